"""Scenario files of schema version 2 (engine sets, an event sequence, a pad, a target by its
elements): campaigns/delta-iii.toml against the record built field by field
(tests/test_vehicle_kernels.py), the optimum's problem against the benchmark's own statement, a
500-run-shaped campaign, and the bad inputs the issue names, each one line naming the key."""
import math
import re
from pathlib import Path

import numpy as np
import pytest

from conftest import CAMPAIGNS
from core.flight import simulate_batch
from core.params import STATUS
from mc.cli import main
from mc.inputs.scenario import load_scenario

DELTA = CAMPAIGNS / "delta-iii.toml"


def test_the_delta_iii_file_builds_the_benchmarks_record():
    from test_vehicle_kernels import delta_iii

    got = load_scenario(DELTA).records(1)
    want = delta_iii(guide=("burnout", 0))
    for f in ("m0", "g_m0", "mu", "re", "atmo_on", "rho0", "h_scale", "area", "gr_count", "gr_n", "gr_tvac",
              "gr_mdot", "gr_prop", "gr_dry", "tgt_a", "tgt_e", "ol_rise", "ol_kick", "ol_kick_time", "law",
              "peg_downrange"):
        assert np.allclose(got[f], want[f], rtol=1e-12, atol=0), f
    assert np.allclose(got["tgt_h"], want["tgt_h"], atol=1e-12) and np.allclose(got["tgt_p"], want["tgt_p"], atol=1e-12)
    assert np.allclose(got["omega"], want["omega"], atol=1e-18) and np.allclose(got["v0"], want["v0"], atol=1e-9)
    o = simulate_batch(got)[0]
    assert STATUS[int(o["status"])] == "ok"
    assert o["final_mass"] > 7529.71 * 0.985


@pytest.mark.flight_free  # the phases' small kernel only
def test_the_optimums_problem_is_the_benchmarks_statement():
    from core.reference.ascent import ascent_problem, delta_iii_problem

    p = ascent_problem(load_scenario(DELTA).records(1))
    q = delta_iii_problem()
    assert len(p["phases"]) == len(q["phases"])
    for a, b in zip(p["phases"], q["phases"]):
        for f in ("duration_s", "free", "max_duration_s", "thrust_n", "mass_flow_kg_s", "exit_area_m2"):
            x, y = getattr(a, f), getattr(b, f)
            assert (x == y) if x is None or isinstance(x, bool) else x == pytest.approx(y, rel=1e-12), f
        assert a.mass_drop_kg == pytest.approx(b.mass_drop_kg, abs=1e-9)
    assert p["environment"] == q["environment"]
    assert np.allclose(p["start"].state, q["start"].state, atol=1e-6) and p["start"].mass_kg == q["start"].mass_kg
    for f in ("a_m", "e", "i", "raan", "argp"):
        assert getattr(p["target"], f) == pytest.approx(getattr(q["target"], f), abs=1e-12), f


def test_the_monte_carlo_campaign_flies_and_meets_its_element_requirements(tmp_path):
    out = tmp_path / "mc"
    assert main(["run", str(CAMPAIGNS / "delta-iii-monte-carlo.toml"), "--out", str(out), "--runs", "40",
                 "--jobs", "1", "--quiet"]) == 0
    import pandas as pd

    d = pd.read_parquet(out / "runs")
    assert (d["status"] == "ok").all()
    assert (d["sma_error"].abs() < 20e3).all() and (d["ecc_error"].abs() < 0.002).all()
    assert (np.degrees(d["inc_error"].abs()) < 0.05).all() and (np.degrees(d["argp_error"].abs()) < 0.2).all()
    assert d["final_mass"].std() > 10.0  # the dispersions reach the delivered mass


