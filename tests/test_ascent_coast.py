"""The ascent optimum with coasts of free length and restarts (core.reference.ascent, core.reference.kepler).

Checks:

(a) the thesis's Table 4.1 case in vacuum (:func:`thesis_problem`: release at 10 km and 300 m/s,
    270 km circular, no altitude below 100 km from stage-2 ignition on): with one restart of
    stage 2 the optimum is at or below the direct optimum -- by more than 300 kg (about 5 %), after
    a coast of about 270 s (the issue's independent pseudospectral figures: > 300 kg, about 290 s;
    bench/restart_optimum_check.py solves the same problems with yapss);
(b) 500 km: direct ascent needs more propellant than the vehicle carries (6 436 kg of 6 350), with
    one restart it is within the load (about 5 780 kg);
(c) a very-high-thrust two-burn transfer from a 200 km to a 500 km circular orbit approaches the
    impulsive Hohmann figures (86.29 + 85.34 m/s, 2 746.1 s between the impulses), and a lower
    thrust never costs less delta-v;
(d) the Kepler coast: energy and angular momentum conserved to 1e-9 relative (numpy and CasADi),
    its state against an integration of the two-body equations, the time to apoapsis;
(e) the path constraints as flown by the independent replay (the floor, a coast's perigee), the
    phase list of :func:`with_restarts`, bad arguments.

Each optimum is solved once per session (a fixture); the file takes 15-30 s on this shared
2-core machine (each Table 4.1 problem 2-6 s, 10-60 Ipopt iterations).
"""
import math

import numpy as np
import pytest

ca = pytest.importorskip("casadi")

from core.reference import kepler  # noqa: E402
from core.reference.ascent import (AltitudeFloor, CircularTarget, CoastPerigee, Environment, Phase,  # noqa: E402
                                   Start, solve_ascent, thesis_problem, with_restarts)

MU, RE = 3.986004418e14, 6_378_137.0
#: the issue's independent figures (pseudospectral, vacuum, from the Table 4.1 release, 100 km floor)
ISSUE_500_DIRECT, ISSUE_500_RESTART, LOADED = 6436.0, 5780.0, 6350.0
#: the impulsive Hohmann transfer 200 -> 500 km circular (notes, section 4a): m/s, s
HOHMANN = (86.29, 85.34, 2746.1)


def _solve(**kw):
    prob = thesis_problem(**kw)
    return solve_ascent(**prob, n_intervals=60, step=2.0)


@pytest.fixture(scope="session")
def table_4_1():
    """Direct and one-restart optima of the Table 4.1 case (270 km, 100 km floor)."""
    return _solve(restarts=0), _solve(restarts=1)


@pytest.fixture(scope="session")
def km500():
    """500 km: direct with stage 2's load relaxed (what it needs), one restart with the load."""
    return _solve(altitude_m=500e3, restarts=0, stage2_propellant_kg=None), _solve(altitude_m=500e3, restarts=1)


def _transfer(accel, n_intervals=20, **restart_cost):
    """The two-burn transfer 200 -> 500 km circular of a 1 000 kg vehicle of 3 km/s exhaust speed
    and ``accel`` m/s^2 at its start; per burn the delta-v ``vex ln(m0/m1)``, and the coast."""
    r1 = RE + 200e3
    start = Start((r1, 0.0, 0.0), (0.0, math.sqrt(MU / r1), 0.0), 1000.0, 0.0)
    vex, thrust = 3000.0, accel * 1000.0
    phases = with_restarts([Phase(free=True, thrust_n=thrust, mass_flow_kg_s=thrust / vex, propellant_kg=300.0,
                                  name="kick")], 1, **restart_cost)
    res = solve_ascent(phases, Environment(mu=MU, re=RE), start, CircularTarget(RE + 500e3, 0.0, 0.0),
                       n_intervals=n_intervals, step=1.0, constraints=[CoastPerigee(100e3)])
    bm = res.boundary_masses
    return res, [vex * math.log(bm[k, 1] / bm[k, 2]) for k in (0, 2)]


@pytest.fixture(scope="session")
def transfers():
    return {a: _transfer(a) for a in (100.0, 1.0)}


