"""The thesis cases fly to their target orbits; events are not smeared by the step;
the Earth-rotation option.

References: thesis Table 4.2 (IGM errors of the comparison case: 0.23 m, 1.99 / 1.42 m/s),
Tables 4.7 / 4.8 (scenarios 1, 2), Table 4.5 (comparison case: fuel 6206.4 kg, 24.354 MN s),
Section 4.1 ("inserted ... roughly in 212 s").  Orbit checks use an independent numpy
two-body computation from the final state.
"""
import math

import numpy as np
import pytest

from core.params import STATUS, STATUS_OK
from core.dynamics import aero_force
from core.flight import simulate_batch, simulate_one

from conftest import CAMPAIGNS, THESIS_CASES, scenario_records

MU = 3.986004418e14
ERR_FIELDS = ("eps_rl", "eps_rm", "eps_vk", "eps_vl", "eps_vm")


def _orbit_numpy(o, mu=MU):
    r = np.array([o["rx"], o["ry"], o["rz"]], float)
    v = np.array([o["vx"], o["vy"], o["vz"]], float)
    rn = np.linalg.norm(r)
    a = 1.0 / (2.0 / rn - v @ v / mu)
    evec = np.cross(v, np.cross(r, v)) / mu - r / rn
    e = np.linalg.norm(evec)
    return a, e


@pytest.mark.parametrize("name", THESIS_CASES)
def test_reaches_target_orbit(name, nominal_results):
    rec, o = nominal_results[name]
    assert STATUS[int(o["status"])] == "ok", f"{name}: status {STATUS[int(o['status'])]}"
    # insertion errors (thesis reports 0.2-0.4 m and 1.4-3.1 m/s; the located cut-off does better)
    for f in ("eps_rl", "eps_rm"):
        assert abs(o[f]) <= 1.0, f"{name}: {f} = {o[f]} m"
    for f in ("eps_vk", "eps_vl", "eps_vm"):
        assert abs(o[f]) <= 0.1, f"{name}: {f} = {o[f]} m/s"
    # time of flight from ignition: the thesis flies this vehicle in about 212 s
    assert 200.0 <= o["time_of_flight"] <= 215.0, f"{name}: time of flight {o['time_of_flight']} s"
    # the orbit, recomputed here from the final state
    a, e = _orbit_numpy(o)
    assert o["sma"] == pytest.approx(a, rel=1e-12)
    assert o["ecc"] == pytest.approx(e, rel=1e-6, abs=1e-12)
    h_t = rec["tgt_r"] - rec["re"]
    for alt in (a * (1 - e) - rec["re"], a * (1 + e) - rec["re"], o["perigee_alt"], o["apogee_alt"]):
        assert abs(alt - h_t) < 5.0, f"{name}: perigee/apogee {alt:.2f} m vs target {h_t:.0f} m"
    # target plane = the xy plane through the site, due east: inclination = site latitude
    assert o["inc"] == pytest.approx(rec["lat"], abs=1e-5)
    assert o["inc_target"] < 1e-5
    # bookkeeping: mass and impulse are conserved quantities of the model
    vex = rec["st_isp"][0] * rec["g0"]  # both stages: Isp 400 s
    assert o["propellant_used"] + o["final_mass"] + 0.0 == pytest.approx(rec["m0"], rel=1e-12)
    assert o["total_impulse"] == pytest.approx(o["propellant_used"] * vex, rel=1e-9)
    # burn time: 160 s + (tof - 165 s) at 30 kg/s
    assert o["propellant_used"] == pytest.approx(30.0 * (o["time_of_flight"] - 5.0), rel=1e-9)


def test_comparison_case_vs_table_4_5(nominal_results):
    rec, o = nominal_results["thesis-comparison"]
    # thesis Table 4.5: IGM fuel 6206.4 kg, energy (= total impulse) 24.354 MN s
    assert o["propellant_used"] == pytest.approx(6206.4, rel=0.02)
    assert o["total_impulse"] == pytest.approx(24.354e6, rel=0.02)
    # "roughly in 212 s"
    assert o["time_of_flight"] == pytest.approx(212.0, rel=0.02)


# ---------------------------------------------------------------- events and the step
STEPS = (0.05, 0.1, 0.2, 0.5)


@pytest.fixture(scope="module")
def step_study():
    recs = np.concatenate([scenario_records(n, dt=dt) for n in THESIS_CASES for dt in STEPS])
    out = simulate_batch(recs)
    return {(n, dt): (recs[i * len(STEPS) + j], out[i * len(STEPS) + j])
            for i, n in enumerate(THESIS_CASES) for j, dt in enumerate(STEPS)}


