"""The INS error-model kernels (core.nav) against plain-numpy / scipy re-implementations."""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from core.nav import ins as nav
from core.models import rng
from core.params import RUN_DTYPE

#: flies nothing and starts no process that does (its own small kernels only): runs while the session
#: compiles the flight's kernels
pytestmark = pytest.mark.flight_free

MASK = (1 << 64) - 1


# ---- an independent re-implementation of core.rng (Python integers) -------------------------------
def _splitmix(x):
    z = (x + 0x9E3779B97F4A7C15) & MASK
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
    return z ^ (z >> 31)


def _uniform(seed, counter):
    h = _splitmix((seed & MASK) ^ _splitmix(counter & MASK))
    return ((h >> 11) + 1) / 9007199254740993.0


def _normal_pair(seed, counter):
    u1, u2 = _uniform(seed, 2 * counter), _uniform(seed, 2 * counter + 1)
    r = math.sqrt(-2.0 * math.log(u1))
    return r * math.cos(2 * math.pi * u2), r * math.sin(2 * math.pi * u2)


def _skew(p):
    return np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])


def _record(sigma=None, fixed=None, draw=nav.DRAW_ALL, seed=42, tmax=300.0, drop=0.0, mu=3.986004418e14):
    r = np.zeros(1, RUN_DTYPE)
    r["nav_on"] = 1
    r["nav_draw"] = draw
    r["nav_sigma"] = np.zeros(nav.NSIG) if sigma is None else sigma
    r["nav_fixed"] = np.zeros(nav.NFIX) if fixed is None else fixed
    r["seed"] = seed
    r["tmax"] = tmax
    r["drop"] = drop
    r["nav_mu"] = mu
    return r


def test_normal_pair_matches_the_reference_and_is_normal():
    from scipy import stats

    for seed, c in ((0, 0), (123456789, 17), (2 ** 62 + 5, nav.NOISE_COUNTER + 999)):
        a, b = rng.normal_pair(seed, c)
        ra, rb = _normal_pair(seed, c)
        assert a == pytest.approx(ra, rel=1e-14, abs=1e-15) and b == pytest.approx(rb, rel=1e-14, abs=1e-15)
        assert a == rng.normal(seed, c)
    x = np.array([rng.normal_pair(99, c) for c in range(40000)])
    for col in (x[:, 0], x[:, 1], x.ravel()):
        assert stats.kstest(col, "norm").pvalue > 1e-3
    assert abs(np.corrcoef(x[:, 0], x[:, 1])[0, 1]) < 5 / math.sqrt(40000)
    assert abs(np.corrcoef(x[:-1, 0], x[1:, 0])[0, 1]) < 5 / math.sqrt(40000)


@pytest.mark.parametrize("phi", [(1e-3, -2e-3, 5e-4), (3e-3, 4e-3, -6e-3), (0.2, -0.1, 0.3), (0.0, 0.0, 0.0),
                                 (1.5, 0.0, 0.0)])
def test_rotation_is_the_rotation_vector_of_scipy(phi):
    R = np.array(nav.rotation(*phi)).reshape(3, 3)
    ref = Rotation.from_rotvec(phi).as_matrix()
    assert np.allclose(R, ref, rtol=0, atol=1e-15)
    assert np.allclose(R.T @ R, np.eye(3), rtol=0, atol=4e-16)
    # the small-angle form of the notes: R ~ I + [phi x] to second order
    th = np.linalg.norm(phi)
    assert np.abs(R - (np.eye(3) + _skew(phi))).max() <= 0.51 * th ** 2 + 1e-16


