"""One ascent from release to orbit insertion: fixed-step RK4 with exact events.

Equations of motion (thesis eqs 2.27-2.29) in the inertial xyz frame::

    dr/dt = v
    dv/dt = -mu r / |r|^3 + (F / m) u_T + D / m
    dm/dt = -mdot

Events are never smeared by the step:

* staging (burnout, coast end) and guidance cycles are scheduled times; the
  step is shortened so that each lands on a step boundary, and the stage phase
  (thrust on/off, mass flow) is held constant over every step;
* cut-off (thesis eq 4.4: the velocity-error magnitude stops decreasing) is
  located inside the step: when ``|eps_v|^2`` grows, its minimum is bracketed
  by the last three step ends and found by Brent's method on the length of a
  single RK4 step from the first of them.

Failures end the run with a status code (never an exception): guidance not
converged, propellant depleted, ground impact, non-finite state, time limit.
"""
import math

import numpy as np

from ._jit import jit
from .aero import cd_lookup
from .atmosphere import _HB, H_TOP, R0_GEOPOT, density_isound
from .frames import from_klm, rv2coe, site_axes, to_klm
from .gravity import gravity
from .igm import (NSL, SEG_COLS, SL_AOK, SL_APC, SL_AYC, SL_CDP, SL_CDY, SL_CG, SL_CPC, SL_CYC, SL_FORM,
                  SL_GAMMA, SL_HC, SL_P0, SL_P1, SL_SDP, SL_SDY, SL_SG, SL_SPC, SL_SYC,
                  SL_TAU, SL_TGO, SL_TS, SL_Y0, SL_Y1, guidance_mass, igm_solve)
from .rng import normal
from .params import (
    LAW_IGM_FLIGHT, MAX_STAGES, NTRAJ, OUT_DTYPE, STATUS_DEPLETED, STATUS_GROUND, STATUS_MISSED,
    STATUS_NONFINITE, STATUS_NOT_CONVERGED, STATUS_OK, STATUS_TIMEOUT,
)
from .propulsion import NPH, PH_MDOT, PH_STAGE, PH_T0, PH_T1, PH_VEX, stage_phases

H_ATMO_TOP = 86000.0  # m geometric: density is zero above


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
    (:mod:`core.igm`): one square root, no trigonometry.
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


@jit
def aero_force(rec, x, y, z, vx, vy, vz):
    """Drag force (N) and dynamic pressure (Pa), Mach (-) at a state.

    Drag ``D = 1/2 rho |v_a|^2 S Cd(M)`` against the air-relative velocity
    ``v_a = v - omega x r`` (``omega = 0`` on the non-rotating Earth; eqs 2.31, 2.32).
    """
    return _aero(rec, math.sqrt(x * x + y * y + z * z), x, y, z, vx, vy, vz)


@jit
def _air_velocity(rec, x, y, z, vx, vy, vz):
    """Air-relative velocity ``v - omega x r`` (m/s; ``v`` on the non-rotating Earth)."""
    if rec.rot_on != 0:
        w = rec.omega
        return vx - (w[1] * z - w[2] * y), vy - (w[2] * x - w[0] * z), vz - (w[0] * y - w[1] * x)
    return vx, vy, vz


@jit
def _aero(rec, r, x, y, z, vx, vy, vz):
    """:func:`aero_force` with the radius ``|r|`` (m) already known."""
    h = r - rec.re
    if rec.atmo_on == 0 or h >= H_ATMO_TOP:
        return 0.0, 0.0, 0.0, 0.0, 0.0
    vax, vay, vaz = _air_velocity(rec, x, y, z, vx, vy, vz)
    rho, isnd = density_isound(h)
    rho *= rec.rho_scale
    V = math.sqrt(vax * vax + vay * vay + vaz * vaz)
    mach = V * isnd
    hv = 0.5 * rho * V  # q / V
    cd = cd_lookup(mach, rec.cd_mach, rec.cd_val, rec.n_cd) * rec.cd_scale
    k = -hv * rec.area * cd  # D / |v_a|, so that D = k v_a without dividing by |v_a|
    return k * vax, k * vay, k * vaz, hv * V, mach


@jit
def _rhs(rec, x, y, z, vx, vy, vz, m, F, ux, uy, uz, thrusting, atmo):
    """Derivatives at one state (eqs 2.27-2.29) with thrust ``F`` along ``u``.

    Returns
    -------
    tuple
        ``(dx, dy, dz, dvx, dvy, dvz, ax, ay, az, q, mach)``: velocity, total
        acceleration, non-gravitational (sensed) acceleration, dynamic
        pressure and Mach number (0 outside the atmosphere).  The mass rate
        is ``-mdot`` while thrusting (held by the caller).
        ``atmo`` False leaves drag out (the caller's flag, for the part of a
        split step beyond the top of the atmosphere: see :func:`_resolve_kinks`).
    """
    r2 = x * x + y * y + z * z
    r = math.sqrt(r2)
    kg = -rec.mu / (r2 * r)  # inverse-square gravity (eq 2.37), inlined to share |r|
    im = 1.0 / m
    if atmo and r - rec.re < H_ATMO_TOP:
        dx, dy, dz, q, mach = _aero(rec, r, x, y, z, vx, vy, vz)
        ax = dx * im
        ay = dy * im
        az = dz * im
    else:
        ax = ay = az = q = mach = 0.0
    if thrusting:
        f = F * im
        ax += f * ux
        ay += f * uy
        az += f * uz
    return vx, vy, vz, ax + kg * x, ay + kg * y, az + kg * z, ax, ay, az, q, mach


@jit
def rk4_step(rec, t, s, h, F, mdot, law, thrusting, out):
    """Classical RK4 step of length ``h`` from ``(t, s)`` into ``out`` (phase held over the step).

    The state ``s`` / ``out`` has :data:`NS` entries: position (3), velocity (3),
    mass, the accelerometer's velocity counter (3, the integral of the sensed
    acceleration) and the integral of the dynamic pressure (unused).  The mass
    is integrated exactly (constant mass flow).  The thrust direction is
    evaluated once per distinct stage time (:func:`step_directions`).  Written
    with scalars only: array views per stage cost about three times as much.

    Returns
    -------
    ax, ay, az, q : float
        Sensed acceleration (m/s^2) and dynamic pressure (Pa) at the step start.
    """
    ax, ay, az, q, _ = _rk4(rec, t, s, h, F, mdot, law, thrusting, out, rec.atmo_on != 0)
    return ax, ay, az, q


