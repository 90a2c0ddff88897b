"""Equations of motion and the RK4 steps every phase of a flight is integrated with.

Equations of motion (thesis eqs 2.27-2.29) in the inertial xyz frame::

    dr/dt = v
    dv/dt = -mu r / |r|^3 + (F / m) u_T + D / m
    dm/dt = -mdot

The state (:data:`NS` entries): position (3), velocity (3), mass, the
accelerometer's sensed-velocity counter (3: the integral of the sensed,
non-gravitational acceleration), the integral of the thrust ``int F dt`` and of
the thrust acceleration ``int F/m dt`` (thesis eq 3.17's cost).  With an INS
(:mod:`core.nav.ins`) the state is :data:`NSI` long: the truth, then the INS's
view in the same layout (navigated position and velocity, the true mass, the
INS's sensed-velocity counter), which is what the guidance is given.

Two thrust models, one step each:

* **held thrust** (:func:`rk4_step`, :func:`_rk4`, with an INS :func:`_rk4_ins`):
  the thrust ``F`` and mass flow ``mdot`` of the phase are held over the step
  (the mass is integrated exactly), the thrust direction comes from the
  steering law through :func:`core.guidance.step_directions`; a coast is this
  step with no thrust.  The two thrust integrals are not integrated (the run
  loop sums ``F h`` itself; the thrust outputs follow from the phases,
  :func:`core.flight.outputs.thrust_outputs_held`);
* **commanded thrust** (:func:`_rk4_cmd`, with an INS :func:`_rk4_cmd_ins`): E
  guidance's (thesis Sections 3.2, 4.1.2), re-evaluated at every RK4 stage: the
  thrust acceleration ``a_T = a(t) - g(r)`` (:func:`core.guidance.eguidance.thrust_accel`)
  from the position the guidance believes, the commanded thrust ``F_c = |a_T| m``
  (eq 3.40), delivered as commanded or clipped to the engine's range
  ``[fmin, fmax]``, with the mass flow ``F / vex``; the mass and both thrust
  integrals are integrated by RK4.

:func:`advance` dispatches between them (inlined in the run loop); :func:`step` is the same
dispatch out of line, for the loop's rare paths.
"""
import math


from ._jit import jit, jit_noalloc
from .guidance import igm_angle_form, igm_law, step_directions
from .guidance import thrust_xyz as law_xyz
from .guidance.igm import _angle_direction, _tangent_xyz
from .guidance.eguidance import thrust_accel
from .models.aero import cd_lookup
from .models.atmosphere import density_isound, pressure
from .models.propulsion import set_thrust
from .nav.ins import I_ON, error_step, node_at, node_matrices, point, point_step, step_bias, vrw_step
from .params import ATMO_EXPONENTIAL, ATMO_US1976, LAW_IGM_THESIS, MAX_GROUPS, P0_EXPONENTIAL

