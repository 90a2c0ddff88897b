"""The optimal reference trajectory (core.optimal, thesis Section 4.1.3).

Checks, on the thesis's comparison case (Table 4.1):

(a) the NLP's final state meets the insertion conditions to tight tolerance
    (klm residuals, and independently the osculating orbit is the circular
    target orbit);
(b) flying its steering history open-loop with the simulator's integrator
    (core.dynamics.rk4_step, through core.reference.replay) reaches the same final state --
    to round-off in vacuum, within the atmosphere table's error with it;
(c) its propellant is no more than IGM's on the same case;

plus the CasADi atmosphere and drag against the numba kernels.  The solves use
a coarser grid than the default (42 intervals, RK4 steps of at most 0.5 s, in
place of 105 and the scenario's 0.2 s) to keep the file at about 10 s: the
propellant differs from the default grid's by 3e-5 kg (README).
"""
import math

import numpy as np
import pytest

from conftest import CAMPAIGNS, scenario_records

ca = pytest.importorskip("casadi")

from core.models.aero import cd_lookup  # noqa: E402
from core.models.atmosphere import atmosphere, density_sound, speed_of_sound  # noqa: E402
from core.models.frames import rv2coe  # noqa: E402
from core.dynamics import NS, aero_force  # noqa: E402
from core.flight import simulate_one  # noqa: E402
from core.flight.cutoff import velocity_error  # noqa: E402

GRID = dict(n_intervals=42, step=0.5)

#: one worker for this module and tests/test_peg.py: they share scenario 1's optimum (fixtures.optimum)
pytestmark = pytest.mark.xdist_group("optimum")


@pytest.fixture(scope="module")
def case():
    """The thesis comparison record, its IGM run (one row per step) and two optimal solutions."""
    from core.reference.optimal import solve_optimal

    rec = scenario_records("thesis-comparison")
    rec["rec_every"] = 1
    warm = simulate_one(rec, trajectory=True)
    orbit = solve_optimal(rec[0], warm=warm, **GRID)
    point = solve_optimal(rec[0], warm=warm, insertion="igm", **GRID)
    return rec[0], warm, orbit, point


# ---- the symbolic models against the simulator's kernels ----------------------------------------
def test_casadi_atmosphere_matches_layer_equations_and_table():
    from core.reference.optimal import atmosphere_casadi

    h = ca.SX.sym("h")
    f = ca.Function("atm", [h], list(atmosphere_casadi(h)))
    hs = np.concatenate([np.linspace(0.0, 90_000.0, 9001),
                         [11_000.0, 20_000.0, 32_000.0, 47_000.0, 51_000.0, 71_000.0, 85_999.9, 86_000.0]])
    rho_c, a_c = (np.asarray(x).ravel() for x in f.map(hs.size)(hs.reshape(1, -1)))
    exact = np.array([atmosphere(x) for x in hs])
    table = np.array([density_sound(x) for x in hs])
    inside = exact[:, 2] > 0.0
    # the same layer equations: equal to round-off
    assert np.max(np.abs(rho_c[inside] / exact[inside, 2] - 1.0)) < 1e-12
    assert np.max(np.abs(a_c / np.array([speed_of_sound(T) for T in exact[:, 0]]) - 1.0)) < 1e-12
    # the simulator's 5 m table: within its interpolation error; zero density at the same heights
    assert np.array_equal(rho_c == 0.0, table[:, 0] == 0.0)
    t_in = table[:, 0] > 0.0
    assert np.max(np.abs(rho_c[t_in] / table[t_in, 0] - 1.0)) < 1e-6
    assert np.max(np.abs(a_c / table[:, 1] - 1.0)) < 1e-8
    # derivatives are finite everywhere (if_else branches are evaluated at clamped heights)
    df = ca.Function("datm", [h], [ca.jacobian(atmosphere_casadi(h)[0], h)])
    assert np.all(np.isfinite(np.asarray(df.map(hs.size)(hs.reshape(1, -1)))))


def test_casadi_cd_matches_cd_lookup():
    from core.reference.optimal import cd_casadi

    rec = scenario_records("thesis-comparison")[0]
    n = int(rec["n_cd"])
    m = ca.SX.sym("m")
    f = ca.Function("cd", [m], [cd_casadi(m, list(rec["cd_mach"][:n]), list(rec["cd_val"][:n]))])
    for mach in np.concatenate([np.linspace(-1.0, 30.0, 3101), rec["cd_mach"][:n]]):
        assert float(f(mach)) == pytest.approx(cd_lookup(mach, rec["cd_mach"], rec["cd_val"], n),
                                               rel=1e-13, abs=1e-15)


