"""Iterative Guidance Mode, 3-D spherical Earth (thesis Section 3.3.2), re-derived.

Derivation (what is implemented, with the thesis's equations it follows or corrects)
------------------------------------------------------------------------------------
Time ``s`` is measured from the current guidance solution; ``T`` is the time to
go.  In the target frame klm (eq 3.57, rotated by ``Gamma`` about z so that the
predicted insertion point lies on l) the motion is approximated with an average
gravity ``gbar = (g_i + g_f) / 2`` (eqs 3.61, 3.62), where ``g_f`` is gravity at
the target point ``(0, r_f, 0)``.

Thrust direction: two forms (``steering``), both with the pitch angle ``gp``
of ``u``'s projection on the kl plane (tan gp = u_l / u_k, the thesis's pitch
plane) and the same K1..K4 structure.

*Linear angle* (:data:`STEER_ANGLE`; eq 3.52, the small-angle form, applied
to both planes: the thesis's K equations are derived for it)::

    gamma_p(s) = gamma_p0 - K1 + K2 s
    gamma_y(s) = gamma_y0 - K3 + K4 s
    u = (cos gp cos gy, sin gp cos gy, sin gy)

*Linear tangent* (:data:`STEER_TANGENT`; eqs 3.51, 3.63, 3.64 as printed)::

    tan gp(s) = tan gp0 - K1 + K2 s
    tan gy(s) = tan gy0 - K3 + K4 s
    u = (1, tan gp, tan gy) / sqrt(1 + tan^2 gp + tan^2 gy)

with ``gy`` the yaw of ``u``'s projection on the km plane (tan gy = u_m / u_k,
the thesis's yaw plane, Section 3.3.2), *not* the spherical yaw (sin gy = u_m)
of the angle form.  This form is the exact optimum of the flat-Earth,
constant-gravity, vacuum ascent that IGM's model describes: minimising the
burn time with ``dr/ds = v``, ``dv/ds = a(s) u + g`` and the terminal velocity,
l and m positions fixed, the costates obey ``lambda_r' = 0``,
``lambda_v' = -lambda_r`` and the thrust points along the primer vector
``u = lambda_v / |lambda_v|`` (Lawden); the downrange (k) position is free, so
``lambda_r,k = 0`` (transversality), ``lambda_v,k`` is constant and
``lambda_v,l``, ``lambda_v,m`` are linear in time: ``u_l / u_k`` and
``u_m / u_k`` are linear in time, which is this form exactly (the spherical
yaw's ``tan gy = u_m / sqrt(u_k^2 + u_l^2)`` is not linear; in the plane, gy =
0, the two coincide and reduce to eq 3.44).  The thrust can never pass the
vertical (``u_k > 0`` whatever K1, K2), which is what the angle form does on
high targets (its ``gp0 - K1`` reaches 119 deg at ignition on the 270 km case).
No trigonometry is needed to fly it: ``u`` follows from the tangents by one
square root (:func:`step_directions`).

Thrust integrals (Table 3.1, corrected; see :func:`core.models.propulsion.thrust_integrals`)
over the stage sequence with coasts counted as zero thrust::

    L = int a ds,  J = int a s ds,  S = T L - J,  Q = T J - int a s^2 ds

*Velocity-only solution* (eqs 3.45, 3.46, 3.49 corrected): the velocity to be
gained ``dV = v_f - v - gbar T`` (a 3-vector; the print is garbled) fixes the
direction ``u0 = dV / |dV|`` -- ``tan gp0 = dV_l / dV_k`` (eq 3.49 with its signs
corrected and the ``g_k`` term kept) and ``sin gy0 = dV_m / |dV|`` (angle form)
or ``tan gy0 = dV_m / dV_k`` (tangent form, which needs ``dV_k > 0``: a
solution without it is reported as not converged) -- and the time to go from
``L(T) = |dV|`` (eq 3.46 generalised to the stage sequence).

*Position constraints* (eqs 3.65-3.68 corrected).  Linearising ``u`` about
``u0`` with ``e_p = du/dgp`` and ``e_y = du/dgy``, the velocity gained is
``L u0 + e_p (-K1 L + K2 J) + e_y (-K3 L + K4 J)``; keeping it equal to ``dV``
gives ``K1 = K2 J / L`` and ``K3 = K4 J / L`` (the print has ``Vex`` for ``L``:
with it the 270 km case misses by about 100 m/s).  The position gained is
``S u0 + e_p (-K1 S + K2 Q) + e_y (-K3 S + K4 Q)``; requiring the l and m
components at ``T`` to equal the target's gives, with ``D = Q - J S / L``
(which shrinks like ``T^3``)::

    dr   = r_f - (r + v T + gbar T^2 / 2 + S u0)
    K4 D = dr_m / e_y,m
    K2 D = (dr_l - e_y,l K4 D) / e_p,l

(eq 3.66's ``S sin gamma0`` is ``S sin gp0``, and eq 3.68 has K1, K2 where K3,
K4 belong; with yaw the terms couple through ``e_y,l = -sin gp0 sin gy0``).

*Position constraints, tangent form* (eqs 3.65-3.68 re-derived for the
tangent variables).  The same linearisation of ``u`` about ``u0``, in
``tp = tan gp`` and ``ty = tan gy``: with ``n = sqrt(1 + tp0^2 + ty0^2) =
|dV| / dV_k``::

    e_p = du/d(tp) = (-tp0, 1 + ty0^2, -tp0 ty0) / n^3
    e_y = du/d(ty) = (-ty0, -tp0 ty0, 1 + tp0^2) / n^3

In the plane (ty0 = 0) ``e_p = cos^2(gp0) du/dgp``: the K equations of the
angle form with ``e_p`` scaled by ``cos^2 gp0`` (eqs 3.53, 3.54: the tangent's
increment is the angle's over ``cos^2``).  The velocity equation is unchanged,
``K1 = K2 J / L``, ``K3 = K4 J / L``.  In the position equations ``e_p`` now has
an m component, so the l and m constraints form a 2x2 system; its determinant
``e_p,l e_y,m - e_y,l e_p,m = 1 / n^4`` never vanishes, and::

    Dp = n ((1 + tp0^2) dr_l + tp0 ty0 dr_m)
    Dy = n ((1 + ty0^2) dr_m + tp0 ty0 dr_l)
    K2 = Dp / D,  K4 = Dy / D

The predicted insertion point moves by ``e_p Dp + e_y Dy``: to ``l = r_f``,
``m = 0`` and along k by ``-(tp0 Dp + ty0 Dy) / n^3``.

*Iteration*: Gamma, T and gbar are iterated together; the predicted insertion
point includes the displacement of the K terms, and ``Gamma`` is moved by the
angle of that point from the l axis.  The loop returns a converged flag and its
iteration count instead of raising (QuantEcon style).
"""
import math

