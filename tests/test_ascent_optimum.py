"""The multi-phase ascent optimum (core.reference.ascent) on the Delta III benchmark (Betts 2010, Ex. 6.15).

Checks:

(a) the optimum of the benchmark as published (vehicle, phases, environment, pad start, five
    elements; notes, section 1) delivers 7529.71 kg within 0.75 kg (0.01 %) of SOCS's
    7529.712412 kg, t_f within 0.2 s of 924.14 s, stage 2 burning about 663.1 s and leaving
    about 885.7 kg; its terminal conditions hold, and the independent replay (scipy DOP853 on
    the numpy equations) reaches the orbit's elements;
(b) the phase-boundary masses are the benchmark's (they follow from the data);
(c) a vacuum constant-thrust burn of the model against the rocket equation, to 1e-9;
(d) elements -> (r, v) -> elements in all four RAAN quadrants and argp on both sides of 180 deg,
    and the target's h and e vectors as the notes give them;
(e) sea-level thrust ``T_vac - p0 A_e``; the CasADi and numpy equations alike; the altitude floor
    where it binds; no exception on non-convergence; bad arguments.

The Delta III solve is one session fixture on the module's default grid (60 intervals, RK4 steps
of at most 4 s): 3-7 s on this shared 2-core machine (1 s to build, 2-4 s of Ipopt in 20
iterations, 1-1.5 s of replay); the file takes 8-25 s, a third of it the altitude floor's three
solves.  The thesis's optimum
(:func:`core.reference.optimal.solve_optimal`) is not touched: tests/test_optimal.py covers it.
"""
import math

import numpy as np
import pytest

ca = pytest.importorskip("casadi")

#: flies nothing (CasADi and Ipopt, scipy's replay, the atmosphere's and rv2coe's small kernels): runs
#: while the session compiles the flight's kernels; one group, so one worker solves the Delta III
#: optimum (the session fixture ``delta_iii``, five tests) once
pytestmark = [pytest.mark.flight_free, pytest.mark.xdist_group("ascent-optimum")]

from core.reference.ascent import (DELTA_III_PUBLISHED, TERMINAL, CircularTarget, ElementTarget,  # noqa: E402
                                   Environment, Phase, Start, acceleration_casadi, acceleration_numpy,
                                   boundary_masses, delta_iii_problem, elements_to_rv, fly_intervals,
                                   orbit_vectors, reflight, rv_to_elements, solve_ascent)

#: the benchmark's phase table (notes, section 1): mass at each phase's start (after its drop) and end, kg
NOTES_MASSES = [(301_454.0, 171_863.885), (158_183.885, 79_623.770), (72_783.770, 32_294.000), (23_464.000, None)]


@pytest.fixture(scope="session")
def delta_iii():
    """The benchmark and its optimum on the default grid (solved once)."""
    prob = delta_iii_problem()
    return prob, solve_ascent(**prob)


# ---- (a) the optimum --------------------------------------------------------------------------------
@pytest.mark.slow  # an Ipopt solve (the first of the five on the fixture: the Delta III optimum)
def test_delta_iii_optimum_matches_the_published_one(delta_iii):
    _, res = delta_iii
    assert res.converged, res.status
    assert res.iterations > 0
    assert abs(res.final_mass - DELTA_III_PUBLISHED["final_mass"]) < 0.75  # 0.01 %
    assert abs(res.time_of_flight - 924.14) < 0.2
    assert abs(res.last_duration - 663.14) < 0.2
    assert abs(res.residual_propellant - 885.7) < 0.75
    # m(t_f) = payload + stage-2 structure + what stage 2 keeps
    assert res.final_mass == pytest.approx(4164.0 + 2480.0 + res.residual_propellant, abs=1e-9)
    assert res.mass[-1] == pytest.approx(res.final_mass, abs=1e-9)


