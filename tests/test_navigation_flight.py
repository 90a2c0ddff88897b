"""The guidance flying on the INS: the first-order results of the navigation notes, against the kernel.

The references are independent of the kernel's INS code: first-order error propagation
(``b T``, ``b T^2 / 2``, ``phi x dV``, ``b_g x int t f dt``) evaluated on the flight's own
time history with numpy quadrature.
"""
import math
from pathlib import Path

import numpy as np
import pytest

from core.nav import ins as nav
from core.models.frames import from_klm, to_klm
from core.params import LAWS, OUTPUTS
from core.flight import simulate_batch, simulate_one
from mc.inputs.scenario import load_scenario
from bench.nav_convergence import BA, DV0, against_reference, case_errors

ROOT = Path(__file__).resolve().parents[1]
NOMINAL = ROOT / "campaigns" / "thesis-mc-nominal.toml"
EG = ROOT / "campaigns" / "thesis-comparison-e-guidance.toml"
FLIGHT = {"guidance.law": "igm-flight", "guidance.update_period_s": 2.0, "guidance.hold_time_to_go_s": 1.0,
          "guidance.cutoff": "predicted"}
NAMES = [n for n, _, _ in OUTPUTS]
NAV_ERR = ["nav_err_rk", "nav_err_rl", "nav_err_rm", "nav_err_vk", "nav_err_vl", "nav_err_vm"]


def _scenario(path=NOMINAL, **ov):
    return load_scenario(path, {k.replace("__", "."): v for k, v in ov.items()})


def _flight(law):
    if law == "e-guidance":
        return EG, {}
    return NOMINAL, (dict(FLIGHT) if law == "igm-flight" else {"guidance.law": law})


def _ins_records(law, fixed=None, n=1, **ov):
    path, o = _flight(law)
    o = {**o, "navigation.model": "ins", **ov}
    R = _scenario(path, **{k.replace(".", "__"): v for k, v in o.items()}).records(n, seeds=np.arange(1, n + 1))
    if fixed is not None:
        R["nav_fixed"] = fixed
    return R


def _same(a, b, names):
    bad = []
    for k in names:
        x, y = np.asarray(a[k], dtype=float), np.asarray(b[k], dtype=float)
        if not np.array_equal(x.view(np.int64), y.view(np.int64)):
            bad.append(k)
    return bad


@pytest.mark.parametrize("law", sorted(LAWS))
def test_zero_errors_fly_exactly_the_perfect_flight(law):
    """An INS with every error zero: the navigated state is the truth bit for bit, so is everything else."""
    path, o = _flight(law)
    perfect = _scenario(path, **{k.replace(".", "__"): v for k, v in o.items()}).records(3, seeds=[1, 2, 3])
    perfect["r0"][:, 0] += [0.0, 100.0, -50.0]  # (a run that fails must fail the same way)
    ins = _ins_records(law, n=3)
    ins["r0"] = perfect["r0"]
    assert (ins["nav_on"] == 1).all() and (perfect["nav_on"] == 0).all()
    a, b = simulate_batch(perfect), simulate_batch(ins)
    assert (a["status"] == 0).sum() >= 2
    assert not np.any([b[k] for k in NAV_ERR])  # the navigated state is the truth, exactly
    if law != "e-guidance":
        assert _same(a, b, NAMES) == []
    else:
        # E guidance's INS step is another function whose RK4 sums the compiler may vectorise otherwise:
        # the flights agree to the last bit or two (1 ulp of the final velocity)
        assert list(a["status"]) == list(b["status"])
        for k in NAMES[1:]:
            assert np.allclose(a[k], b[k], rtol=1e-12, atol=1e-9, equal_nan=True), k


def _history(rec):
    """Time history of one flight (every step) and its sensed velocity gain ``dV(t) = v - v0 - int g``."""
    r = rec.copy()
    r["rec_every"] = 1
    out, tr = simulate_one(r, trajectory=True)
    t = tr[:, 0]
    keep = np.concatenate([[True], np.diff(t) > 0])  # event rows repeat a time
    t, tr = t[keep], tr[keep]
    rv = tr[:, 1:4]
    g = -float(r["mu"]) * rv / np.linalg.norm(rv, axis=1)[:, None] ** 3
    gi = np.concatenate([np.zeros((1, 3)), np.cumsum(0.5 * np.diff(t)[:, None] * (g[1:] + g[:-1]), axis=0)])
    dV = tr[:, 4:7] - tr[0, 4:7] - gi
    return out[0], t, dV