@jit
def _rk4(rec, t, s, h, F, mdot, law, thrusting, out, atmo):
    """:func:`rk4_step` with drag included only if ``atmo`` (and below the top).

    Returns :func:`rk4_step`'s values and the Mach number of the fourth stage
    (the predicted end state; 0 outside the atmosphere), which flags a step
    that may have crossed a Cd breakpoint (:func:`_resolve_kinks`).
    """
    ux0 = uy0 = uz0 = ux1 = uy1 = uz1 = ux2 = uy2 = uz2 = 0.0
    if thrusting:
        ux0, uy0, uz0, ux1, uy1, uz1, ux2, uy2, uz2 = step_directions(t, h, law)
    x = s[0]
    y = s[1]
    z = s[2]
    vx = s[3]
    vy = s[4]
    vz = s[5]
    m = s[6]
    md = -mdot if thrusting else 0.0
    h2 = 0.5 * h
    mh = m + h2 * md
    a1, b1, c1, d1, e1, f1, g1, i1, j1, q1, _m1 = _rhs(rec, x, y, z, vx, vy, vz, m, F, ux0, uy0, uz0, thrusting, atmo)
    a2, b2, c2, d2, e2, f2, g2, i2, j2, q2, _m2 = _rhs(
        rec, x + h2 * a1, y + h2 * b1, z + h2 * c1, vx + h2 * d1, vy + h2 * e1, vz + h2 * f1, mh,
        F, ux1, uy1, uz1, thrusting, atmo)
    a3, b3, c3, d3, e3, f3, g3, i3, j3, q3, _m3 = _rhs(
        rec, x + h2 * a2, y + h2 * b2, z + h2 * c2, vx + h2 * d2, vy + h2 * e2, vz + h2 * f2, mh,
        F, ux1, uy1, uz1, thrusting, atmo)
    a4, b4, c4, d4, e4, f4, g4, i4, j4, q4, _m4 = _rhs(
        rec, x + h * a3, y + h * b3, z + h * c3, vx + h * d3, vy + h * e3, vz + h * f3, m + h * md,
        F, ux2, uy2, uz2, thrusting, atmo)
    w = h / 6.0
    out[0] = x + w * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    out[1] = y + w * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
    out[2] = z + w * (c1 + 2.0 * c2 + 2.0 * c3 + c4)
    out[3] = vx + w * (d1 + 2.0 * d2 + 2.0 * d3 + d4)
    out[4] = vy + w * (e1 + 2.0 * e2 + 2.0 * e3 + e4)
    out[5] = vz + w * (f1 + 2.0 * f2 + 2.0 * f3 + f4)
    out[6] = m + h * md
    out[7] = s[7] + w * (g1 + 2.0 * g2 + 2.0 * g3 + g4)
    out[8] = s[8] + w * (i1 + 2.0 * i2 + 2.0 * i3 + i4)
    out[9] = s[9] + w * (j1 + 2.0 * j2 + 2.0 * j3 + j4)
    out[10] = s[10] + w * (q1 + 2.0 * q2 + 2.0 * q3 + q4)
    return g1, i1, j1, q1, _m4


# ---------------------------------------------------------------------------------------------
# Steps that cross a kink of the right-hand side.  RK4 is fourth order only where the right-hand
# side is smooth.  The model has, inside the atmosphere, a jump (the density drops to zero at the
# 86 km top) and kinks (the lapse rate of the 1976 atmosphere changes at each layer base; Cd is
# interpolated linearly between Mach breakpoints).  A step straddling one loses its order: at
# 0.2 s steps these ~17 crossings moved the insertion point along the track by 0.5-10 mm, against
# 0.01 mm for the smooth parts (bench/convergence.py).  Each crossing is located inside the step
# and the step re-taken as two steps meeting at it (:func:`_resolve_kinks`).
KINK_Z = np.array([R0_GEOPOT * hb / (R0_GEOPOT - hb) for hb in _HB[1:]])  # m geometric: layer bases
Z_ATMO_TOP = min(H_ATMO_TOP, R0_GEOPOT * H_TOP / (R0_GEOPOT - H_TOP))  # m geometric: density jump
ATMO_TOP_UNDERSHOOT = 1e-3  # m below the top at which a step crossing it is split
MACH_KINK_TOL = 1e-9  # Mach: a breakpoint reached within this is not crossed again


@jit
def _radius_rate(s):
    """Radius (m) and radial speed (m/s) of a state."""
    r = math.sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2])
    return r, (s[0] * s[3] + s[1] * s[4] + s[2] * s[5]) / r


@jit
def mach_at(rec, s):
    """Mach number (-) of a state: air-relative speed over the speed of sound at its altitude
    (defined above the top of the atmosphere too, unlike :func:`_aero`'s)."""
    vx, vy, vz = _air_velocity(rec, s[0], s[1], s[2], s[3], s[4], s[5])
    _, isnd = density_isound(math.sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2]) - rec.re)
    return math.sqrt(vx * vx + vy * vy + vz * vz) * isnd


@jit
def _hermite_root(r0, d0, r1, d1, target):
    """Root in (0, 1) of the cubic Hermite interpolant p(0) = r0, p'(0) = d0, p(1) = r1, p'(1) = d1
    equal to ``target`` (Newton from the linear guess, four iterations); 2.0 if none."""
    x = (target - r0) / (r1 - r0)
    for _ in range(4):
        x2 = x * x
        x3 = x2 * x
        p = ((2.0 * x3 - 3.0 * x2 + 1.0) * r0 + (x3 - 2.0 * x2 + x) * d0
             + (-2.0 * x3 + 3.0 * x2) * r1 + (x3 - x2) * d1)
        dp = ((6.0 * x2 - 6.0 * x) * (r0 - r1) + (3.0 * x2 - 4.0 * x + 1.0) * d0
              + (3.0 * x2 - 2.0 * x) * d1)
        if dp == 0.0:
            return 2.0
        x -= (p - target) / dp
    if x > 0.0 and x < 1.0:
        return x
    return 2.0


