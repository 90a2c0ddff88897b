"""E guidance (Cherry's explicit guidance), varying-thrust case: thesis Sections 3.2 and 4.1.2, re-derived.

Derivation (what is implemented, with the thesis's equations it follows or corrects)
------------------------------------------------------------------------------------
The guidance meets a terminal position ``r_f`` and velocity ``v_f`` (the target
insertion state, in the inertial xyz frame as the thesis's E guidance and its
Table 4.4) at a fixed final time ``t_f`` (eqs 3.8-3.12).  With the time to go
``tau = t_f - t`` (``T`` at the solution), each axis is handled alike
(eqs 3.18, 3.31); for x::

    x''(t) = c1 y1(tau) + c2 y2(tau)                       (eq 3.22)
    y1 = a0 + a1 tau + a2 tau^2,   y2 = tau y1             (eqs 4.5, 4.6)

``x''`` is the *total* acceleration (gravity included): the thrust
acceleration is ``a_T = x'' - g`` (eqs 3.19, 3.36, 3.37), so gravity is handled
exactly as the thesis does -- :func:`thrust_accel` subtracts ``g`` at the
vehicle's current position each time the equations of motion are evaluated,
and the total acceleration then follows the polynomial whatever the gravity
field.  Drag is not compensated (the thesis says nothing of it): it is a
disturbance that the re-solutions (1 Hz in the thesis) correct.

Integrating once and twice from the solution time ``t`` to ``t_f``::

    v_f - v         = int_t^tf x''(s) ds                                  (eq 3.20, 3.25)
    r_f - r - v T   = int_t^tf int_t^s x''(u) du ds = int_t^tf (tf - u) x''(u) du   (eq 3.21, 3.26)

The print writes the double integral with both limits ``t0 .. tf`` and
garbles eq 3.21's middle term; the inner integral runs to ``s`` and, swapped,
gives the single integral with the weight ``tf - u`` -- that is what eqs
3.28c, 3.28d must be.  With the moments ``M_k = int_0^T tau^k y1(tau) dtau``::

    F = [[f11, f12], [f21, f22]] = [[M0, M1], [M1, M2]]        (eqs 3.27, 3.28 corrected)
    (c1, c2) = E (v_f - v, r_f - r - v T),  E = F^-1            (eqs 3.29, 3.30)

(``f12 = int y2 = M1`` and ``f21 = int tau y1 = M1``: F is symmetric because
``y2 = tau y1``.)  ``det F = M0 M2 - M1^2 > 0`` whenever ``y1`` keeps one sign
on ``(0, T)`` (Cauchy-Schwarz with the weight ``y1``); the thesis's Table 4.3
polynomial has no real root.  The same ``y1, y2`` serve every axis (Section
4.1.2), so the commanded acceleration vector is
``a(t) = y1(tau) (C1 + C2 tau)`` with ``C1 = (c1, c3, c5)``,
``C2 = (c2, c4, c6)`` (eqs 3.31-3.38).  Scaling ``y1`` by ``k`` scales F by
``k`` and ``C1, C2`` by ``1/k``: only ``a1/a0`` and ``a2/a0`` shape the
trajectory.

Thrust magnitude ``F_T = |a_T| m`` (eqs 3.39, 3.40), flown as a throttle
command; the mass flow follows the thrust at the stage's Isp (the run loop,
:func:`core.flight.loop.fly`).

*Coasts* (an extension: the thesis's Chapter 4 vehicle coasts 5 s between its
stages and the thesis does not say how its E guidance treats it).  While no
engine burns, the total acceleration is gravity, not the polynomial.  The
basis functions are taken as zero over the coast intervals still ahead, and
the coast's gravity -- ``g`` at the current position, held -- moves to the
left-hand side::

    b_v = v_f - v - g T_c,   b_r = r_f - r - v T - g P_c,
    T_c = int_coast dtau,    P_c = int_coast tau dtau,

with ``M_k`` summed over the burn intervals only.  With no coast ahead this is
exactly eqs 3.27-3.30.

Kernels never raise: :func:`solve` returns a status code.
"""
import math

from .._jit import jit, jit_noalloc
from ..models.frames import from_klm, to_klm
from ..models.gravity import gravity
from ..models.propulsion import PH_MDOT, PH_T0, PH_T1

# layout of the E-guidance law array
EG_A0 = 0  # a0 of y1, m/s^2 (eq 4.5)
EG_A1 = 1  # a1, m/s^3
EG_A2 = 2  # a2, m/s^4
EG_TF = 3  # final time from ignition, s
EG_C1 = 4  # C1 = (c1, c3, c5) in xyz, slots 4..6 (dimensionless: a = y1 (C1 + C2 tau))
EG_C2 = 7  # C2 = (c2, c4, c6) in xyz, slots 7..9, 1/s
EG_TS = 10  # time of the solution from ignition, s
EG_DET = 11  # det F / (M0 M2) of the solution (1: best conditioned, 0: singular)
EG_GAMMA = 12  # range angle Gamma of the target insertion point (rec.eg_gamma), rad
EG_TGO = 13  # time to go at the last solution, s (nan before the first)
EG_RF = 14  # target insertion position r_f in xyz, slots 14..16, m
EG_VF = 17  # target insertion velocity v_f in xyz, slots 17..19, m/s
NEG = 20