def _klm(o, vec):
    gam = math.atan2(o["rx"], o["ry"])
    return np.array(to_klm(gam, *vec))


def _navigated_velocity_error(o, tgt_v):
    """The velocity error (klm, eq 4.2) of the navigated state itself: what the guidance drove to zero."""
    gam = math.atan2(o["rx"], o["ry"])
    r = np.array([o["rx"], o["ry"], o["rz"]]) + from_klm(gam, o["nav_err_rk"], o["nav_err_rl"], o["nav_err_rm"])
    v = np.array([o["vx"], o["vy"], o["vz"]]) + from_klm(gam, o["nav_err_vk"], o["nav_err_vl"], o["nav_err_vm"])
    g = math.atan2(r[0], r[1])
    vk, vl, vm = to_klm(g, *v)
    return np.array([vk - tgt_v, vl, vm])


def test_constant_accelerometer_bias_gives_b_T_and_b_T2_over_2():
    fixed = np.zeros(nav.NFIX)
    b = np.array([1.0, -0.7, 0.5]) * 9.80665e-3  # ~1 mg per axis
    fixed[nav.FX_BA:nav.FX_BA + 3] = b
    for law in ("igm-flight", "igm-thesis"):
        R = _ins_records(law, fixed)
        o = simulate_batch(R)[0]
        assert o["status"] == 0
        T = o["t_event"] + R["drop"][0]  # from the hand-over at release
        dv = np.array([o["nav_err_vk"], o["nav_err_vl"], o["nav_err_vm"]])
        dr = np.array([o["nav_err_rk"], o["nav_err_rl"], o["nav_err_rm"]])
        # gravity feedback over ~210 s changes these by ~(T^2 / 6) mu / r^3 ~ 1 %
        assert np.allclose(dv, _klm(o, b * T), rtol=0, atol=0.02 * np.linalg.norm(b) * T)
        assert np.allclose(dr, _klm(o, b * T * T / 2), rtol=0, atol=0.01 * np.linalg.norm(b) * T * T / 2)
        # the guidance put the navigated state on target, so the truth is off by about the navigation error
        # (and by the ~3e-5 rad between the klm frames of the two positions: ~0.25 m/s radially)
        assert np.linalg.norm(_navigated_velocity_error(o, R["tgt_v"][0])) < 0.07  # guidance-only p99.865
        ev = np.array([o["eps_vk"], o["eps_vl"], o["eps_vm"]])
        assert np.linalg.norm(ev + dv) < 0.07 + 7800.0 * np.linalg.norm(dr) / 6.6e6


def test_tilt_alone_gives_phi_cross_dv_sensed():
    fixed = np.zeros(nav.NFIX)
    phi = np.array([0.3, -0.2, 0.5]) * 1e-3  # rad
    fixed[nav.FX_PHI0:nav.FX_PHI0 + 3] = phi
    R = _ins_records("igm-flight", fixed)
    o, t, dV = _history(R[0])
    assert o["status"] == 0
    expect = np.cross(phi, dV[-1])  # true velocity error (xyz), first order
    err = np.array([o["eps_vx"], o["eps_vy"], o["eps_vz"]])  # true minus target velocity at the guidance's Gamma
    # the vector int f dt is ~7.6 km/s here (the notes' ~11 km/s is the path length int |f| dt, which a
    # constant tilt does not see): 0.5 mrad gives ~3.8 m/s; agreement to the gravity feedback (~2 %)
    assert 7000.0 < np.linalg.norm(dV[-1]) < 8500.0
    assert np.linalg.norm(err - expect) < 0.05 * np.linalg.norm(expect), (err, expect)
    # and the INS believed it was on target: its own velocity error is ~0
    assert np.linalg.norm(_navigated_velocity_error(o, R["tgt_v"][0])) < 0.07