def test_sensed_force_and_pointing_are_the_matrix_products():
    r = _record(fixed=np.r_[np.zeros(6), [1e-3, -2e-3, 3e-3], [1e-4, -3e-4, 2e-4], [1e-4, -2e-4, 3e-4, 5e-5, -1e-4, 2e-4],
                            np.zeros(6)])
    ins = np.zeros(nav.NI)
    nav.ins_setup(r[0], ins)
    k = np.array([1e-4, -3e-4, 2e-4])
    M = np.zeros((3, 3))
    for q, (i, j) in enumerate(nav.MIS_IJ):
        M[i, j] = r["nav_fixed"][0, nav.FX_MIS + q]
    A = np.eye(3) + np.diag(k) + M
    phi = np.array([2e-4, -1e-3, 4e-4])
    R = np.array(nav.rotation(*phi))
    f = np.array([31.7, -4.2, 0.9])
    got = np.array(nav.sense(ins, R, *f))
    Rm = Rotation.from_rotvec(phi).as_matrix()
    assert np.allclose(got, Rm.T @ (A @ f) + [1e-3, -2e-3, 3e-3], rtol=1e-15, atol=1e-14)
    u = np.array([0.8, 0.6, 0.0])
    assert np.allclose(nav.point(R, *u), Rm @ u, atol=1e-16)
    # the check of signs in the notes: a tilt alone, perfect sensors -> f_nav is the command
    ins0 = np.zeros(nav.NI)
    nav.ins_setup(_record()[0], ins0)
    F = 40.0 * u
    assert np.allclose(nav.sense(ins0, R, *nav.point(R, *F)), F, rtol=0, atol=1e-14)


