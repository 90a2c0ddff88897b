"""The flight machinery every run loop shares: state layout, equations of motion, RK4 step, kinks.

Equations of motion (thesis eqs 2.27-2.29) in the inertial xyz frame::

    dr/dt = v
    dv/dt = -mu r / |r|^3 + (F / m) u_T + D / m
    dm/dt = -mdot

* :func:`rk4_step` / :func:`_rk4`: one classical RK4 step with the stage phase
  (thrust, mass flow) held; the thrust direction comes from the steering law
  through the registry :func:`core.guidance.step_directions` (law id ``lid``);
* :func:`_resolve_kinks`: a step that crossed a kink of the right-hand side
  (atmosphere layer bases, its top, Cd breakpoints) re-taken in parts meeting
  at the crossing;
* :func:`traj_row`: one time-history row; :func:`finish`: the run's output
  record (errors in the klm frame at the final state, orbital elements, status).
* :func:`_rk4_ins`: with an INS (:mod:`core.nav`) the step that integrates the
  navigated state beside the truth in the same stages (the truth's stages are
  :func:`_truth`, shared with :func:`_rk4`); :func:`step` dispatches between the
  two for the loops that step rarely (kinks, the cut-off's Brent search).  A state with the INS beside it is
  longer than the truth's: its last :data:`NS` entries are the INS's view in
  the truth's layout (navigated position, velocity, the true mass, the INS's
  sensed-velocity counter, an unused slot), which is what the guidance is given.

Nothing here knows a guidance law's internals: the run loops (:mod:`core.sim`
for the constant-thrust laws, :mod:`core.sim_eguidance` for the throttled E
guidance) import this module, and it imports neither of them.
"""
import math

import numpy as np

from ._jit import jit, jit_noalloc
from .aero import cd_lookup
from .atmosphere import _HB, H_TOP, R0_GEOPOT, density_isound
from .frames import rv2coe, site_axes, to_klm
from .guidance import step_directions
from .nav import I_ON, error_step, node_at, node_matrices, point_step, step_bias, vrw_step
from .params import LAW_IGM_THESIS, STATUS_MISSED, STATUS_OK

H_ATMO_TOP = 86000.0  # m geometric: density is zero above
NS = 11  # state: r (3), v (3), m, accelerometer velocity counter (3), integral of q (unused)
NSI = 2 * NS  # state with the INS beside the truth: the truth (NS), then the INS's view (NS, same layout)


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
def rk4_step(rec, t, s, h, F, mdot, law, thrusting, out, lid=LAW_IGM_THESIS):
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
    ax, ay, az, q, _ = _rk4(rec, t, s, h, F, mdot, law, thrusting, out, rec.atmo_on != 0, lid)
    return ax, ay, az, q