from .._jit import jit, jit_noalloc
from ..models.gravity import gravity
from ..params import LAW_IGM_FLIGHT
from ..models.propulsion import PH_MDOT, PH_T0, PH_T1, PH_VEX, thrust_integrals, thrust_integrals_from_l

# layout of the steering-law array produced by a solution
SL_GAMMA = 0  # Gamma of the klm frame, rad
SL_TS = 1  # time of the solution, s from ignition
SL_P0 = 2  # gamma_p0 - K1, rad (linear-tangent: tan gamma_p0 - K1, -)
SL_P1 = 3  # K2, rad/s (linear-tangent: 1/s)
SL_Y0 = 4  # gamma_y0 - K3, rad (linear-tangent: tan gamma_y0 - K3, -)
SL_Y1 = 5  # K4, rad/s (linear-tangent: 1/s)
SL_TGO = 6  # time to go at the solution, s
SL_CG = 7  # cos Gamma
SL_SG = 8  # sin Gamma
SL_TAU = 9  # tau of the burning stage used by the solution, s
# cache of the integrator (step_directions): half step and the rotations it makes
SL_HC = 10  # half step the cache is for, s (nan: empty)
SL_CDP = 11  # cos of the pitch change over a half step
SL_SDP = 12  # sin of the pitch change over a half step
SL_CDY = 13  # cos of the yaw change over a half step
SL_SDY = 14  # sin of the yaw change over a half step
# cache of the integrator: cos/sin of the pitch and yaw angles at the end of the last step, keyed
# by the angles themselves (step_directions), so that a step starting where the last
# one ended needs no trigonometry; valid only if SL_AOK == 1 (a zeroed array is empty)
SL_AOK = 15
SL_APC = 16  # pitch angle the cache holds, rad
SL_CPC = 17  # its cosine
SL_SPC = 18  # its sine
SL_AYC = 19  # yaw angle the cache holds, rad
SL_CYC = 20  # its cosine
SL_SYC = 21  # its sine
SL_FORM = 22  # steering form of the law: STEER_ANGLE (0, also a zeroed array) or STEER_TANGENT (1)
NSL = 23
STEER_ANGLE = 0  # gamma_p, gamma_y linear in time (eq 3.52); u spherical in them
STEER_TANGENT = 1  # tan gamma_p, tan gamma_y linear in time (eqs 3.51, 3.63, 3.64); u ~ (1, tan gp, tan gy)
SEG_COLS = 7  # columns of the burn-segment work array (see _burn_profile)


@jit_noalloc
def guidance_mass(t, m0, ph, nph, jett_at_end):
    """Mass (kg) the guidance believes the vehicle has at time ``t`` from ignition.

    Open-loop from its own knowledge: ``m0`` minus the mass flow of each burn
    phase over its elapsed part, minus the jettison mass of every burn phase
    already over (``jett_at_end[k]`` for phase ``k``).
    """
    m = m0
    for k in range(nph):
        t0 = ph[k, PH_T0]
        t1 = ph[k, PH_T1]
        if t <= t0:
            break
        te = t if t < t1 else t1
        m -= ph[k, PH_MDOT] * (te - t0)
        if t >= t1:
            m -= jett_at_end[k]
    return m


