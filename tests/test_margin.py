"""Margin outputs: propellant left in the burning stage at the end of a run and its delta-v.

References are independent of the kernel's bookkeeping: the loads and burn times of the
scenario (stage 1 burns its timer or runs dry, whatever the kernel does), the propellant
used reported by the run, the mass at stage-2 ignition read from the time history, and
Tsiolkovsky's equation evaluated here.
"""
import math

import numpy as np
import pytest

from core.params import STATUS, STATUS_DEPLETED, STATUS_GROUND, STATUS_OK
from core.flight import simulate_batch, simulate_one

from conftest import scenario_records

G0 = 9.80665


def _tsiolkovsky(vex, m_end, left):
    return vex * math.log(m_end / (m_end - left))


@pytest.mark.parametrize("mdot", [28.0, 30.0, 31.5])
def test_igm_margin_is_the_last_stage_load_less_its_burn(mdot):
    """Thesis MC nominal with the true mass flow changed: stage 1 burns its 160 s timer (28,
    30 kg/s: 4480 / 4800 kg) or runs dry (31.5 kg/s: 4800 kg at 152.4 s); stage 2 burns the rest
    of the run's propellant_used; what it has left is the margin."""
    rec = scenario_records("thesis-mc-nominal")
    rec["st_mdot"][0, :2] = mdot
    o = simulate_batch(rec)[0]
    assert int(o["status"]) in (STATUS_OK, 7), STATUS[int(o["status"])]  # ok or missed_orbit: cut off
    s1 = min(4800.0, 160.0 * mdot)
    left = 1550.0 - (o["propellant_used"] - s1)
    assert o["propellant_margin"] == pytest.approx(left, abs=1e-6)
    assert o["dv_margin"] == pytest.approx(_tsiolkovsky(400.0 * G0, o["final_mass"], left), rel=1e-12)
    assert 100.0 < o["propellant_margin"] < 400.0


def test_margin_on_the_thesis_cases(nominal_results):
    """All four thesis cases: stage 1 burns its whole 4800 kg; margin = 6350 kg loaded - used."""
    for name, (rec, o) in nominal_results.items():
        loaded = float(np.sum(rec["st_prop"][: int(rec["n_stages"])]))
        assert o["propellant_margin"] == pytest.approx(loaded - o["propellant_used"], abs=1e-6), name
        vex = float(rec["st_isp"][1]) * float(rec["g0"])
        assert o["dv_margin"] == pytest.approx(_tsiolkovsky(vex, o["final_mass"], o["propellant_margin"]),
                                               rel=1e-12), name


def test_margin_of_a_depleted_run_is_zero():
    rec = scenario_records("thesis-mc-nominal")
    rec["st_prop"][0, 1] = 50.0
    o = simulate_batch(rec)[0]
    assert int(o["status"]) == STATUS_DEPLETED
    assert o["propellant_margin"] == pytest.approx(0.0, abs=1e-9)
    assert o["dv_margin"] == pytest.approx(0.0, abs=1e-6)


def test_margin_of_a_run_ending_outside_a_burn_is_nan():
    """Ground impact during the release drop (released 10 m up, 5 s drop): no stage burns."""
    rec = scenario_records("thesis-comparison")
    rec["r0"][0, 1] = rec["re"][0] + 10.0
    o = simulate_batch(rec)[0]
    assert int(o["status"]) == STATUS_GROUND and o["t_event"] < 0.0
    assert math.isnan(o["propellant_margin"]) and math.isnan(o["dv_margin"])


def test_margin_at_a_stage_1_failure_is_what_stage_1_has_left():
    """Guidance not converged at ignition (one iteration allowed): stage 1 still holds all 4800 kg."""
    rec = scenario_records("thesis-comparison", maxit=1)
    o = simulate_batch(rec)[0]
    assert o["t_event"] == 0.0
    assert o["propellant_margin"] == pytest.approx(4800.0, abs=1e-9)
    assert o["dv_margin"] == pytest.approx(_tsiolkovsky(400.0 * G0, 6500.0, 4800.0), rel=1e-12)


def test_e_guidance_margin_from_the_throttled_burn():
    """E guidance throttles: the stage-2 burn is its mass at ignition (time history) less the final mass."""
    rec = scenario_records("thesis-comparison-e-guidance")
    rec["st_prop"][0, 1] = 1700.0  # room left in stage 2 (the shipped design burns all 1550 kg)
    rec["m0"] = 6650.0
    o, traj = simulate_one(rec, trajectory=True)
    o = o[0]
    assert int(o["status"]) == STATUS_OK, STATUS[int(o["status"])]
    t = traj[:, 0]
    m_ign2 = traj[np.flatnonzero(np.isclose(t, 165.0))[0], 7]  # mass at stage-2 ignition (after the coast)
    left = 1700.0 - (m_ign2 - o["final_mass"])
    assert left > 1.0
    assert o["propellant_margin"] == pytest.approx(left, abs=1e-6)
    assert o["dv_margin"] == pytest.approx(_tsiolkovsky(400.0 * G0, o["final_mass"], left), rel=1e-12)