@pytest.mark.parametrize("rotating", [False, True])
def test_casadi_drag_matches_aero_force(rotating):
    from core.reference.optimal import drag_casadi

    rec = scenario_records("thesis-comparison")
    if rotating:
        rec["rot_on"] = 1
        rec["omega"] = [2e-5, 5e-5, 4e-5]
        rec["rho_scale"] = 1.1
        rec["cd_scale"] = 0.9
    rec = rec[0]
    r = ca.SX.sym("r", 3)
    v = ca.SX.sym("v", 3)
    f = ca.Function("drag", [r, v], list(drag_casadi(rec, r, v)))
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(500):
        alt = rng.uniform(0.0, 95e3)
        ang = rng.uniform(-0.1, 0.1)
        rv = (rec["re"] + alt) * np.array([math.sin(ang), math.cos(ang), rng.uniform(-0.01, 0.01)])
        rv *= (rec["re"] + alt) / np.linalg.norm(rv)
        vv = rng.uniform(-3000.0, 3000.0, 3)
        dx, dy, dz, q, mach = aero_force(rec, *rv, *vv)
        D, qc, mc = f(rv, vv)
        D = np.asarray(D).ravel()
        if q == 0.0:
            assert np.all(D == 0.0) and float(qc) == 0.0
            continue
        checked += 1
        # the numba kernel reads the atmosphere table (within 1e-6 of the equations)
        assert D == pytest.approx([dx, dy, dz], rel=2e-6, abs=1e-9 * math.hypot(dx, dy, dz))
        assert float(qc) == pytest.approx(q, rel=2e-6)
        assert float(mc) == pytest.approx(mach, rel=1e-8)
    assert checked > 300


# ---- (a) the target is met -------------------------------------------------------------------
@pytest.mark.parametrize("which", ["orbit", "point"])
def test_final_state_meets_target(case, which):
    rec, warm, orbit, point = case
    res = orbit if which == "orbit" else point
    assert res.converged, res.status
    assert 0 < res.iterations < 100
    r = res.position[-1]
    v = res.velocity[-1]
    s = np.zeros(NS)
    s[0:3] = r
    s[3:6] = v
    evk, evl, evm = velocity_error(rec, s)  # the simulator's own klm errors
    assert abs(math.hypot(r[0], r[1]) - rec["tgt_r"]) < 1e-4  # m
    assert abs(r[2]) < 1e-4
    assert max(abs(evk), abs(evl), abs(evm)) < 1e-6  # m/s
    assert max(abs(x) for x in res.residuals.values()) < 1e-4
    # independently: the osculating orbit is the 270 km circular target orbit, in the xy plane
    a, e, inc, *_ = rv2coe(*r, *v, rec["mu"])
    assert abs(a - rec["tgt_r"]) < 0.01
    assert e < 1e-8
    assert inc < 1e-12 or abs(inc - math.pi) < 1e-12
    # the burn sequence: stage 1 160 s, coast 5 s, then the free last burn
    assert res.time_of_flight == pytest.approx(165.0 + res.last_burn, abs=1e-9)
    assert res.t[-1] == pytest.approx(res.time_of_flight, abs=1e-9)
    coast = (res.t > 160.0 + 1e-9) & (res.t < 165.0 - 1e-9)
    assert np.all(np.isnan(res.pitch[coast]))
    # propellant and impulse from the scenario's mass flow and Isp (30 kg/s, 400 s, g0)
    assert res.propellant_used == pytest.approx(30.0 * (160.0 + res.last_burn), rel=1e-12)
    assert res.total_impulse == pytest.approx(res.propellant_used * 400.0 * rec["g0"], rel=1e-12)
    assert res.final_mass == pytest.approx(rec["m0"] - res.propellant_used, rel=1e-12)
    assert res.propellant_bound == "relaxed"  # the mode, not a mass (it was the propellant used, kg)


def test_insertion_point_fixed_at_igm(case):
    rec, (out, traj), orbit, point = case
    gam_igm = math.atan2(out[0]["rx"], out[0]["ry"])
    assert point.insertion_range_angle == pytest.approx(gam_igm, abs=1e-15)
    assert point.final_range_angle == pytest.approx(gam_igm, abs=1e-10)
    assert math.isnan(orbit.insertion_range_angle)
    # with the insertion point free the optimum moves it downrange (and is cheaper)
    assert orbit.final_range_angle > gam_igm + 0.01
    assert orbit.propellant_used < point.propellant_used


# ---- (b) re-flight with the simulator's integrator -------------------------------------------
def test_ignition_state_is_the_simulators(case):
    from core.reference.replay import ignition_state

    rec, (out, traj), orbit, point = case
    row = traj[np.flatnonzero(traj[:, 0] == 0.0)[0]]
    # the NLP starts from the simulator's own ignition state
    assert np.array_equal(orbit.position[0], row[1:4]) and np.array_equal(orbit.velocity[0], row[4:7])
    assert orbit.mass[0] == row[7] == rec["m0"]
    # the drop flown by core.replay: the same RK4 steps (the simulator may split one at a Cd kink)
    s = ignition_state(rec)
    assert np.linalg.norm(s[0:3] - row[1:4]) < 1e-5 and np.linalg.norm(s[3:6] - row[4:7]) < 1e-6
    assert s[6] == rec["m0"]