H_ATMO_TOP = 86000.0  # m geometric: density is zero above
#: state layout (entries of a state array)
I_M = 6  # mass
I_CNT = 7  # sensed-velocity counter, 3 entries
I_IMP = 10  # int F dt (commanded thrust only)
I_DVT = 11  # int F/m dt (commanded thrust only)
NS = 12  # entries of the truth's state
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
    """:func:`aero_force` with the radius ``|r|`` (m) already known.

    The 1976 atmosphere (``atmo_on`` 1; no drag at and above 86 km) or the exponential one
    (``atmo_on`` 2: ``rho0 exp(-h / h_scale)`` at every altitude; isothermal, its pressure
    ``p0 rho / rho0`` and its speed of sound ``sqrt(1.4 p0 / rho0)``, ``p0`` = 101 325 Pa).
    """
    h = r - rec.re
    if rec.atmo_on == ATMO_EXPONENTIAL:
        vax, vay, vaz = _air_velocity(rec, x, y, z, vx, vy, vz)
        rho = rec.rho0 * math.exp(-h / rec.h_scale)
        isnd = math.sqrt(rec.rho0 / (1.4 * P0_EXPONENTIAL))  # isothermal: a^2 = 1.4 p0 / rho0
    elif rec.atmo_on == 0 or h >= H_ATMO_TOP:
        return 0.0, 0.0, 0.0, 0.0, 0.0
    else:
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
        split step beyond the top of the atmosphere: see :func:`core.flight.kinks.resolve_kinks`).
    """
    r2 = x * x + y * y + z * z
    r = math.sqrt(r2)
    kg = -rec.mu / (r2 * r)  # inverse-square gravity (eq 2.37), inlined to share |r|
    im = 1.0 / m
    if atmo and (r - rec.re < H_ATMO_TOP or rec.atmo_on == ATMO_EXPONENTIAL):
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
    evaluated once per distinct stage time (:func:`core.guidance.step_directions`).
    Written with scalars only (no array views per stage).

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

    Writes the truth's :data:`NS` entries of ``out`` (the thrust integrals copied unchanged).  Returns ``(g1, i1, j1, q1, m4)`` as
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
    out[10] = s[10]  # the thrust integrals: the commanded-thrust step's (held: constant)
    out[11] = s[11]
    return g1, i1, j1, q1, _m4, x2, y2, z2, d2 - g2, e2 - i2, f2 - j2, Fwx, Fwy, Fwz


@jit_noalloc
def _rk4(rec, t, s, h, F, mdot, law, thrusting, out, atmo, lid):
    """:func:`rk4_step` with drag included only if ``atmo`` (and below the top).

    Returns :func:`rk4_step`'s values and the Mach number of the fourth stage
    (the predicted end state; 0 outside the atmosphere), which flags a step
    that may have crossed a Cd breakpoint (:func:`core.flight.kinks.resolve_kinks`).  Compiled without numba's
    reference counting (:func:`core._jit.jit_noalloc`): a call costs no atomic operations on its arrays.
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
    the step (:func:`core.nav.ins.point_step`).  The INS senses
    the truth's specific force, ``f_nav = R^T A f_true + b_a``
    (:func:`core.nav.ins.sense`), and integrates ``dr_nav/dt = v_nav``,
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
    midpoint, held over the interval, :func:`core.nav.ins.node_matrices`), so::

        w(t + h) = w + h/6 [D (f_1 + 2 f_2 + 2 f_3 + f_4) + 6 b_a] + h Gam(q + w h/2)
        q(t + h) = q + h w + h^2/12 [D (f_1 + 2 f_2 + 2 f_3 + f_4) + 6 b_a] + h^2/2 Gam(q + w h/2)

    with ``Gam`` linear in the error state, taken at its midpoint with the gravity and its gradient at
    the truth's midpoint (:func:`core.nav.ins.error_step`: second order over the flight; with the gradient
    at the start, a first-order term was left: 3.5e-5 m/s at a 0.2 s step in
    ``bench/nav_convergence.py``'s case).
    One matrix product a step instead of four stages of the INS's equations:
    the INS costs a fraction of the truth's step (``bench/bench_nav.py``).  With
    every error zero ``q`` and ``w`` stay exactly zero: the INS's view is the
    truth, bit for bit.

    The velocity random walk is in the step: inside a node interval a constant force
    added to ``b_a`` (:func:`core.nav.ins.vrw_slope`), across a node its increments in closed
    form (:func:`core.nav.ins.vrw_step`).  ``s`` and ``out`` have :data:`NSI` entries (the INS's
    view from index :data:`NS`).

    Compiled once, without numba's reference counting (:func:`core._jit.jit_noalloc`: it
    allocates nothing), and called by the run loop through :func:`advance` or :func:`step`.
    """
    h2 = 0.5 * h
    kn, _xn = node_at(ins, W, t + h2)  # the attitude at the step's midpoint (core.nav.ins.node_matrices)
    R, D = node_matrices(W, kn)
    ux0 = uy0 = uz0 = ux1 = uy1 = uz1 = ux2 = uy2 = uz2 = 0.0
    if thrusting:
        cx0, cy0, cz0, cx1, cy1, cz1, cx2, cy2, cz2 = step_directions(lid, t, h, law)
        # the pointing error at the midpoint, R u1 - u1, held over the step (core.nav.ins.point_step)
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
    # the INS's error state over the step (core.nav.ins.error_step), its sensed-velocity counter here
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


@jit(inline="always")
def _rhs_at(rec, law, t, e0, e1, e2, e3, e4, e5, m, p0, p1, p2, burning, vex, fmin, fmax, clip, pointed, R, atmo):
    """Derivatives of the state with the E-guidance thrust commanded from the position ``p``.

    ``p`` is where the guidance believes the vehicle is (the truth ``e0..e2`` with perfect
    navigation, the navigated position with an INS).  With ``pointed`` the command ``c``
    (in the navigated frame) is flown along ``R c`` (:func:`core.nav.ins.point`: the rotation keeps
    its length, so the commanded thrust ``|c| m`` is unchanged).

    Returns
    -------
    tuple
        ``(dr (3), dv (3), dm, F, F/m, F_c, sensed acceleration (3), q, Mach)``: the
        derivatives of the state, the delivered and commanded thrust (N), the sensed
        (non-gravitational) acceleration (m/s^2), the dynamic pressure (Pa) and the Mach number.
    """
    r2 = e0 * e0 + e1 * e1 + e2 * e2
    r = math.sqrt(r2)
    kg = -rec.mu / (r2 * r)
    if atmo:
        dx, dy, dz, q, mach = aero_force(rec, e0, e1, e2, e3, e4, e5)
    else:
        dx = dy = dz = q = mach = 0.0
    im = 1.0 / m
    sx = dx * im
    sy = dy * im
    sz = dz * im
    fc = 0.0
    fd = 0.0
    dm = 0.0
    if burning:
        tx, ty, tz = thrust_accel(t, p0, p1, p2, law, rec.mu)
        an = math.sqrt(tx * tx + ty * ty + tz * tz)
        if pointed:
            tx, ty, tz = point(R, tx, ty, tz)
        fc = an * m
        fd = fc
        if clip:
            if fd < fmin:
                fd = fmin
            if fd > fmax:
                fd = fmax
        if an > 0.0:
            k = fd * im / an
            sx += k * tx
            sy += k * ty
            sz += k * tz
        else:
            fd = 0.0
        dm = -fd / vex
    return (e3, e4, e5, sx + kg * e0, sy + kg * e1, sz + kg * e2, dm, fd, fd * im, fc,
            sx, sy, sz, q, mach)


_NO_R = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)


@jit
def rhs_cmd(rec, law, t, e0, e1, e2, e3, e4, e5, m, burning, vex, fmin, fmax, clip):
    """:func:`_rhs_at` with the command from the position given (the navigated one with an INS)."""
    return _rhs_at(rec, law, t, e0, e1, e2, e3, e4, e5, m, e0, e1, e2, burning, vex, fmin, fmax, clip, False, _NO_R,
                   rec.atmo_on != 0)


@jit(inline="always")
def _stage(rec, law, tc, e, c, k, burning, vex, fmin, fmax, clip, pointed, R, qx, qy, qz, wx, wy, wz, atmo):
    """One later RK4 stage of :func:`_rk4_cmd` / :func:`_rk4_cmd_ins`: :func:`_rhs_at` at time ``tc``
    and the state ``e + c k`` (``k`` the previous stage's derivatives, ``c`` = h/2 or h), the
    command from the navigated position ``e + c k + (q + c w)`` with an INS (``pointed``) or from
    the true position without one."""
    a0 = e[0] + c * k[0]
    a1 = e[1] + c * k[1]
    a2 = e[2] + c * k[2]
    if pointed:
        n0 = a0 + (qx + c * wx)
        n1 = a1 + (qy + c * wy)
        n2 = a2 + (qz + c * wz)
    else:
        n0 = a0
        n1 = a1
        n2 = a2
    return _rhs_at(rec, law, tc, a0, a1, a2, e[3] + c * k[3], e[4] + c * k[4], e[5] + c * k[5], e[6] + c * k[6],
                   n0, n1, n2, burning, vex, fmin, fmax, clip, pointed, R, atmo)


@jit(inline="always")
def _combine(e, h, k1, k2, k3, k4, out):
    """The RK4 step's end state from the stages of :func:`_rk4_cmd`: the truth's :data:`NS` entries."""
    w = h / 6.0
    for j in range(7):
        out[j] = e[j] + w * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
    Fwx = k1[10] + 2.0 * k2[10] + 2.0 * k3[10] + k4[10]  # the sensed-force sums of the step
    Fwy = k1[11] + 2.0 * k2[11] + 2.0 * k3[11] + k4[11]
    Fwz = k1[12] + 2.0 * k2[12] + 2.0 * k3[12] + k4[12]
    out[7] = e[7] + w * Fwx
    out[8] = e[8] + w * Fwy
    out[9] = e[9] + w * Fwz
    out[I_IMP] = e[I_IMP] + w * (k1[7] + 2.0 * k2[7] + 2.0 * k3[7] + k4[7])
    out[I_DVT] = e[I_DVT] + w * (k1[8] + 2.0 * k2[8] + 2.0 * k3[8] + k4[8])
    return Fwx, Fwy, Fwz


@jit_noalloc
def _rk4_cmd(rec, law, t, e, h, vex, fmin, fmax, clip, out, atmo):
    """Classical RK4 step of a burn under commanded thrust, ``e`` -> ``out`` (thrust re-evaluated at each stage).

    Returns
    -------
    ax, ay, az, q : float
        Sensed acceleration (m/s^2) and dynamic pressure (Pa) at the step start.
    mach : float
        Mach number at the fourth stage (the predicted end state).
    fc1, fc2, fc3, fc4 : float
        Commanded thrust (N) at the four evaluations.
    """
    h2 = 0.5 * h
    # the stages inlined (numba's IR)
    a0 = e[0]
    a1 = e[1]
    a2 = e[2]
    k1 = _rhs_at(rec, law, t, a0, a1, a2, e[3], e[4], e[5], e[6], a0, a1, a2, True, vex, fmin, fmax, clip, False, _NO_R,
                 atmo)
    k2 = _stage(rec, law, t + h2, e, h2, k1, True, vex, fmin, fmax, clip, False, _NO_R, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                atmo)
    k3 = _stage(rec, law, t + h2, e, h2, k2, True, vex, fmin, fmax, clip, False, _NO_R, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                atmo)
    k4 = _stage(rec, law, t + h, e, h, k3, True, vex, fmin, fmax, clip, False, _NO_R, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                atmo)
    _combine(e, h, k1, k2, k3, k4, out)
    return k1[10], k1[11], k1[12], k1[13], k4[14], k1[9], k2[9], k3[9], k4[9]


@jit_noalloc
def _rk4_cmd_ins(rec, law, t, e, h, vex, fmin, fmax, clip, out, atmo, ins, W):
    """:func:`_rk4_cmd` with the INS beside the truth (its view from ``e[NS]``).

    The INS is integrated in the error form of :func:`_rk4_ins` (its difference from
    the truth, ``q = r_nav - r``, ``w = v_nav - v``, by the truth's four stage forces; the
    attitude's ``R`` and ``D`` of the noise interval of the step's midpoint,
    :func:`core.nav.ins.node_matrices`, the velocity random walk in the step).
    The guidance commands each stage's thrust from the navigated position, taken as the truth's
    stage position plus ``q + c w`` (``c`` = 0, h/2, h/2, h: the RK4 stage's offset).  The INS's
    own stage positions differ from that by ``h^2 (D f + b_a + Gam) / 4`` (below 1e-4 m at a
    0.2 s step with a 1e-2 m/s^2 sensed-force error), which turns the command by 1e-10 rad.
    With every error zero the INS's view is the truth, bit for bit.
    """
    h2 = 0.5 * h
    kn, _xn = node_at(ins, W, t + h2)  # the attitude at the step's midpoint (as _rk4_ins)
    R, D = node_matrices(W, kn)
    o = NS
    x = e[0]
    y = e[1]
    z = e[2]
    qx = e[o] - x
    qy = e[o + 1] - y
    qz = e[o + 2] - z
    wx = e[o + 3] - e[3]
    wy = e[o + 4] - e[4]
    wz = e[o + 5] - e[5]
    k1 = _rhs_at(rec, law, t, x, y, z, e[3], e[4], e[5], e[6], x + qx, y + qy, z + qz,
                 True, vex, fmin, fmax, clip, True, R, atmo)
    k2 = _stage(rec, law, t + h2, e, h2, k1, True, vex, fmin, fmax, clip, True, R, qx, qy, qz, wx, wy, wz, atmo)
    k3 = _stage(rec, law, t + h2, e, h2, k2, True, vex, fmin, fmax, clip, True, R, qx, qy, qz, wx, wy, wz, atmo)
    k4 = _stage(rec, law, t + h, e, h, k3, True, vex, fmin, fmax, clip, True, R, qx, qy, qz, wx, wy, wz, atmo)
    Fwx, Fwy, Fwz = _combine(e, h, k1, k2, k3, k4, out)
    # the INS in the error form (core.nav.ins.error_step, as _rk4_ins)
    bx, by, bz, inside = step_bias(ins, W, t, h, kn)
    DWx, DWy, DWz = error_step(ins, D, bx, by, bz, x + h2 * k1[0], y + h2 * k1[1], z + h2 * k1[2],
                               qx, qy, qz, wx, wy, wz,
                               k2[3] - k2[10], k2[4] - k2[11], k2[5] - k2[12],  # the truth's gravity at stage 2
                               Fwx, Fwy, Fwz, h, out, o)
    w = h / 6.0
    out[o + 7] = e[o + 7] + w * (Fwx + DWx)  # the INS's sensed-velocity counter
    out[o + 8] = e[o + 8] + w * (Fwy + DWy)
    out[o + 9] = e[o + 9] + w * (Fwz + DWz)
    if not inside:  # a step across a node: the walk's increments in closed form
        vrw_step(ins, W, t, h, out, o)
    return k1[10], k1[11], k1[12], k1[13], k4[14], k1[9], k2[9], k3[9], k4[9]


@jit(inline="always")
def advance(rec, lid, t, s, h, thr, law, out, atmo, nav_on, ins, W, t_ign):
    """One RK4 step of the phase's thrust model from ``(t, s)`` into ``out``: every step of a run.

    ``thr = (F, mdot, vex, fmin, fmax, thrusting, cmd, clip, gen, open_loop, mask)``: the phase's
    held thrust (N) and mass flow (kg/s), exhaust velocity (m/s) and engine range (N) of a
    commanded thrust, whether an engine burns, whether the law commands the thrust (E guidance),
    clips it, whether the thrust comes from the engine model (``gen``: an exit area or a thrust
    table of the engine sets ``mask``, ignited at ``t_ign``) or the direction from the open-loop
    steering.  While an engine burns: ``cmd``, :func:`_rk4_cmd` (with an INS, ``nav_on``:
    :func:`_rk4_cmd_ins`); ``gen`` or ``open_loop``, :func:`_rk4_gen`; otherwise the held-thrust
    step :func:`_rk4` (:func:`_rk4_ins`), a coast when no engine burns.  Inlined (numba's IR) into
    the run loop, which is compiled without reference counting (:func:`core.flight.loop._loop`): the
    branches cost nothing beside the step they take.  The loop's rare paths take it through
    :func:`step`.

    Returns
    -------
    ax, ay, az, q : float
        Sensed acceleration (m/s^2) and dynamic pressure (Pa) at the step start.
    mach : float
        Mach number of the fourth stage (the kink test, :mod:`core.flight.kinks`).
    f1, f2, f3, f4 : float
        Thrust at the four stages (N; held thrust: ``F``).
    """
    F, mdot, vex, fmin, fmax, thrusting, cmd, clip, gen, open_loop, mask = thr
    if thrusting:
        if cmd:
            if nav_on:
                return _rk4_cmd_ins(rec, law, t, s, h, vex, fmin, fmax, clip, out, atmo, ins, W)
            return _rk4_cmd(rec, law, t, s, h, vex, fmin, fmax, clip, out, atmo)
        if gen or open_loop:
            return _rk4_gen(rec, lid, t, s, h, law, mask, t_ign, open_loop, out, atmo)
    if nav_on:
        ax, ay, az, q, m4 = _rk4_ins(rec, t, s, h, F, mdot, law, thrusting, out, atmo, lid, ins, W)
    else:
        ax, ay, az, q, m4 = _rk4(rec, t, s, h, F, mdot, law, thrusting, out, atmo, lid)
    return ax, ay, az, q, m4, F, F, F, F


@jit_noalloc
def step(rec, lid, t, s, h, thr, law, out, atmo, ins, W, t_ign):
    """:func:`advance` out of line, the INS on when ``ins[I_ON]`` is set: the step of the loop's
    rare paths (a step split at a kink, the cut-off's search, an event located in a step)."""
    return advance(rec, lid, t, s, h, thr, law, out, atmo, ins[I_ON] != 0.0, ins, W, t_ign)


@jit_noalloc
def sensed_accel(rec, t, s, F, law, thrusting):
    """Non-gravitational acceleration magnitude (thrust + drag), m/s^2, and q (Pa)."""
    if thrusting and not igm_angle_form(rec.law, law):
        # every other steering in its own function: merging them with the IGM angle form's
        # directions before the sums would change how it compiles and move the last bit of
        # its max_accel (and the IGM tangent form's: it keeps its own, as before the seam)
        if igm_law(rec.law):
            return _sensed_accel_tangent(rec, t, s, F, law)
        return _sensed_accel_law(rec, t, s, F, law)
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


@jit_noalloc
def _sensed_accel_tangent(rec, t, s, F, law):
    """:func:`sensed_accel` while an IGM linear-tangent law thrusts."""
    dx, dy, dz, q, mach = aero_force(rec, s[0], s[1], s[2], s[3], s[4], s[5])
    m = s[6]
    ux, uy, uz = _tangent_xyz(t, law)
    fm = F / m
    ax = dx / m + fm * ux
    ay = dy / m + fm * uy
    az = dz / m + fm * uz
    return math.sqrt(ax * ax + ay * ay + az * az), q


@jit_noalloc
def _sensed_accel_law(rec, t, s, F, law):
    """:func:`sensed_accel` while thrusting, for any steering law (:func:`core.guidance.thrust_xyz`)."""
    dx, dy, dz, q, mach = aero_force(rec, s[0], s[1], s[2], s[3], s[4], s[5])
    m = s[6]
    ux, uy, uz = law_xyz(rec.law, t, law)
    fm = F / m
    ax = dx / m + fm * ux
    ay = dy / m + fm * uy
    az = dz / m + fm * uz
    return math.sqrt(ax * ax + ay * ay + az * az), q


# ---- the engine model and the open-loop steering (vehicle description 2) ---------------------
@jit
def ambient_pressure(rec, h):
    """Ambient pressure (Pa) at altitude ``h`` (m): the 1976 atmosphere's, the exponential one's
    ``p0 rho / rho0`` (isothermal, ``p0`` = 101 325 Pa), none in vacuum."""
    if rec.atmo_on == ATMO_US1976:
        return pressure(h)
    if rec.atmo_on == ATMO_EXPONENTIAL:
        return P0_EXPONENTIAL * math.exp(-h / rec.h_scale)
    return 0.0


@jit_noalloc
def engine_thrust(rec, mask, t, t_ign, h):
    """Thrust (N) and mass flow (kg/s) of the engine sets of ``mask`` (a bit each) at ``t`` (s from
    lift-off) and altitude ``h`` (m): :func:`core.models.propulsion.set_thrust` summed, at the
    ambient pressure there (:func:`ambient_pressure`)."""
    p = ambient_pressure(rec, h)
    F = 0.0
    md = 0.0
    for g in range(MAX_GROUPS):
        if (mask >> g) & 1:
            f, m = set_thrust(rec, g, t - t_ign[g], p)
            F += f
            md += m
    return F, md


@jit_noalloc
def open_loop_direction(rec, t, x, y, z, vx, vy, vz):
    """Unit thrust direction (xyz) of the open-loop steering before closed-loop guidance starts.

    A vertical rise (along the radius) for ``ol_rise`` s from lift-off, then a pitch-over: the
    direction tilts from the vertical towards the downrange horizontal (the ``x`` axis's azimuth,
    projected on the local horizontal) at a constant rate to ``ol_kick`` in ``ol_kick_time`` s;
    then it holds that tilt until the air-relative velocity is tilted as much, and follows the
    air-relative velocity from there (a gravity turn: zero angle of attack).  With ``ol_rise < 0``
    (a carrier's release) it follows the air-relative velocity from the start.
    """
    r = math.sqrt(x * x + y * y + z * z)
    ux = x / r
    uy = y / r
    uz = z / r
    if rec.ol_rise < 0.0:  # a carrier's release: along the air-relative velocity from the start
        ax, ay, az = _air_velocity(rec, x, y, z, vx, vy, vz)
        va = math.sqrt(ax * ax + ay * ay + az * az)
        if va > 0.0:
            return ax / va, ay / va, az / va
        return ux, uy, uz
    tk = t - rec.ol_rise
    if tk <= 0.0 or rec.ol_kick == 0.0:
        return ux, uy, uz
    # the downrange horizontal: x minus its radial part
    dx = 1.0 - ux * ux
    dy = -ux * uy
    dz = -ux * uz
    dn = math.sqrt(dx * dx + dy * dy + dz * dz)
    dx /= dn
    dy /= dn
    dz /= dn
    th = rec.ol_kick * (min(1.0, tk / rec.ol_kick_time) if rec.ol_kick_time > 0.0 else 1.0)
    if tk >= rec.ol_kick_time:
        ax, ay, az = _air_velocity(rec, x, y, z, vx, vy, vz)
        va = math.sqrt(ax * ax + ay * ay + az * az)
        if va > 0.0:
            vr = (ax * ux + ay * uy + az * uz) / va  # cos of the velocity's tilt from the vertical
            if vr <= math.cos(rec.ol_kick):
                return ax / va, ay / va, az / va
    c = math.cos(th)
    sn = math.sin(th)
    return c * ux + sn * dx, c * uy + sn * dy, c * uz + sn * dz


@jit(inline="always")
def _gen_stage(rec, lid, law, mask, t_ign, open_loop, tc, x, y, z, vx, vy, vz, m, dirs, j, atmo):
    """One RK4 stage of :func:`_rk4_gen`: the derivatives at ``(tc, x..vz, m)`` with the engine
    model's thrust along the open-loop direction or the law's (``dirs``, its ``j``-th)."""
    r2 = x * x + y * y + z * z
    r = math.sqrt(r2)
    kg = -rec.mu / (r2 * r)
    im = 1.0 / m
    if atmo and (r - rec.re < H_ATMO_TOP or rec.atmo_on == ATMO_EXPONENTIAL):
        dx, dy, dz, q, mach = _aero(rec, r, x, y, z, vx, vy, vz)
    else:
        dx = dy = dz = q = mach = 0.0
    F, md = engine_thrust(rec, mask, tc, t_ign, r - rec.re)
    if open_loop:
        ux, uy, uz = open_loop_direction(rec, tc, x, y, z, vx, vy, vz)
    else:
        ux = dirs[3 * j]
        uy = dirs[3 * j + 1]
        uz = dirs[3 * j + 2]
    f = F * im
    ax = dx * im + f * ux
    ay = dy * im + f * uy
    az = dz * im + f * uz
    return vx, vy, vz, ax + kg * x, ay + kg * y, az + kg * z, -md, ax, ay, az, q, mach, F, f


@jit_noalloc
def _rk4_gen(rec, lid, t, s, h, law, mask, t_ign, open_loop, out, atmo):
    """Classical RK4 step of a burn whose thrust comes from the engine model at each stage (an exit
    area, a thrust table: :func:`engine_thrust`) or whose direction from the state (the open-loop
    steering, :func:`open_loop_direction`); the mass and the thrust integrals ``int F dt``,
    ``int F/m dt`` integrated by RK4.  Perfect navigation.

    Returns
    -------
    ax, ay, az, q : float
        Sensed acceleration (m/s^2) and dynamic pressure (Pa) at the step start.
    mach : float
        Mach number at the fourth stage.
    f1, f2, f3, f4 : float
        Thrust (N) at the four stages.
    """
    h2 = 0.5 * h
    if open_loop:
        d0 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    else:
        d0 = step_directions(lid, t, h, law)
    # the law's directions at t, t + h/2 (stages 2 and 3), t + h
    dirs = (d0[0], d0[1], d0[2], d0[3], d0[4], d0[5], d0[3], d0[4], d0[5], d0[6], d0[7], d0[8])
    x = s[0]
    y = s[1]
    z = s[2]
    vx = s[3]
    vy = s[4]
    vz = s[5]
    m = s[6]
    k1 = _gen_stage(rec, lid, law, mask, t_ign, open_loop, t, x, y, z, vx, vy, vz, m, dirs, 0, atmo)
    k2 = _gen_stage(rec, lid, law, mask, t_ign, open_loop, t + h2, x + h2 * k1[0], y + h2 * k1[1], z + h2 * k1[2],
                    vx + h2 * k1[3], vy + h2 * k1[4], vz + h2 * k1[5], m + h2 * k1[6], dirs, 1, atmo)
    k3 = _gen_stage(rec, lid, law, mask, t_ign, open_loop, t + h2, x + h2 * k2[0], y + h2 * k2[1], z + h2 * k2[2],
                    vx + h2 * k2[3], vy + h2 * k2[4], vz + h2 * k2[5], m + h2 * k2[6], dirs, 2, atmo)
    k4 = _gen_stage(rec, lid, law, mask, t_ign, open_loop, t + h, x + h * k3[0], y + h * k3[1], z + h * k3[2],
                    vx + h * k3[3], vy + h * k3[4], vz + h * k3[5], m + h * k3[6], dirs, 3, atmo)
    w = h / 6.0
    for j in range(7):
        out[j] = s[j] + w * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
    for j in range(3):
        out[7 + j] = s[7 + j] + w * (k1[7 + j] + 2.0 * k2[7 + j] + 2.0 * k3[7 + j] + k4[7 + j])
    out[I_IMP] = s[I_IMP] + w * (k1[12] + 2.0 * k2[12] + 2.0 * k3[12] + k4[12])
    out[I_DVT] = s[I_DVT] + w * (k1[13] + 2.0 * k2[13] + 2.0 * k3[13] + k4[13])
    return k1[7], k1[8], k1[9], k1[10], k4[11], k1[12], k2[12], k3[12], k4[12]