# ---- (a) Table 4.1 ------------------------------------------------------------------------------
@pytest.mark.slow
def test_restart_optimum_at_or_below_direct_on_table_4_1(table_4_1):
    direct, restart = table_4_1
    assert direct.converged and restart.converged, (direct.status, restart.status)
    saving = direct.propellant_used - restart.propellant_used
    assert saving > 300.0  # the issue's "more than 300 kg"
    assert 0.045 < saving / direct.propellant_used < 0.06  # "about 5 %"
    coast = restart.coasts[-1]
    assert coast["free"] and 240.0 < coast["duration"] < 320.0  # "about 290 s"
    # both within the load; the floor holds as re-flown
    assert direct.residual_propellant > 0.0 and restart.residual_propellant > 0.0
    for res in (direct, restart):
        floor_from = [p.name for p in res.problem["phases"]].index(res.problem["constraints"][0].from_phase)
        assert np.min(res.replay.min_altitude_by_phase[floor_from:]) > 100e3 - 1.0
        assert res.replay.position_diff < 1.0
        assert abs(res.replay.element_errors["a"]) < 5.0
        assert res.step <= 1.25 * 2.0  # the grid on the optimum's own durations (regridded if need be)


# ---- (b) 500 km ---------------------------------------------------------------------------------
@pytest.mark.slow
def test_500_km_feasible_with_a_restart_and_not_direct(km500):
    direct, restart = km500
    assert direct.converged and restart.converged, (direct.status, restart.status)
    assert direct.propellant_used > LOADED + 50.0  # beyond the load: 6 436 kg
    assert abs(direct.propellant_used - ISSUE_500_DIRECT) < 5.0
    assert restart.residual_propellant > 0.0 and restart.propellant_used < LOADED
    assert abs(restart.propellant_used - ISSUE_500_RESTART) < 20.0
    assert restart.stages["stage 2"]["burns"] == 2


# ---- (c) the Hohmann limit ----------------------------------------------------------------------
def test_high_thrust_transfer_approaches_hohmann(transfers):
    res, dv = transfers[100.0]
    assert res.converged, res.status
    assert dv[0] == pytest.approx(HOHMANN[0], abs=0.01)
    assert dv[1] == pytest.approx(HOHMANN[1], abs=0.01)
    # impulse to impulse: the coast and half of each burn
    d = res.durations
    assert d[1] + 0.5 * (d[0] + d[2]) == pytest.approx(HOHMANN[2], abs=1.0)
    assert res.coasts[0]["perigee_altitude"] == pytest.approx(200e3, abs=500.0)
    assert res.coasts[0]["apogee_altitude"] == pytest.approx(500e3, abs=500.0)


def test_lower_thrust_never_costs_less(transfers):
    hi, lo = transfers[100.0][1], transfers[1.0][1]
    assert transfers[1.0][0].converged
    assert sum(lo) >= sum(hi) - 1e-6
    assert sum(hi) >= HOHMANN[0] + HOHMANN[1] - 0.01


def test_restart_cost_in_propellant_and_time(transfers):
    base = transfers[100.0][0]
    # 2 kg for the restart: taken from the stage before burn 2, which is then lighter
    fuel, _ = _transfer(100.0, ignition_propellant_kg=2.0)
    assert fuel.converged
    assert fuel.stages["kick"]["ignition_propellant"] == 2.0
    assert 1.9 < fuel.propellant_used - base.propellant_used < 2.0
    # and 5 s of ullage before its thrust: in vacuum the same propellant, the coast 5 s shorter
    both, _ = _transfer(100.0, ignition_propellant_kg=2.0, ignition_time_s=5.0)
    assert both.converged
    assert both.propellant_used == pytest.approx(fuel.propellant_used, abs=1e-6)
    assert both.segment_durations[2] == 5.0
    assert both.durations[1] + 5.0 == pytest.approx(fuel.durations[1], abs=1e-3)


# ---- (d) the Kepler coast -----------------------------------------------------------------------
@pytest.mark.parametrize("v_scale", [0.9, 1.0, 1.3, 1.5])  # ellipses, near-circular, hyperbola
def test_kepler_coast_conserves_energy_and_angular_momentum(v_scale):
    r0 = np.array([RE + 300e3, 2.0e5, -1.0e5])
    v0 = v_scale * math.sqrt(MU / np.linalg.norm(r0)) * np.array([0.1, 0.95, 0.3]) / np.linalg.norm([0.1, 0.95, 0.3])
    en = lambda r, v: 0.5 * v @ v - MU / np.linalg.norm(r)  # noqa: E731
    fn = kepler.coast_function(4)
    du, tu, vu = kepler.units(MU, RE)
    for dt in (10.0, 1000.0, 5000.0):
        r1, v1 = kepler.propagate(r0, v0, dt, MU, RE)
        assert abs(en(r1, v1) / en(r0, v0) - 1.0) < 1e-9
        assert np.linalg.norm(np.cross(r1, v1) - np.cross(r0, v0)) / np.linalg.norm(np.cross(r0, v0)) < 1e-9
        chi = kepler.solve_chi(r0 / du, v0 / vu, dt / tu)
        rc, vc, tres, _ = (np.asarray(x).ravel() for x in fn(r0 / du, v0 / vu, chi, dt / tu))
        assert abs(float(tres[0])) < 1e-10
        assert np.linalg.norm(rc * du - r1) < 1e-6 * np.linalg.norm(r1)
        assert np.linalg.norm(vc * vu - v1) < 1e-6 * np.linalg.norm(v1)