@pytest.mark.parametrize("which", ["orbit", "point"])
def test_replay_reaches_the_same_final_state(case, which):
    rec, warm, orbit, point = case
    res = orbit if which == "orbit" else point
    rp = res.replay
    assert rp.refine == 1 and rp.step == pytest.approx(res.step)
    # only the atmosphere differs (equations in the NLP, the 5 m table in the simulator)
    assert rp.position_diff < 5e-3  # m
    assert rp.velocity_diff < 5e-5  # m/s
    assert max(abs(rp.residuals[k]) for k in ("eps_rl", "eps_rm")) < 5e-3
    assert max(abs(rp.residuals[k]) for k in ("eps_vk", "eps_vl", "eps_vm")) < 5e-5
    assert rp.propellant_used == pytest.approx(res.propellant_used, rel=1e-12)
    assert rp.total_impulse == pytest.approx(res.total_impulse, rel=1e-12)
    # the whole path, node by node
    tr = rp.traj
    for tn, rn, vn in zip(res.t[::7], res.position[::7], res.velocity[::7]):
        i = np.argmin(np.abs(tr[:, 0] - tn))
        assert abs(tr[i, 0] - tn) < 1e-9
        assert np.linalg.norm(tr[i, 1:4] - rn) < 5e-3
        assert np.linalg.norm(tr[i, 4:7] - vn) < 5e-5
    # a finer step on the same steering law: the transcription's RK4 error is small
    from core.reference.optimal import replay_optimal

    fine = replay_optimal(rec, res, refine=4)
    assert fine.step == pytest.approx(res.step / 4)
    assert fine.position_diff < 0.1
    assert fine.velocity_diff < 1e-3


def _primer_misfit(mu, t, r, pitch):
    """Largest angle (rad) between an in-plane steering history and the best-fitting primer vector.

    Lawden's necessary condition for a minimum-propellant burn in vacuum (D. F.
    Lawden, *Optimal Trajectories for Space Navigation*, 1963): the thrust
    points along the primer vector ``p`` (the velocity costate), which obeys
    ``p'' = G(r) p`` with the gravity gradient ``G = mu / r^3 (3 e e^T - I)``
    along the trajectory, continuously through coasts.  ``p(t) = Phi(t) x0`` is
    linear in its initial value ``x0 = (p, p')(0)``; the in-plane condition
    ``p_x sin(pitch) - p_y cos(pitch) = 0`` at every burning sample is a
    homogeneous linear system in ``x0``, solved by SVD.
    """
    def A(rv):
        n = np.linalg.norm(rv)
        e = rv / n
        M = np.zeros((6, 6))
        M[0:3, 3:6] = np.eye(3)
        M[3:6, 0:3] = mu / n ** 3 * (3.0 * np.outer(e, e) - np.eye(3))
        return M

    Phi = np.eye(6)
    P = [Phi]
    for k in range(len(t) - 1):  # RK4 on the transition matrix, midpoint position interpolated
        h = t[k + 1] - t[k]
        am = A(0.5 * (r[k] + r[k + 1]))
        k1 = A(r[k]) @ Phi
        k2 = am @ (Phi + 0.5 * h * k1)
        k3 = am @ (Phi + 0.5 * h * k2)
        k4 = A(r[k + 1]) @ (Phi + h * k3)
        Phi = Phi + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        P.append(Phi)
    P = np.array(P)
    burn = np.isfinite(pitch)
    idx = [0, 1, 3, 4]  # in-plane components of (p, p')
    rows = (np.sin(pitch[burn])[:, None] * P[burn, 0][:, idx]
            - np.cos(pitch[burn])[:, None] * P[burn, 1][:, idx])
    x0 = np.zeros(6)
    x0[idx] = np.linalg.svd(rows)[2][-1]
    p = P[burn, 0:3] @ x0
    d = np.angle(np.exp(1j * (np.arctan2(p[:, 1], p[:, 0]) - pitch[burn])))
    if np.median(np.abs(d)) > 1.0:  # the null vector's sign is arbitrary
        d = np.angle(np.exp(1j * (d + np.pi)))
    return float(np.max(np.abs(d)))


