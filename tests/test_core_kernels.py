"""Kernels of core/ against plain-numpy references written here, and the thrust
integrals L, J, S, Q against numerical quadrature of their definitions."""
import math

import numpy as np
import pytest
from scipy import integrate

from core.models.aero import cd_lookup
from core.models.frames import from_klm, rv2coe, site_axes, to_klm
from core.models.gravity import gravity
from core.guidance.igm import SEG_COLS, _burn_profile, _integrals, _tgo_from_dv, guidance_mass
from core.models.propulsion import (NPH, PH_DEPLETE, PH_MDOT, PH_STAGE, PH_T0, PH_T1, PH_VEX,
                             stage_phases, thrust_integrals)

#: flies nothing and starts no process that does (its own small kernels only): runs while the session
#: compiles the flight's kernels
pytestmark = pytest.mark.flight_free

MU = 3.986004418e14
RE = 6378137.0
G0 = 9.80665
rng = np.random.default_rng(20240601)


# ---------------------------------------------------------------- gravity
def test_gravity_vs_numpy():
    for _ in range(200):
        r = rng.normal(size=3)
        r *= rng.uniform(RE, 5 * RE) / np.linalg.norm(r)
        g_ref = -MU * r / np.linalg.norm(r) ** 3
        g = np.array(gravity(r[0], r[1], r[2], MU))
        np.testing.assert_allclose(g, g_ref, rtol=1e-14, atol=0)
    # magnitude at the surface: mu / Re^2 = 9.7983 m/s^2
    assert np.linalg.norm(gravity(0.0, RE, 0.0, MU)) == pytest.approx(9.798285, rel=1e-6)


# ---------------------------------------------------------------- drag table
MACH = np.array([0.0, 0.6, 0.8, 0.9, 1.0, 1.05, 1.1, 1.2, 1.5, 2.0, 3.0, 4.0, 5.0, 10.0])
CD = np.array([0.30, 0.30, 0.32, 0.36, 0.45, 0.50, 0.49, 0.45, 0.41, 0.36, 0.30, 0.27, 0.25, 0.25])


def test_cd_lookup_vs_np_interp():
    tab_m = np.zeros(32)
    tab_c = np.zeros(32)
    tab_m[:MACH.size] = MACH
    tab_c[:CD.size] = CD
    n = MACH.size
    # includes every breakpoint, values between, and clamping outside [0, 10]
    pts = np.concatenate([MACH, rng.uniform(-2.0, 15.0, 500), [-1e9, 1e9, 10.0 + 1e-12]])
    for m in pts:
        assert cd_lookup(m, tab_m, tab_c, n) == pytest.approx(np.interp(m, MACH, CD), abs=1e-15), m
    # a single-entry table is a constant
    assert cd_lookup(3.0, tab_m, tab_c, 1) == CD[0]
    # only the first n entries are used (padding beyond n ignored)
    tab_c2 = tab_c.copy()
    tab_c2[n:] = 99.0
    assert cd_lookup(50.0, tab_m, tab_c2, n) == CD[-1]