@jit_noalloc
def _burn_profile(t, m0, ph, nph, jett_at_end, seg):
    """Future burn segments from ``t``: rows (s0, s1, tau, vex, L, J, P), times from now.

    Coasts are skipped (zero thrust).  Columns 4-6 hold the whole segment's
    thrust integrals (:func:`_segment_totals`), which do not change while the
    time to go is iterated.  ``seg`` needs :data:`SEG_COLS` columns.  Returns
    the number of rows.
    """
    n = 0
    for k in range(nph):
        t1 = ph[k, PH_T1]
        if t1 <= t:
            continue
        mdot = ph[k, PH_MDOT]
        if mdot <= 0.0:
            continue
        ts = ph[k, PH_T0] if ph[k, PH_T0] > t else t
        m = guidance_mass(ts, m0, ph, nph, jett_at_end)
        seg[n, 0] = ts - t
        seg[n, 1] = t1 - t
        seg[n, 2] = m / mdot
        seg[n, 3] = ph[k, PH_VEX]
        n += 1
    _segment_totals(seg, n)
    return n


@jit_noalloc
def _segment_totals(seg, n):
    """Columns 4-6 of ``seg``: L, J, P of each whole segment (nan for an open-ended one)."""
    for k in range(n):
        d = seg[k, 1] - seg[k, 0]
        if math.isfinite(d) and d < seg[k, 2]:
            l, j, p = thrust_integrals(seg[k, 3], seg[k, 2], d, seg[k, 0])
        else:
            l = j = p = math.nan
        seg[k, 4] = l
        seg[k, 5] = j
        seg[k, 6] = p


@jit_noalloc
def _tgo_from_dv(dv, seg, nseg):
    """Time to go ``T`` with ``L(T) = dv`` over the burn segments (eq 3.46 generalised)."""
    return _tgo_x(dv, seg, nseg)[0]


@jit_noalloc
def _tgo_x(dv, seg, nseg):
    """:func:`_tgo_from_dv` and ``x = ln(tau / (tau - d))`` of the segment it ends in.

    In the segment where ``T`` falls, ``T = s0 + tau (1 - exp(-x))`` with
    ``x = (dv - L_before) / vex``; then ``ln(tau / (tau - (T - s0))) = x``
    exactly, so the thrust integrals at ``T`` need no logarithm
    (:func:`_integrals_x`).
    """
    lcum = 0.0
    for k in range(nseg):
        s0 = seg[k, 0]
        s1 = seg[k, 1]
        tau = seg[k, 2]
        vex = seg[k, 3]
        d = s1 - s0
        if k < nseg - 1 and d < tau:
            lk = seg[k, 4]
            if lcum + lk < dv:
                lcum += lk
                continue
        x = (dv - lcum) / vex
        return s0 + tau * (1.0 - math.exp(-x)), x
    return math.nan, math.nan


@jit_noalloc
def _integrals(T, seg, nseg):
    """Thrust integrals L, J, S, Q over ``[0, T]`` of the burn segments."""
    return _integrals_x(T, seg, nseg, math.nan)


@jit_noalloc
def _integrals_x(T, seg, nseg, x):
    """:func:`_integrals`, given ``x = ln(tau / (tau - d))`` of the segment ``T`` ends in (from
    :func:`_tgo_x`; ``nan``: take the logarithm)."""
    L = 0.0
    J = 0.0
    P = 0.0
    for k in range(nseg):
        s0 = seg[k, 0]
        if s0 >= T:
            break
        if seg[k, 1] <= T:
            l = seg[k, 4]
            j = seg[k, 5]
            p = seg[k, 6]
        elif math.isnan(x):
            l, j, p = thrust_integrals(seg[k, 3], seg[k, 2], T - s0, s0)
        else:
            l, j, p = thrust_integrals_from_l(seg[k, 3], seg[k, 2], T - s0, s0, seg[k, 3] * x)
        L += l
        J += j
        P += p
    return L, J, T * L - J, T * J - P


@jit
def _small_rotation(c, s, d):
    """cos/sin of ``a + d`` from ``c = cos a``, ``s = sin a`` for a small ``d`` (rad).

    ``cos d`` and ``sin d`` by their series to ``d^4`` and ``d^5`` when
    ``|d| < 1e-3`` (the next terms are below 2e-21: exact in double
    precision), by ``cos``/``sin`` otherwise.
    """
    if abs(d) < 1e-3:
        d2 = d * d
        cd = 1.0 - d2 * (0.5 - d2 * (1.0 / 24.0))
        sd = d * (1.0 - d2 * ((1.0 / 6.0) - d2 * (1.0 / 120.0)))
    else:
        cd = math.cos(d)
        sd = math.sin(d)
    return c * cd - s * sd, s * cd + c * sd


@jit_noalloc(inline="always")
def _burn_segments(t, m0, ph, nph, jett_at_end, seg, tau_now):
    """The burn segments ahead of ``t`` into ``seg`` (:func:`_burn_profile`), with the burning
    stage's ``tau`` replaced by ``tau_now`` when that is finite and a burn is under way.

    Returns the number of segments (0: no burn ahead).  Allocates nothing; shared by
    :func:`igm_solve` and :func:`core.guidance.peg.peg_solve`.
    """
    nseg = _burn_profile(t, m0, ph, nph, jett_at_end, seg)
    if nseg > 0 and math.isfinite(tau_now) and seg[0, 0] <= 0.0:
        seg[0, 2] = tau_now
        _segment_totals(seg, nseg)
    return nseg


