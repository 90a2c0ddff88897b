"""Shared helpers of the tests: scenario records, one batch of nominal runs, the engine tests' small
campaign; the fixtures by domain in ``tests/fixtures/`` (the session's one compile of the kernels and
the order of the tests, the command line, the optimum, the reports)."""
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

pytest_plugins = ["fixtures.session", "fixtures.optimum", "fixtures.reports"]

CAMPAIGNS = ROOT / "campaigns"
THESIS_CASES = ("thesis-comparison", "thesis-scenario-1", "thesis-scenario-2", "thesis-mc-nominal")


def scenario_records(name, n=1, **overrides):
    """Run records of a scenario in campaigns/, with record fields overridden (``dt=0.2``)."""
    from mc.inputs.scenario import load_scenario

    recs = load_scenario(CAMPAIGNS / f"{name}.toml").records(n)
    for k, v in overrides.items():
        recs[k] = v
    return recs


@pytest.fixture(scope="session")
def nominal_results():
    """Outputs of the four thesis scenarios at their own step (one compiled batch)."""
    from core.flight import simulate_batch

    recs = np.concatenate([scenario_records(n) for n in THESIS_CASES])
    out = simulate_batch(recs)
    return {n: (recs[i], out[i]) for i, n in enumerate(THESIS_CASES)}


#: a small dispersed campaign on the Monte Carlo nominal (three dispersions), for the engine tests
CAMPAIGN_TEXT = """
schema_version = 1
name = "{name}"
scenario = "{scenario}"
runs = {runs}
seed = {seed}
sampling = "{sampling}"
chunk_size = {chunk}

[[dispersion]]
name = "m0"
path = "vehicle.liftoff_mass_kg"
distribution = {{ dist = "normal", sigma = 10.0 }}

[[dispersion]]
name = "mdot"
paths = ["vehicle.stage[1].mass_flow_kg_s", "vehicle.stage[2].mass_flow_kg_s"]
distribution = {{ dist = "uniform", half_width = 2.0 }}

[[dispersion]]
name = "vx0"
path = "release.velocity_m_s.x"
distribution = {{ dist = "uniform", nominal = 300.0, half_width = 30.0 }}

"""
#: the requirement block the engine tests add to it
REQUIREMENT_TEXT = """[[requirement]]
name = "vk"
output = "eps_vk"
abs = true
max = 5.0
"""


def write_campaign(d, name="c", runs=24, seed=3, sampling="random", chunk=8, extra="",
                   scenario=CAMPAIGNS / "thesis-mc-nominal.toml", requirement=True):
    """Write the small test campaign as ``d/name.toml``; return its path."""
    p = Path(d) / f"{name}.toml"
    p.write_text(CAMPAIGN_TEXT.format(name=name, scenario=scenario, runs=runs, seed=seed, sampling=sampling,
                                      chunk=chunk) + (REQUIREMENT_TEXT if requirement else "") + extra)
    return p