# ---------------------------------------------------------------- frames
def _rot3(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rot1(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def coe2rv(a, e, i, raan, argp, nu, mu=MU):
    """Numpy reference: state from classical elements (perifocal frame rotated by 3-1-3)."""
    p = a * (1 - e * e)
    r_pf = p / (1 + e * math.cos(nu)) * np.array([math.cos(nu), math.sin(nu), 0.0])
    v_pf = math.sqrt(mu / p) * np.array([-math.sin(nu), e + math.cos(nu), 0.0])
    Q = _rot3(raan) @ _rot1(i) @ _rot3(argp)
    return Q @ r_pf, Q @ v_pf


def rv2coe_numpy(r, v, mu=MU):
    """Numpy reference of the classical elements (Curtis, Algorithm 4.2)."""
    rn = np.linalg.norm(r)
    h = np.cross(r, v)
    hn = np.linalg.norm(h)
    i = math.acos(h[2] / hn)
    n = np.cross([0.0, 0.0, 1.0], h)
    nn = np.linalg.norm(n)
    raan = math.atan2(n[1], n[0]) % (2 * math.pi)
    evec = np.cross(v, h) / mu - r / rn
    e = np.linalg.norm(evec)
    argp = math.acos(np.clip(n @ evec / (nn * e), -1, 1))
    if evec[2] < 0:
        argp = 2 * math.pi - argp
    nu = math.acos(np.clip(evec @ r / (e * rn), -1, 1))
    if r @ v < 0:
        nu = 2 * math.pi - nu
    a = 1.0 / (2.0 / rn - v @ v / mu)
    return a, e, i, raan, argp, nu


def _angdiff(x, y):
    return abs((x - y + math.pi) % (2 * math.pi) - math.pi)


def test_rv2coe_inclined_ellipses():
    for _ in range(300):
        a = rng.uniform(RE + 200e3, 4 * RE)
        e = rng.uniform(0.001, 0.8)
        i = rng.uniform(0.05, math.pi - 0.05)  # inclined, prograde and retrograde
        raan, argp, nu = rng.uniform(0, 2 * math.pi, 3)
        r, v = coe2rv(a, e, i, raan, argp, nu)
        got = rv2coe(*r, *v, MU)
        ref = rv2coe_numpy(r, v)
        for k, (g, want, truth) in enumerate(zip(got, ref, (a, e, i, raan, argp, nu))):
            if k in (3, 4, 5):
                assert _angdiff(g, want) < 1e-7 and _angdiff(g, truth) < 1e-7, (k, g, want, truth)
            else:
                assert g == pytest.approx(want, rel=1e-9) and g == pytest.approx(truth, rel=1e-8), (k, g, truth)


def test_rv2coe_special_cases():
    # equatorial ellipse: node undefined -> raan 0, argp measured from x
    r, v = coe2rv(8e6, 0.1, 0.0, 0.0, 1.0, 0.5)
    a, e, i, raan, argp, nu = rv2coe(*r, *v, MU)
    assert a == pytest.approx(8e6, rel=1e-10) and e == pytest.approx(0.1, rel=1e-9)
    assert i == pytest.approx(0.0, abs=1e-12) and raan == 0.0
    assert _angdiff(argp, 1.0) < 1e-8 and _angdiff(nu, 0.5) < 1e-8
    # circular inclined orbit: argp 0, nu is the argument of latitude
    r, v = coe2rv(7e6, 0.0, 0.7, 1.2, 0.0, 0.9)
    a, e, i, raan, argp, nu = rv2coe(*r, *v, MU)
    assert e < 1e-10 and argp == 0.0
    assert _angdiff(raan, 1.2) < 1e-9 and _angdiff(nu, 0.9) < 1e-7 and i == pytest.approx(0.7, abs=1e-12)
    # hyperbola: negative semi-major axis
    r = np.array([7e6, 0.0, 0.0])
    v = np.array([0.0, 1.2 * math.sqrt(2 * MU / 7e6), 0.0])
    a, e, *_ = rv2coe(*r, *v, MU)
    assert a < 0 and e > 1
    assert a == pytest.approx(1.0 / (2 / 7e6 - v @ v / MU), rel=1e-12)


def test_klm_round_trip_and_matrix():
    for _ in range(200):
        gam = rng.uniform(-math.pi, math.pi)
        x = rng.normal(size=3) * 1e6
        # thesis eq 3.57
        C = np.array([[math.cos(gam), -math.sin(gam), 0], [math.sin(gam), math.cos(gam), 0], [0, 0, 1]])
        klm = np.array(to_klm(gam, *x))
        np.testing.assert_allclose(klm, C @ x, rtol=0, atol=1e-8)
        np.testing.assert_allclose(np.array(from_klm(gam, *klm)), x, rtol=0, atol=1e-8)
    # a point at range angle theta = atan2(x, y) lies on l when Gamma = theta
    theta = 0.04
    p = (RE * math.sin(theta), RE * math.cos(theta), 0.0)
    k, l, m = to_klm(theta, *p)
    assert abs(k) < 1e-8 and l == pytest.approx(RE, rel=1e-15)


def test_site_axes_orthonormal_and_up():
    out = np.empty((3, 3))
    for lat, lon, az in ((0.738, 0.515, math.pi / 2), (-0.3, 2.0, 0.1), (1.2, -1.0, 3.0)):
        site_axes(lat, lon, az, out)
        np.testing.assert_allclose(out @ out.T, np.eye(3), atol=1e-14)
        np.testing.assert_allclose(out[1], [math.cos(lat) * math.cos(lon), math.cos(lat) * math.sin(lon),
                                            math.sin(lat)], atol=1e-15)
        np.testing.assert_allclose(np.cross(out[0], out[1]), out[2], atol=1e-15)
        # x is horizontal, at azimuth az from north
        north = np.array([-math.sin(lat) * math.cos(lon), -math.sin(lat) * math.sin(lon), math.cos(lat)])
        assert out[0] @ out[1] == pytest.approx(0.0, abs=1e-15)
        assert out[0] @ north == pytest.approx(math.cos(az), abs=1e-14)


# ---------------------------------------------------------------- stage sequence
def _phases(isp, mdot, burn, prop, coast):
    n = len(isp)
    out = np.zeros((9, NPH))
    k = stage_phases(n, np.array(isp, float), np.array(mdot, float), np.array(burn, float),
                     np.array(prop, float), np.array(coast, float), G0, out)
    return out[:k]


def test_stage_phases_thesis_sequence():
    ph = _phases([400, 400], [30, 30], [160, np.inf], [4800, 1550], [5, 0])
    # burn 0-160, coast 160-165, burn 165-(165 + 1550/30): stage 2 ends by depletion
    assert ph.shape[0] == 3
    np.testing.assert_allclose(ph[:, PH_T0], [0, 160, 165])
    np.testing.assert_allclose(ph[:, PH_T1], [160, 165, 165 + 1550 / 30])
    np.testing.assert_allclose(ph[:, PH_MDOT], [30, 0, 30])
    np.testing.assert_allclose(ph[:, PH_VEX], [400 * G0, 0, 400 * G0])
    np.testing.assert_allclose(ph[:, PH_STAGE], [0, 0, 1])
    np.testing.assert_allclose(ph[:, PH_DEPLETE], [0, 0, 1])


def test_stage_phases_depletion_before_burn_time():
    # stage 1 at 32 kg/s holds 4800 kg: empty at 150 s, before its planned 160 s
    ph = _phases([400, 380], [32, 28], [160, np.inf], [4800, 1550], [5, 0])
    np.testing.assert_allclose(ph[:, PH_T1], [150, 155, 155 + 1550 / 28])
    assert ph[0, PH_DEPLETE] == 0  # not the last stage: staging, not a failure
    assert ph[2, PH_DEPLETE] == 1
    assert ph[2, PH_VEX] == pytest.approx(380 * G0)
    # unlimited propellant: the open last burn never ends
    ph = _phases([400, 400], [30, 30], [160, np.inf], [4800, np.inf], [0, 0])
    # (its PH_DEPLETE flag is set, inf <= inf, but no code reads the flag)
    assert ph.shape[0] == 2 and ph[1, PH_T1] == np.inf
    # three stages with two coasts
    ph = _phases([300, 350, 400], [50, 20, 10], [60, 100, np.inf], [3000, 2000, 500], [3, 7, 0])
    np.testing.assert_allclose(ph[:, PH_T0], [0, 60, 63, 163, 170])
    np.testing.assert_allclose(ph[:, PH_T1], [60, 63, 163, 170, 220])


def _guidance_mass_numpy(t, m0, ph, jett):
    """Reference: m0 - integral of mdot over [0, t] - jettisons of burn phases already over."""
    tt = np.linspace(0.0, t, 20001) if t > 0 else np.array([0.0])
    md = np.zeros_like(tt)
    for k in range(ph.shape[0]):
        md += np.where((tt >= ph[k, PH_T0]) & (tt < ph[k, PH_T1]), ph[k, PH_MDOT], 0.0)
    burned = integrate.trapezoid(md, tt) if t > 0 else 0.0
    dropped = sum(jett[k] for k in range(ph.shape[0]) if t >= ph[k, PH_T1])
    return m0 - burned - dropped


def test_guidance_mass():
    ph = _phases([400, 400], [30, 25], [160, np.inf], [4800, 1550], [5, 0])
    jett = np.array([400.0, 0.0, 0.0])
    for t in (0.0, 1.0, 80.0, 159.9, 160.0, 162.0, 165.0, 180.0, 200.0):
        m = guidance_mass(t, 6500.0, ph, ph.shape[0], jett)
        # exact: piecewise linear
        if t < 160:
            exact = 6500 - 30 * t
        elif t < 165:
            exact = 6500 - 4800 - 400
        else:
            exact = 6500 - 4800 - 400 - 25 * (t - 165)
        assert m == pytest.approx(exact, abs=1e-9), t
        # and the trapezoid reference (tolerance: the jump at 160 s is smeared by one grid cell)
        assert m == pytest.approx(_guidance_mass_numpy(t, 6500.0, ph, jett), abs=0.5), t


# ---------------------------------------------------------------- thrust integrals
def _a_profile(seg):
    """Thrust acceleration a(s) from burn segment rows (s0, s1, tau, vex); 0 in coasts."""
    def a(s):
        for s0, s1, tau, vex in seg:
            if s0 <= s < s1:
                return vex / (tau - (s - s0))
        return 0.0
    return a


def _quad_LJSQ(seg, T):
    """L, J and the double integrals S, Q by nested adaptive quadrature (breakpoints at the phase edges)."""
    a = _a_profile(seg)
    brk = sorted({float(x) for row in seg for x in row[:2] if 0 < x < T})

    def q(f, lo, hi):
        pts = [b for b in brk if lo < b < hi]
        return integrate.quad(f, lo, hi, points=pts or None, limit=200, epsabs=0.0, epsrel=1e-13)[0]

    L = q(a, 0.0, T)
    J = q(lambda s: a(s) * s, 0.0, T)
    # S = int_0^T int_0^s a(u) du ds, Q = int_0^T int_0^s a(u) u du ds (thesis Table 3.1 definitions)
    S = q(lambda s: q(a, 0.0, s) if s > 0 else 0.0, 0.0, T)
    Q = q(lambda s: q(lambda u: a(u) * u, 0.0, s) if s > 0 else 0.0, 0.0, T)
    return L, J, S, Q


def test_thrust_integrals_single_burn_vs_quadrature_and_closed_forms():
    vex, tau = 400 * G0, 6500.0 / 30.0
    for T, s0 in ((50.0, 0.0), (150.0, 0.0), (40.0, 12.5)):
        l, j, p = thrust_integrals(vex, tau, T, s0)
        a = lambda s: vex / (tau - (s - s0))  # noqa: E731
        assert l == pytest.approx(integrate.quad(a, s0, s0 + T, epsrel=1e-13)[0], rel=1e-10)
        assert j == pytest.approx(integrate.quad(lambda s: a(s) * s, s0, s0 + T, epsrel=1e-13)[0], rel=1e-10)
        assert p == pytest.approx(integrate.quad(lambda s: a(s) * s * s, s0, s0 + T, epsrel=1e-13)[0], rel=1e-10)
    # the notes' single-burn closed forms: S = T L - J, Q = tau S - vex T^2 / 2
    T = 120.0
    seg = np.array([[0.0, np.inf, tau, vex]])
    L, J, S, Q = _integrals(T, seg, 1)
    assert L == pytest.approx(vex * math.log(tau / (tau - T)), rel=1e-13)
    assert J == pytest.approx(tau * L - vex * T, rel=1e-12)
    assert S == pytest.approx(T * L - J, rel=1e-12)
    assert Q == pytest.approx(tau * S - vex * T * T / 2, rel=1e-10)
    Lq, Jq, Sq, Qq = _quad_LJSQ([(0.0, 1e9, tau, vex)], T)
    assert (L, J, S, Q) == pytest.approx((Lq, Jq, Sq, Qq), rel=1e-8)


@pytest.mark.parametrize("t_now", [0.0, 37.0, 158.0, 162.0])
def test_integrals_burn_coast_burn_vs_quadrature(t_now):
    """L, J, S, Q over burn / 5 s coast / burn (the thesis sequence), from several 'now' times."""
    m0 = 6500.0
    ph = _phases([400, 390], [30, 28], [160, np.inf], [4800, 1550], [5, 0])
    # guidance knows no depletion: open last burn
    ph[-1, PH_T1] = np.inf
    jett = np.array([150.0, 0.0, 0.0])
    seg = np.zeros((9, SEG_COLS))
    n = _burn_profile(t_now, m0, ph, ph.shape[0], jett, seg)
    # independent segment table (times from now): tau = mass at segment start / mdot
    m2 = m0 - 4800 - 150
    ref = [(165 - t_now, np.inf, m2 / 28, 390 * G0)]
    if t_now < 160:
        ref.insert(0, (0.0, 160 - t_now, (m0 - 30 * t_now) / 30, 400 * G0))
    assert n == len(ref)
    np.testing.assert_allclose(seg[:n, :4], np.array(ref), rtol=1e-14)
    for T in (165 - t_now + 30.0, 165 - t_now + 45.0, 160 - t_now - 1.0 if t_now < 150 else 2.0,
              165 - t_now - 2.0):
        L, J, S, Q = _integrals(T, seg, n)
        Lq, Jq, Sq, Qq = _quad_LJSQ(ref, T)
        assert L == pytest.approx(Lq, rel=1e-9), ("L", T)
        assert J == pytest.approx(Jq, rel=1e-9), ("J", T)
        assert S == pytest.approx(Sq, rel=1e-8), ("S", T)
        assert Q == pytest.approx(Qq, rel=1e-8), ("Q", T)


def test_tgo_from_dv_inverts_L():
    m0 = 6500.0
    ph = _phases([400, 400], [30, 30], [160, np.inf], [4800, np.inf], [5, 0])
    seg = np.zeros((9, SEG_COLS))
    n = _burn_profile(0.0, m0, ph, ph.shape[0], np.zeros(9), seg)
    for T in (50.0, 159.0, 170.0, 200.0):
        L = _integrals(T, seg, n)[0]
        assert _tgo_from_dv(L, seg, n) == pytest.approx(T, abs=1e-8)
    # a dV reached exactly at burnout of stage 1 is reached at 160 s, not in the coast
    L160 = _integrals(160.0, seg, n)[0]
    assert _tgo_from_dv(L160 + 1e-6, seg, n) == pytest.approx(165.0, abs=1e-6)


def test_integrals_at_the_time_to_go_need_no_log():
    """_integrals_x (the last segment's log taken from the time-to-go solution) == _integrals."""
    from core.guidance.igm import _integrals_x, _tgo_x

    m0 = 6500.0
    ph = _phases([400, 390], [30, 28], [160, np.inf], [4800, 1550], [5, 0])
    ph[-1, PH_T1] = np.inf
    for t_now in (0.0, 100.0, 163.0, 180.0):
        seg = np.zeros((9, SEG_COLS))
        n = _burn_profile(t_now, m0, ph, ph.shape[0], np.array([150.0, 0, 0, 0, 0, 0, 0, 0, 0]), seg)
        for dv in (500.0, 3000.0, 5500.0, 7000.0):
            T, x = _tgo_x(dv, seg, n)
            if not np.isfinite(T):
                continue
            a = _integrals(T, seg, n)
            b = _integrals_x(T, seg, n, x)
            assert b[0] == pytest.approx(dv, rel=1e-13)  # L(T) = dV by construction
            np.testing.assert_allclose(b, a, rtol=1e-11)


def test_small_rotation_is_exact_in_double_precision():
    from core.guidance.igm import _small_rotation

    rng = np.random.default_rng(7)
    for a, d in zip(rng.uniform(-3, 3, 200), np.concatenate([rng.uniform(-1e-3, 1e-3, 100),
                                                          rng.uniform(-0.5, 0.5, 100)])):
        c, s = _small_rotation(np.cos(a), np.sin(a), d)
        assert abs(c - np.cos(a + d)) < 4e-16 and abs(s - np.sin(a + d)) < 4e-16