@jit(inline="always")
def _first_guess(r0, r1, v0, v1, v2, gam_guess, tgo_guess, vfk, seg, nseg):
    """Starting Gamma (rad) and time to go (s) of the iteration.

    The guesses when they are usable (``gam_guess`` finite, ``tgo_guess > 0``), else the range
    angle of the position, ``atan2(x, y)``, and the time to gain ``|(v_fk, 0, 0) - v|`` by
    thrust alone (no gravity loss, :func:`_tgo_from_dv`).
    """
    gam = gam_guess
    if not math.isfinite(gam):
        gam = math.atan2(r0, r1)
    T = tgo_guess
    if not (T > 0.0):
        dx = vfk - v0
        T = _tgo_from_dv(math.sqrt(dx * dx + v1 * v1 + v2 * v2), seg, nseg)
    return gam, T


@jit(inline="always")
def _klm_state(c, s, r0, r1, r2, v0, v1, v2, gi_x, gi_y, gi_z, gf):
    """Position (m), velocity (m/s) and average gravity ``gbar`` (m/s^2) in the klm frame.

    ``c, s``: cos and sin of Gamma (eq 3.57: klm is xyz rotated by Gamma about z);
    ``gbar = (g_i + g_f) / 2`` with ``g_i`` the gravity at the position (xyz) and ``g_f`` the
    gravity at the target point, ``-mu / r_f^2`` along l (eqs 3.61, 3.62).
    """
    rk = c * r0 - s * r1
    rl = s * r0 + c * r1
    vk = c * v0 - s * v1
    vl = s * v0 + c * v1
    gbk = 0.5 * (c * gi_x - s * gi_y)
    gbl = 0.5 * (s * gi_x + c * gi_y + gf)
    gbm = 0.5 * gi_z
    return rk, rl, r2, vk, vl, v2, gbk, gbl, gbm


@jit(inline="always")
def _velocity_to_gain(vfk, vfl, vk, vl, vm, gbk, gbl, gbm, T):
    """Velocity to be gained by thrust ``dV = v_f - v - gbar T`` (klm, m/s) and ``|dV|``
    (eqs 3.45, 3.46 corrected: a 3-vector)."""
    dvk = vfk - vk - gbk * T
    dvl = vfl - vl - gbl * T
    dvm = -vm - gbm * T
    return dvk, dvl, dvm, math.sqrt(dvk * dvk + dvl * dvl + dvm * dvm)


@jit(inline="always")
def _velocity_only(rk, rl, rm, vk, vl, vm, gbk, gbl, gbm, T, dvk, dvl, dvm, dv, S):
    """Direction of ``dV`` and the insertion point velocity-only steering reaches at ``T``.

    Returns ``cos gp0, sin gp0, cos gy0, sin gy0`` of ``u0 = dV / |dV|`` (eq 3.49 with its signs
    corrected; no trigonometry), ``|dV_kl|`` (m/s) and the point
    ``x = r + v T + gbar T^2 / 2 + S u0`` (klm, m; ``S`` the thrust integral, m).
    """
    dkl = math.sqrt(dvk * dvk + dvl * dvl)
    cp = dvk / dkl
    sp = dvl / dkl
    cy = dkl / dv
    sy = dvm / dv
    u0k = cp * cy
    u0l = sp * cy
    half = 0.5 * T * T
    xk = rk + vk * T + gbk * half + S * u0k
    xl = rl + vl * T + gbl * half + S * u0l
    xm = rm + vm * T + gbm * half + S * sy
    return cp, sp, cy, sy, dkl, xk, xl, xm


@jit(inline="always")
def _k_tangent(tp, ty, dv, dvk, tgt_r, xk, xl, xm):
    """``K2 D``, ``K4 D`` of the tangent form and the insertion point they move ``x`` to (m).

    ``e_p = (-tp, 1 + ty^2, -tp ty) / n^3``, ``e_y = (-ty, -tp ty, 1 + tp^2) / n^3`` with
    ``n = |dV| / dV_k``; the l, m rows of ``[e_p e_y]`` have determinant ``1 / n^4``, so
    ``[Dp, Dy] = n^4 adj [dr_l, dr_m]`` (module docstring, eqs 3.65-3.68 re-derived).  The point
    moves to ``l = r_f``, ``m = 0`` and along k by ``-(tp Dp + ty Dy) / n^3``.
    """
    n = dv / dvk
    drl = tgt_r - xl
    drm = 0.0 - xm
    Dp = n * ((1.0 + tp * tp) * drl + tp * ty * drm)
    Dy = n * ((1.0 + ty * ty) * drm + tp * ty * drl)
    n3 = 1.0 / (n * n * n)
    xk -= (tp * Dp + ty * Dy) * n3
    return Dp, Dy, xk, tgt_r, 0.0