@pytest.mark.parametrize("name", THESIS_CASES)
def test_insertion_independent_of_step(name, step_study):
    ref_rec, ref = step_study[(name, STEPS[0])]
    for dt in STEPS[1:]:
        rec, o = step_study[(name, dt)]
        assert int(o["status"]) == STATUS_OK
        for f in ("eps_rl", "eps_rm"):
            assert abs(o[f] - ref[f]) < 0.01, f"{name} dt={dt}: {f} {o[f]} vs {ref[f]} m"
        for f in ("eps_vk", "eps_vl", "eps_vm"):
            assert abs(o[f] - ref[f]) < 1e-3, f"{name} dt={dt}: {f} {o[f]} vs {ref[f]} m/s"
        dr = math.dist([o["rx"], o["ry"], o["rz"]], [ref["rx"], ref["ry"], ref["rz"]])
        dv = math.dist([o["vx"], o["vy"], o["vz"]], [ref["vx"], ref["vy"], ref["vz"]])
        assert dr < 0.02 and dv < 1e-3, f"{name} dt={dt}: insertion state differs by {dr:.4f} m, {dv:.2e} m/s"
        assert o["time_of_flight"] == pytest.approx(ref["time_of_flight"], abs=1e-4)


@pytest.mark.parametrize("name", THESIS_CASES)
def test_cutoff_located_inside_the_step(name, step_study):
    for dt in STEPS:
        rec, o = step_study[(name, dt)]
        ev = math.sqrt(o["eps_vk"] ** 2 + o["eps_vl"] ** 2 + o["eps_vm"] ** 2)
        # a cut-off sampled at step ends leaves up to (acceleration x step) of velocity error:
        # 3-4 m/s at 0.01 s for this vehicle (about 35 g at burnout), 17 m/s at 0.05 s
        sampled = o["max_accel"] * dt
        assert ev < 0.01, f"{name} dt={dt}: |eps_v| = {ev:.4f} m/s"
        assert ev < 1e-3 * sampled, f"{name} dt={dt}: |eps_v| {ev:.4f} m/s vs sampled scale {sampled:.1f} m/s"
        # the cut-off time is not a step end
        frac = (o["time_of_flight"] - 165.0) / dt
        assert abs(frac - round(frac)) > 1e-6 or o["cutoff_iter"] > 0


def test_staging_on_step_boundaries():
    """With a step that divides neither 160 s nor 5 s, burnout and re-ignition still land exactly."""
    rec = scenario_records("thesis-mc-nominal", dt=0.3)
    out, traj = simulate_one(rec, trajectory=True)
    assert int(out["status"][0]) == STATUS_OK
    t, m, thrust = traj[:, 0], traj[:, 7], traj[:, 13]
    for te in (160.0, 165.0):
        assert np.min(np.abs(t - te)) < 1e-9, f"no step ends at {te} s"
    i160 = np.argmin(np.abs(t - 160.0))
    # RK4 integrates dm/dt = -mdot exactly: mass at burnout is m0 - 30 * 160
    assert m[i160] == pytest.approx(6500.0 - 30.0 * 160.0, abs=1e-8)
    coast = (t > 160.0 + 1e-9) & (t < 165.0 - 1e-9)
    assert coast.any() and np.all(thrust[coast] == 0.0) and np.all(m[coast] == m[i160])
    burn2 = t > 165.0 + 1e-9
    np.testing.assert_allclose(m[burn2], m[i160] - 30.0 * (t[burn2] - 165.0), atol=1e-7)
    # guidance cycles (every 5 s) also land on step ends
    for tg in np.arange(5.0, 200.0, 5.0):
        assert np.min(np.abs(t - tg)) < 1e-9, f"no step ends at the guidance cycle {tg} s"


def test_time_history_ends_at_cutoff():
    """No recorded sample after the cut-off: time increases to the cut-off and stops there."""
    bad = []
    for dt in (0.1, 0.2, 0.5):
        rec = scenario_records("thesis-comparison", dt=dt)
        out, traj = simulate_one(rec, trajectory=True)
        tcut = out["time_of_flight"][0]
        t = traj[:, 0]
        assert t[-1] == pytest.approx(tcut, abs=1e-9)
        late = t[t > tcut + 1e-9]
        if late.size or not np.all(np.diff(t) > 0):
            bad.append(f"dt={dt}: rows at t={late} after the cut-off at {tcut:.4f} s")
    assert not bad, (
        "BUG core/sim.py _run (cut_mode 0): the minimum of |eps_v| is bracketed over two steps "
        "[ta, tn], but the step end tb, already past the cut-off, was recorded in the time history "
        "(time goes back at the last row): " + "; ".join(bad))