@pytest.mark.slow  # on the Delta III optimum
def test_delta_iii_terminal_conditions_and_elements(delta_iii):
    prob, res = delta_iii
    env = prob["environment"]
    assert set(res.residuals) == set(TERMINAL)
    hs = math.sqrt(env.mu * env.re)
    for k in ("h_x", "h_y", "h_z"):
        assert abs(res.residuals[k]) / hs < 1e-9
    for k in ("e_p", "e_q"):
        assert abs(res.residuals[k]) < 1e-9
    err = res.element_errors
    assert abs(err["a"]) < 1e-2 and abs(err["e"]) < 1e-9
    for k in ("i", "raan", "argp"):
        assert abs(err[k]) < 1e-9
    # the insertion: above the floor, near perigee (true anomaly free)
    assert res.min_altitude >= -1e-6
    assert res.floor_margin > -1e-2
    assert res.elements["nu"] < math.radians(20.0) or res.elements["nu"] > math.radians(340.0)


@pytest.mark.slow  # on the Delta III optimum
def test_delta_iii_replay_reaches_the_orbit(delta_iii):
    """The control history re-flown by DOP853 (rtol 1e-12) on the numpy equations: a within 1 km,
    e within 1e-4, angles within 0.01 deg (it does far better: about 1 m, 1e-8, 1e-7 deg)."""
    _, res = delta_iii
    rp = res.replay
    assert rp is not None and rp.method == "DOP853"
    assert rp.position_diff < 1.0 and rp.velocity_diff < 1e-3
    assert abs(rp.mass_diff) < 1e-6
    ee = rp.element_errors
    assert abs(ee["a"]) < 1e3 and abs(ee["e"]) < 1e-4
    for k in ("i", "raan", "argp"):
        assert abs(math.degrees(ee[k])) < 0.01
    # what the 4 s RK4 steps actually give (docs/optimal-reference.md): metres, not kilometres
    assert abs(ee["a"]) < 10.0 and abs(ee["e"]) < 1e-6
    assert rp.min_altitude > -1e-6


@pytest.mark.slow  # on the Delta III optimum
def test_delta_iii_warm_start_returns_the_same_optimum(delta_iii):
    prob, res = delta_iii
    again = solve_ascent(**prob, warm=res, options={"replay": False})
    assert again.converged
    assert again.iterations <= 10
    # the warm start's last burn is the reference the intervals are spread by, so the grid moves a
    # little (1.3e-5 kg here)
    assert again.final_mass == pytest.approx(res.final_mass, abs=1e-4)


# ---- (b) phase-boundary masses ----------------------------------------------------------------------
@pytest.mark.slow  # on the Delta III optimum
def test_phase_boundary_masses_are_the_benchmarks(delta_iii):
    prob, res = delta_iii
    for bm in (boundary_masses(prob["phases"], prob["start"].mass_kg), res.boundary_masses):
        for k, (ms, me) in enumerate(NOTES_MASSES):
            assert round(bm[k, 1], 3) == ms
            if me is not None:
                assert round(bm[k, 2], 3) == me
        assert bm[0, 0] == 301_454.0
        np.testing.assert_allclose(bm[1:, 0] - bm[1:, 1], [6 * 2280.0, 3 * 2280.0, 8830.0], rtol=0, atol=1e-9)
    # the stage-1 flow empties stage 1 exactly at 261 s; the solved last phase ends at the final mass
    assert res.boundary_masses[2, 2] == pytest.approx(32_294.0, abs=1e-9)
    assert res.boundary_masses[3, 2] == pytest.approx(res.final_mass, abs=1e-9)
    # the node histories carry the same masses at the phase boundaries
    for k in range(4):
        m = res.mass[res.phase == k]
        assert m[0] == pytest.approx(res.boundary_masses[k, 1], abs=1e-9)
        assert m[-1] == pytest.approx(res.boundary_masses[k, 2], abs=1e-9)