@jit(inline="always")
def _k_angle(cp, sp, cy, sy, tgt_r, xk, xl, xm):
    """``K2 D``, ``K4 D`` of the angle form and the insertion point they move ``x`` to (m).

    ``e_p = du/dgp = (-sin gp0 cos gy0, cos gp0 cos gy0, 0)``, ``e_y = du/dgy = (-cos gp0 sin gy0,
    -sin gp0 sin gy0, cos gy0)``; ``Dy = dr_m / e_y,m``, ``Dp = (dr_l - e_y,l Dy) / e_p,l``
    (eqs 3.66-3.68 corrected); the K terms displace the point by ``e_p Dp + e_y Dy``.
    """
    epk = -sp * cy
    epl = cp * cy
    eyk = -cp * sy
    eyl = -sp * sy
    eym = cy
    Dy = (0.0 - xm) / eym
    Dp = ((tgt_r - xl) - eyl * Dy) / epl
    # displacement of the K terms: e_p (-K1 S + K2 Q) + e_y (-K3 S + K4 Q) = e_p Dp + e_y Dy
    xk += epk * Dp + eyk * Dy
    xl += epl * Dp + eyl * Dy
    xm += eym * Dy
    return Dp, Dy, xk, xl, xm


@jit(inline="always")
def _position_constraints(tangent, tp, ty, cp, sp, cy, sy, dv, dvk, tgt_r, xk, xl, xm, L, J, S, Q):
    """K1..K4 that put the insertion point on ``l = r_f``, ``m = 0``, and the point they give (m).

    ``D = Q - J S / L``; ``K2 = Dp / D``, ``K4 = Dy / D``, ``K1 = K2 J / L``, ``K3 = K4 J / L``
    (eqs 3.65-3.68 corrected: the velocity gained stays ``dV``); ``Dp``, ``Dy`` from
    :func:`_k_tangent` or :func:`_k_angle`.  K1, K3 in rad (tangent form: -), K2, K4 in rad/s
    (tangent form: 1/s).
    """
    D = Q - J * S / L
    if tangent:
        Dp, Dy, xk, xl, xm = _k_tangent(tp, ty, dv, dvk, tgt_r, xk, xl, xm)
    else:
        Dp, Dy, xk, xl, xm = _k_angle(cp, sp, cy, sy, tgt_r, xk, xl, xm)
    K2 = Dp / D
    K4 = Dy / D
    K1 = K2 * J / L
    K3 = K4 * J / L
    return K1, K2, K3, K4, xk, xl, xm


@jit(inline="always")
def _insertion_angle(xk, xl):
    """Angle (rad) of the predicted insertion point ``(xk, xl)`` from the l axis, ``atan2(xk, xl)``.

    By its series for the small angles of a warm start (``xl > 0``, ``|xk / xl| < 1e-3``: the
    next term is below 2e-22).
    """
    if xl > 0.0 and abs(xk) < 1e-3 * xl:
        zz = xk / xl
        z2 = zz * zz
        return zz * (1.0 - z2 * ((1.0 / 3.0) - z2 * 0.2))
    return math.atan2(xk, xl)


@jit(inline="always")
def _law_origin(tangent, tp, ty, dvk, dvl, dvm, dkl, K1, K3):
    """The steering law's pitch and yaw terms at the solution, ``gamma_p0 - K1``, ``gamma_y0 - K3``
    (rad; tangent form: ``tan gp0 - K1``, ``tan gy0 - K3``, -)."""
    if tangent:
        return tp - K1, ty - K3
    return math.atan2(dvl, dvk) - K1, math.atan2(dvm, dkl) - K3


