"""``python -m mc simulate``: JSON output, Parquet time history, and bad input handling.

The JSON output and the time history are checked on a real ``python -m mc`` process (exit status 0: one
JSON line and nothing else on stdout); the text output and the bad files with ``mc.cli.main`` in this
process (``fixtures.cli``: exit status, stdout and stderr as the process has them).
"""
import json
import math
import re

import pytest

from conftest import CAMPAIGNS
from fixtures.cli import mc_in_process, mc_process

STABLE_KEYS = ("status", "reason", "time_of_flight", "propellant_used", "total_impulse", "final_mass",
               "eps_rl", "eps_rm", "eps_vk", "eps_vl", "eps_vm", "sma", "ecc", "inc",
               "perigee_alt", "apogee_alt", "max_q", "max_accel", "n_updates")


def test_simulate_json_and_trajectory(tmp_path):
    out_file = tmp_path / "traj.parquet"
    p = mc_process("simulate", CAMPAIGNS / "thesis-comparison.toml", "--json", "--trajectory", out_file)
    assert p.returncode == 0, p.stderr
    lines = [ln for ln in p.stdout.splitlines() if ln.strip()]
    assert len(lines) == 1, "--json prints exactly one JSON object"
    d = json.loads(lines[0])
    for k in STABLE_KEYS:
        assert k in d, f"missing key {k}"
    assert d["status"] == "ok" and d["reason"] == ""
    for k in STABLE_KEYS[2:]:
        assert isinstance(d[k], (int, float)) and math.isfinite(d[k]), k
    assert isinstance(d["n_updates"], int)
    assert abs(d["eps_rl"]) < 1.0 and abs(d["eps_vk"]) < 0.1
    # the time history
    import pyarrow.parquet as pq

    tab = pq.read_table(out_file)
    df = tab.to_pandas()
    for col in ("t", "x", "y", "z", "vx", "vy", "vz", "mass", "altitude", "mach", "q", "thrust", "stage"):
        assert col in df.columns, col
    meta = {k.decode(): v.decode() for k, v in (tab.schema.metadata or {}).items()}
    assert meta.get("unit.t") == "s" and meta.get("unit.x") == "m"
    # (the row order at the cut-off is checked in test_core_thesis_cases.test_time_history_ends_at_cutoff)
    assert (df["t"].iloc[:-2].diff().dropna() > 0).all(), "time not increasing"
    assert df["t"].iloc[0] == pytest.approx(-5.0)  # release, 5 s before ignition
    assert df["t"].iloc[-1] == pytest.approx(d["time_of_flight"], abs=1e-9)
    last = df.iloc[-1]
    assert last["x"] == pytest.approx(d["rx"]) and last["vy"] == pytest.approx(d["vy"])
    assert df["mass"].iloc[0] == pytest.approx(6500.0) and last["mass"] == pytest.approx(d["final_mass"])
    assert df["altitude"].iloc[0] == pytest.approx(10000.0)
    assert df["altitude"].max() < 300e3 and df["q"].max() == pytest.approx(d["max_q"], rel=0.05)


def test_simulate_text_output():
    p = mc_in_process("simulate", CAMPAIGNS / "thesis-scenario-1.toml")
    assert p.returncode == 0, p.stderr
    assert "thesis-scenario-1" in p.stdout and "status            ok" in p.stdout


BASE = (CAMPAIGNS / "thesis-comparison.toml").read_text()


def _sub(pattern, repl, text=BASE):
    new, n = re.subn(pattern, repl, text, count=1, flags=re.M)
    assert n == 1, pattern
    return new


BAD = {
    "missing-key": (lambda: _sub(r"^diameter_m = .*$", ""), "vehicle.diameter_m"),
    "wrong-type": (lambda: _sub(r"^diameter_m = .*$", 'diameter_m = "0.8"'), "vehicle.diameter_m"),
    "unknown-key": (lambda: _sub(r"^diameter_m = .*$", "diameter_m = 0.8\ncolour = 'red'"), "vehicle.colour"),
    "negative-mass": (lambda: _sub(r"^liftoff_mass_kg = .*$", "liftoff_mass_kg = -6500.0"),
                      "vehicle.liftoff_mass_kg"),
    "negative-propellant": (lambda: _sub(r"^propellant_kg = 4800.0.*$", "propellant_kg = -10.0"),
                            "vehicle.stage[1].propellant_kg"),
    "negative-step": (lambda: _sub(r"^step_s = .*$", "step_s = -0.1"), "simulation.step_s"),
    "target-below-release": (lambda: _sub(r"^altitude_m = 270000.0.*$", "altitude_m = 5000.0"),
                             "target.altitude_m"),
    "unreadable-toml": (lambda: BASE.replace("[vehicle]", "[vehicle\n"), None),
    "missing-file": (None, None),
}


@pytest.mark.flight_free
@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_scenario_files(case, tmp_path):
    make, key = BAD[case]
    f = tmp_path / f"bad-{case}.toml"
    if make is not None:
        f.write_text(make())
    traj = tmp_path / "never.parquet"
    p = mc_in_process("simulate", f, "--json", "--trajectory", traj)
    assert p.returncode == 2, (p.returncode, p.stderr)
    err = p.stderr.strip().splitlines()
    assert len(err) == 1, f"stderr must be one line, got: {p.stderr!r}"
    assert "Traceback" not in p.stderr
    assert f.name in err[0], err[0]
    if key is not None:
        assert key in err[0], err[0]
    assert p.stdout.strip() == ""
    assert not traj.exists(), "a trajectory was written for a bad scenario"
    assert sorted(x.name for x in tmp_path.iterdir()) == ([f.name] if make else [])