# ---- (c) the rocket equation ------------------------------------------------------------------------
@pytest.mark.parametrize("final_mass", [6644.0, 7529.71])
def test_vacuum_burn_matches_the_rocket_equation(final_mass):
    """Delta III's stage 2, no gravity, no air, a fixed direction: |dv| = vex ln(m0/m1) (5781.09 m/s
    for the full 700 s, 5207.72 m/s to 7529.71 kg), by the NLP's RK4 and by the replay's DOP853."""
    s2 = delta_iii_problem()["phases"][-1]
    vex = s2.thrust_n / s2.mass_flow_kg_s
    D = (23_464.0 - final_mass) / s2.mass_flow_kg_s
    dv = vex * math.log(23_464.0 / final_mass)
    assert dv == pytest.approx(5781.09 if final_mass == 6644.0 else 5207.72, abs=0.01)
    env = Environment(mu=0.0, re=6_378_145.0)
    start = Start((7.0e6, 0.0, 0.0), (0.0, 0.0, 0.0), 23_464.0, None)
    u = np.array([0.6, 0.8, 0.0])
    ph = [Phase(duration_s=D, thrust_n=s2.thrust_n, mass_flow_kg_s=s2.mass_flow_kg_s)]
    fin = fly_intervals(ph, env, start, [u], n_intervals=[70], step=1.0)
    assert np.linalg.norm(fin[3:6]) == pytest.approx(dv, rel=1e-9)
    np.testing.assert_allclose(fin[3:6] / np.linalg.norm(fin[3:6]), u, atol=1e-12)
    assert fin[6] == pytest.approx(final_mass, abs=1e-9)
    iv = {"t0": np.array([0.0]), "h": np.array([D]), "phase": np.array([0]), "w0": u[None, :], "w1": u[None, :]}
    s, _, _ = reflight(ph, env, start, iv)
    assert np.linalg.norm(s[3:6]) == pytest.approx(dv, rel=1e-9)
    assert s[6] == pytest.approx(final_mass, abs=1e-8)


# ---- (d) elements -----------------------------------------------------------------------------------
def _ang(a, b):
    return abs((a - b + math.pi) % (2.0 * math.pi) - math.pi)


@pytest.mark.parametrize("raan_deg", [30.0, 120.0, 210.0, 269.8, 330.0])
@pytest.mark.parametrize("argp_deg", [10.0, 130.5, 179.0, 181.0, 250.0, 350.0])
def test_elements_round_trip_every_quadrant(raan_deg, argp_deg):
    from core.models.frames import rv2coe

    mu = 3.986012e14
    for i_deg in (28.5, 98.0):
        for e in (0.1, 0.7308):
            for nu in (0.0, 1.0, 2.5, 3.5, 5.9):
                el = (24_361_140.0, e, math.radians(i_deg), math.radians(raan_deg), math.radians(argp_deg), nu)
                r, v = elements_to_rv(*el, mu)
                got = rv_to_elements(r, v, mu)
                assert got["a"] == pytest.approx(el[0], rel=1e-11)
                assert got["e"] == pytest.approx(e, abs=1e-12)
                for k, x in zip(("i", "raan", "argp", "nu"), el[2:]):
                    assert _ang(got[k], x) < 1e-10, (k, raan_deg, argp_deg, i_deg, e, nu)
                # the simulator's own rv2coe (acos with sign checks) agrees, to the 2e-8 rad that an
                # acos loses next to 0 and pi
                ref = rv2coe(*r, *v, mu)
                for x, y in zip(ref[2:], (got["i"], got["raan"], got["argp"], got["nu"])):
                    assert _ang(x, y) < 1e-7