@jit_noalloc
def igm_solve(t, r, v, m0, ph, nph, jett_at_end, mu, tgt_r, tgt_v, tgt_fpa,
              gam_guess, tgo_guess, use_k, maxit, tol, seg, law, tau_now, steering):
    """One IGM solution: iterate Gamma, T and gbar; return the steering law.

    Each iteration (module docstring): the klm state and ``gbar`` for the current Gamma
    (:func:`_klm_state`), ``dV`` and the time to go ``L(T) = |dV|`` (:func:`_velocity_to_gain`,
    :func:`_tgo_x`), the velocity-only insertion point (:func:`_velocity_only`), the K terms
    (:func:`_position_constraints`, if ``use_k``) and the move of Gamma to the predicted
    insertion point (:func:`_insertion_angle`).  Converged when ``T`` moves by less than ``tol``
    and Gamma by less than ``1e-3 m / tgt_r``.

    Parameters
    ----------
    t : float
        Time of the solution from ignition, s.
    r, v : ndarray (3,)
        Position (m) and velocity (m/s) in xyz.
    m0 : float
        Guidance's mass at ignition, kg.
    ph : ndarray (nph, NPH)
        Guidance's stage sequence (:func:`core.models.propulsion.stage_phases`).
    nph : int
    jett_at_end : ndarray (nph,)
        Guidance's jettison mass at the end of each phase, kg.
    mu : float
        Gravitational parameter, m^3/s^2.
    tgt_r, tgt_v, tgt_fpa : float
        Target radius (m), speed (m/s) and flight-path angle (rad).
    gam_guess, tgo_guess : float
        Starting values (previous solution, or ``nan`` for none), rad and s.
    use_k : bool
        Include the position constraints (K1..K4); False gives velocity-only steering.
    maxit : int
        Iteration limit.
    tol : float
        Convergence tolerance on T, s (Gamma to ``1e-3 m / tgt_r``).
    seg : ndarray (>= nph, SEG_COLS)
        Work array.
    law : ndarray (NSL,)
        The steering law (:func:`_store`), written when the iteration converges or reaches
        ``maxit``; left as it was when it fails (no burn ahead, a non-positive or non-finite
        time to go, ``dV_k <= 0`` in the tangent form, a non-finite K term).
    tau_now : float
        If finite, the burning stage's ``tau`` (s) to use instead of the one
        from the guidance's mass model (the flight-style law passes the value
        estimated from sensed acceleration); ``nan`` otherwise.
    steering : int
        :data:`STEER_ANGLE` (angles linear in time, eq 3.52) or
        :data:`STEER_TANGENT` (tangents linear in time, eqs 3.63, 3.64; see
        the module docstring).

    Returns
    -------
    converged : bool
    iterations : int
        Never raises: a failed iteration returns ``(False, its number)``.
    """
    nseg = _burn_segments(t, m0, ph, nph, jett_at_end, seg, tau_now)
    if nseg == 0:
        return False, 0
    r0 = r[0]
    r1 = r[1]
    r2 = r[2]
    v0 = v[0]
    v1 = v[1]
    v2 = v[2]
    gi_x, gi_y, gi_z = gravity(r0, r1, r2, mu)
    gf = -mu / (tgt_r * tgt_r)
    vfk = tgt_v * math.cos(tgt_fpa)
    vfl = tgt_v * math.sin(tgt_fpa)
    gam, T = _first_guess(r0, r1, v0, v1, v2, gam_guess, tgo_guess, vfk, seg, nseg)
    gtol = 1e-3 / tgt_r
    tangent = steering == STEER_TANGENT
    gam_used = gam
    p0 = 0.0
    p1 = 0.0
    y0 = 0.0
    y1 = 0.0
    # cos/sin of Gamma, carried through the iterations by small rotations (_small_rotation)
    c = math.cos(gam)
    s = math.sin(gam)
    c_used = c
    s_used = s
    for it in range(1, maxit + 1):
        rk, rl, rm, vk, vl, vm, gbk, gbl, gbm = _klm_state(c, s, r0, r1, r2, v0, v1, v2, gi_x, gi_y, gi_z, gf)
        dvk, dvl, dvm, dv = _velocity_to_gain(vfk, vfl, vk, vl, vm, gbk, gbl, gbm, T)
        Tn, xlog = _tgo_x(dv, seg, nseg)
        if not (Tn > 0.0) or not math.isfinite(Tn):
            return False, it
        # re-evaluate dV at the new T for a consistent direction
        dvk, dvl, dvm, dv = _velocity_to_gain(vfk, vfl, vk, vl, vm, gbk, gbl, gbm, Tn)
        L, J, S, Q = _integrals_x(Tn, seg, nseg, xlog)
        cp, sp, cy, sy, dkl, xk, xl, xm = _velocity_only(rk, rl, rm, vk, vl, vm, gbk, gbl, gbm, Tn,
                                                         dvk, dvl, dvm, dv, S)
        tp = 0.0
        ty = 0.0
        if tangent:
            if not (dvk > 0.0):
                return False, it  # u ~ (1, tan gp, tan gy) has u_k > 0: dV pointing back is out of its reach
            tp = dvl / dvk  # tan gp0 = dV_l / dV_k (eq 3.49)
            ty = dvm / dvk  # tan gy0 = dV_m / dV_k: yaw in the km plane
        K1 = 0.0
        K2 = 0.0
        K3 = 0.0
        K4 = 0.0
        if use_k:
            K1, K2, K3, K4, xk, xl, xm = _position_constraints(tangent, tp, ty, cp, sp, cy, sy, dv, dvk,
                                                               tgt_r, xk, xl, xm, L, J, S, Q)
        dgam = _insertion_angle(xk, xl)
        ok = abs(Tn - T) < tol and abs(dgam) < gtol
        gam_used = gam
        c_used = c
        s_used = s
        gam = gam + dgam
        c, s = _small_rotation(c, s, dgam)
        T = Tn
        if not (math.isfinite(K1) and math.isfinite(K2) and math.isfinite(K3) and math.isfinite(K4)
                and math.isfinite(dkl) and dkl > 0.0):
            return False, it
        if ok or it == maxit:
            p0, y0 = _law_origin(tangent, tp, ty, dvk, dvl, dvm, dkl, K1, K3)
            p1 = K2
            y1 = K4
        if ok:
            _store(law, gam_used, t, p0, p1, y0, y1, T, seg[0, 2], c_used, s_used, steering)
            return True, it
    _store(law, gam_used, t, p0, p1, y0, y1, T, seg[0, 2], c_used, s_used, steering)
    return False, maxit


@jit
def _store(law, gam, t, p0, p1, y0, y1, T, tau, cg, sg, steering):
    """Write a solution into the law array (:data:`NSL`): Gamma (rad) and its cos/sin as the
    iteration carried them, the solution's time (s) and time to go (s), the steering terms
    ``p0, p1, y0, y1`` (rad, rad/s; tangent form: -, 1/s), the burning stage's ``tau`` (s) and
    the steering form; the integrator's caches (:func:`step_directions`) emptied."""
    law[SL_GAMMA] = gam
    law[SL_TS] = t
    law[SL_P0] = p0
    law[SL_P1] = p1
    law[SL_Y0] = y0
    law[SL_Y1] = y1
    law[SL_TGO] = T
    law[SL_CG] = cg  # cos Gamma, sin Gamma as carried by the iteration
    law[SL_SG] = sg
    law[SL_TAU] = tau
    law[SL_HC] = math.nan
    law[SL_AOK] = 0.0
    law[SL_FORM] = steering