@jit
def _cd_kink(rec, k):
    """True if the slope of the Cd table (clamped outside it) changes at breakpoint ``k``."""
    n = rec.n_cd
    m = rec.cd_mach
    c = rec.cd_val
    sl = 0.0 if k == 0 else (c[k] - c[k - 1]) / (m[k] - m[k - 1])
    sr = 0.0 if k == n - 1 else (c[k + 1] - c[k]) / (m[k + 1] - m[k])
    return sl != sr


@jit
def _zone_bounds(z):
    """Altitudes (m) of the kinks just below and above geometric altitude ``z`` (m)."""
    lo = -math.inf
    for k in range(KINK_Z.shape[0]):
        if KINK_Z[k] <= z:
            lo = KINK_Z[k]
        else:
            return lo, KINK_Z[k]
    if z < Z_ATMO_TOP:
        return lo, Z_ATMO_TOP
    return Z_ATMO_TOP, math.inf


@jit
def _mach_bounds(rec, m):
    """Mach numbers of the Cd-slope kinks just below and above ``m`` (-)."""
    lo = -math.inf
    for k in range(rec.n_cd):
        if _cd_kink(rec, k):
            if rec.cd_mach[k] <= m:
                lo = rec.cd_mach[k]
            else:
                return lo, rec.cd_mach[k]
    return lo, math.inf


@jit
def _resolve_kinks(rec, t, s, h, F, mdot, law, thrusting, s_new, s_x, s_y):
    """Re-take a step ``(t, s) -> s_new`` of length ``h`` that crossed a kink, split at each crossing.

    Crossings: the geometric altitudes of the 1976 layer bases and of the
    top of the atmosphere (the radius's cubic Hermite interpolant from the
    step's end states and radial speeds, Newton; at the top aimed
    :data:`ATMO_TOP_UNDERSHOOT` below it, the part outside flown without drag
    so that no stage of either part samples the far side of the jump), and every Cd breakpoint where the
    table's slope changes (Mach interpolated linearly over the step, a trial
    step there, then the quadratic through the three Mach values; the
    trial-step Mach is within ~1e-4 of the breakpoint, the quadratic's within
    ~1e-9).  The earliest crossing is taken first; the rest of the step is
    checked again.  ``s`` is not modified; ``s_x`` and ``s_y`` are work
    states.

    Returns
    -------
    int
        RK4 steps taken besides the first (0 if nothing was crossed).
    """
    extra = 0
    tc = t
    hc = h
    start = s
    m0 = mach_at(rec, s)
    re = rec.re
    ncd = rec.n_cd
    cdm = rec.cd_mach
    for _ in range(64):
        m1 = mach_at(rec, s_new)
        r0 = math.sqrt(start[0] * start[0] + start[1] * start[1] + start[2] * start[2])
        r1 = math.sqrt(s_new[0] * s_new[0] + s_new[1] * s_new[1] + s_new[2] * s_new[2])
        z0 = r0 - re
        z1 = r1 - re
        if hc <= 1e-9 or (z0 >= Z_ATMO_TOP and z1 >= Z_ATMO_TOP):
            return extra
        # earliest altitude crossing
        xa = 2.0
        at_top = False
        lo = min(z0, z1)
        hi = max(z0, z1)
        if lo < Z_ATMO_TOP <= hi or (lo < KINK_Z[-1] and hi > KINK_Z[0]):
            _, rd0 = _radius_rate(start)
            _, rd1 = _radius_rate(s_new)
            for k in range(KINK_Z.shape[0] + 1):
                zk = KINK_Z[k] if k < KINK_Z.shape[0] else Z_ATMO_TOP
                if lo < zk <= hi and z0 != zk:
                    tgt = zk + re
                    if k == KINK_Z.shape[0]:
                        tgt -= ATMO_TOP_UNDERSHOOT
                    x = _hermite_root(r0, hc * rd0, r1, hc * rd1, tgt)
                    if x < xa:
                        xa = x
                        at_top = k == KINK_Z.shape[0]
        # earliest Cd-breakpoint crossing (below the top only)
        xm = 2.0
        mk_sel = 0.0
        if ncd > 1 and z0 < Z_ATMO_TOP:
            mlo = min(m0, m1)
            mhi = max(m0, m1)
            for k in range(ncd):
                mk = cdm[k]
                if mlo < mk < mhi and abs(m0 - mk) > MACH_KINK_TOL and _cd_kink(rec, k):
                    x = (mk - m0) / (m1 - m0)
                    if x < xm:
                        xm = x
                        mk_sel = mk
        if xa > 1.0 and xm > 1.0:
            return extra
        if xa <= xm:
            h1 = xa * hc
            up = z1 > z0
            # at the top, the part of the step outside the atmosphere is flown without drag
            _rk4(rec, tc, start, h1, F, mdot, law, thrusting, s_x, not (at_top and not up))
            extra += 1
            if at_top and up:
                _rk4(rec, tc + h1, s_x, hc - h1, F, mdot, law, thrusting, s_new, False)
                return extra + 1
            mx = mach_at(rec, s_x)
        else:
            # trial step at the linear estimate, then the quadratic through (0, m0), (xm, mt), (1, m1)
            rk4_step(rec, tc, start, xm * hc, F, mdot, law, thrusting, s_x)
            mt = mach_at(rec, s_x)
            x = xm
            # Newton on the quadratic q(x) = m0 + b x + c x^2 through the three points
            c2 = ((m1 - m0) - (mt - m0) / xm) / (1.0 - xm) if xm < 1.0 else 0.0
            b2 = (mt - m0) / xm - c2 * xm
            for _j in range(3):
                dq = b2 + 2.0 * c2 * x
                if dq == 0.0:
                    break
                x -= (m0 + b2 * x + c2 * x * x - mk_sel) / dq
            if not (x > 0.0 and x < 1.0):
                x = xm
            h1 = x * hc
            rk4_step(rec, tc, start, h1, F, mdot, law, thrusting, s_x)
            extra += 2
            mx = mk_sel  # reached to ~1e-9: counted as on the breakpoint, not crossed again
        s_y[:] = s_x
        start = s_y
        tc = tc + h1
        hc = hc - h1
        m0 = mx
        rk4_step(rec, tc, start, hc, F, mdot, law, thrusting, s_new)
        extra += 1
    return extra