#: status codes of :func:`solve`
EG_OK = 0
EG_SINGULAR = 1  # det F <= DET_MIN M0 M2 (y1 changes sign on the interval, or no burn time left)
EG_NONFINITE = 2  # a non-finite coefficient
EG_NO_TIME = 3  # the final time is not ahead
#: smallest accepted det F / (M0 M2) (a perfectly conditioned F gives 1/4 .. 1)
DET_MIN = 1e-12


@jit
def y1_moments(a0, a1, a2, ta, tb):
    """Moments ``M_k = int_ta^tb tau^k y1(tau) dtau`` (k = 0, 1, 2) of ``y1 = a0 + a1 tau + a2 tau^2``.

    Parameters
    ----------
    a0, a1, a2 : float
        Coefficients of ``y1`` (eq 4.5), m/s^2, m/s^3, m/s^4.
    ta, tb : float
        Limits in time to go, s (``0 <= ta <= tb``).

    Returns
    -------
    M0, M1, M2 : float
        ``int y1``, ``int tau y1``, ``int tau^2 y1`` over ``[ta, tb]`` (m/s, m, m s).
        ``M0 = f11``, ``M1 = f12 = f21``, ``M2 = f22`` (eqs 3.28, corrected).
    """
    a = (a0, a1, a2)
    m0 = 0.0
    m1 = 0.0
    m2 = 0.0
    for j in range(3):
        p1 = j + 1
        m0 += a[j] * (tb ** p1 - ta ** p1) / p1
        m1 += a[j] * (tb ** (p1 + 1) - ta ** (p1 + 1)) / (p1 + 1)
        m2 += a[j] * (tb ** (p1 + 2) - ta ** (p1 + 2)) / (p1 + 2)
    return m0, m1, m2


@jit(inline="always")
def _coefficients(e11, e12, e22, rf, vf, r, v, g, tc, pc, T, j):
    """Component ``j`` of the solution's ``c1, c2`` (the 2x2 system's inverse ``e`` applied to the
    velocity and position gaps left after gravity's ``g tc``, ``g pc``: :func:`solve`)."""
    bv = vf[j] - v[j] - g * tc
    br = rf[j] - r[j] - v[j] * T - g * pc
    return e11 * bv + e12 * br, e12 * bv + e22 * br


@jit_noalloc
def solve(t, r, v, rf, vf, tf, a0, a1, a2, ph, nph, mu, law):
    """One E-guidance solution: the coefficients ``C1, C2`` of every axis (eqs 3.27-3.30).

    Parameters
    ----------
    t : float
        Time of the solution from ignition, s.
    r, v : ndarray (3,)
        Position (m) and velocity (m/s) in xyz.
    rf, vf : ndarray (3,)
        Target insertion position (m) and velocity (m/s) in xyz.
    tf : float
        Final time from ignition, s.
    a0, a1, a2 : float
        Coefficients of ``y1`` (eq 4.5).
    ph : ndarray (nph, NPH)
        The guidance's stage sequence (:func:`core.models.propulsion.stage_phases`):
        the polynomial is flown over its burn phases, gravity alone over its
        coasts.
    nph : int
    mu : float
        Gravitational parameter, m^3/s^2.
    law : ndarray (NEG,)
        Filled with the law on success (left unchanged otherwise).

    Returns
    -------
    int
        :data:`EG_OK`, or :data:`EG_SINGULAR`, :data:`EG_NONFINITE`, :data:`EG_NO_TIME`.
    """
    T = tf - t
    if not (T > 0.0):
        return EG_NO_TIME
    f11 = 0.0
    f12 = 0.0
    f22 = 0.0
    tburn = 0.0
    pburn = 0.0
    for k in range(nph):
        if ph[k, PH_MDOT] <= 0.0:
            continue
        s0 = ph[k, PH_T0] if ph[k, PH_T0] > t else t
        s1 = ph[k, PH_T1] if ph[k, PH_T1] < tf else tf
        if s1 <= s0:
            continue
        ta = tf - s1
        tb = tf - s0
        m0, m1, m2 = y1_moments(a0, a1, a2, ta, tb)
        f11 += m0
        f12 += m1
        f22 += m2
        tburn += tb - ta
        pburn += 0.5 * (tb * tb - ta * ta)
    tc = T - tburn  # coast time ahead
    pc = 0.5 * T * T - pburn  # int over the coasts of tau dtau
    if tc < 0.0:
        tc = 0.0
    if pc < 0.0:
        pc = 0.0
    det = f11 * f22 - f12 * f12
    scale = f11 * f22
    if not (det > DET_MIN * abs(scale)) or not math.isfinite(det):
        return EG_SINGULAR
    gx, gy, gz = gravity(r[0], r[1], r[2], mu)
    e11 = f22 / det
    e12 = -f12 / det
    e22 = f11 / det
    c1x, c2x = _coefficients(e11, e12, e22, rf, vf, r, v, gx, tc, pc, T, 0)
    c1y, c2y = _coefficients(e11, e12, e22, rf, vf, r, v, gy, tc, pc, T, 1)
    c1z, c2z = _coefficients(e11, e12, e22, rf, vf, r, v, gz, tc, pc, T, 2)
    if not (math.isfinite(c1x) and math.isfinite(c2x) and math.isfinite(c1y) and math.isfinite(c2y)
            and math.isfinite(c1z) and math.isfinite(c2z)):
        return EG_NONFINITE
    law[EG_A0] = a0
    law[EG_A1] = a1
    law[EG_A2] = a2
    law[EG_TF] = tf
    law[EG_C1] = c1x
    law[EG_C1 + 1] = c1y
    law[EG_C1 + 2] = c1z
    law[EG_C2] = c2x
    law[EG_C2 + 1] = c2y
    law[EG_C2 + 2] = c2z
    law[EG_TS] = t
    law[EG_DET] = det / scale
    return EG_OK