# ---------------------------------------------------------------------------------------------
# The guidance-law interface (core.guidance dispatches to these for igm-thesis and igm-flight)

@jit
def init_law(law):
    """Law state before the first solution (Gamma = 0: its cosine 1)."""
    law[SL_CG] = 1.0


@jit(inline="always")
def solve(rec, t, s, gph, gnph, gjett, tau_now, nupd, law, law_try, work):
    """One guidance cycle: :func:`igm_solve` warm-started from the current law ``law`` into ``law_try``.

    The previous solution's Gamma and time to go (advanced to ``t``) are the
    starting values (none at the first cycle, ``nupd == 0``); flight IGM drops
    the position constraints once less than ``rec.kdrop`` is left.  ``s``: the
    state the guidance knows (position, velocity in its first six entries);
    ``work``: a work array of at least :data:`SEG_COLS` columns.

    Returns
    -------
    converged : bool
    iterations : int
    """
    tgo_est = law[SL_TGO] - (t - law[SL_TS])
    gam_guess = law[SL_GAMMA] if nupd > 0 else math.nan
    tgo_guess = tgo_est if nupd > 0 else math.nan
    use_k = True
    if rec.law == LAW_IGM_FLIGHT and nupd > 0 and tgo_est < rec.kdrop:
        use_k = False
    return igm_solve(t, s[0:3], s[3:6], rec.g_m0, gph, gnph, gjett, rec.mu,
                     rec.tgt_r, rec.tgt_v, rec.tgt_fpa, gam_guess, tgo_guess,
                     use_k, rec.maxit, rec.tol, work, law_try, tau_now, rec.steering)


@jit
def time_to_go(t, law):
    """Time to go (s) at time ``t`` (s from ignition): the solution's, less the time since it."""
    return law[SL_TGO] - (t - law[SL_TS])


@jit
def law_outputs(law):
    """Gamma (rad), time to go at the solution (s) and tau (s) of the last solution."""
    return law[SL_GAMMA], law[SL_TGO], law[SL_TAU]


# ---------------------------------------------------------------------------------------------
# Steering: thrust directions from the law state

@jit
def thrust_direction(t, law):
    """Unit thrust vector (xyz) of the steering law at time ``t`` and its klm angles.

    ``gamma_p = p0 + p1 (t - ts)``, ``gamma_y = y0 + y1 (t - ts)``,
    ``u_klm = (cos gp cos gy, sin gp cos gy, sin gy)`` (eqs 3.56, 3.52),
    resolved in xyz with ``C^T`` (eq 3.58b).  A linear-tangent law
    (``law[SL_FORM]``, :func:`_tangent_direction`) returns its pitch
    ``atan(tan gp)`` and the yaw out of the kl plane, ``asin(u_m)``, as the
    angle form's (the time history's columns mean the same for both).
    """
    if law[SL_FORM] != 0.0:
        uk, ul, um = _tangent_direction(t - law[SL_TS], law)
        c = law[SL_CG]
        sg = law[SL_SG]
        return (c * uk + sg * ul, -sg * uk + c * ul, um, math.atan2(ul, uk),
                math.atan2(um, math.sqrt(uk * uk + ul * ul)))
    return _angle_direction(t, law)


@jit
def _tangent_xyz(t, law):
    """Unit thrust vector (xyz) of a linear-tangent law at ``t`` (:func:`_tangent_direction`)."""
    uk, ul, um = _tangent_direction(t - law[SL_TS], law)
    c = law[SL_CG]
    sg = law[SL_SG]
    return c * uk + sg * ul, -sg * uk + c * ul, um


@jit
def thrust_xyz(t, law):
    """Unit thrust vector (xyz) at ``t`` (:func:`thrust_direction` without the angles)."""
    if law[SL_FORM] != 0.0:
        return _tangent_xyz(t, law)
    ux, uy, uz, _, _ = _angle_direction(t, law)
    return ux, uy, uz


@jit
def _angle_direction(t, law):
    """:func:`thrust_direction` of a linear-angle law."""
    s = t - law[SL_TS]
    gp = law[SL_P0] + law[SL_P1] * s
    gy = law[SL_Y0] + law[SL_Y1] * s
    if gy == 0.0:
        cy = 1.0
        sy = 0.0
    else:
        cy = math.cos(gy)
        sy = math.sin(gy)
    uk = math.cos(gp) * cy
    ul = math.sin(gp) * cy
    c = law[SL_CG]
    sg = law[SL_SG]
    return c * uk + sg * ul, -sg * uk + c * ul, sy, gp, gy