def test_delta_iii_target_vectors_are_the_notes():
    """RAAN 269.8 / argp 130.5 give h/(Re sqrt(mu/Re)) = (-0.63654, 0.00222, 1.17236) and
    e = (0.49002, 0.47291, 0.26516) (notes, section 1)."""
    prob = delta_iii_problem()
    env, tgt = prob["environment"], prob["target"]
    h, P, Q, e = tgt.vectors(env.mu)
    hu = env.re * math.sqrt(env.mu / env.re)
    np.testing.assert_allclose(h / hu, [-0.63654, 0.00222, 1.17236], atol=5e-6)
    np.testing.assert_allclose(e * P, [0.49002, 0.47291, 0.26516], atol=5e-6)
    # and through a state on the orbit (any true anomaly)
    r, v = elements_to_rv(tgt.a_m, tgt.e, tgt.i, tgt.raan, tgt.argp, 0.4, env.mu)
    hv, ev = orbit_vectors(r, v, env.mu)
    np.testing.assert_allclose(hv, h, rtol=1e-12)
    np.testing.assert_allclose(ev, e * P, atol=1e-12)
    assert abs(Q @ P) < 1e-15 and abs(Q @ h) < 1e-3
    # the elements from degrees
    assert tgt == ElementTarget(24_361_140.0, 0.7308, math.radians(28.5), math.radians(269.8), math.radians(130.5))