def test_kepler_coast_against_integration():
    from scipy.integrate import solve_ivp
    r0 = np.array([RE + 200e3, 0.0, 0.0])
    v0 = np.array([0.0, 7900.0, 500.0])
    dt = 3000.0
    sol = solve_ivp(lambda t, y: np.concatenate([y[3:], -MU * y[:3] / np.linalg.norm(y[:3]) ** 3]), (0, dt),
                    np.concatenate([r0, v0]), method="DOP853", rtol=1e-13, atol=1e-6)
    r1, v1 = kepler.propagate(r0, v0, dt, MU, RE)
    assert np.linalg.norm(r1 - sol.y[:3, -1]) < 1e-3
    assert np.linalg.norm(v1 - sol.y[3:, -1]) < 1e-6
    # time to apoapsis of the 200 x 500 km Hohmann ellipse from its perigee: half its period
    a = RE + 350e3
    vp = math.sqrt(MU * (2.0 / (RE + 200e3) - 1.0 / a))
    assert kepler.time_to_apoapsis(r0, np.array([0.0, vp, 0.0]), MU) == pytest.approx(math.pi * math.sqrt(a ** 3 / MU),
                                                                                      rel=1e-12)


# ---- (e) constraints, phase lists, bad arguments --------------------------------------------------
def test_coast_perigee_constraint_holds(transfers):
    res = transfers[1.0][0]
    assert res.perigee_margin >= -1e-6
    assert res.replay.coast_perigee_altitude[1] > 100e3


def test_with_restarts_phase_list():
    ph = thesis_problem(restarts=2, ignition_propellant_kg=1.0, ignition_time_s=2.0, min_coast_s=10.0,
                        max_coast_s=3000.0)["phases"]
    names = [p.name for p in ph]
    assert names[-5:] == ["stage 2 burn 1", "coast 1", "stage 2 burn 2", "coast 2", "stage 2 burn 3"]
    burns = [p for p in ph if p.stage == "stage 2"]
    assert len(burns) == 3 and all(p.free and p.propellant_kg == 1550.0 for p in burns)
    assert burns[0].ignition_propellant_kg == 0.0 and burns[1].ignition_time_s == 2.0
    coasts = [p for p in ph if p.name.startswith("coast ")]
    assert all(p.free and p.min_duration == 10.0 and p.max_duration == 3000.0 for p in coasts)


def test_bad_arguments():
    F, md = 117_679.8, 30.0
    env = Environment(mu=MU, re=RE)
    start = Start((RE + 200e3, 0.0, 0.0), (0.0, 7784.0, 0.0), 1000.0, 0.0)
    tgt = CircularTarget(RE + 500e3, 0.0, 0.0)
    with pytest.raises(ValueError, match="not the last"):  # a free burn before the last, of no restarted stage
        solve_ascent([Phase(free=True, thrust_n=F, mass_flow_kg_s=md, propellant_kg=100.0, name="a"),
                      Phase(duration_s=5.0, name="c"),
                      Phase(free=True, thrust_n=F, mass_flow_kg_s=md, propellant_kg=100.0, name="b")],
                     env, start, tgt)
    with pytest.raises(ValueError, match="min_duration_s"):  # a coast whose minimum is above its maximum
        Phase(free=True, min_duration_s=100.0, max_duration_s=50.0, name="coast")
    with pytest.raises(ValueError, match="no propellant left"):  # a restart costing more than the load
        solve_ascent(with_restarts([Phase(free=True, thrust_n=F, mass_flow_kg_s=md, propellant_kg=10.0, name="s")],
                                   1, ignition_propellant_kg=20.0), env, start, tgt)
    with pytest.raises(ValueError, match="from_phase"):
        solve_ascent(**{**thesis_problem(restarts=1), "constraints": [AltitudeFloor(1e5, "no such phase")]})
    with pytest.raises(ValueError, match="restarts"):
        with_restarts([Phase(free=True, thrust_n=F, mass_flow_kg_s=md, propellant_kg=10.0)], 0)
    with pytest.raises(ValueError, match="an ignition cost belongs to a burn"):
        Phase(duration_s=5.0, ignition_time_s=1.0)