def test_vacuum_optimum_replays_to_round_off_and_follows_the_primer_vector(case):
    """In vacuum: the re-flight is exact, and the steering satisfies Lawden's condition."""
    from core.reference.optimal import solve_optimal, steering_angles_xyz

    rec = scenario_records("thesis-comparison", atmo_on=0)[0]
    res = solve_optimal(rec, **GRID)
    assert res.converged
    assert res.replay.position_diff < 1e-6  # m, over 390 km of flight
    assert res.replay.velocity_diff < 1e-8  # m/s
    tr = res.replay.traj
    pitch = np.where(tr[:, 13] > 0.0, tr[:, 8], np.nan)
    pitch[0] = res.pitch[0]  # ignition row
    assert _primer_misfit(rec["mu"], tr[:, 0], tr[:, 1:4], pitch) < 3e-3  # rad (1.6e-4 at 105 intervals)
    # the check discriminates: IGM's steering on the same vacuum case misses it by far
    rec1 = scenario_records("thesis-comparison", atmo_on=0, rec_every=1)
    out, traj = simulate_one(rec1, trajectory=True)
    traj = traj[traj[:, 0] >= 0.0]
    tm, gp, gy, st = steering_angles_xyz(rec1[0], traj)
    p_rows = np.full(traj.shape[0], np.nan)
    p_rows[np.searchsorted(traj[:, 0], tm)] = gp  # each step's estimate at its end row
    assert _primer_misfit(rec["mu"], traj[:, 0], traj[:, 1:4], p_rows) > 0.05


def test_steering_estimate_recovers_known_angles(case):
    """steering_angles_xyz on the re-flight, whose steering angles are known exactly."""
    from core.reference.optimal import steering_angles_xyz

    rec, warm, orbit, point = case
    tr = orbit.replay.traj
    tm, gp, gy, st = steering_angles_xyz(rec, tr)
    iv = orbit.intervals
    k = np.searchsorted(iv["t0"], tm, side="right") - 1
    frac = (tm - iv["t0"][k]) / iv["h"][k]
    true = iv["p0"][k] + (iv["p1"][k] - iv["p0"][k]) * frac
    assert np.all(iv["mdot"][k] > 0.0)
    assert np.max(np.abs(gp - true)) < 2e-4  # rad, at 0.5 s steps
    assert np.max(np.abs(gy)) < 1e-12


# ---- (c) no worse than IGM ----------------------------------------------------------------------
def test_optimum_uses_no_more_propellant_than_igm(case):
    rec, (out, traj), orbit, point = case
    igm = out[0]
    assert igm["status"] == 0
    assert orbit.warm_start["propellant_used"] == igm["propellant_used"]
    assert point.propellant_used <= igm["propellant_used"]
    assert orbit.propellant_used <= point.propellant_used
    assert orbit.total_impulse <= igm["total_impulse"]
    assert orbit.time_of_flight <= igm["time_of_flight"]


# ---- API: the scenario-level entry point, flags and bad input --------------------------------
def test_solve_optimal_reference_from_a_file_and_yaw(thesis_optimum):
    """A scenario with a release heading (yaw steering) solved from its file
    (``solve_optimal_reference(CAMPAIGNS / "thesis-scenario-1.toml", **GRID)``: ``fixtures.optimum``,
    the optimum tests/test_peg.py also reads)."""
    from fixtures.optimum import GRID as SHARED_GRID

    assert SHARED_GRID == GRID
    res = thesis_optimum("thesis-scenario-1")
    assert res.converged
    assert max(abs(x) for x in res.residuals.values()) < 1e-4
    assert np.nanmax(np.abs(res.yaw)) > 1e-3  # the plane change is steered out
    assert res.replay.position_diff < 5e-3 and res.replay.velocity_diff < 5e-5
    assert res.propellant_used <= res.warm_start["propellant_used"]
    row = res.summary()
    assert row["propellant_used"] == res.propellant_used and row["eps_rl"] == res.residuals["eps_rl"]


def test_not_converged_is_a_flag_not_an_exception(case):
    from core.reference.optimal import solve_optimal

    rec, warm, orbit, point = case
    res = solve_optimal(rec, warm=warm, max_iter=1, n_intervals=21, step=1.0)
    assert not res.converged
    assert res.iterations == 1
    assert "Maximum" in res.status


def test_bad_arguments():
    from core.reference.optimal import solve_optimal
    from mc.errors import InputError
    from mc.studies.optimal_reference import solve_optimal_reference

    rec = scenario_records("thesis-comparison")[0]
    with pytest.raises(ValueError, match="n_intervals"):
        solve_optimal(rec, n_intervals=2)
    with pytest.raises(TypeError, match="n_intervals"):
        solve_optimal(rec, n_intervals=4.5)
    with pytest.raises(ValueError, match="step"):
        solve_optimal(rec, step=0.0)
    with pytest.raises(ValueError, match="insertion"):
        solve_optimal(rec, insertion="apogee")
    with pytest.raises(TypeError, match="RUN_DTYPE"):
        solve_optimal(np.zeros(1))
    with pytest.raises(InputError, match="no-such-scenario.toml"):
        solve_optimal_reference(CAMPAIGNS / "no-such-scenario.toml")