# ---- (e) thrust, the floor, non-convergence, bad input ----------------------------------------------
@pytest.mark.parametrize("atmo", [("exponential", 1.225, 7200.0), ("us1976",)])
def test_sea_level_thrust_falls_by_p0_exit_area(atmo):
    """T_vac = 1000 kN, A_e = 1 m^2 at sea level: 898.675 kN (notes, section 5, check 3)."""
    env = Environment(mu=0.0, re=6_378_137.0, atmosphere=atmo)
    r = np.array([env.re, 0.0, 0.0])
    v = np.zeros(3)
    u = np.array([0.0, 1.0, 0.0])
    a = acceleration_numpy(env, r, v, 1000.0, 1.0e6, 1.0, u)
    assert a[1] * 1000.0 == pytest.approx(898_675.0, rel=1e-9)
    rs, vs = ca.SX.sym("r", 3), ca.SX.sym("v", 3)
    f = ca.Function("a", [rs, vs], [acceleration_casadi(env, rs, vs, 1000.0, 1.0e6, 1.0, ca.DM(u))])
    np.testing.assert_allclose(np.asarray(f(r, v)).ravel(), a, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("atmo", [("exponential", 1.225, 7200.0), ("us1976",), ("none",)])
@pytest.mark.parametrize("cd", [0.5, ((0.0, 0.8, 1.2, 3.0, 10.0), (0.3, 0.35, 0.6, 0.4, 0.3))])
def test_casadi_and_numpy_equations_agree(atmo, cd):
    """The NLP's right-hand side (CasADi; the 1976 layers of optimal.atmosphere_casadi, the clamped
    Cd ramps of optimal.cd_casadi) against the replay's (numpy; the numba layer equations,
    np.interp), with drag, rotation and a nozzle exit area, from the ground to 120 km and Mach 0.3
    to 25 (the drag's 1 mm/s smoothing is below 1e-10 relative at these speeds)."""
    env = Environment(mu=3.986012e14, re=6_378_145.0, omega=7.29211585e-5, atmosphere=atmo, cd=cd,
                      area_m2=4.0 * math.pi)
    rs, vs = ca.SX.sym("r", 3), ca.SX.sym("v", 3)
    u = np.array([0.3, 0.9, 0.3]) / np.linalg.norm([0.3, 0.9, 0.3])
    f = ca.Function("a", [rs, vs], [acceleration_casadi(env, rs, vs, 50_000.0, 2.0e6, 3.0, ca.DM(u))])
    rng = np.random.default_rng(7)
    for h in (0.0, 5_000.0, 11_000.0, 25_000.0, 47_000.0, 60_000.0, 85_000.0, 90_000.0, 120_000.0):
        for speed in (100.0, 300.0, 900.0, 2500.0, 7500.0):
            d = rng.normal(size=3)
            r = (env.re + h) * d / np.linalg.norm(d)
            va = rng.normal(size=3)
            v = np.cross(env.omega_vec, r) + speed * va / np.linalg.norm(va)
            a_np = acceleration_numpy(env, r, v, 50_000.0, 2.0e6, 3.0, u)
            np.testing.assert_allclose(np.asarray(f(r, v)).ravel(), a_np, rtol=1e-9, atol=1e-12)


def _floor_case(min_altitude):
    """A low-thrust (0.3 g) burn from 1 km, 6.5 km/s horizontal, in vacuum, to a 150 km circle: the
    free optimum goes through the ground."""
    env = Environment(mu=3.986004418e14, re=6_378_137.0)
    st = Start((env.re + 1000.0, 0.0, 0.0), (0.0, 6500.0, 0.0), 10_000.0, min_altitude_m=min_altitude)
    ph = [Phase(free=True, max_duration_s=700.0, thrust_n=30_000.0, mass_flow_kg_s=30_000.0 / (300 * 9.80665))]
    return ph, env, st, CircularTarget(env.re + 150e3, 0.0, 0.0)


@pytest.mark.slow  # an Ipopt solve
def test_altitude_floor_holds_where_it_binds():
    free = solve_ascent(*_floor_case(None), n_intervals=30, step=6.0, options={"replay": False})
    assert free.converged and free.min_altitude < -1000.0
    always = solve_ascent(*_floor_case(0.0), n_intervals=30, step=6.0)
    auto = solve_ascent(*_floor_case(0.0), n_intervals=30, step=6.0, options={"altitude_floor": "auto"})
    assert always.converged and auto.converged
    assert always.passes == ["with the altitude floor"]
    assert auto.passes == ["without the altitude floor", "with the altitude floor"]
    assert auto.final_mass == pytest.approx(always.final_mass, abs=1e-4)
    assert always.final_mass < free.final_mass - 1.0  # the floor costs propellant
    assert abs(always.floor_margin) < 1e-2  # binds, to Ipopt's tolerance
    assert always.min_altitude > -1e-2
    assert always.replay.min_altitude > -5.0  # between the RK4 step ends it is not imposed
    assert abs(always.element_errors["a"]) < 1e-3 and always.element_errors["e"] < 1e-9


@pytest.mark.slow  # an Ipopt solve
def test_no_exception_when_ipopt_stops_early():
    prob = delta_iii_problem()
    res = solve_ascent(**prob, n_intervals=20, step=8.0, options={"max_iter": 2})
    assert not res.converged
    assert res.iterations == 2
    assert "Maximum_Iterations" in res.status
    assert math.isfinite(res.final_mass) and res.replay is not None


def test_bad_arguments():
    prob = delta_iii_problem()
    with pytest.raises(ValueError):
        Phase(thrust_n=1.0, mass_flow_kg_s=1.0)  # no duration, not free
    with pytest.raises(ValueError):
        Phase(duration_s=1.0, thrust_n=1.0)  # thrust without mass flow
    with pytest.raises(ValueError):
        Phase(free=True, thrust_n=1.0, mass_flow_kg_s=1.0)  # free, unbounded
    ph = list(prob["phases"])
    with pytest.raises(ValueError):
        solve_ascent(ph[::-1], prob["environment"], prob["start"], prob["target"])  # free phase first
    with pytest.raises(ValueError):
        solve_ascent(ph, prob["environment"], prob["start"], prob["target"], n_intervals=3)
    with pytest.raises(TypeError):
        solve_ascent(ph, prob["environment"], prob["start"], prob["target"], n_intervals=60.0)
    with pytest.raises(ValueError):
        Environment(mu=1.0, re=1.0, atmosphere=("isothermal",))
    # mappings are taken for the phases, the environment and the start
    bm = boundary_masses([{"duration_s": 10.0, "thrust_n": 1.0, "mass_flow_kg_s": 2.0, "mass_drop_kg": 5.0}], 100.0)
    np.testing.assert_allclose(bm, [[100.0, 95.0, 75.0]])