def test_constant_errors_are_fixed_plus_sigma_times_the_seeded_normals():
    sigma = np.array([1e-4, 2e-3, 1e-5, 1e-4, 1e-3, 3e-4, 1e-4, 1e-3, 5.0, 0.05])
    fixed = np.linspace(-1, 1, nav.NFIX) * 1e-3
    out = np.empty(nav.NFIX)
    for seed in (1, 987654321):
        nav.constant_errors(fixed, sigma, nav.DRAW_ALL, seed, out)
        for j in range(nav.NFIX):
            n = _normal_pair(seed, nav.CONST_COUNTER + j // 2)[j % 2]
            assert out[j] == pytest.approx(fixed[j] + sigma[nav.COMP_SIGMA[j]] * n, rel=1e-13, abs=1e-18)
    nav.constant_errors(fixed, sigma, 0, 1, out)
    assert np.array_equal(out, fixed)
    # one source's draws do not depend on the other sources' sigmas, nor on which sources are drawn
    s2 = sigma.copy()
    s2[nav.SIG_GYRO] = 0.0
    o2 = np.empty(nav.NFIX)
    nav.constant_errors(fixed, s2, nav.DRAW_ALL, 1, o2)
    nav.constant_errors(fixed, sigma, nav.DRAW_ALL, 1, out)
    gyro = slice(nav.FX_BG, nav.FX_BG + 3)
    keep = np.ones(nav.NFIX, bool)
    keep[gyro] = False
    assert np.array_equal(o2[keep], out[keep]) and np.array_equal(o2[gyro], fixed[gyro])
    for src in range(nav.NSIG):
        nav.constant_errors(fixed, sigma, 1 << src, 1, o2)
        mine = np.array([k == src for k in nav.COMP_SIGMA])
        assert np.array_equal(o2[mine], out[mine]) and np.array_equal(o2[~mine], fixed[~mine])


def test_ins_setup_maps_the_record():
    fixed = np.arange(1, nav.NFIX + 1) * 1e-5
    r = _record(fixed=fixed, draw=0, drop=4.0, mu=3.9e14)
    ins = np.zeros(nav.NI)
    W = nav.ins_setup(r[0], ins)
    assert ins[nav.I_ON] == 1.0 and ins[nav.I_T0] == -4.0 and ins[nav.I_MU] == 3.9e14
    assert np.array_equal(ins[nav.I_PHI0:nav.I_PHI0 + 3], fixed[0:3])
    assert np.array_equal(ins[nav.I_BA:nav.I_BA + 3], fixed[6:9])
    A = ins[nav.I_A:nav.I_A + 9].reshape(3, 3)
    assert np.array_equal(np.diag(A), 1.0 + fixed[9:12])
    assert A[0, 1] == fixed[12] and A[2, 1] == fixed[17]
    assert np.array_equal(ins[nav.I_DR0:nav.I_DR0 + 3], fixed[18:21])
    # a node every NOISE_DT over the flight; without noise the walks are zero, the attitude is node 0's
    assert ins[nav.I_NOISE] == 0.0 and W.shape == (math.ceil((300.0 + 4.0) / nav.NOISE_DT) + 3, nav.NW)
    nav.fill_to(ins, W, 42, 300.0)
    filled = int(ins[nav.I_NFILL])
    assert filled == W.shape[0] and not W[:filled, nav.W_A:nav.W_R].any()
    # each interval's matrices at its midpoint: alignment plus the gyro bias's drift over half a node spacing
    for k in (0, 7):
        Rm = Rotation.from_rotvec(fixed[0:3] + fixed[3:6] * (k + 0.5) * nav.NOISE_DT).as_matrix()
        assert np.allclose(W[k, nav.W_R:nav.W_R + 9], Rm.ravel(), rtol=0, atol=3e-16)
        assert np.allclose(W[k, nav.W_D:nav.W_D + 9], (Rm.T @ A - np.eye(3)).ravel(), rtol=0, atol=3e-16)
    # perfect navigation: nothing
    r["nav_on"] = 0
    nav.ins_setup(r[0], ins)
    assert not ins.any()


def _walks(seed, arw, vrw, taus, drop=0.0, incremental=False):
    sigma = np.zeros(nav.NSIG)
    sigma[nav.SIG_ARW] = arw
    sigma[nav.SIG_VRW] = vrw
    r = _record(sigma=sigma, seed=seed, drop=drop)
    ins = np.zeros(nav.NI)
    W = nav.ins_setup(r[0], ins)
    t0 = -drop
    if incremental:
        for tau in sorted(taus):
            if t0 + tau >= nav.fill_to(ins, W, seed, t0 + tau - 3.0):
                nav.fill_to(ins, W, seed, t0 + tau)
    else:
        nav.fill_to(ins, W, seed, t0 + max(taus))
    phi = np.array([nav.attitude_error(ins, W, t0 + tau) for tau in taus])
    v = np.array([nav.vrw_terms(ins, W, t0 + tau) for tau in taus])
    return phi, v


def test_random_walks_have_the_variance_of_a_wiener_process():
    arw, vrw = 1e-4, 2e-3  # rad/sqrt(s), m/s/sqrt(s)
    taus = [50.0, 200.0]
    n = 3000
    P = np.empty((n, 2, 3))
    V = np.empty((n, 2, 6))
    for s in range(n):
        P[s], V[s] = _walks(1000 + s, arw, vrw, taus)
    tol = 5 * math.sqrt(2.0 / (3 * n))  # 5 sigma of a variance estimate from 3n samples
    for j, tau in enumerate(taus):
        assert np.var(P[:, j, :]) / (arw ** 2 * tau) == pytest.approx(1.0, abs=tol)
        assert np.var(V[:, j, :3]) / (vrw ** 2 * tau) == pytest.approx(1.0, abs=tol)
        # int_0^tau W dt has variance tau^3 / 3 (to the node spacing)
        assert np.var(V[:, j, 3:]) / (vrw ** 2 * tau ** 3 / 3) == pytest.approx(1.0, abs=tol * 1.5)
    # the increment over (50, 200) is independent of the value at 50
    inc = P[:, 1, :] - P[:, 0, :]
    c = np.corrcoef(inc.ravel(), P[:, 0, :].ravel())[0, 1]
    assert abs(c) < 5 / math.sqrt(3 * n)
    # the two walks and the three axes are uncorrelated
    assert abs(np.corrcoef(P[:, 1, 0], V[:, 1, 0])[0, 1]) < 5 / math.sqrt(n)
    assert abs(np.corrcoef(P[:, 1, 0], P[:, 1, 1])[0, 1]) < 5 / math.sqrt(n)


def test_walks_are_piecewise_linear_and_their_integral_exact():
    seed = 77
    drop = 3.5
    fine = np.linspace(0.0, 12.0, 1201)
    phi, v = _walks(seed, 1e-4, 2e-3, fine, drop=drop)
    nodes = np.arange(0.0, 13.0, nav.NOISE_DT)
    at_nodes = np.array([_walks(seed, 1e-4, 2e-3, [t], drop=drop)[1][0, :3] for t in nodes])
    # linear interpolation between the nodes
    for i in range(3):
        assert np.allclose(v[:, i], np.interp(fine, nodes, at_nodes[:, i]), rtol=0, atol=1e-15)
    # the position term is the time integral of the velocity term (trapezoid: exact for a polyline)
    for i in range(3):
        integ = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(fine) * (v[1:, i] + v[:-1, i]))])
        assert np.allclose(v[:, 3 + i], integ, rtol=0, atol=1e-14)
    assert np.array_equal(phi[0], [0.0, 0.0, 0.0]) and np.array_equal(v[0], np.zeros(6))
    # the nodes generated as the flight goes (the run loops' fill_to) are the same as all at once
    phi2, v2 = _walks(seed, 1e-4, 2e-3, fine, drop=drop, incremental=True)
    assert np.array_equal(phi2, phi) and np.array_equal(v2, v)
    # without noise the look-ups read zeros
    p0, v0 = _walks(seed, 0.0, 0.0, fine, drop=drop)
    assert not p0.any() and not v0.any()