BAD = [
    ("a missing set", lambda t: t.replace('set = "srb_air"\nat = { burnout = "srb_ground" }',
                                           'set = "srb_airr"\nat = { burnout = "srb_ground" }', 1),
     "sequence[3].set", "'srb_airr' is not an engine set"),
    ("a cycle", lambda t: t.replace('event = "guidance"                # PEG takes over from the open-loop steering as the first solids drop\nat = { burnout = "srb_ground" }',
                                    'event = "guidance"\nname = "a"\nat = { after = "b" }\n\n[[sequence]]\nevent = "drop"\nname = "b"\nmass_kg = 10.0\nat = { after = "a" }'),
     "sequence[5].at", "a loop of events"),
    ("a negative thrust table", lambda t: t.replace('thrust_vac_n = 1083100.0\npropellant_kg = 95550.0\nburn_time_s = 261.0',
                                                   'isp_s = 300.0\npropellant_kg = 95550.0\nthrust_table = { time_s = [0.0, 261.0], thrust_n = [-1.0, 5.0] }'),
     "vehicle.engine_set[3].thrust_table.thrust_n", ">= 0 everywhere"),
    ("an empty thrust table", lambda t: t.replace('thrust_vac_n = 1083100.0\npropellant_kg = 95550.0\nburn_time_s = 261.0',
                                                 'isp_s = 300.0\npropellant_kg = 95550.0\nthrust_table = { time_s = [], thrust_n = [] }'),
     "vehicle.engine_set[3].thrust_table.time_s", "at least 2"),
    ("a jettison before ignition", lambda t: t.replace('set = "srb_air"\nat = { burnout = "srb_air" }',
                                                      'set = "srb_air"\nat = { time_s = 10.0 }'),
     "sequence[6].at", "before it ignites"),
    ("an unreachable inclination", lambda t: t.replace("inclination_deg = 28.5", "inclination_deg = 20.0"),
     "target.inclination_deg", "cannot be reached from latitude 28.5"),
    ("an IGM law on an elliptic target", lambda t: t.replace('law = "peg"', 'law = "igm-thesis"'),
     "guidance.law", "use \"peg\""),
    ("a condition that changes the thrust", lambda t: t.replace('set = "upper"\nat = { burnout = "core" }',
                                                               'set = "upper"\nat = { altitude_m = 100000.0 }'),
     "sequence[8].at", "only a 'drop' or the 'guidance'"),
]


@pytest.mark.flight_free  # refused before any flight (exit status 2)
@pytest.mark.parametrize("case, edit, key, words", BAD, ids=[c[0] for c in BAD])
def test_bad_input_is_one_line_naming_the_key(tmp_path, capsys, case, edit, key, words):
    text = DELTA.read_text()
    bad = edit(text)
    assert bad != text, "the edit did not apply"
    f = tmp_path / "bad.toml"
    f.write_text(bad)
    assert main(["simulate", str(f)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"error: {f}: {key}: "), err
    assert words in err[0], err[0]


@pytest.fixture(scope="module")
def delta_optimum():
    pytest.importorskip("casadi")
    from core.reference.ascent import ascent_problem, solve_ascent

    rec = load_scenario(DELTA).records(1)
    return rec, solve_ascent(**ascent_problem(rec))


def test_the_optimums_control_flown_by_the_simulators_rk4_reaches_the_orbit(delta_optimum):
    """The optimum's control re-flown by the simulator's own equations and RK4 stage
    (core.reference.replay.replay_ascent_record): at the transcription's own steps it lands on the
    NLP's end state (one model, two codes: 0.4 um measured); at 1/8 of them it converges on the
    DOP853 re-flight (3.1 cm, the transcription's RK4 error at its 4 s steps) and the orbit's
    elements: a within 1 m, e 1.1e-8, i, RAAN, argp within 1e-6 deg."""
    from core.reference.replay import replay_ascent_record

    rec, res = delta_optimum
    assert res.converged
    same = replay_ascent_record(rec, res, refine=1)
    assert same["position_diff"] < 1e-4 and same["velocity_diff"] < 1e-7 and abs(same["mass_diff"]) < 1e-6
    fine = replay_ascent_record(rec, res, refine=8)
    assert abs(fine["position_diff"] - res.replay.position_diff) < 1e-3 * res.replay.position_diff + 1e-3
    e = fine["element_errors"]
    assert abs(e["a"]) < 5.0 and abs(e["e"]) < 1e-6
    for k in ("i", "raan", "argp"):
        assert abs(math.degrees(e[k])) < 1e-6, k
    assert fine["min_altitude"] >= -1e-6