@jit(inline="always")
def _truth(rec, s, h, F, mdot, thrusting, atmo, ux0, uy0, uz0, ux1, uy1, uz1, ux2, uy2, uz2, out):
    """The truth's RK4 step, the thrust directions of its stages given (``u0`` start, ``u1``
    midpoint, ``u2`` end): :func:`_rk4`'s arithmetic, shared by :func:`_rk4` and :func:`_rk4_ins`
    (inlined into both at numba's IR level: one text of the truth's stages, the same machine code).

    Writes the truth's :data:`NS` entries of ``out``.  Returns ``(g1, i1, j1, q1, m4)`` as
    :func:`_rk4` does, then what the INS's step needs: the second stage's position and the truth's
    gravity there (``x2, y2, z2`` and ``d2 - g2, e2 - i2, f2 - j2``) and the
    sensed-force sum ``f1 + 2 f2 + 2 f3 + f4`` (``Fw``).
    """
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
    x2 = x + h2 * a1  # the second stage's position (the INS's gravity gradient is taken there)
    y2 = y + h2 * b1
    z2 = z + h2 * c1
    a2, b2, c2, d2, e2, f2, g2, i2, j2, q2, _m2 = _rhs(
        rec, x2, y2, z2, vx + h2 * d1, vy + h2 * e1, vz + h2 * f1, mh,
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
    Fwx = g1 + 2.0 * g2 + 2.0 * g3 + g4  # the sensed-force sums of the step
    Fwy = i1 + 2.0 * i2 + 2.0 * i3 + i4
    Fwz = j1 + 2.0 * j2 + 2.0 * j3 + j4
    out[7] = s[7] + w * Fwx
    out[8] = s[8] + w * Fwy
    out[9] = s[9] + w * Fwz
    out[10] = s[10] + w * (q1 + 2.0 * q2 + 2.0 * q3 + q4)
    return g1, i1, j1, q1, _m4, x2, y2, z2, d2 - g2, e2 - i2, f2 - j2, Fwx, Fwy, Fwz


@jit_noalloc
def _rk4(rec, t, s, h, F, mdot, law, thrusting, out, atmo, lid):
    """:func:`rk4_step` with drag included only if ``atmo`` (and below the top).

    Returns :func:`rk4_step`'s values and the Mach number of the fourth stage
    (the predicted end state; 0 outside the atmosphere), which flags a step
    that may have crossed a Cd breakpoint (:func:`_resolve_kinks`).  Compiled without numba's
    reference counting (:func:`core._jit.jit_noalloc`): with it, the run loop's call of every step
    cost six atomic operations on its three arrays, 6-7 % of a perfect-navigation run.
    """
    ux0 = uy0 = uz0 = ux1 = uy1 = uz1 = ux2 = uy2 = uz2 = 0.0
    if thrusting:
        ux0, uy0, uz0, ux1, uy1, uz1, ux2, uy2, uz2 = step_directions(lid, t, h, law)
    g1, i1, j1, q1, m4, _x2, _y2, _z2, _gx, _gy, _gz, _a, _b, _c = _truth(
        rec, s, h, F, mdot, thrusting, atmo, ux0, uy0, uz0, ux1, uy1, uz1, ux2, uy2, uz2, out)
    return g1, i1, j1, q1, m4


@jit_noalloc
def _rk4_ins(rec, t, s, h, F, mdot, law, thrusting, out, atmo, lid, ins, W):
    """:func:`_rk4` of the truth with the INS integrated beside it in the same step.

    The steering law commands ``u_cmd`` in the navigated frame; the thrust lies
    along ``u_true = R(phi) u_cmd``, with the pointing error of the step's midpoint held over
    the step (:func:`core.nav.point_step`).  The INS senses
    the truth's specific force, ``f_nav = R^T A f_true + b_a``
    (:func:`core.nav.sense`), and integrates ``dr_nav/dt = v_nav``,
    ``dv_nav/dt = f_nav + g_ins(r_nav)`` and its sensed-velocity counter.

    The INS's state is carried as its difference from the truth,
    ``q = r_nav - r``, ``w = v_nav - v``::

        dq/dt = w,   dw/dt = D f_true + b_a + Gam,   D = R^T A - I,
        Gam = g_ins(r + q) - g(r) = (mu_ins / mu - 1) g(r) - mu / r^3 (q - 3 (r . q) r / r^2)

    (the INS's gravity to first order about the truth's: the second-order term,
    ``1.5 mu |q|^2 / r^4``, is 3e-6 m/s^2 at a 3 km position error, 6e-4 m/s
    over the ascent).  This is RK4 on that equation with the truth's four stage
    forces ``f_1 .. f_4``, summed by linearity: ``D`` is one matrix over the step
    (those of the noise-node interval of the step's midpoint: the attitude at the interval's
    midpoint, held over the interval, :func:`core.nav.node_matrices`), so::

        w(t + h) = w + h/6 [D (f_1 + 2 f_2 + 2 f_3 + f_4) + 6 b_a] + h Gam(q + w h/2)
        q(t + h) = q + h w + h^2/12 [D (f_1 + 2 f_2 + 2 f_3 + f_4) + 6 b_a] + h^2/2 Gam(q + w h/2)

    with ``Gam`` linear in the error state, taken at its midpoint with the gravity and its gradient at
    the truth's midpoint (:func:`core.nav.error_step`: second order over the flight; with the gradient
    at the start, a first-order term was left: 3.5e-5 m/s at a 0.2 s step in
    ``bench/nav_convergence.py``'s case).
    One matrix product a step instead of four stages of the INS's equations:
    the INS costs a fraction of the truth's step (``bench/bench_nav.py``).  With
    every error zero ``q`` and ``w`` stay exactly zero: the INS's view is the
    truth, bit for bit.

    The velocity random walk is in the step: inside a node interval a constant force
    added to ``b_a`` (:func:`core.nav.vrw_slope`), across a node its increments in closed
    form (:func:`core.nav.vrw_step`).  ``s`` and ``out`` have :data:`NSI` entries (the INS's
    view from index :data:`NS`).

    Compiled once, without numba's reference counting (:func:`core._jit.jit_noalloc`: it allocates nothing),
    and called by the run loops directly (:func:`core.sim._run`'s drop and powered loops) or
    through :func:`step`.  Inlined at numba's IR level instead (as it was), its five array
    arguments were bound to new variables whose reference counts numba could not prune across
    the step's branches: ten atomic increments and decrements a step, half of what the INS cost
    (``bench/bench_nav.py``).
    """
    h2 = 0.5 * h
    kn, _xn = node_at(ins, W, t + h2)  # the attitude at the step's midpoint (core.nav.node_matrices)
    R, D = node_matrices(W, kn)
    ux0 = uy0 = uz0 = ux1 = uy1 = uz1 = ux2 = uy2 = uz2 = 0.0
    if thrusting:
        cx0, cy0, cz0, cx1, cy1, cz1, cx2, cy2, cz2 = step_directions(lid, t, h, law)
        # the pointing error at the midpoint, R u1 - u1, held over the step (core.nav.point_step)
        ux0, uy0, uz0, ux1, uy1, uz1, ux2, uy2, uz2 = point_step(R, cx0, cy0, cz0, cx1, cy1, cz1, cx2, cy2, cz2)
    # the truth: _rk4's arithmetic (the same text, _truth)
    g1, i1, j1, q1, _m4, xm, ym, zm, gmx, gmy, gmz, Fwx, Fwy, Fwz = _truth(
        rec, s, h, F, mdot, thrusting, atmo, ux0, uy0, uz0, ux1, uy1, uz1, ux2, uy2, uz2, out)
    x = s[0]
    y = s[1]
    z = s[2]
    vx = s[3]
    vy = s[4]
    vz = s[5]
    # the INS's error state over the step (core.nav.error_step), its sensed-velocity counter here
    bx, by, bz, inside = step_bias(ins, W, t, h, kn)
    o = NS
    DWx, DWy, DWz = error_step(ins, D, bx, by, bz, xm, ym, zm, s[o] - x, s[o + 1] - y, s[o + 2] - z,
                               s[o + 3] - vx, s[o + 4] - vy, s[o + 5] - vz, gmx, gmy, gmz,
                               Fwx, Fwy, Fwz, h, out, o)
    w = h / 6.0
    out[o + 7] = out[7] + ((s[o + 7] - s[7]) + w * DWx)
    out[o + 8] = out[8] + ((s[o + 8] - s[8]) + w * DWy)
    out[o + 9] = out[9] + ((s[o + 9] - s[9]) + w * DWz)
    if not inside:  # a step across a node: the walk's increments in closed form
        vrw_step(ins, W, t, h, out, o)
    return g1, i1, j1, q1, _m4


@jit_noalloc
def step(rec, t, s, h, F, mdot, law, thrusting, out, atmo, lid, ins=None, W=None):
    """The RK4 step of :func:`_resolve_kinks` and :func:`core.sim._brent_cutoff`: :func:`_rk4`, or
    :func:`_rk4_ins` when ``ins`` holds an INS.

    Perfect navigation (``ins`` None, or ``ins[I_ON] == 0``) is :func:`_rk4` itself:
    the same arithmetic, no extra work.  Compiled without reference counting (:func:`core._jit.jit_noalloc`,
    as :func:`_rk4_ins`): a call costs no atomic operations.  The run loops' every-step calls
    go to :func:`_rk4` or :func:`_rk4_ins` themselves (numba keeps this dispatcher out of line).
    """
    if ins is None:
        return _rk4(rec, t, s, h, F, mdot, law, thrusting, out, atmo, lid)
    if ins[I_ON] == 0.0:
        return _rk4(rec, t, s, h, F, mdot, law, thrusting, out, atmo, lid)
    return _rk4_ins(rec, t, s, h, F, mdot, law, thrusting, out, atmo, lid, ins, W)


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
def _resolve_kinks(rec, t, s, h, F, mdot, law, thrusting, s_new, s_x, s_y, lid=LAW_IGM_THESIS, ins=None, W=None):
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
    states.  With an INS (``ins``, ``W``: :func:`step`) every part is a step of
    the truth and the INS together.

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
            step(rec, tc, start, h1, F, mdot, law, thrusting, s_x, not (at_top and not up), lid, ins, W)
            extra += 1
            if at_top and up:
                step(rec, tc + h1, s_x, hc - h1, F, mdot, law, thrusting, s_new, False, lid, ins, W)
                return extra + 1
            mx = mach_at(rec, s_x)
        else:
            # trial step at the linear estimate, then the quadratic through (0, m0), (xm, mt), (1, m1)
            step(rec, tc, start, xm * hc, F, mdot, law, thrusting, s_x, rec.atmo_on != 0, lid, ins, W)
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
            step(rec, tc, start, h1, F, mdot, law, thrusting, s_x, rec.atmo_on != 0, lid, ins, W)
            extra += 2
            mx = mk_sel  # reached to ~1e-9: counted as on the breakpoint, not crossed again
        s_y[:] = s_x
        start = s_y
        tc = tc + h1
        hc = hc - h1
        m0 = mx
        step(rec, tc, start, hc, F, mdot, law, thrusting, s_new, rec.atmo_on != 0, lid, ins, W)
        extra += 1
    return extra


@jit_noalloc
def _kink_bounds(rec, s):
    """:func:`_zone_bounds` and :func:`_mach_bounds` at a state."""
    zlo, zhi = _zone_bounds(math.sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2]) - rec.re)
    mlo, mhi = _mach_bounds(rec, mach_at(rec, s))
    return zlo, zhi, mlo, mhi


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
def finish(rec, out, i, status, t, s, m_ign, jettisoned, impulse, maxq, maxa,
           nupd, itmax, itlast, gam_law, tgo_law, tau_law, cut_it, nsteps, tcut, tau_true):
    """Fill the output record ``out[i]`` of a run that ended at ``(t, s)`` with ``status``.

    Errors in the klm frame at the final state's own insertion frame (eq 4.2,
    with eq 4.2c corrected), osculating orbital elements, the run's extrema and
    counters.  ``gam_law``, ``tgo_law``, ``tau_law``: the range angle Gamma of
    the guidance's insertion point (rad), its time to go (s) and the tau it
    used (s) at its last solution (:func:`core.guidance.law_outputs`).  A cut-off
    (``STATUS_OK``) below ``rec.min_perigee`` becomes ``STATUS_MISSED``.
    """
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
    gk, gl, gm = to_klm(gam_law, s[0], s[1], s[2])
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
    out[i].gamma = gam_law
    out[i].tgo_last = tgo_law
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
    out[i].tau_guidance = tau_law
    out[i].tau_true = tau_true
    _plane_errors(out, i, ax, inc, raan)
    if s.shape[0] > NS:
        _nav_errors(out, i, s, s.shape[0] - NS)


@jit
def _nav_errors(out, i, s, o):
    """Navigation errors at the end: the INS's view (from ``s[o]``) minus the truth, in klm at the true position."""
    gam = math.atan2(s[0], s[1])
    out[i].nav_err_rk, out[i].nav_err_rl, out[i].nav_err_rm = to_klm(gam, s[o] - s[0], s[o + 1] - s[1],
                                                                      s[o + 2] - s[2])
    out[i].nav_err_vk, out[i].nav_err_vl, out[i].nav_err_vm = to_klm(gam, s[o + 3] - s[3], s[o + 4] - s[4],
                                                                      s[o + 5] - s[5])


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