def test_attitude_error_is_alignment_plus_drift():
    fixed = np.zeros(nav.NFIX)
    fixed[0:3] = [1e-4, 2e-3, -3e-4]
    fixed[3:6] = [1e-5, -2e-5, 5e-6]
    r = _record(fixed=fixed, drop=5.0)
    ins = np.zeros(nav.NI)
    W = nav.ins_setup(r[0], ins)
    assert nav.fill_to(ins, W, 42, 123.4) >= 123.4  # no noise: the attitude's nodes only
    for t in (-5.0, 0.0, 123.4):
        assert np.allclose(nav.attitude_error(ins, W, t), fixed[0:3] + fixed[3:6] * (t + 5.0), rtol=1e-15)


@pytest.mark.parametrize("noise", [False, True])
def test_node_matrices_hold_the_exact_rotation_of_the_interval_midpoint(noise):
    """R and D over each node interval against scipy's rotation of the exact attitude (alignment, gyro
    bias and angle random walk of a tactical unit, ten times over): exact at the interval's midpoint,
    within half the attitude's change over the interval elsewhere in it, exact for a constant attitude."""
    fixed = np.zeros(nav.NFIX)
    fixed[0:3] = [3e-3, -2e-2, 1e-3]
    fixed[3:6] = [5e-5, -4e-5, 2e-5]  # rad/s: 10 deg/h
    fixed[9:12] = [1e-3, -2e-3, 5e-4]
    fixed[12:18] = [1e-3, -5e-4, 2e-4, 8e-4, -3e-4, 6e-4]
    sigma = np.zeros(nav.NSIG)
    sigma[nav.SIG_ARW] = 3e-4 if noise else 0.0  # rad/sqrt(s): 1 deg/sqrt(h)
    r = _record(fixed=fixed, sigma=sigma, drop=2.5)
    ins = np.zeros(nav.NI)
    W = nav.ins_setup(r[0], ins)
    nav.fill_to(ins, W, 42, 200.0)
    A = ins[nav.I_A:nav.I_A + 9].reshape(3, 3)
    worst = 0.0
    mid = np.arange(-2.5, 190.0, nav.NOISE_DT) + 0.5 * nav.NOISE_DT
    for t in np.r_[mid, np.linspace(-2.5, 190.0, 397)]:
        k, x = nav.node_at(ins, W, t)
        R, D = (np.array(m).reshape(3, 3) for m in nav.node_matrices(W, k))
        Rx = Rotation.from_rotvec(np.array(nav.attitude_error(ins, W, t))).as_matrix()
        # the attitude's change over the interval bounds the error of the held value
        dphi = np.linalg.norm(np.array(nav.attitude_error(ins, W, -2.5 + (k + 1) * nav.NOISE_DT))
                              - np.array(nav.attitude_error(ins, W, -2.5 + k * nav.NOISE_DT)))
        err = np.abs(R - Rx).max()
        assert err <= abs(x - 0.5) * dphi * (1 + 1e-6) + 1e-15, (t, err, dphi)
        assert np.abs(D - (R.T @ A - np.eye(3))).max() <= 1e-15
        if x == 0.5:
            assert err <= 1e-15
        worst = max(worst, err)
    assert worst > 1e-6  # the attitude moves inside the intervals
    # a constant attitude (alignment alone): exact everywhere
    fixed[3:6] = 0.0
    insc = np.zeros(nav.NI)
    Wc = nav.ins_setup(_record(fixed=fixed, drop=2.5)[0], insc)
    nav.fill_to(insc, Wc, 42, 200.0)
    Rc = Rotation.from_rotvec(fixed[0:3]).as_matrix()
    for t in (-2.5, 10.3, 150.0):
        R, D = (np.array(m).reshape(3, 3) for m in nav.node_matrices(Wc, nav.node_at(insc, Wc, t)[0]))
        assert np.abs(R - Rc).max() <= 1e-16
    # every error zero: R = I and D = 0 exactly
    ins0 = np.zeros(nav.NI)
    W0 = nav.ins_setup(_record(drop=2.5)[0], ins0)
    nav.fill_to(ins0, W0, 42, 200.0)
    for t in (-2.5, 10.3, 150.0):
        R, D = nav.node_matrices(W0, nav.node_at(ins0, W0, t)[0])
        assert R == (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0) and not any(D)