@jit
def _tangent_direction(s, law):
    """klm thrust direction of a linear-tangent law ``s`` seconds after its solution.

    ``tan gp = p0 + p1 s``, ``tan gy = y0 + y1 s`` (eqs 3.63, 3.64) and
    ``u = (1, tan gp, tan gy) / sqrt(1 + tan^2 gp + tan^2 gy)``
    (:mod:`core.guidance.igm`): one square root, no trigonometry.
    """
    tp = law[SL_P0] + law[SL_P1] * s
    ty = law[SL_Y0] + law[SL_Y1] * s
    w = 1.0 / math.sqrt(1.0 + tp * tp + ty * ty)
    return w, tp * w, ty * w


@jit
def _step_directions_tangent(t, h, law):
    """:func:`step_directions` of a linear-tangent law: the directions at ``t``, ``t + h/2``,
    ``t + h`` from their tangents (:func:`_tangent_direction`), resolved in xyz (eq 3.58b)."""
    s = t - law[SL_TS]
    k0, l0, m0 = _tangent_direction(s, law)
    k1, l1, m1 = _tangent_direction(s + 0.5 * h, law)
    k2, l2, m2 = _tangent_direction((t + h) - law[SL_TS], law)
    c = law[SL_CG]
    sg = law[SL_SG]
    return (c * k0 + sg * l0, -sg * k0 + c * l0, m0,
            c * k1 + sg * l1, -sg * k1 + c * l1, m1,
            c * k2 + sg * l2, -sg * k2 + c * l2, m2)


@jit
def _rotate_twice(c0, s0, cd, sd):
    """cos/sin of ``a + d`` and ``a + 2 d`` from ``cos a``, ``sin a``, ``cos d = cd``, ``sin d = sd``."""
    c1 = c0 * cd - s0 * sd
    s1 = s0 * cd + c0 * sd
    c2 = c1 * cd - s1 * sd
    s2 = s1 * cd + c1 * sd
    return c1, s1, c2, s2


@jit
def _cos_sin_cached(a, law, ka, kc, ks):
    """cos/sin of angle ``a`` (rad), from the law array's cache if it holds exactly ``a``."""
    if law[SL_AOK] == 1.0 and law[ka] == a:
        return law[kc], law[ks]
    return math.cos(a), math.sin(a)


@jit
def step_directions(t, h, law):
    """Thrust directions (xyz) at ``t``, ``t + h/2`` and ``t + h`` for one RK4 step.

    The same law as :func:`thrust_direction`; because the angles are linear in
    time, the directions at the half and full step are the one at ``t``
    rotated by ``p1 h / 2`` (pitch) and ``y1 h / 2`` (yaw), whose cosines and
    sines are cached in the law array for the current step length.  The
    cosines and sines at ``t + h`` are cached too, keyed by the angles
    themselves: the next step, which starts there under the same law, takes
    them instead of calling cos/sin (any change of the law, or a step from
    elsewhere, changes the angle and misses the cache).  A step in the middle
    of a guidance cycle thus needs no trigonometry at all.  A linear-tangent
    law (``law[SL_FORM]``) takes :func:`_step_directions_tangent` (three
    square roots, no cache).
    """
    if law[SL_FORM] != 0.0:
        return _step_directions_tangent(t, h, law)
    s = t - law[SL_TS]
    gp = law[SL_P0] + law[SL_P1] * s
    gy = law[SL_Y0] + law[SL_Y1] * s
    hh = 0.5 * h
    if law[SL_HC] != hh:
        law[SL_HC] = hh
        law[SL_CDP] = math.cos(law[SL_P1] * hh)
        law[SL_SDP] = math.sin(law[SL_P1] * hh)
        law[SL_CDY] = math.cos(law[SL_Y1] * hh)
        law[SL_SDY] = math.sin(law[SL_Y1] * hh)
    cp0, sp0 = _cos_sin_cached(gp, law, SL_APC, SL_CPC, SL_SPC)
    cp1, sp1, cp2, sp2 = _rotate_twice(cp0, sp0, law[SL_CDP], law[SL_SDP])
    se = (t + h) - law[SL_TS]
    law[SL_APC] = law[SL_P0] + law[SL_P1] * se
    law[SL_CPC] = cp2
    law[SL_SPC] = sp2
    if gy == 0.0 and law[SL_Y1] == 0.0:
        cy0 = cy1 = cy2 = 1.0
        sy0 = sy1 = sy2 = 0.0
    else:
        cy0, sy0 = _cos_sin_cached(gy, law, SL_AYC, SL_CYC, SL_SYC)
        cy1, sy1, cy2, sy2 = _rotate_twice(cy0, sy0, law[SL_CDY], law[SL_SDY])
    law[SL_AYC] = law[SL_Y0] + law[SL_Y1] * se
    law[SL_CYC] = cy2
    law[SL_SYC] = sy2
    law[SL_AOK] = 1.0
    c = law[SL_CG]
    sg = law[SL_SG]
    k0 = cp0 * cy0
    l0 = sp0 * cy0
    k1 = cp1 * cy1
    l1 = sp1 * cy1
    k2 = cp2 * cy2
    l2 = sp2 * cy2
    return (c * k0 + sg * l0, -sg * k0 + c * l0, sy0,
            c * k1 + sg * l1, -sg * k1 + c * l1, sy1,
            c * k2 + sg * l2, -sg * k2 + c * l2, sy2)