@jit
def _kink_bounds(rec, s):
    """:func:`_zone_bounds` and :func:`_mach_bounds` at a state."""
    zlo, zhi = _zone_bounds(math.sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2]) - rec.re)
    mlo, mhi = _mach_bounds(rec, mach_at(rec, s))
    return zlo, zhi, mlo, mhi


@jit
def velocity_error(rec, s):
    """klm velocity error (eq 4.2, with eq 4.2c corrected) at the state's own insertion frame.

    The klm frame is placed at the current position (Gamma = range angle of
    ``r``), so ``l`` is radial and ``k`` horizontal in the target plane.

    Returns
    -------
    evk, evl, evm : float
        Velocity error components, m/s.
    """
    gam = math.atan2(s[0], s[1])
    vk, vl, vm = to_klm(gam, s[3], s[4], s[5])
    return (vk - rec.tgt_v * math.cos(rec.tgt_fpa),
            vl - rec.tgt_v * math.sin(rec.tgt_fpa),
            vm)


@jit
def _ev2(rec, s):
    a, b, c = velocity_error(rec, s)
    return a * a + b * b + c * c


@jit
def _brent_cutoff(rec, t0, s0, hmax, F, mdot, law, out):
    """Minimise ``|eps_v|^2`` over a single RK4 step of length ``h`` in ``[0, hmax]``.

    Brent's method (golden section with parabolic steps; Press et al.,
    *Numerical Recipes*, 10.3).  Leaves the state at the minimum in ``out``.

    Returns
    -------
    h : float
        Step length to the minimum, s.
    iterations : int
    """
    cg = 0.3819660112501051
    a = 0.0
    b = hmax
    xx = a + cg * (b - a)
    w = xx
    v = xx
    rk4_step(rec, t0, s0, xx, F, mdot, law, True, out)
    fx = _ev2(rec, out)
    fw = fx
    fv = fx
    d = 0.0
    e = 0.0
    it = 0
    for it in range(1, 101):
        xm = 0.5 * (a + b)
        tol1 = 1e-10 + 1e-9 * abs(xx)
        tol2 = 2.0 * tol1
        if abs(xx - xm) <= tol2 - 0.5 * (b - a):
            break
        if abs(e) > tol1:
            r = (xx - w) * (fx - fv)
            q = (xx - v) * (fx - fw)
            p = (xx - v) * q - (xx - w) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                p = -p
            q = abs(q)
            etemp = e
            e = d
            if abs(p) >= abs(0.5 * q * etemp) or p <= q * (a - xx) or p >= q * (b - xx):
                e = (a - xx) if xx >= xm else (b - xx)
                d = cg * e
            else:
                d = p / q
                u = xx + d
                if u - a < tol2 or b - u < tol2:
                    d = tol1 if xm - xx >= 0.0 else -tol1
        else:
            e = (a - xx) if xx >= xm else (b - xx)
            d = cg * e
        if abs(d) >= tol1:
            u = xx + d
        else:
            u = xx + (tol1 if d >= 0.0 else -tol1)
        rk4_step(rec, t0, s0, u, F, mdot, law, True, out)
        fu = _ev2(rec, out)
        if fu <= fx:
            if u >= xx:
                a = xx
            else:
                b = xx
            v = w
            w = xx
            xx = u
            fv = fw
            fw = fx
            fx = fu
        else:
            if u < xx:
                a = u
            else:
                b = u
            if fu <= fw or w == xx:
                v = w
                w = u
                fv = fw
                fw = fu
            elif fu <= fv or v == xx or v == w:
                v = u
                fv = fu
    rk4_step(rec, t0, s0, xx, F, mdot, law, True, out)
    return xx, it


@jit
def traj_row(traj, n, t, s, gp, gy, F, stage, rec):
    """Write time-history row ``n`` (columns :data:`core.params.TRAJ_COLUMNS`); return ``n + 1``.

    ``gp``, ``gy``: the thrust's pitch and yaw (rad; ``nan`` unpowered), ``F``
    its thrust (N), ``stage`` the stage index (-1 before ignition).  Altitude,
    Mach and dynamic pressure are evaluated from the state.  A full array is
    left as it is (the row is dropped).
    """
    if n >= traj.shape[0]:
        return n
    traj[n, 0] = t
    for j in range(7):
        traj[n, 1 + j] = s[j]
    traj[n, 8] = gp
    traj[n, 9] = gy
    r = math.sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2])
    traj[n, 10] = r - rec.re
    _, _, _, q, mach = aero_force(rec, s[0], s[1], s[2], s[3], s[4], s[5])
    traj[n, 11] = mach
    traj[n, 12] = q
    traj[n, 13] = F
    traj[n, 14] = stage
    return n + 1


@jit
def _record(traj, n, t, s, law, thrusting, F, stage, rec):
    """:func:`traj_row` with the IGM law's klm angles at ``t`` while thrusting."""
    if thrusting:
        _, _, _, gp, gy = thrust_direction(t, law)
        return traj_row(traj, n, t, s, gp, gy, F, stage, rec)
    return traj_row(traj, n, t, s, math.nan, math.nan, 0.0, stage, rec)


@jit
def _sensed_accel(rec, t, s, F, law, thrusting):
    """Non-gravitational acceleration magnitude (thrust + drag), m/s^2, and q (Pa)."""
    if thrusting and law[SL_FORM] != 0.0:
        # the tangent form in its own function: merging the two forms' directions before the
        # sums would change how they compile and move the last bit of the angle form's max_accel
        return _sensed_accel_tangent(rec, t, s, F, law)
    dx, dy, dz, q, mach = aero_force(rec, s[0], s[1], s[2], s[3], s[4], s[5])
    m = s[6]
    ax = dx / m
    ay = dy / m
    az = dz / m
    if thrusting:
        ux, uy, uz, gp, gy = _angle_direction(t, law)
        ax += F / m * ux
        ay += F / m * uy
        az += F / m * uz
    return math.sqrt(ax * ax + ay * ay + az * az), q