def test_gyro_bias_gives_bg_cross_int_t_f():
    fixed = np.zeros(nav.NFIX)
    bg = np.array([1.0, -2.0, 1.5]) * math.radians(1.0) / 3600.0  # ~1-2 deg/h
    fixed[nav.FX_BG:nav.FX_BG + 3] = bg
    R = _ins_records("igm-flight", fixed)
    o, t, dV = _history(R[0])
    assert o["status"] == 0
    T = t[-1] - t[0]
    # int_0^T (t - t0) f dt = T dV(T) - int_0^T dV dt  (by parts)
    idV = np.sum(0.5 * np.diff(t)[:, None] * (dV[1:] + dV[:-1]), axis=0)
    expect = np.cross(bg, T * dV[-1] - idV)
    err = np.array([o["eps_vx"], o["eps_vy"], o["eps_vz"]])
    assert np.linalg.norm(err - expect) < 0.06 * np.linalg.norm(expect), (err, expect)


def test_handover_errors_carry_to_the_navigation_error():
    fixed = np.zeros(nav.NFIX)
    fixed[nav.FX_DR0:nav.FX_DR0 + 3] = [8.0, -5.0, 6.0]
    fixed[nav.FX_DV0:nav.FX_DV0 + 3] = [0.1, 0.05, -0.08]
    R = _ins_records("igm-flight", fixed)
    o = simulate_batch(R)[0]
    T = o["t_event"]
    dv = np.array([o["nav_err_vk"], o["nav_err_vl"], o["nav_err_vm"]])
    dr = np.array([o["nav_err_rk"], o["nav_err_rl"], o["nav_err_rm"]])
    dv0 = fixed[nav.FX_DV0:nav.FX_DV0 + 3]
    dr0 = fixed[nav.FX_DR0:nav.FX_DR0 + 3]
    # no sensor error: the two states part only through the gravity gradient (mu / r^3 T^2 ~ 6 %)
    assert np.allclose(dv, _klm(o, dv0), rtol=0, atol=0.1 * np.linalg.norm(dv0) + 0.02)
    assert np.allclose(dr, _klm(o, dr0 + dv0 * T), rtol=0, atol=0.1 * np.linalg.norm(dr0 + dv0 * T))


def test_draws_replay_bit_identically_and_differ_between_runs():
    R = _ins_records("igm-flight", n=4, **{"navigation.grade": "tactical", "navigation.alignment_tilt_mrad": 0.3,
                                            "navigation.alignment_heading_mrad": 2.0,
                                            "navigation.handover_velocity_m_s": 0.075})
    a = simulate_batch(R)
    b = simulate_batch(R[::-1])[::-1]
    c = np.concatenate([simulate_batch(R[i:i + 1]) for i in range(4)])
    assert _same(a, b, NAMES) == [] and _same(a, c, NAMES) == []
    assert len(set(np.round(a["nav_err_vk"], 9))) == 4
    # without the draws (navigation.draw = false, as mc budget flies the other groups) nothing is drawn
    R2 = R.copy()
    R2["nav_draw"] = 0
    assert not np.any([simulate_batch(R2)[k] for k in NAV_ERR])