def test_point_step_holds_the_midpoint_pointing_error():
    """The step's three pointed directions: the midpoint's exact, the ends' within |phi| |u - u1| of exact."""
    phi = np.array([1e-3, -2e-3, 5e-4])
    Rm = Rotation.from_rotvec(phi).as_matrix()
    R = tuple(Rm.ravel())
    p0, dp = 0.4, 1e-3  # pitch at the step's start, its change over half a step
    u = [np.array([math.cos(p0 + i * dp), math.sin(p0 + i * dp), 0.0]) for i in range(3)]
    out = np.array(nav.point_step(R, *u[0], *u[1], *u[2])).reshape(3, 3)
    assert np.abs(out[1] - Rm @ u[1]).max() <= 1e-16
    for i in (0, 2):
        err = np.linalg.norm(out[i] - Rm @ u[i])
        assert 0.1 * np.linalg.norm(phi) * dp < err <= np.linalg.norm(phi) * dp * (1 + 1e-6)
    # the ends' errors are opposite: their sum is second order
    assert np.linalg.norm((out[0] - Rm @ u[0]) + (out[2] - Rm @ u[2])) < 1e-3 * np.linalg.norm(phi) * dp
    # no error: the commands themselves
    I = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    assert nav.point_step(I, *u[0], *u[1], *u[2]) == tuple(np.concatenate(u))


def test_sense_d_is_the_matrix_product():
    D = np.array([[1e-3, -2e-4, 3e-4], [5e-5, -2e-3, 1e-4], [-3e-4, 2e-4, 4e-4]])
    f = np.array([31.7, -4.2, 0.9])
    b = np.array([1e-3, -2e-3, 3e-3])
    assert np.allclose(nav.sense_d(tuple(D.ravel()), *f, *b), f + D @ f + b, rtol=1e-15, atol=1e-15)
    assert nav.sense_d((0.0,) * 9, *f, 0.0, 0.0, 0.0) == tuple(f)


def test_ins_gravity():
    ins = np.zeros(nav.NI)
    ins[nav.I_MU] = 3.986004418e14
    r = np.array([1.0e5, 6.6e6, -2.0e4])
    assert np.allclose(nav.ins_gravity(ins, *r), -3.986004418e14 * r / np.linalg.norm(r) ** 3, rtol=1e-15)