@jit
def _sensed_accel_tangent(rec, t, s, F, law):
    """:func:`_sensed_accel` while a linear-tangent law thrusts."""
    dx, dy, dz, q, mach = aero_force(rec, s[0], s[1], s[2], s[3], s[4], s[5])
    m = s[6]
    ux, uy, uz = _tangent_xyz(t, law)
    fm = F / m
    ax = dx / m + fm * ux
    ay = dy / m + fm * uy
    az = dz / m + fm * uz
    return math.sqrt(ax * ax + ay * ay + az * az), q


@jit
def _finish(rec, out, i, status, t, s, m_ign, jettisoned, impulse, maxq, maxa,
            nupd, itmax, itlast, law, cut_it, nsteps, tcut, tau_true):
    out[i].status = status
    out[i].t_event = t
    out[i].time_of_flight = tcut
    out[i].propellant_used = m_ign - s[6] - jettisoned
    out[i].total_impulse = impulse
    out[i].final_mass = s[6]
    gam = math.atan2(s[0], s[1])
    rk, rl, rm = to_klm(gam, s[0], s[1], s[2])
    vk, vl, vm = to_klm(gam, s[3], s[4], s[5])
    out[i].eps_rl = rl - rec.tgt_r
    out[i].eps_rm = rm
    out[i].eps_vk = vk - rec.tgt_v * math.cos(rec.tgt_fpa)
    out[i].eps_vl = vl - rec.tgt_v * math.sin(rec.tgt_fpa)
    out[i].eps_vm = vm
    gk, gl, gm = to_klm(law[SL_GAMMA], s[0], s[1], s[2])
    out[i].eps_rk_guidance = gk
    a, e, inc_t, raan_t, argp_t, nu_t = rv2coe(s[0], s[1], s[2], s[3], s[4], s[5], rec.mu)
    ax = np.empty((3, 3))
    site_axes(rec.lat, rec.lon, rec.azimuth, ax)
    re_ = np.empty(3)
    ve_ = np.empty(3)
    for j in range(3):
        re_[j] = ax[0, j] * s[0] + ax[1, j] * s[1] + ax[2, j] * s[2]
        ve_[j] = ax[0, j] * s[3] + ax[1, j] * s[4] + ax[2, j] * s[5]
    a2, e2, inc, raan, argp, nu = rv2coe(re_[0], re_[1], re_[2], ve_[0], ve_[1], ve_[2], rec.mu)
    out[i].sma = a
    out[i].ecc = e
    out[i].inc = inc
    out[i].inc_target = min(inc_t, math.pi - inc_t)
    out[i].raan = raan
    out[i].argp = argp
    out[i].true_anomaly = nu
    if a > 0.0:
        out[i].perigee_alt = a * (1.0 - e) - rec.re
        out[i].apogee_alt = a * (1.0 + e) - rec.re
    else:
        hx = s[1] * s[5] - s[2] * s[4]
        hy = s[2] * s[3] - s[0] * s[5]
        hz = s[0] * s[4] - s[1] * s[3]
        h2 = hx * hx + hy * hy + hz * hz
        out[i].perigee_alt = h2 / (rec.mu * (1.0 + e)) - rec.re
        out[i].apogee_alt = math.inf
    if status == STATUS_OK and out[i].perigee_alt < rec.min_perigee:
        out[i].status = STATUS_MISSED
    out[i].max_q = maxq
    out[i].max_accel = maxa
    out[i].n_updates = nupd
    out[i].iter_max = itmax
    out[i].iter_last = itlast
    out[i].gamma = law[SL_GAMMA]
    out[i].tgo_last = law[SL_TGO]
    out[i].cutoff_iter = cut_it
    out[i].n_steps = nsteps
    out[i].rx = s[0]
    out[i].ry = s[1]
    out[i].rz = s[2]
    out[i].vx = s[3]
    out[i].vy = s[4]
    out[i].vz = s[5]
    r = math.sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2])
    out[i].altitude = r - rec.re
    out[i].tau_guidance = law[SL_TAU]
    out[i].tau_true = tau_true
    _plane_errors(out, i, ax, inc, raan)


@jit
def _plane_errors(out, i, ax, inc, raan):
    """Inclination and node errors of the final orbit (ECI ``inc``, ``raan``, rad) against the target plane.

    The target orbit lies in the ``xy`` plane and moves from ``y`` towards ``x``: its
    angular momentum is along ``-z``, in ECI ``h_t = -ax[2]`` (rows of ``ax``: the xyz
    axes in ECI, :func:`core.frames.site_axes`); ``i_t = acos(h_tz)``,
    ``Omega_t = atan2(h_tx, -h_ty)`` (the node vector ``z x h_t``, as in
    :func:`core.frames.rv2coe`).
    """
    hx = -ax[2, 0]
    hy = -ax[2, 1]
    hz = -ax[2, 2]
    out[i].inc_error = inc - math.acos(min(1.0, max(-1.0, hz)))
    if hx * hx + hy * hy < 1e-18:
        out[i].node_error = math.nan
    else:
        d = raan - math.atan2(hx, -hy)
        d = (d + math.pi) % (2.0 * math.pi) - math.pi
        out[i].node_error = math.pi if d == -math.pi else d


@jit
def sensed_mean_accel(rec, dvx, dvy, dvz, window, counter):
    """Accelerometer reading: mean non-gravitational acceleration over a window.

    ``a_m = (1 + k) dv / window + b + sigma n`` per axis, with scale-factor
    error ``k`` (``acc_scale``), bias ``b`` (``acc_bias``, m/s^2) and white
    noise of standard deviation ``sigma`` (``acc_noise``, m/s^2 per reading)
    drawn from the run's seed and the reading's counter (:mod:`core.rng`).

    Returns
    -------
    float
        Magnitude of the sensed mean acceleration, m/s^2.
    """
    k = 1.0 + rec.acc_scale
    ax = k * dvx / window + rec.acc_bias[0]
    ay = k * dvy / window + rec.acc_bias[1]
    az = k * dvz / window + rec.acc_bias[2]
    if rec.acc_noise > 0.0:
        ax += rec.acc_noise * normal(rec.seed, 3 * counter)
        ay += rec.acc_noise * normal(rec.seed, 3 * counter + 1)
        az += rec.acc_noise * normal(rec.seed, 3 * counter + 2)
    return math.sqrt(ax * ax + ay * ay + az * az)