def _cross(a):
    """The matrix [a x] (a x b = [a x] b)."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def test_navigation_grade_insertion_3_sigma_is_the_first_order_prediction():
    """A navigation-grade INS under transfer alignment, every source drawn (noise too), nothing else dispersed:
    the true insertion velocity errors' 3 sigma per klm axis against first-order covariance propagation.

    The guidance flies the navigated state onto the target, so the truth ends off by minus the navigation
    error; to first order that error (navigation notes) is::

        dv = -int phi x f dt + (A - I) dV + b_a T + dv0 + N_v W_v(T),
        phi(t) = phi0 + b_g t + N_a W_a(t),   int phi x f = phi0 x dV + b_g x J + int N_a W_a x f,

    with ``dV = int f dt``, ``J = int t f dt = T dV - int dV dt`` and, for the angle random walk,
    ``int W_a x f dt = -int (dV(T) - dV(s)) x dW_a(s)``: its covariance is ``N_a^2 int [G(s) x][G(s) x]^T ds``,
    ``G(s) = dV(T) - dV(s)``.  The covariance of ``dv`` is the sum over the independent sources of the
    scenario's 1-sigma figures, evaluated with numpy quadrature on the nominal flight's time history.
    """
    ov = {"navigation.grade": "navigation", "navigation.alignment_tilt_mrad": 0.1,
          "navigation.alignment_heading_mrad": 1.0, "navigation.handover_position_m": 5.0,
          "navigation.handover_velocity_m_s": 0.05}
    n = 300
    R = _ins_records("igm-flight", n=n, **ov)
    out = simulate_batch(R)
    ok = out["status"] == 0
    assert ok.all()
    nominal = _ins_records("igm-flight", fixed=np.zeros(nav.NFIX), **ov)
    nominal["nav_draw"] = 0
    o, t, dV = _history(nominal[0])
    T = t[-1] - t[0]
    D = dV[-1]
    J = T * D - np.sum(0.5 * np.diff(t)[:, None] * (dV[1:] + dV[:-1]), axis=0)
    s = R["nav_sigma"][0]
    sig_t, sig_h = s[nav.SIG_TILT], s[nav.SIG_HEADING]
    C = _cross(D) @ np.diag([sig_t ** 2, sig_h ** 2, sig_t ** 2]) @ _cross(D).T  # alignment (heading about y)
    C += s[nav.SIG_GYRO] ** 2 * _cross(J) @ _cross(J).T
    G = D[None, :] - dV
    GG = np.array([_cross(g) @ _cross(g).T for g in G])
    C += s[nav.SIG_ARW] ** 2 * np.sum(0.5 * np.diff(t)[:, None, None] * (GG[1:] + GG[:-1]), axis=0)
    C += np.diag(s[nav.SIG_ACC_SCALE] ** 2 * D ** 2 + s[nav.SIG_ACC_MIS] ** 2 * (D @ D - D ** 2))
    C += (s[nav.SIG_ACC_BIAS] ** 2 * T ** 2 + s[nav.SIG_VRW] ** 2 * T + s[nav.SIG_DV0] ** 2) * np.eye(3)
    gam = math.atan2(o["rx"], o["ry"])
    Q = np.array([to_klm(gam, *e) for e in np.eye(3)]).T  # xyz -> klm
    pred = 3.0 * np.sqrt(np.diag(Q @ C @ Q.T))
    got = 3.0 * np.array([np.std(out[k][ok], ddof=1) for k in ("eps_vk", "eps_vl", "eps_vm")])
    nav3 = 3.0 * np.array([np.std(out[k][ok], ddof=1) for k in ("nav_err_vk", "nav_err_vl", "nav_err_vm")])
    # heading 1 mrad x ~7.6 km/s: the out-of-plane line dominates (~23 m/s at 3 sigma); the in-plane ones are
    # the tilt's (~2 m/s); the guidance's own error (~0.02 m/s 1 sigma) and the gravity feedback (~2 %) are
    # below the sampling error of a 3 sigma from 300 runs (~4 % 1 sigma)
    assert pred[2] > 5 * max(pred[0], pred[1]) > 5.0
    assert np.all(np.abs(got / pred - 1.0) < 0.15), (got, pred)
    assert np.all(np.abs(nav3 / pred - 1.0) < 0.15), (nav3, pred)


@pytest.mark.parametrize("law", ["igm-thesis", "e-guidance"])
def test_velocity_random_walk_alone_is_the_walk_at_cut_off(law):
    """A velocity random walk alone: the navigation error at cut-off is the walk's value there (velocity) and
    its integral (position), whatever steps the flight took (inside a node interval the walk is a constant
    force integrated by the step; across a node its closed-form increments), to the gravity feedback."""
    sigma_rt_h = 2.0 if law != "e-guidance" else 0.3  # m/s/sqrt(h) (E guidance has less propellant to spare)
    path, o = _flight(law)
    o = {**o, "navigation.model": "ins", "navigation.velocity_random_walk_m_s_rt_h": sigma_rt_h}
    R = _scenario(path, **{k.replace(".", "__"): v for k, v in o.items()}).records(3, seeds=[11, 12, 13])
    R["nav_draw"] = 1 << nav.SIG_VRW
    if law != "e-guidance":  # (E guidance: the scenario's own drop; its cycles are off the nodes' grid)
        R["drop"] = [0.0, 1.3, 0.7]  # nodes off the steps' grid: steps straddle them
    out = simulate_batch(R)
    from core.params import STATUS_DEPLETED

    for j in range(3):
        oj = out[j]
        # (the E-guidance scenario burns its last kilogram at the nominal: a perturbed run may end depleted
        # at the same time, its navigation error recorded there all the same)
        assert oj["status"] == 0 or (law == "e-guidance" and oj["status"] == STATUS_DEPLETED)
        ins = np.zeros(nav.NI)
        W = nav.ins_setup(R[j], ins)
        t_end = oj["t_event"]
        nav.fill_to(ins, W, int(R["seed"][j]), t_end + 5.0)
        w = nav.vrw_terms(ins, W, t_end)
        dv = np.array([oj["nav_err_vk"], oj["nav_err_vl"], oj["nav_err_vm"]])
        dr = np.array([oj["nav_err_rk"], oj["nav_err_rl"], oj["nav_err_rm"]])
        ev, er = _klm(oj, w[:3]), _klm(oj, w[3:])
        T = t_end + R["drop"][j]
        assert np.linalg.norm(ev) > 0.01  # ~ 2 / 60 * sqrt(3 x 206) = 0.8 m/s (0.12 for E guidance)
        # the gravity gradient (at most 2 mu / r^3) feeds the position error back: bounded by
        # 2 mu / r^3 |dr| T on the velocity (~0.02 m/s here) and half that times T on the position
        G = 2.0 * float(R["mu"][j]) / math.hypot(oj["rx"], oj["ry"], oj["rz"]) ** 3
        assert np.linalg.norm(dv - ev) < 1e-6 + G * np.linalg.norm(er) * T
        assert np.linalg.norm(dr - er) < 1e-6 + 0.5 * G * np.linalg.norm(er) * T * T


@pytest.mark.parametrize("law, mu_ratio", [("igm-thesis", 1.0), ("igm-flight", 1.0), ("e-guidance", 1.0),
                                           ("igm-flight", 1.0 + 1e-4)])
def test_error_state_matches_a_tight_integration_along_the_truth(law, mu_ratio):
    """The kernel's INS error state against scipy's DOP853 on the same equations, along the flight's
    own truth (``bench/nav_convergence.py``): hand-over errors of 1 km and 1 m/s (so that the gravity
    gradient moves them by ~1e2 m and ~1 m/s) and a 1 mg accelerometer bias.  Measured: 1.3e-8 of
    the velocity error and 3e-9 of the position error for each law.  With the gradient at each
    step's start instead of its midpoint (the form before 2026-12-17) it was 1.3e-5 and 2e-6: a
    first-order term, which these bounds (1e-6 and 1e-7) reject.  The last case gives the INS a
    gravity model 1e-4 too strong (``mur g``: ~0.2 m/s over the flight), which the reference carries
    too (``mur = mu_ins / mu - 1``)."""
    R = _ins_records(law, case_errors(), **{"simulation.record_every": 1})
    assert R["nav_mu"][0] == R["mu"][0]
    R["nav_mu"] = R["mu"] * mu_ratio
    o, er, ev, qk, wk = against_reference(R[0])
    assert o["status"] in ((0, 2) if law == "e-guidance" else (0,))
    # the gradient's effect is large here: the reference is not the hand-over error carried unchanged
    assert np.linalg.norm(wk - _klm(o, DV0 + BA * (o["t_event"] + R["drop"][0]))) > 0.1
    assert np.linalg.norm(ev) < 1e-6 * np.linalg.norm(wk), (ev, wk)
    assert np.linalg.norm(er) < 1e-7 * np.linalg.norm(qk), (er, qk)