@jit
def commanded_accel(t, law):
    """Total acceleration (gravity included) the law commands at time ``t``, xyz, m/s^2.

    ``a = y1(tau) (C1 + C2 tau)`` with ``tau = t_f - t`` (eqs 3.22, 3.31, 4.5, 4.6).
    """
    tau = law[EG_TF] - t
    y1 = law[EG_A0] + tau * (law[EG_A1] + tau * law[EG_A2])
    return (y1 * (law[EG_C1] + law[EG_C2] * tau),
            y1 * (law[EG_C1 + 1] + law[EG_C2 + 1] * tau),
            y1 * (law[EG_C1 + 2] + law[EG_C2 + 2] * tau))


@jit
def thrust_accel(t, x, y, z, law, mu):
    """Thrust acceleration ``a_T = a - g(r)`` at time ``t`` and position ``(x, y, z)`` (eqs 3.19, 3.36-3.38), m/s^2."""
    ax, ay, az = commanded_accel(t, law)
    gx, gy, gz = gravity(x, y, z, mu)
    return ax - gx, ay - gy, az - gz


# ---- the law's side of the guidance seam (core.guidance) ------------------------------------------
@jit
def init_law(rec, law, law_try):
    """Law state before the first solution, in ``law`` and ``law_try`` alike: the final time, the
    target insertion state at the fixed range angle ``rec.eg_gamma`` (eq 3.58b) and no solution yet."""
    gam = rec.eg_gamma
    rx, ry, rz = from_klm(gam, 0.0, rec.tgt_r, 0.0)
    vx, vy, vz = from_klm(gam, rec.tgt_v * math.cos(rec.tgt_fpa), rec.tgt_v * math.sin(rec.tgt_fpa), 0.0)
    for a in (law, law_try):
        a[EG_TF] = rec.eg_tf
        a[EG_GAMMA] = gam
        a[EG_TGO] = math.nan
        a[EG_RF] = rx
        a[EG_RF + 1] = ry
        a[EG_RF + 2] = rz
        a[EG_VF] = vx
        a[EG_VF + 1] = vy
        a[EG_VF + 2] = vz


@jit(inline="always")
def solve_cycle(rec, t, s, gph, gnph, law, law_try):
    """One guidance cycle: :func:`solve` from the state ``s`` the guidance knows into ``law_try``
    (left as it was, the last solution, when it fails); returns ``(converged, 0)``."""
    T = law[EG_TF] - t
    code = solve(t, s[0:3], s[3:6], law[EG_RF:EG_RF + 3], law[EG_VF:EG_VF + 3], rec.eg_tf,
                 rec.eg_coef[0], rec.eg_coef[1], rec.eg_coef[2], gph, gnph, rec.mu, law_try)
    if code == EG_OK:
        law_try[EG_TGO] = T
    return code == EG_OK, 0


@jit
def time_to_go(t, law):
    """Time to go (s) to the final time at ``t`` (s from ignition)."""
    return law[EG_TF] - t


@jit
def law_outputs(law):
    """Gamma (rad, fixed), the time to go at the last solution (s) and tau (none: nan)."""
    return law[EG_GAMMA], law[EG_TGO], math.nan


@jit
def record_angles(rec, t, s, law):
    """Pitch and yaw (rad) of the thrust acceleration at ``t`` and the position of ``s``, in the
    klm frame of the target's Gamma (eq 3.52's angles); nan when it is zero."""
    tx, ty, tz = thrust_accel(t, s[0], s[1], s[2], law, rec.mu)
    uk, ul, um = to_klm(law[EG_GAMMA], tx, ty, tz)
    an = math.sqrt(uk * uk + ul * ul + um * um)
    if an > 0.0:
        return math.atan2(ul, uk), math.asin(max(-1.0, min(1.0, um / an)))
    return math.nan, math.nan