@jit
def tau_from_dv(dv, window, vex):
    """Time constant ``tau = m / mdot`` (s) at the end of a window from its velocity gain.

    With constant mass flow, ``dv = vex ln((tau + window) / tau)`` over the
    window, so ``tau = window / (exp(dv / vex) - 1)`` -- the exact form of
    flight IGM's ``tau = vex / a`` for a finite sampling window.
    """
    x = dv / vex
    if x <= 0.0:
        return math.inf
    return window / math.expm1(x)


@jit
def predict_cutoff(rec, s, tau, vex):
    """Time (s) until the velocity error reaches zero, from the current state.

    Velocity to be gained ``dV = v_f(r_c) - v - g dt`` where ``v_f`` is the
    target velocity at the predicted insertion point ``r_c = r + v dt``; the
    burn gains ``vex ln(tau / (tau - dt))``, so ``dt = tau (1 - exp(-|dV| / vex))``
    (fixed point, three passes).
    """
    gx, gy, gz = gravity(s[0], s[1], s[2], rec.mu)
    vfk = rec.tgt_v * math.cos(rec.tgt_fpa)
    vfl = rec.tgt_v * math.sin(rec.tgt_fpa)
    dtc = 0.0
    for _ in range(3):
        gam = math.atan2(s[0] + s[3] * dtc, s[1] + s[4] * dtc)
        fx, fy, fz = from_klm(gam, vfk, vfl, 0.0)
        dx = fx - s[3] - gx * dtc
        dy = fy - s[4] - gy * dtc
        dz = fz - s[5] - gz * dtc
        dv = math.sqrt(dx * dx + dy * dy + dz * dz)
        dtc = tau * (1.0 - math.exp(-dv / vex))
    return dtc


@jit
def _guidance_phase(gph, gnph, t):
    for k in range(gnph):
        if t < gph[k, PH_T1] - 1e-9:
            return k
    return gnph - 1


NS = 11  # state: r (3), v (3), m, accelerometer velocity counter (3), integral of q (unused)