def test_max_accel_is_at_cutoff():
    """Above the atmosphere the sensed acceleration F/m grows until cut-off: its maximum is F/m there."""
    recs = np.concatenate([scenario_records(n, dt=dt) for n in THESIS_CASES for dt in (0.1, 0.2, 0.5)])
    out = simulate_batch(recs)
    bad = []
    for rec, o in zip(recs, out):
        F = rec["st_mdot"][1] * rec["st_isp"][1] * rec["g0"]
        a_cut = F / o["final_mass"]
        if abs(o["max_accel"] / a_cut - 1) > 1e-6:
            bad.append(f"dt={rec['dt']}: {o['max_accel']:.3f} vs {a_cut:.3f}")
    assert not bad, (
        "BUG core/sim.py _run: max_accel exceeds F/m at cut-off (m/s^2) -- maxa is updated from k1 "
        "of the step that starts at tb, a step end past the cut-off when the bracket [ta, tn] "
        "spans two steps: " + "; ".join(bad))


# ---------------------------------------------------------------- Earth rotation
def _rotating_records(name, n=1):
    import tomllib

    from mc.inputs.scenario import Scenario, validate

    data = tomllib.loads((CAMPAIGNS / f"{name}.toml").read_text())
    data["environment"]["earth_rotation"] = True
    return Scenario(validate(data, f"{name}+rotation")).records(n)


@pytest.mark.parametrize("name", ["thesis-comparison", "thesis-scenario-2"])
def test_earth_rotation_reaches_orbit(name):
    rec = _rotating_records(name)
    o = simulate_batch(rec)[0]
    assert STATUS[int(o["status"])] == "ok"
    for f in ("eps_rl", "eps_rm"):
        assert abs(o[f]) <= 1.0, f
    for f in ("eps_vk", "eps_vl", "eps_vm"):
        assert abs(o[f]) <= 0.1, f
    assert np.linalg.norm(rec["omega"][0]) == pytest.approx(7.2921159e-5, rel=1e-12)
    # the release velocity is Earth-relative: inertial = relative + omega x r
    base = scenario_records(name)
    np.testing.assert_allclose(rec["v0"][0] - np.cross(rec["omega"][0], rec["r0"][0]), base["v0"][0],
                               atol=1e-9)


def test_earth_rotation_air_relative_drag():
    rec = _rotating_records("thesis-comparison")[0]
    assert rec["rot_on"] == 1
    w = np.asarray(rec["omega"])
    r = np.array([1200.0, rec["re"] + 8000.0, -300.0])
    # at rest relative to the rotating Earth: v = omega x r, no wind, no drag
    v = np.cross(w, r)
    assert np.linalg.norm(v) > 100.0  # the site moves at ~340 m/s inertially
    dx, dy, dz, q, mach = aero_force(rec, *r, *v)
    # (zero up to the round-off of omega x r: 1e-13 m/s of airspeed)
    assert max(abs(dx), abs(dy), abs(dz)) < 1e-20 and q < 1e-20 and mach < 1e-14
    # moving at u relative to the air: D = -1/2 rho |u| u S Cd(M(|u|)), numpy reference
    from core.models.atmosphere import atmosphere

    u = np.array([250.0, -40.0, 30.0])
    D = np.array(aero_force(rec, *r, *(v + u))[:3])
    T, p, rho = atmosphere(np.linalg.norm(r) - rec["re"])
    un = np.linalg.norm(u)
    M = un / math.sqrt(1.4 * 287.053 * T)
    cd = np.interp(M, rec["cd_mach"][: rec["n_cd"]], rec["cd_val"][: rec["n_cd"]]) * rec["cd_scale"]
    # (the run loop reads the tabulated atmosphere, within 1e-5 of the exact equations)
    np.testing.assert_allclose(D, -0.5 * rho * un * u * rec["area"] * cd, rtol=1e-5)
    # the same inertial velocity on the non-rotating Earth sees the full inertial airspeed
    rec0 = scenario_records("thesis-comparison")[0]
    D0 = np.array(aero_force(rec0, *r, *(v + u))[:3])
    assert np.linalg.norm(D0) > 2.0 * np.linalg.norm(D)
