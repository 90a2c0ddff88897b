"""Campaign-level scenario overrides: applied before the scenario's validation, stored, re-applied by rerun."""
import json
import re
from pathlib import Path

import numpy as np
import pytest

import mc
from mc import dataset as ds
from mc.inputs.campaign import load_campaign, scenario_from_manifest
from mc.cli import main

from fixtures.session import PROCESSES

ROOT = Path(__file__).resolve().parents[1]
NOMINAL = ROOT / "campaigns" / "thesis-mc-nominal.toml"

BASE = f"""schema_version = 1
name = "ovr"
scenario = "{NOMINAL}"
runs = 12
seed = 5
sampling = "random"
chunk_size = 6
{{overrides}}
[[dispersion]]
name = "mdot"
paths = ["vehicle.stage[1].mass_flow_kg_s", "vehicle.stage[2].mass_flow_kg_s"]
distribution = {{{{ dist = "uniform", half_width = 2.0 }}}}

[[dispersion]]
name = "bias_x"
path = "sensor.bias_m_s2.x"
distribution = {{{{ dist = "normal", sigma = 0.01 }}}}
"""

OVERRIDES = """
[overrides]
"guidance.law" = "igm-flight"
"guidance.update_period_s" = 2.0
"sensor.noise_m_s2" = 0.02
"sensor.bias_m_s2.y" = 0.003
"vehicle.stage[2].propellant_kg" = 1500.0
"""


def _campaign(tmp_path, name, overrides):
    f = tmp_path / f"{name}.toml"
    f.write_text(BASE.format(overrides=overrides))
    return f


def test_overrides_reach_the_records_and_the_physics(tmp_path):
    plain = load_campaign(_campaign(tmp_path, "plain", ""))
    camp = load_campaign(_campaign(tmp_path, "ovr", OVERRIDES))
    d = camp.scenario.data
    assert d["guidance"]["law"] == "igm-flight" and d["guidance"]["update_period_s"] == 2.0
    assert d["sensor"]["noise_m_s2"] == 0.02 and d["sensor"]["bias_m_s2"] == [0.0, 0.003, 0.0]
    assert d["vehicle"]["stage"][1]["propellant_kg"] == 1500.0
    assert plain.scenario.data["guidance"]["law"] == "igm-thesis"
    # the dispersions start from the overridden nominal; the other override values are in every record
    from core.params import LAWS
    from mc.inputs.campaign import RecordBuilder
    values, seeds = camp.sample()
    cols = [i["column"] for i in camp.inputs()]
    R = RecordBuilder(camp.scenario, camp.inputs())(np.column_stack([values[c] for c in cols]), seeds)
    assert (R["law"] == LAWS["igm-flight"]).all() and (R["upd"] == 2.0).all() and (R["acc_noise"] == 0.02).all()
    assert (R["st_prop"][:, 1] == 1500.0).all() and (R["acc_bias"][:, 1] == 0.003).all()
    assert np.array_equal(R["acc_bias"][:, 0], values["sensor.bias_m_s2.x"])  # dispersed on top
    # and they change the flights: 2 s major cycles give more guidance updates than the thesis's 5 s
    mc.run_campaign(camp, tmp_path / "o")
    mc.run_campaign(plain, tmp_path / "p")
    o, p = mc.load_dataset(tmp_path / "o"), mc.load_dataset(tmp_path / "p")
    assert np.array_equal(o["vehicle.stage[1].mass_flow_kg_s"], p["vehicle.stage[1].mass_flow_kg_s"])
    assert (o["n_updates"] > 1.5 * p["n_updates"]).all()
    assert not np.array_equal(o["final_mass"], p["final_mass"])
    man = ds.read_manifest(tmp_path / "o")
    assert man["overrides"] == {"guidance.law": "igm-flight", "guidance.update_period_s": 2.0,
                                "sensor.noise_m_s2": 0.02, "sensor.bias_m_s2.y": 0.003,
                                "vehicle.stage[2].propellant_kg": 1500.0}
    assert man["guidance_law"] == "igm-flight"
    assert scenario_from_manifest(man).data == camp.scenario.data


@pytest.mark.xdist_group(PROCESSES)
def test_rerun_applies_the_stored_overrides(tmp_path, capsys):
    camp = _campaign(tmp_path, "ovr", OVERRIDES)
    d = tmp_path / "o"
    assert main(["run", str(camp), "--out", str(d), "--quiet", "--jobs", "2"]) == 0
    capsys.readouterr()
    camp.unlink()  # rerun reads the manifest, not the file
    df = mc.load_dataset(d)
    for rid in (0, 7, 11):
        assert main(["rerun", str(d), "--run", str(rid), "--json"]) == 0
        got = json.loads(capsys.readouterr().out)
        assert got["reproduced"] is True and got["n_updates"] == df.loc[rid, "n_updates"]


def test_flight_campaign_by_overrides_equals_the_flight_scenario_file(tmp_path):
    # campaigns/flight-igm-monte-carlo.toml selects the flight law by [overrides] on the thesis nominal;
    # the same campaign on thesis-mc-nominal-flight.toml (no overrides) gives a byte-identical dataset
    text = (ROOT / "campaigns" / "flight-igm-monte-carlo.toml").read_text()
    assert '"guidance.law" = "igm-flight"' in text
    ovr = tmp_path / "by-overrides.toml"
    ovr.write_text(text.replace('scenario = "thesis-mc-nominal.toml"', f'scenario = "{NOMINAL}"'))
    body = re.sub(r"(?ms)^\[overrides\]\n.*?\n\n", "", text)
    assert '"guidance.law"' not in body
    fil = tmp_path / "by-file.toml"
    fil.write_text(body.replace('scenario = "thesis-mc-nominal.toml"',
                                f'scenario = "{ROOT / "campaigns" / "thesis-mc-nominal-flight.toml"}"'))
    mc.run_campaign(ovr, tmp_path / "a", runs=24)
    mc.run_campaign(fil, tmp_path / "b", runs=24)
    parts = lambda q: {f.name: f.read_bytes() for f in sorted((q / "runs").glob("part-*"))}  # noqa: E731
    assert parts(tmp_path / "a") == parts(tmp_path / "b") and len(parts(tmp_path / "a")) == 1
    a, b = load_campaign(ovr).scenario.data, load_campaign(fil).scenario.data
    assert a["guidance"] == b["guidance"] and a["sensor"] == b["sensor"]