@jit
def _run(recs, i, out, traj, do_rec):
    """Simulate run ``i`` of ``recs`` into ``out[i]``; return the number of trajectory rows."""
    rec = recs[i]
    nst = rec.n_stages
    big = 2 * MAX_STAGES + 1
    flight = rec.law == LAW_IGM_FLIGHT
    # true stage sequence
    ph = np.zeros((big, NPH))
    nph = stage_phases(nst, rec.st_isp, rec.st_mdot, rec.st_burn, rec.st_prop,
                       rec.st_coast, rec.g0, ph)
    jett = np.zeros(big)
    for kk in range(nph):
        if ph[kk, PH_MDOT] > 0.0:
            jett[kk] = rec.st_jett[int(ph[kk, PH_STAGE])]
    last_burn = nph - 1
    # guidance's knowledge of the sequence (it does not model depletion)
    gph = np.zeros((big, NPH))
    ginf = np.full(MAX_STAGES, np.inf)
    gnph = stage_phases(rec.g_n_stages, rec.g_isp, rec.g_mdot, rec.g_burn, ginf,
                        rec.g_coast, rec.g0, gph)
    gjett = np.zeros(big)
    for kk in range(gnph):
        if gph[kk, PH_MDOT] > 0.0:
            gjett[kk] = rec.g_jett[int(gph[kk, PH_STAGE])]
    seg = np.zeros((big, SEG_COLS))
    law = np.zeros(NSL)
    law[SL_CG] = 1.0
    law_try = np.zeros(NSL)
    s = np.zeros(NS)
    s_new = np.zeros(NS)
    s_a = np.zeros(NS)
    s_b = np.zeros(NS)
    s_x = np.zeros(NS)
    s_y = np.zeros(NS)
    for j in range(3):
        s[j] = rec.r0[j]
        s[3 + j] = rec.v0[j]
    s[6] = rec.m0
    dt = rec.dt
    nrec = 0
    nsteps = 0
    maxq = 0.0
    maxa = 0.0
    eps_t = 1e-9
    tau_true = math.nan
    # bounds of the current altitude zone and Cd-slope interval (a step that leaves them may
    # have crossed a kink of the right-hand side: _resolve_kinks)
    atmo = rec.atmo_on != 0
    zlo, zhi, mlo, mhi = _kink_bounds(rec, s)
    # ---- release drop (unpowered) -------------------------------------------
    t = -rec.drop
    if do_rec:
        nrec = _record(traj, nrec, t, s, law, False, 0.0, -1.0, rec)
    while t < -eps_t:
        if -t <= dt * (1.0 + 1e-9):
            h = -t
            tn = 0.0
        else:
            h = dt
            tn = t + dt
        _, _, _, _, m4 = _rk4(rec, t, s, h, 0.0, 0.0, law, False, s_new, atmo)
        if atmo:
            z1 = math.sqrt(s_new[0] * s_new[0] + s_new[1] * s_new[1] + s_new[2] * s_new[2]) - rec.re
            if not (zlo <= z1 < zhi and mlo <= m4 < mhi):
                nsteps += _resolve_kinks(rec, t, s, h, 0.0, 0.0, law, False, s_new, s_x, s_y)
                zlo, zhi, mlo, mhi = _kink_bounds(rec, s_new)
        s[:] = s_new
        t = tn
        nsteps += 1
        aa, qq = _sensed_accel(rec, t, s, 0.0, law, False)
        maxq = max(maxq, qq)
        maxa = max(maxa, aa)
        if do_rec:
            nrec = _record(traj, nrec, t, s, law, False, 0.0, -1.0, rec)
        r = math.sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2])
        if r < rec.re:
            _finish(rec, out, i, STATUS_GROUND, t, s, rec.m0, 0.0, 0.0, maxq, maxa,
                    0, 0, 0, law, 0, nsteps, math.nan, tau_true)
            return nrec
    t = 0.0
    m_ign = s[6]
    # ---- powered flight ---------------------------------------------------------
    kph = 0
    jettisoned = 0.0
    impulse = 0.0
    nupd = 0
    itmax = 0
    itlast = 0
    next_guid = 0.0
    armed = 0  # number of armed step ends seen (for the bracket)
    fb = 0.0
    fc = 0.0
    maxq_prev = 0.0
    maxa_prev = 0.0
    ta = 0.0
    upd = rec.upd
    t_cyc = 0.0  # time of the previous guidance cycle
    c_cyc = np.zeros(3)  # accelerometer counter at the previous guidance cycle
    t_cut = math.inf  # predicted cut-off time (flight-style law)
    while True:
        # staging events that are due
        while kph < nph and t >= ph[kph, PH_T1] - eps_t:
            if ph[kph, PH_MDOT] > 0.0:
                s[6] -= jett[kph]
                jettisoned += jett[kph]
            kph += 1
            armed = 0
        if kph >= nph:
            _finish(rec, out, i, STATUS_DEPLETED, t, s, m_ign, jettisoned, impulse, maxq,
                    maxa, nupd, itmax, itlast, law, 0, nsteps, math.nan, tau_true)
            return nrec
        mdot = ph[kph, PH_MDOT]
        thrusting = mdot > 0.0
        F = mdot * ph[kph, PH_VEX]
        # predicted cut-off reached (flight-style law)
        if t >= t_cut - eps_t:
            aa, qq = _sensed_accel(rec, t, s, F, law, True)
            maxa = max(maxa, aa)
            if do_rec:
                nrec = _record(traj, nrec, t, s, law, True, F, ph[kph, PH_STAGE], rec)
            _finish(rec, out, i, STATUS_OK, t, s, m_ign, jettisoned, impulse, maxq,
                    maxa, nupd, itmax, itlast, law, 0, nsteps, t, tau_true)
            return nrec
        # guidance cycle
        if t >= next_guid - eps_t:
            tgo_est = law[SL_TGO] - (t - law[SL_TS])
            tau_now = math.nan
            if flight and nupd > 0:
                gk = _guidance_phase(gph, gnph, t)
                gmdot = gph[gk, PH_MDOT]
                window = t - t_cyc
                if gmdot > 0.0 and window > eps_t:
                    vexg = gph[gk, PH_VEX]
                    tau_nom = guidance_mass(t, rec.g_m0, gph, gnph, gjett) / gmdot
                    t_ign = gph[gk, PH_T0]
                    tau_now = tau_nom
                    if t - window >= t_ign - eps_t:
                        a_m = sensed_mean_accel(rec, s[7] - c_cyc[0], s[8] - c_cyc[1],
                                                s[9] - c_cyc[2], window, nupd)
                        tau_s = tau_from_dv(a_m * window, window, vexg)
                        w = 0.0
                        if rec.blend > 0.0:
                            w = min(1.0, max(0.0, 1.0 - (t - t_ign) / rec.blend))
                        tau_now = w * tau_nom + (1.0 - w) * tau_s
            t_cyc = t
            c_cyc[0] = s[7]
            c_cyc[1] = s[8]
            c_cyc[2] = s[9]
            if nupd == 0 or tgo_est >= rec.hold:
                gam_guess = law[SL_GAMMA] if nupd > 0 else math.nan
                tgo_guess = tgo_est if nupd > 0 else math.nan
                use_k = True
                if flight and nupd > 0 and tgo_est < rec.kdrop:
                    use_k = False
                ok, nit = igm_solve(t, s[0:3], s[3:6], rec.g_m0, gph, gnph, gjett, rec.mu,
                                    rec.tgt_r, rec.tgt_v, rec.tgt_fpa, gam_guess, tgo_guess,
                                    use_k, rec.maxit, rec.tol, seg, law_try, tau_now, rec.steering)
                nupd += 1
                itlast = nit
                itmax = max(itmax, nit)
                law[:] = law_try
                tau_true = s[6] / mdot if thrusting else math.nan
                if not ok:
                    _finish(rec, out, i, STATUS_NOT_CONVERGED, t, s, m_ign, jettisoned,
                            impulse, maxq, maxa, nupd, itmax, itlast, law, 0, nsteps, math.nan,
                            tau_true)
                    return nrec
            while next_guid <= t + eps_t:
                next_guid += upd
        if t >= rec.tmax - eps_t:
            _finish(rec, out, i, STATUS_TIMEOUT, t, s, m_ign, jettisoned, impulse, maxq, maxa,
                    nupd, itmax, itlast, law, 0, nsteps, math.nan, tau_true)
            return nrec
        # next step, shortened to land on the next event
        t_ev = ph[kph, PH_T1]
        if next_guid < t_ev:
            t_ev = next_guid
        if rec.tmax < t_ev:
            t_ev = rec.tmax
        if t_cut < t_ev:
            t_ev = t_cut
        if t_ev - t <= dt * (1.0 + 1e-9):
            h = t_ev - t
            tn = t_ev
        else:
            h = dt
            tn = t + dt
        sax, say, saz, sq, m4 = _rk4(rec, t, s, h, F, mdot, law, thrusting, s_new, atmo)
        nsteps += 1
        r1 = math.sqrt(s_new[0] * s_new[0] + s_new[1] * s_new[1] + s_new[2] * s_new[2])  # |r| at the step end
        if atmo and zlo < Z_ATMO_TOP:
            z1 = r1 - rec.re
            if not (zlo <= z1 < zhi and (mlo <= m4 < mhi or z1 >= Z_ATMO_TOP)):
                nsteps += _resolve_kinks(rec, t, s, h, F, mdot, law, thrusting, s_new, s_x, s_y)
                zlo, zhi, mlo, mhi = _kink_bounds(rec, s_new)
                r1 = math.sqrt(s_new[0] * s_new[0] + s_new[1] * s_new[1] + s_new[2] * s_new[2])
        # q and sensed acceleration at the step start (from k1); the values before
        # this step are kept in case the cut-off turns out to lie before its start
        maxq_prev = maxq
        maxa_prev = maxa
        maxq = max(maxq, sq)
        maxa = max(maxa, math.sqrt(sax * sax + say * say + saz * saz))
        # one test for the whole state: a NaN or inf anywhere makes the sum non-finite
        if not math.isfinite(s_new[0] + s_new[1] + s_new[2] + s_new[3] + s_new[4] + s_new[5] + s_new[6]):
            _finish(rec, out, i, STATUS_NONFINITE, t, s, m_ign, jettisoned, impulse, maxq,
                    maxa, nupd, itmax, itlast, law, 0, nsteps, math.nan, tau_true)
            return nrec
        # cut-off: armed in the last burn when the predicted time to go is short
        tgo_now = law[SL_TGO] - (tn - law[SL_TS])
        if thrusting and kph == last_burn and tgo_now < rec.arm and rec.cut_mode == 0:
            armed += 1
            if armed == 1:
                fb = _ev2(rec, s)
            fc = _ev2(rec, s_new)
            if armed >= 2 and fc > fb:
                # thesis eq 4.4: the minimum of |eps_v| is bracketed in [ta, tn] by the
                # last three step ends (or in [t, tn] on the first armed pair); locate it
                # inside the step
                if armed >= 3:
                    t0 = ta
                    s_b[:] = s_a
                else:
                    t0 = t
                    s_b[:] = s
                hc, cit = _brent_cutoff(rec, t0, s_b, tn - t0, F, mdot, law, s_new)
                tcut = t0 + hc
                impulse += F * (tcut - t)  # negative when the cut-off is before t
                if tcut < t:
                    # the step end at t was never reached: forget it
                    maxq = maxq_prev
                    maxa = maxa_prev
                    while do_rec and nrec > 0 and traj[nrec - 1, 0] > tcut:
                        nrec -= 1
                s[:] = s_new
                aa, qq = _sensed_accel(rec, tcut, s, F, law, True)
                maxa = max(maxa, aa)
                if do_rec:
                    nrec = _record(traj, nrec, tcut, s, law, True, F, ph[kph, PH_STAGE], rec)
                _finish(rec, out, i, STATUS_OK, tcut, s, m_ign, jettisoned, impulse, maxq,
                        maxa, nupd, itmax, itlast, law, cit, nsteps, tcut, tau_true)
                return nrec
            # still decreasing: this step's start becomes the bracket's first point
            s_a[:] = s
            ta = t
            fb = fc
        else:
            armed = 0
        if rec.cut_mode == 1 and thrusting and h > eps_t and math.isinf(t_cut):
            gk = _guidance_phase(gph, gnph, tn)
            if gk == gnph - 1 and tgo_now < rec.arm:
                # minor loop: time the cut-off from the sensed acceleration of this step
                vexg = gph[gk, PH_VEX]
                a_m = sensed_mean_accel(rec, s_new[7] - s[7], s_new[8] - s[8], s_new[9] - s[9],
                                        h, 1000000000 + nsteps)
                tau_e = tau_from_dv(a_m * h, h, vexg)
                dtc = predict_cutoff(rec, s_new, tau_e, vexg)
                if dtc <= dt:
                    t_cut = tn + dtc
        impulse += F * h
        s, s_new = s_new, s
        t = tn
        if do_rec and (nsteps % rec.rec_every == 0 or abs(t - t_ev) < eps_t):
            nrec = _record(traj, nrec, t, s, law, thrusting, F, ph[kph, PH_STAGE], rec)
        if r1 < rec.re:
            _finish(rec, out, i, STATUS_GROUND, t, s, m_ign, jettisoned, impulse, maxq, maxa,
                    nupd, itmax, itlast, law, 0, nsteps, math.nan, tau_true)
            return nrec


