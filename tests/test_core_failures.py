"""Runs that do not reach orbit end with a status code, never an exception."""
import math

import numpy as np
import pytest

from core.params import (STATUS, STATUS_GROUND, STATUS_NOT_CONVERGED, STATUS_OK,
                         STATUS_TIMEOUT)
from core.flight import simulate_batch

from conftest import scenario_records


def test_vehicle_unknown_to_guidance_ends_with_a_status():
    """Truth dispersed, guidance knowledge nominal (mdot 30 kg/s, m0 6500 kg, Isp 400 s)."""
    cases = [
        dict(st_mdot=32.0), dict(st_mdot=28.0), dict(m0=6800.0), dict(st_isp=380.0),
        dict(st_mdot=32.0, m0=6800.0, st_isp=380.0), dict(st_mdot=28.0, st_isp=420.0),
        dict(m0=6200.0), dict(cd_scale=3.0), dict(rho_scale=2.0),
    ]
    recs = np.concatenate([scenario_records("thesis-mc-nominal") for _ in cases])
    for i, c in enumerate(cases):
        for k, v in c.items():
            recs[k][i] = v
    out = simulate_batch(recs)
    for c, o in zip(cases, out):
        code = int(o["status"])
        assert code in STATUS and STATUS[code] != "exception", f"{c}: status {code}"
        assert math.isfinite(o["t_event"]), c
        assert np.isfinite([o["rx"], o["ry"], o["rz"], o["vx"], o["vy"], o["vz"], o["final_mass"]]).all(), c
        if code == STATUS_OK:
            assert 150.0 < o["time_of_flight"] < 260.0, c
        # mass bookkeeping holds whatever the ending (no jettison in this vehicle)
        assert o["final_mass"] + o["propellant_used"] == pytest.approx(recs["m0"][0] if "m0" not in c else c["m0"])
    # drag is not in the guidance's model, but the guidance closes the loop on the (perfectly
    # known) state: tripled Cd or doubled density still reach the orbit
    for c, o in zip(cases, out):
        if set(c) <= {"cd_scale", "rho_scale"}:
            assert int(o["status"]) == STATUS_OK, c
            assert abs(o["eps_rl"]) < 1.0 and max(abs(o["eps_vk"]), abs(o["eps_vl"])) < 0.1, c
    # NB: status "ok" means the cut-off was reached, not that the orbit was: with the true mass
    # flow 32 kg/s (guidance: 30) the run cuts off with eps_vl of about 1 km/s


def test_forced_propellant_depleted():
    rec = scenario_records("thesis-mc-nominal")
    rec["st_prop"][0, 1] = 50.0  # 50 kg in the last stage: 1.67 s of burn
    rec["m0"] = 6500.0
    o = simulate_batch(rec)[0]
    assert STATUS[int(o["status"])] == "propellant_depleted", STATUS[int(o["status"])]
    assert o["t_event"] == pytest.approx(165.0 + 50.0 / 30.0, abs=1e-6)
    assert o["propellant_used"] == pytest.approx(4800.0 + 50.0, rel=1e-10)
    assert math.isnan(o["time_of_flight"])


def test_forced_guidance_not_converged():
    rec = scenario_records("thesis-comparison", maxit=1)
    o = simulate_batch(rec)[0]
    assert int(o["status"]) == STATUS_NOT_CONVERGED, STATUS[int(o["status"])]
    assert o["n_updates"] == 1 and o["iter_last"] == 1
    assert o["t_event"] == pytest.approx(0.0, abs=1e-9)  # the first solution, at ignition


def test_forced_ground_impact_during_drop():
    rec = scenario_records("thesis-comparison")
    rec["r0"][0, 1] = rec["re"][0] + 800.0  # released at 800 m ...
    rec["v0"][0] = (300.0, -250.0, 0.0)  # ... diving at 40 deg; 5 s drop
    o = simulate_batch(rec)[0]
    assert int(o["status"]) == STATUS_GROUND, STATUS[int(o["status"])]
    # free fall from 800 m at -250 m/s: y(t) = 800 - 250 t - g t^2 / 2 hits zero at ~3.0 s
    g = rec["mu"][0] / rec["re"][0] ** 2
    t_hit = (-250.0 + math.sqrt(250.0 ** 2 + 2 * g * 800.0)) / g
    assert -5.0 + t_hit <= o["t_event"] <= -5.0 + t_hit + rec["dt"][0] + 1e-9
    assert o["altitude"] < 0.0 and o["altitude"] > -300.0 * rec["dt"][0]
    assert o["propellant_used"] == 0.0


def test_forced_ground_impact_under_power():
    rec = scenario_records("thesis-mc-nominal")
    rec["r0"][0, 1] = rec["re"][0] + 400.0
    rec["v0"][0] = (200.0, -300.0, 0.0)  # 1.8 m/s^2 of thrust cannot stop this dive
    o = simulate_batch(rec)[0]
    assert int(o["status"]) == STATUS_GROUND, STATUS[int(o["status"])]
    assert 0.0 < o["t_event"] < 2.0
    assert o["propellant_used"] == pytest.approx(30.0 * o["t_event"], rel=1e-9)


def test_forced_time_limit():
    rec = scenario_records("thesis-comparison", tmax=50.0)
    o = simulate_batch(rec)[0]
    assert int(o["status"]) == STATUS_TIMEOUT, STATUS[int(o["status"])]
    assert o["t_event"] == pytest.approx(50.0, abs=1e-9)
    assert o["propellant_used"] == pytest.approx(30.0 * 50.0, rel=1e-10)


def test_reasons_in_words():
    from mc.dataset import outputs_dict

    rec = np.concatenate([scenario_records("thesis-comparison", tmax=50.0),
                          scenario_records("thesis-comparison", maxit=1)])
    out = simulate_batch(rec)
    d = [outputs_dict(o) for o in out]
    assert d[0]["status"] == "time_limit" and "50.00" in d[0]["reason"]
    assert d[1]["status"] == "guidance_not_converged" and "1 iterations" in d[1]["reason"]
