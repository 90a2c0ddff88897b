"""``mc simulate`` prints its readable summary for a flight of every status (no traceback on the
values a failed flight does not have: time of flight, apogee, ...), and the figures it prints are
the run's (checked against ``--json`` and, where one exists, an analytic value).

Each status is produced by a real flight of a shipped scenario with one value changed.
"""
import json
import math
import re

import pytest

from conftest import CAMPAIGNS

from mc.cli import main

#: status -> (scenario, [(text in the file, replacement)])
CASES = {
    "ok": ("thesis-comparison", []),
    # cut off on a 270 km circle, but the floor is above it
    "missed_orbit": ("thesis-comparison", [("min_perigee_altitude_m = 100000.0", "min_perigee_altitude_m = 300000.0")]),
    # 300 kg in stage 2: 10 s of burn, the guidance wants ~45 s
    "propellant_depleted": ("thesis-comparison", [("propellant_kg = 1550.0", "propellant_kg = 300.0")]),
    # the case: flight IGM aimed at 400 km falls back (the IGM cannot reach it from this release)
    "ground_impact": ("thesis-mc-nominal-flight", [("altitude_m = 220000.0", "altitude_m = 400000.0")]),
    "time_limit": ("thesis-comparison", [("max_time_s = 600.0", "max_time_s = 50.0")]),
    "guidance_not_converged": ("thesis-comparison", [("max_iterations = 100", "max_iterations = 1")]),
    # y1 = tau - 105 changes sign within the flight: det F < 0 (Cauchy-Schwarz fails for a weight of both signs)
    "guidance_singular": ("thesis-comparison-e-guidance",
                          [("coefficients = [352.56, -5.453594056158754, 0.02479167421763324]",
                            "coefficients = [-105.0, 1.0, 0.0]")]),
    # a finite but absurd drag multiplier: the drag overflows to inf in the first step
    "non_finite_state": ("thesis-mc-nominal", [("diameter_m = 0.8 ", "diameter_m = 0.8\ncd_scale = 1e300 ")]),
}


def _scenario(tmp_path, status):
    base, subs = CASES[status]
    text = (CAMPAIGNS / f"{base}.toml").read_text()
    for a, b in subs:
        assert text.count(a) >= 1, a
        text = text.replace(a, b, 1)
    p = tmp_path / f"{status}.toml"
    p.write_text(text)
    return p


def _simulate(capsys, path, *extra):
    rc = main(["simulate", str(path), *extra])
    out = capsys.readouterr()
    return rc, out.out, out.err


@pytest.mark.parametrize("status", list(CASES))
def test_readable_summary_for_every_status(tmp_path, capsys, status):
    p = _scenario(tmp_path, status)
    rc, js, _ = _simulate(capsys, p, "--json")
    assert rc == 0
    d = json.loads(js)
    assert d["status"] == status, (d["status"], d["reason"])
    rc, text, err = _simulate(capsys, p)
    assert rc == 0 and "Traceback" not in text + err
    lines = text.splitlines()
    assert lines[1].startswith(f"status            {status}")
    if status != "ok":
        assert d["reason"] and d["reason"] in lines[1]
    # every figure printed is the run's: time of flight (or the event time), propellant, final mass
    if d["time_of_flight"] is None:
        assert f"- (no cut-off; the run ended at t = {d['t_event']:.3f} s)" in text
        assert "not an insertion" in text
    else:
        assert f"time of flight    {d['time_of_flight']:.3f} s" in text
        assert "insertion errors (klm frame at the insertion point)" in text
    assert f"propellant used   {d['propellant_used']:.2f} kg" in text
    assert f"final mass        {d['final_mass']:.2f} kg" in text
    # a missing value prints as "-", a present one as its number
    for key, label, scale, fmt in (("apogee_alt", "apogee", 1e-3, ".3f"), ("max_accel", "max acceleration", 1, ".2f")):
        m = re.search(rf"{label}\s+(\S+)", text)
        assert m, label
        assert m.group(1) == ("-" if d[key] is None else format(d[key] * scale, fmt)), (key, m.group(1))
    # mass bookkeeping (no jettison in these vehicles): what is left plus what burned is the liftoff mass
    assert d["final_mass"] + d["propellant_used"] == pytest.approx(6500.0, rel=1e-12)


def test_failure_figures_against_analytic_values(tmp_path, capsys):
    # stage 2's 300 kg at 30 kg/s: burnout 10 s after its ignition at 160 + 5 s (stage 1 timer + coast)
    rc, js, _ = _simulate(capsys, _scenario(tmp_path, "propellant_depleted"), "--json")
    d = json.loads(js)
    assert d["t_event"] == pytest.approx(175.0, abs=1e-6)
    assert d["propellant_used"] == pytest.approx(4800.0 + 300.0, rel=1e-10)
    # the time limit: 50 s of full thrust at 30 kg/s
    rc, js, _ = _simulate(capsys, _scenario(tmp_path, "time_limit"), "--json")
    d = json.loads(js)
    assert d["t_event"] == pytest.approx(50.0, abs=1e-9)
    assert d["propellant_used"] == pytest.approx(1500.0, rel=1e-10)
    # the ground impact ends below the ground, within one step's descent
    rc, js, _ = _simulate(capsys, _scenario(tmp_path, "ground_impact"), "--json")
    d = json.loads(js)
    assert d["altitude"] < 0.0 and math.isfinite(d["t_event"]) and d["time_of_flight"] is None


@pytest.mark.flight_free
@pytest.mark.parametrize("status", ["exception", "invalid_input"])
def test_summary_of_a_run_that_was_not_flown(status):
    # the rows the engine writes without a flight (invalid_input, exception) have no outputs at all
    from core.params import STATUS
    from mc.cli.simulate import _fmt_outputs
    from mc.dataset import failed_rows, outputs_dict

    code = {v: k for k, v in STATUS.items()}[status]
    text = _fmt_outputs("x", outputs_dict(failed_rows(1, code)[0]))
    assert f"status            {status}" in text and "- (no flight)" in text


def test_a_non_finite_state_in_the_release_drop_is_non_finite_state(tmp_path, capsys):
    """The Table 4.1 case falls 5 s before ignition; a drag scale of 1e300 makes the fall's state
    infinite at its first step: non_finite_state at t = -5 s (it was recorded as a guidance failure)."""
    text = (CAMPAIGNS / "thesis-comparison.toml").read_text()
    assert "drop_s = 5.0" in text and text.count("diameter_m = 0.8 ") == 1
    p = tmp_path / "drop.toml"
    p.write_text(text.replace("diameter_m = 0.8 ", "diameter_m = 0.8\ncd_scale = 1e300 ", 1))
    rc, js, _ = _simulate(capsys, p, "--json")
    d = json.loads(js)
    assert rc == 0 and d["status"] == "non_finite_state", (d["status"], d["reason"])
    assert d["t_event"] == pytest.approx(-5.0) and d["propellant_used"] == 0.0