@jit
def _batch(recs, out):
    dummy = np.zeros((1, NTRAJ))
    for i in range(recs.shape[0]):
        _run(recs, i, out, dummy, False)


def _check(recs):
    from .params import RUN_DTYPE
    recs = np.ascontiguousarray(recs)
    if recs.dtype != RUN_DTYPE:
        raise TypeError("records must have dtype core.params.RUN_DTYPE")
    if recs.ndim != 1:
        recs = recs.reshape(-1)
    return recs


def simulate_batch(recs):
    """Simulate every run record (one compiled call).

    Parameters
    ----------
    recs : ndarray of :data:`core.params.RUN_DTYPE`, shape (n,)

    Returns
    -------
    ndarray of :data:`core.params.OUT_DTYPE`, shape (n,)
    """
    recs = _check(recs)
    out = np.zeros(recs.shape[0], dtype=OUT_DTYPE)
    from . import sim_eguidance as eg  # E guidance and every law's thrust outputs (it imports this module)
    if (recs["law"] == eg.LAW_E_GUIDANCE).any():
        eg.batch(recs, out)
    else:
        _batch(recs, out)
        eg.thrust_outputs(recs, out)
    return out


def simulate_one(rec, trajectory=False):
    """Simulate one run; optionally return its time history.

    Parameters
    ----------
    rec : record or ndarray of shape (1,) of :data:`core.params.RUN_DTYPE`
    trajectory : bool
        Record a time history (every ``rec_every``-th step and every event).

    Returns
    -------
    out : ndarray of :data:`core.params.OUT_DTYPE`, shape (1,)
    traj : ndarray (n, NTRAJ) or None
        Columns :data:`core.params.TRAJ_COLUMNS`.
    """
    recs = _check(np.atleast_1d(rec))[:1]
    out = np.zeros(1, dtype=OUT_DTYPE)
    from . import sim_eguidance as eg  # E guidance and every law's thrust outputs (it imports this module)
    run = eg.run_eg if recs[0]["law"] == eg.LAW_E_GUIDANCE else _run
    if trajectory:
        r = recs[0]
        nmax = int((r["tmax"] + r["drop"]) / r["dt"] / max(1, r["rec_every"])) + 64
        nmax += int((r["tmax"] + 1.0) / r["upd"]) + 4 * MAX_STAGES
        traj = np.zeros((nmax, NTRAJ))
        n = run(recs, 0, out, traj, True)
        eg.thrust_outputs(recs, out)
        return out, traj[:n].copy()
    dummy = np.zeros((1, NTRAJ))
    run(recs, 0, out, dummy, False)
    eg.thrust_outputs(recs, out)
    return out, None
