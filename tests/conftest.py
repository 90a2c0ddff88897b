"""Shared helpers of the core tests: scenario records and one batch of nominal runs."""
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

CAMPAIGNS = ROOT / "campaigns"
THESIS_CASES = ("thesis-comparison", "thesis-scenario-1", "thesis-scenario-2", "thesis-mc-nominal")


def scenario_records(name, n=1, **overrides):
    """Run records of a scenario in campaigns/, with record fields overridden (``dt=0.2``)."""
    from mc.scenario import load_scenario

    recs = load_scenario(CAMPAIGNS / f"{name}.toml").records(n)
    for k, v in overrides.items():
        recs[k] = v
    return recs


@pytest.fixture(scope="session")
def nominal_results():
    """Outputs of the four thesis scenarios at their own step (one compiled batch)."""
    from core.sim import simulate_batch

    recs = np.concatenate([scenario_records(n) for n in THESIS_CASES])
    out = simulate_batch(recs)
    return {n: (recs[i], out[i]) for i, n in enumerate(THESIS_CASES)}
