"""Powered Explicit Guidance in its Shuttle form, Unified Powered Flight Guidance (law ``peg``).

What is implemented (re-derived from Jaggers 1977 and Brand, Brown, Higgins 1973; "block n" is
the block of the UPFG standard-ascent diagrams of Brand et al., numbered as in the public
walk-through Noiredd/PEGAS docs/upfg.md; where this code departs from them it says so)
---------------------------------------------------------------------------------------------
Notation: time ``s`` from the current guidance solution, ``T`` the time to go, ``a(s)`` the
thrust acceleration of the guidance's stage list (``g_*`` fields; a coast is a phase of
zero thrust), ``r``, ``v`` the state the guidance knows, in the inertial xyz frame.

*Steering* (Jaggers 1977; Brand et al., block 5: the "linear tangent" law): the thrust points
along::

    u(s) = unit(lambda + lambda_dot (s - s_lambda)),   s_lambda = J / L

with ``lambda`` a unit vector and ``lambda_dot`` (1/s) a rate, both fixed between two
solutions.  It is the primer-vector form (Lawden: the optimal thrust direction is the velocity
costate, linear in time in a uniform field), with no small-angle assumption: ``u`` turns
through any angle and never flips, for ``lambda + lambda_dot tau`` never vanishes (in the
default form below its downrange component is the constant ``lambda . i_d > 0``; in the
Shuttle's, ``lambda_dot`` is orthogonal to ``lambda``).

*Thrust integrals* (Brand et al., block 4; the thesis's Table 3.1, corrected, in
:func:`core.models.propulsion.thrust_integrals`) over the burns of the stage list from now to ``T``,
each burn with ``a = vex / (tau - u)`` (``tau = m / mdot`` at its start, ``u`` its local
time), the coasts as gaps::

    L = int a ds,   J = int a s ds,   S = T L - J,   Q = T J - int a s^2 ds

*Velocity to go and time to go* (block 3): ``T`` solves ``L(T) = |v_go|``, the burns before
the last burn to their planned end (the guidance's ``g_burn``), the last one as long as it
takes.  ``lambda = unit(v_go)`` (block 5), so that the linearised velocity gain
``int a (lambda + lambda_dot (s - J/L)) ds = L lambda`` equals ``v_go``.

*Range to go* (block 5; Jaggers 1977): the position still to be gained by thrust is
``r_go = r_d - (r + v T + r_grav) + r_bias``; its linearised value is
``S lambda + (Q - S J / L) lambda_dot``, so::

    lambda_dot = (r_go - S lambda) / (Q - S J / L)

The downrange position is free, and how the law uses that freedom is the one place where it
departs from the Shuttle's (``guidance.peg.downrange``):

* ``"transversality"`` (default): the downrange component of ``r_go`` is the one that leaves
  ``lambda_dot`` without a downrange component, ``r_go . i_d = S lambda . i_d``.  This is the
  optimum's transversality condition: with the position costate ``lambda_r`` constant (uniform
  field) and ``lambda_dot = -lambda_r`` (Lawden), a free final downrange position makes
  ``lambda_r . i_d = 0``; the downrange component of the primer is then constant and the
  pitch's tangent linear in time, the flat-Earth optimum (the IGM tangent form's, eq 3.63).
* ``"shuttle"``: the component that makes ``lambda . lambda_dot = 0``, ``r_go . lambda = S``
  (Jaggers 1977; Brand et al., block 5's ``rgoz``).  It keeps the linear model's velocity gain
  exact to second order, but ties the time at which the primer is orthogonal to its rate to
  ``J / L``; from an ignition at 10 km the climb needs large turns, the biases grow to
  hundreds of kilometres and from the Table 4.1 release the iteration stops converging from
  330 km up (``guidance_not_converged``; above 340 km it settles on spurious solutions that end
  ``missed_orbit`` or ``ground_impact``); at 270 km it costs 7 kg more than the default.

The radial and the out-of-plane components are kept: the cut-off point is at radius ``tgt_r``
in the target plane.

*Thrust-rotation biases* (block 5): the velocity and position the steering ``u(s)`` actually
gains, ``v_thrust = int a u ds`` and ``r_thrust = int a u (T - s) ds``, differ from the linear
model's ``v_go``, ``r_go`` by the biases ``v_bias = v_go - v_thrust``,
``r_bias = r_go - r_thrust``, fed back into the next iteration.  The Shuttle expands
``u`` to second order in the turning angle; here the two integrals are evaluated by
8-point Gauss-Legendre quadrature over each burn of the stage list (exact to round-off for
these smooth integrands), which keeps the biases right through the large turns of an ignition
at 10 km.

*Gravity* (block 7): the velocity and position gained by gravity over the powered flight,
``v_grav``, ``r_grav``, from the free flight (a conic) of the fictitious state
``r_c1 = r - r_thrust / 10 - v_thrust T / 30``, ``v_c1 = v + 1.2 r_thrust / T - v_thrust / 10``
(Brand et al.'s, which puts the thrust's mean effect on the trajectory into the conic's
initial state): ``v_grav = v_c2 - v_c1``, ``r_grav = r_c2 - r_c1 - v_c1 T``.  The conic is
Kepler's problem in universal variables (:func:`_conic`, the Shuttle's conic state
extrapolation).

*Cut-off point and velocity* (block 8): the predicted cut-off position
``r_p = r + v T + r_grav + r_thrust`` projected on the target plane (xy, orbit normal -z) and
scaled to the target radius is the new ``r_d``; the target velocity there is
``v_d = tgt_v (cos fpa i_d + sin fpa i_r)``; then ``v_go = v_d - v - v_grav + v_bias``.

*Corrector* (block 2): between two solutions ``v_go`` is decremented by the velocity the
vehicle actually gained, ``dv = (v - v_prev) - (g(r) + g(r_prev)) dt / 2`` (thrust and drag:
gravity taken out by the trapezoid), and ``r_grav`` is scaled by ``(T / T_prev)^2``.  Drag
is not modelled by the predictor: its effect is in the velocity actually gained and in the
state, so each solution starts from where the drag left the vehicle and the corrections absorb
it.  Blocks 3-8 are iterated from the current state until ``T`` moves by less than
``rec.tol`` (at most ``rec.maxit`` times): the first solution starts from no previous
solution (``r_d`` above the current position, ``v_go = v_d - v - g T``, no biases).  The
iteration contracts linearly with one slow mode (successive changes of ``T`` in a ratio of
0.7-0.8): once two successive ratios agree, the whole iterate is extrapolated to that mode's
limit (Aitken's delta-squared; :func:`_aitken`).

*Near cut-off*: once the time to go is below ``rec.hold`` the run loop stops re-solving and
the last ``u(s)`` is flown open loop; the cut-off is the run loop's (minimum of the velocity
error located in the step).  A solution with ``T`` below :data:`RATE_HOLD_S` keeps the previous
``lambda_dot`` (the ``1 / (Q - S J / L) ~ 1 / T^3`` gain of the range to go would amplify
the last metres into large turns) and re-aims ``lambda`` at ``v_go`` only.

The solver never raises: a non-finite or non-converging iteration returns
``converged = False`` with its iteration count (status ``guidance_not_converged``).
"""
import math

import numpy as np

from .._jit import jit, jit_noalloc
from ..models.frames import target_state
from ..models.gravity import gravity
from ..params import PEG_DOWNRANGE_SHUTTLE, TGT_ELEMENTS
from .igm import _burn_segments, _integrals_x, _tgo_x

# layout of PEG's law state
PL_TS = 0  # time of the solution, s from ignition
PL_TGO = 1  # time to go at the solution, s
PL_TLAM = 2  # time (s from ignition) at which the direction is lambda
PL_LAM = 3  # lambda (3), unit
PL_LDOT = 6  # lambda_dot (3), 1/s
PL_VGO = 9  # velocity to go (3), m/s
PL_RD = 12  # desired cut-off position (3), m
PL_RBIAS = 15  # thrust-rotation position bias (3), m
PL_RGRAV = 18  # position gained by gravity (3), m
PL_VPREV = 21  # velocity at the solution (3), m/s
PL_GPREV = 24  # gravity at the solution's position (3), m/s^2
PL_GAM = 27  # range angle of r_d (klm Gamma), rad
PL_TAU = 28  # tau of the burning stage used by the solution, s
PL_CG = 29  # cos Gamma
PL_SG = 30  # sin Gamma
PL_TGRAV = 31  # time to go r_grav was computed for, s
PL_OK = 32  # 1 once a solution has been stored
NPEG = 33

RATE_HOLD_S = 2.0  # below this time to go a solution keeps the previous lambda_dot, s

# 8-point Gauss-Legendre nodes and weights on [-1, 1]
_GL_X = np.array([-0.9602898564975363, -0.7966664774136267, -0.5255324099163290, -0.1834346424956498,
                  0.1834346424956498, 0.5255324099163290, 0.7966664774136267, 0.9602898564975363])
_GL_W = np.array([0.1012285362903763, 0.2223810344533745, 0.3137066458778873, 0.3626837833783620,
                  0.3626837833783620, 0.3137066458778873, 0.2223810344533745, 0.1012285362903763])


@jit
def init_law(law):
    """Law state before the first solution: none stored (``PL_OK = 0``), Gamma 0."""
    law[PL_CG] = 1.0


@jit
def _direction(law, t):
    """Unit thrust vector (xyz) of the stored solution at ``t`` (s from ignition)."""
    tt = t - law[PL_TLAM]
    x = law[PL_LAM] + law[PL_LDOT] * tt
    y = law[PL_LAM + 1] + law[PL_LDOT + 1] * tt
    z = law[PL_LAM + 2] + law[PL_LDOT + 2] * tt
    w = 1.0 / math.sqrt(x * x + y * y + z * z)
    return x * w, y * w, z * w


@jit
def thrust_xyz(t, law):
    """Unit thrust vector (xyz) at ``t`` (s from ignition)."""
    return _direction(law, t)


@jit
def step_directions(t, h, law):
    """Unit thrust vectors (xyz) at ``t``, ``t + h/2``, ``t + h`` (one RK4 step)."""
    a, b, c = _direction(law, t)
    d, e, f = _direction(law, t + 0.5 * h)
    g, k, m = _direction(law, t + h)
    return a, b, c, d, e, f, g, k, m


@jit
def thrust_direction(t, law):
    """Unit thrust vector (xyz) at ``t`` and its pitch and yaw (rad) in the klm frame of ``r_d``.

    Pitch ``atan2(u_l, u_k)`` (from the local horizontal at the cut-off point, in the target
    plane), yaw ``atan2(u_m, sqrt(u_k^2 + u_l^2))`` (out of the plane), as the IGM tangent form
    reports them.
    """
    ux, uy, uz = _direction(law, t)
    c = law[PL_CG]
    s = law[PL_SG]
    uk = c * ux - s * uy
    ul = s * ux + c * uy
    return ux, uy, uz, math.atan2(ul, uk), math.atan2(uz, math.sqrt(uk * uk + ul * ul))


@jit
def time_to_go(t, law):
    """Time to go (s) at ``t``: the solution's, less the time since it."""
    return law[PL_TGO] - (t - law[PL_TS])


@jit
def law_outputs(law):
    """Gamma of ``r_d`` (rad), time to go at the last solution (s), tau it used (s)."""
    return law[PL_GAM], law[PL_TGO], law[PL_TAU]


@jit_noalloc
def _thrust_gains(T, seg, nseg, lx, ly, lz, dx, dy, dz, slam):
    """``v_thrust = int a u ds`` and ``r_thrust = int a u (T - s) ds`` over ``[0, T]``.

    ``u(s) = unit(lambda + lambda_dot (s - slam))``; 8-point Gauss-Legendre on each burn
    segment (rows of ``seg``: start, end, tau, vex, from now), coasts between them skipped.
    """
    vx = vy = vz = 0.0
    px = py = pz = 0.0
    for k in range(nseg):
        s0 = seg[k, 0]
        if s0 >= T:
            break
        s1 = seg[k, 1]
        if s1 > T:
            s1 = T
        tau = seg[k, 2]
        vex = seg[k, 3]
        hw = 0.5 * (s1 - s0)
        mid = 0.5 * (s1 + s0)
        for q in range(8):
            s = mid + hw * _GL_X[q]
            a = hw * _GL_W[q] * vex / (tau - (s - s0))
            tt = s - slam
            ux = lx + dx * tt
            uy = ly + dy * tt
            uz = lz + dz * tt
            w = a / math.sqrt(ux * ux + uy * uy + uz * uz)
            ux *= w
            uy *= w
            uz *= w
            vx += ux
            vy += uy
            vz += uz
            b = T - s
            px += ux * b
            py += uy * b
            pz += uz * b
    return vx, vy, vz, px, py, pz


@jit(inline="always")
def _stumpff(psi):
    """Stumpff functions ``c2(psi) = (1 - cos sqrt(psi)) / psi``, ``c3 = (sqrt(psi) - sin sqrt(psi)) / psi^1.5``
    (and their hyperbolic forms for ``psi < 0``); by their series for ``|psi| < 1`` (to ``psi^10``:
    the next term is below 1e-22; a guidance arc of 200 s has ``psi`` about 0.06).  Inlined into
    :func:`_conic`'s Newton loop (a call at every iteration of every PEG iteration)."""
    if abs(psi) < 1.0:
        # Horner's scheme on the series' coefficients (-1)^k / (2k + 2)!, (-1)^k / (2k + 3)!
        c2 = 0.5 + psi * (-0.041666666666666664 + psi * (0.001388888888888889 + psi * (-2.48015873015873e-05 + psi * (2.755731922398589e-07 + psi * (-2.08767569878681e-09 + psi * (1.1470745597729725e-11 + psi * (-4.779477332387385e-14 + psi * (1.5619206968586225e-16 + psi * (-4.110317623312165e-19 + psi * (8.896791392450574e-22))))))))))
        c3 = 0.16666666666666666 + psi * (-0.008333333333333333 + psi * (0.0001984126984126984 + psi * (-2.7557319223985893e-06 + psi * (2.505210838544172e-08 + psi * (-1.6059043836821613e-10 + psi * (7.647163731819816e-13 + psi * (-2.8114572543455206e-15 + psi * (8.22063524662433e-18 + psi * (-1.9572941063391263e-20 + psi * (3.868170170630684e-23))))))))))
        return c2, c3
    if psi > 0.0:
        sp = math.sqrt(psi)
        return (1.0 - math.cos(sp)) / psi, (sp - math.sin(sp)) / (psi * sp)
    sp = math.sqrt(-psi)
    return (math.cosh(sp) - 1.0) / (-psi), (math.sinh(sp) - sp) / (-psi * sp)


@jit
def _conic(mu, x, y, z, vx, vy, vz, T):
    """State after a free flight of ``T`` s under inverse-square gravity: Kepler's problem in
    universal variables (Battin 1987, Section 4.5; Vallado, *Fundamentals of Astrodynamics*,
    Algorithm 8), Newton's method on the universal anomaly ``chi`` from ``sqrt(mu) T / r0``,
    Lagrange's ``f``, ``g`` and their rates.  Valid for any conic (ellipse, parabola, hyperbola).
    """
    r0 = math.sqrt(x * x + y * y + z * z)
    sm = math.sqrt(mu)
    rv = (x * vx + y * vy + z * vz) / sm
    alpha = 2.0 / r0 - (vx * vx + vy * vy + vz * vz) / mu  # 1 / a
    chi = sm * T / r0
    rr = r0
    c2 = 0.5
    c3 = 1.0 / 6.0
    psi = 0.0
    for _ in range(30):
        psi = chi * chi * alpha
        c2, c3 = _stumpff(psi)
        ch2 = chi * chi
        rr = ch2 * c2 + rv * chi * (1.0 - psi * c3) + r0 * (1.0 - psi * c2)
        F = sm * T - (ch2 * chi * c3 + rv * ch2 * c2 + r0 * chi * (1.0 - psi * c3))
        d = F / rr
        chi += d
        if abs(d) <= 1e-13 * abs(chi):
            break
    psi = chi * chi * alpha
    c2, c3 = _stumpff(psi)
    ch2 = chi * chi
    rr = ch2 * c2 + rv * chi * (1.0 - psi * c3) + r0 * (1.0 - psi * c2)
    f = 1.0 - ch2 * c2 / r0
    g = T - ch2 * chi * c3 / sm
    fd = sm / (rr * r0) * chi * (psi * c3 - 1.0)
    gd = 1.0 - ch2 * c2 / rr
    return (f * x + g * vx, f * y + g * vy, f * z + g * vz,
            fd * x + gd * vx, fd * y + gd * vy, fd * z + gd * vz)


@jit
def _target_point(px, py, tgt_r, tgt_v, tgt_fpa):
    """``r_d`` (the point ``(px, py)`` of the target plane scaled to ``tgt_r``) and ``v_d`` there.

    The target plane is xy with the orbit normal ``-z``; the downrange direction at ``r_d`` is
    ``i_d = -z x i_r = (i_r,y, -i_r,x, 0)``.  Returns ``rdx, rdy, vdx, vdy, idx, idy``.
    """
    n = math.sqrt(px * px + py * py)
    ex = px / n
    ey = py / n
    c = tgt_v * math.cos(tgt_fpa)
    s = tgt_v * math.sin(tgt_fpa)
    return tgt_r * ex, tgt_r * ey, c * ey + s * ex, -c * ex + s * ey, ey, -ex


@jit(inline="always")
def _target_any(tgt, mu, tgt_r, tgt_v, tgt_fpa, px, py, pz):
    """``r_d`` (m) and ``v_d`` (m/s) at the predicted cut-off point ``p`` (m): the circular target of
    the xy plane (:func:`_target_point`, ``r_d`` with no z) or, for an orbit by its elements
    (``tgt[0] == TGT_ELEMENTS``), the point of the target orbit on the radius through ``p``
    (:func:`core.models.frames.target_state`: its plane's normal ``tgt[3:6]``, periapsis
    ``tgt[6:9]``).  Returns ``rdx, rdy, rdz, vdx, vdy, vdz``."""
    if tgt[0] == TGT_ELEMENTS:
        ts = target_state(tgt[1], tgt[2], tgt[3], tgt[4], tgt[5], tgt[6], tgt[7], tgt[8], tgt[9] != 0.0, tgt[10],
                          mu, px, py, pz)
        return ts[0], ts[1], ts[2], ts[3], ts[4], ts[5]
    rdx, rdy, vdx, vdy, _, _ = _target_point(px, py, tgt_r, tgt_v, tgt_fpa)
    return rdx, rdy, 0.0, vdx, vdy, 0.0


@jit(inline="always")
def _downrange(tgt, rdx, rdy, rdz):
    """The unit downrange direction at ``r_d``: ``-z x i_r`` in the xy plane (circular target), or
    ``h x i_r`` with the target plane's normal ``h`` (elements)."""
    if tgt[0] == TGT_ELEMENTS:
        nr = math.sqrt(rdx * rdx + rdy * rdy + rdz * rdz)
        ix = rdx / nr
        iy = rdy / nr
        iz = rdz / nr
        return tgt[4] * iz - tgt[5] * iy, tgt[5] * ix - tgt[3] * iz, tgt[3] * iy - tgt[4] * ix
    nr = math.sqrt(rdx * rdx + rdy * rdy)
    return rdy / nr, -rdx / nr, 0.0


@jit(inline="always")
def _warm_iterate(law, t, vx, vy, vz, gx, gy, gz):
    """The iterate carried from the previous solution ``law`` to ``t`` (block 2, the corrector).

    ``v_go`` less the velocity gained by thrust and drag since the solution,
    ``(v - v_prev) - (g + g_prev) dt / 2`` (m/s; ``g`` the gravity at the current position,
    m/s^2), the stored ``r_d``, ``r_bias``, ``r_grav`` (m) and the time to go ``T_prev - dt`` (s).
    Returns ``v_go (3), r_d (3), r_bias (3), r_grav (3)``, the time to go ``r_grav`` is for (s)
    and the time to go (s).
    """
    dt = t - law[PL_TS]
    hdt = 0.5 * dt
    vgx = law[PL_VGO] - (vx - law[PL_VPREV] - hdt * (gx + law[PL_GPREV]))
    vgy = law[PL_VGO + 1] - (vy - law[PL_VPREV + 1] - hdt * (gy + law[PL_GPREV + 1]))
    vgz = law[PL_VGO + 2] - (vz - law[PL_VPREV + 2] - hdt * (gz + law[PL_GPREV + 2]))
    return (vgx, vgy, vgz, law[PL_RD], law[PL_RD + 1], law[PL_RD + 2],
            law[PL_RBIAS], law[PL_RBIAS + 1], law[PL_RBIAS + 2],
            law[PL_RGRAV], law[PL_RGRAV + 1], law[PL_RGRAV + 2], law[PL_TGRAV], law[PL_TGO] - dt)


@jit(inline="always")
def _cold_iterate(rx, ry, rz, vx, vy, vz, gx, gy, gz, tgt, mu, tgt_r, tgt_v, tgt_fpa, seg, nseg):
    """The first iterate without a previous solution: ``r_d`` above the current position
    (:func:`_target_any`), the time to go ``T`` from ``L(T) = |v_d - v|`` (s),
    ``v_go = v_d - v - g T`` (m/s), no biases, ``r_grav = g T^2 / 2`` (m), with ``g`` the gravity
    at the current position (m/s^2).  Returns what :func:`_warm_iterate` returns; ``T`` is
    not positive or not finite when the stage list cannot give the velocity.
    """
    rdx, rdy, rdz, vdx, vdy, vdz = _target_any(tgt, mu, tgt_r, tgt_v, tgt_fpa, rx, ry, rz)
    dx = vdx - vx
    dy = vdy - vy
    dz = vdz - vz
    T, _ = _tgo_x(math.sqrt(dx * dx + dy * dy + dz * dz), seg, nseg)
    return (dx - gx * T, dy - gy * T, dz - gz * T, rdx, rdy, rdz, 0.0, 0.0, 0.0,
            0.5 * gx * T * T, 0.5 * gy * T * T, 0.5 * gz * T * T, T, T)


@jit(inline="always")
def _range_to_go(rx, ry, rz, vx, vy, vz, rdx, rdy, rdz, rgx, rgy, rgz, rbx, rby, rbz,
                 lx, ly, lz, T, S, Q, slam, shuttle, tgt):
    """Range to go ``r_go`` (m) and the steering rate ``lambda_dot`` (1/s) of block 5.

    ``r_go = r_d - (r + v T + r_grav) + r_bias`` with its downrange component (along
    ``i_d = (i_r,y, -i_r,x, 0)`` at ``r_d``, :func:`_downrange`) replaced: ``S lambda . i_d`` (transversality,
    ``lambda_dot . i_d = 0``) or, ``shuttle``, the one that makes ``lambda . r_go = S``
    (``lambda . lambda_dot = 0``; Jaggers 1977); then
    ``lambda_dot = (r_go - S lambda) / (Q - S J / L)`` (``slam = J / L``, s).  Returns
    ``r_go (3), lambda_dot (3)`` and False when ``lambda`` is (nearly) orthogonal to the
    downrange direction (``|lambda . i_d| <= 1e-6``: the values are then meaningless).
    """
    gox = rdx - (rx + vx * T + rgx) + rbx
    goy = rdy - (ry + vy * T + rgy) + rby
    goz = rdz - (rz + vz * T + rgz) + rbz
    if tgt[0] == TGT_ELEMENTS:
        idx, idy, idz = _downrange(tgt, rdx, rdy, rdz)
        ld = lx * idx + ly * idy + lz * idz
        c = gox * idx + goy * idy + goz * idz
        gox -= c * idx
        goy -= c * idy
        goz -= c * idz
        rz_ = (S - (lx * gox + ly * goy + lz * goz)) / ld if shuttle else S * ld
        gox += rz_ * idx
        goy += rz_ * idy
        goz += rz_ * idz
        D = Q - S * slam
        return gox, goy, goz, (gox - S * lx) / D, (goy - S * ly) / D, (goz - S * lz) / D, abs(ld) > 1e-6
    nr = math.sqrt(rdx * rdx + rdy * rdy)
    idx = rdy / nr
    idy = -rdx / nr
    ld = lx * idx + ly * idy
    c = gox * idx + goy * idy
    gox -= c * idx
    goy -= c * idy
    if shuttle:
        rz_ = (S - (lx * gox + ly * goy + lz * goz)) / ld
    else:
        rz_ = S * ld
    gox += rz_ * idx
    goy += rz_ * idy
    D = Q - S * slam
    return gox, goy, goz, (gox - S * lx) / D, (goy - S * ly) / D, (goz - S * lz) / D, abs(ld) > 1e-6


@jit(inline="always")
def _gravity_gains(mu, rx, ry, rz, vx, vy, vz, vtx, vty, vtz, ptx, pty, ptz, T):
    """``v_grav`` (m/s) and ``r_grav`` (m) over the time to go ``T`` (s), block 7.

    The conic (:func:`_conic`) of the fictitious state ``r_c1 = r - r_thrust / 10 - v_thrust T / 30``,
    ``v_c1 = v + 1.2 r_thrust / T - v_thrust / 10`` (Brand et al.):
    ``v_grav = v_c2 - v_c1``, ``r_grav = r_c2 - r_c1 - v_c1 T``.
    """
    c1x = rx - 0.1 * ptx - vtx * T / 30.0
    c1y = ry - 0.1 * pty - vty * T / 30.0
    c1z = rz - 0.1 * ptz - vtz * T / 30.0
    w1x = vx + 1.2 * ptx / T - 0.1 * vtx
    w1y = vy + 1.2 * pty / T - 0.1 * vty
    w1z = vz + 1.2 * ptz / T - 0.1 * vtz
    c2x, c2y, c2z, w2x, w2y, w2z = _conic(mu, c1x, c1y, c1z, w1x, w1y, w1z, T)
    return (w2x - w1x, w2y - w1y, w2z - w1z,
            c2x - c1x - w1x * T, c2y - c1y - w1y * T, c2z - c1z - w1z * T)


@jit(inline="always")
def _aitken(c, x, y, z, qx, qy, qz):
    """``X + c (X - X_prev)`` of a 3-vector of :func:`peg_solve`'s iterate, ``c = rho / (1 - rho)``.

    The iteration contracts linearly, its slowest mode dominating (the ratio ``rho`` of
    successive changes of ``T`` settles at 0.7-0.8 on the thesis's cases): once two successive
    ratios agree (within 0.03, ``0 < rho < 0.95``), the whole iterate jumps to the limit of
    that mode (Aitken's delta-squared) and the ratios are counted again.
    """
    x += c * (x - qx)
    y += c * (y - qy)
    z += c * (z - qz)
    return x, y, z


@jit(inline="always")
def _aitken_target(c, rdx, rdy, rdz, qdx, qdy, qdz, tgt, mu, tgt_r, tgt_v, tgt_fpa):
    """:func:`_aitken` of ``r_d`` (m), put back on the target: scaled to the target radius ``tgt_r``
    in the xy plane (circular target), or onto the target orbit (:func:`_target_any`)."""
    if tgt[0] == TGT_ELEMENTS:
        rdx, rdy, rdz = _aitken(c, rdx, rdy, rdz, qdx, qdy, qdz)
        rdx, rdy, rdz, _, _, _ = _target_any(tgt, mu, tgt_r, tgt_v, tgt_fpa, rdx, rdy, rdz)
        return rdx, rdy, rdz
    rdx += c * (rdx - qdx)
    rdy += c * (rdy - qdy)
    f = tgt_r / math.sqrt(rdx * rdx + rdy * rdy)
    rdx *= f
    rdy *= f
    return rdx, rdy, rdz


@jit(inline="always")
def _put3(a, k, x, y, z):
    """``a[k:k + 3] = (x, y, z)`` without a slice (nothing allocated)."""
    a[k] = x
    a[k + 1] = y
    a[k + 2] = z


@jit(inline="always")
def _store(law_try, t, T, slam, lx, ly, lz, ldx, ldy, ldz, vgx, vgy, vgz, rdx, rdy, rdz,
           rbx, rby, rbz, rgx, rgy, rgz, vx, vy, vz, gx, gy, gz, tau):
    """Write a solution into the law state (:data:`NPEG`): its time and time to go (s), the
    time of ``lambda`` (``t + J / L``, s), ``lambda``, ``lambda_dot`` (1/s), ``v_go`` (m/s),
    ``r_d``, ``r_bias``, ``r_grav`` (m), the velocity (m/s) and gravity (m/s^2) at the solution
    (for the next corrector), Gamma of ``r_d`` with its cos/sin, ``tau`` (s) and ``PL_OK = 1``."""
    law_try[PL_TS] = t
    law_try[PL_TGO] = T
    law_try[PL_TLAM] = t + slam
    _put3(law_try, PL_LAM, lx, ly, lz)
    _put3(law_try, PL_LDOT, ldx, ldy, ldz)
    _put3(law_try, PL_VGO, vgx, vgy, vgz)
    _put3(law_try, PL_RD, rdx, rdy, rdz)
    _put3(law_try, PL_RBIAS, rbx, rby, rbz)
    _put3(law_try, PL_RGRAV, rgx, rgy, rgz)
    _put3(law_try, PL_VPREV, vx, vy, vz)
    _put3(law_try, PL_GPREV, gx, gy, gz)
    gam = math.atan2(rdx, rdy)
    law_try[PL_GAM] = gam
    law_try[PL_CG] = math.cos(gam)
    law_try[PL_SG] = math.sin(gam)
    law_try[PL_TAU] = tau
    law_try[PL_TGRAV] = T
    law_try[PL_OK] = 1.0


@jit_noalloc
def peg_solve(t, r, v, m0, ph, nph, jett_at_end, mu, tgt_r, tgt_v, tgt_fpa, maxit, tol,
              seg, law, law_try, tau_now, warm, shuttle, tgt):
    """One UPFG solution from the state ``(r, v)`` at ``t``; the new law state in ``law_try``.

    Blocks 2-8 of the module docstring: the iterate from the previous solution
    (:func:`_warm_iterate`) or from none (:func:`_cold_iterate`); then, until ``T`` moves by less
    than ``tol``, the time to go and thrust integrals, the steering (:func:`_range_to_go`), the
    thrust-rotation biases (:func:`_thrust_gains`), gravity (:func:`_gravity_gains`), the new
    ``r_d`` and ``v_go`` (:func:`_target_point`), with Aitken's extrapolation (:func:`_aitken`).

    Parameters
    ----------
    t : float
        Time from ignition, s.
    r, v : ndarray (3,)
        Position (m) and velocity (m/s) the guidance knows, xyz.
    m0 : float
        The guidance's mass at ignition, kg.
    ph, nph, jett_at_end : ndarray, int, ndarray
        The guidance's stage sequence (:func:`core.models.propulsion.stage_phases` of the ``g_*``
        fields) and the jettison mass at the end of each phase, kg.
    mu : float
        Gravitational parameter, m^3/s^2.
    tgt_r, tgt_v, tgt_fpa : float
        Target radius (m), speed (m/s) and flight-path angle (rad), in the xy plane.
    maxit : int
        Iteration limit.
    tol : float
        Convergence tolerance on the time to go, s.
    seg : ndarray (>= 2 MAX_STAGES + 1, >= 7)
        Work array (burn segments).
    law, law_try : ndarray (NPEG,)
        The previous solution (read if ``warm``) and where the new one goes (a copy of ``law``,
        overwritten by the solution when the iteration converges or reaches ``maxit``).
    tau_now : float
        ``m / mdot`` (s) of the burning stage from the sensed acceleration, or nan (the mass
        model's).
    warm : bool
        Start from the previous solution ``law`` (module docstring, corrector).
    shuttle : bool
        Use the free downrange position as the Shuttle does (``lambda . lambda_dot = 0``) instead
        of the transversality condition (``lambda_dot`` without a downrange component).
    tgt : tuple of 11 floats
        ``(kind, a, e, h (3), p (3), argp_free, nu)``: with ``kind == TGT_ELEMENTS`` the target is
        the orbit of these elements (:func:`core.models.frames.target_state`) and ``tgt_r``,
        ``tgt_v``, ``tgt_fpa`` are not used; else the circular target of the xy plane.

    Returns
    -------
    converged : bool
    iterations : int
        Never raises: a non-finite iteration returns ``(False, its number)``.
    """
    for k in range(NPEG):
        law_try[k] = law[k]
    nseg = _burn_segments(t, m0, ph, nph, jett_at_end, seg, tau_now)
    if nseg == 0:
        return False, 0
    rx = r[0]
    ry = r[1]
    rz = r[2]
    vx = v[0]
    vy = v[1]
    vz = v[2]
    gx, gy, gz = gravity(rx, ry, rz, mu)
    warm = warm and law[PL_OK] == 1.0
    if warm:
        (vgx, vgy, vgz, rdx, rdy, rdz, rbx, rby, rbz, rgx, rgy, rgz,
         tgrav, T) = _warm_iterate(law, t, vx, vy, vz, gx, gy, gz)
    else:
        (vgx, vgy, vgz, rdx, rdy, rdz, rbx, rby, rbz, rgx, rgy, rgz,
         tgrav, T) = _cold_iterate(rx, ry, rz, vx, vy, vz, gx, gy, gz, tgt, mu, tgt_r, tgt_v, tgt_fpa, seg, nseg)
        if not (T > 0.0 and math.isfinite(T)):
            return False, 0
    keep_rate = warm and T < RATE_HOLD_S
    ldx = law[PL_LDOT]
    ldy = law[PL_LDOT + 1]
    ldz = law[PL_LDOT + 2]
    dprev = math.nan  # change of T in the previous iteration, s
    rprev = math.nan  # ratio of the last two changes
    for it in range(1, maxit + 1):
        # the iterate at the start of this iteration (for the extrapolation below)
        qgx, qgy, qgz = vgx, vgy, vgz
        qbx, qby, qbz = rbx, rby, rbz
        qrx, qry, qrz = rgx, rgy, rgz
        qdx, qdy, qdz = rdx, rdy, rdz
        # block 3: time to go from |v_go| over the stage list
        vgo = math.sqrt(vgx * vgx + vgy * vgy + vgz * vgz)
        Tn, xlog = _tgo_x(vgo, seg, nseg)
        if not (Tn > 0.0 and math.isfinite(Tn)):
            return False, it
        # block 4: thrust integrals
        L, J, S, Q = _integrals_x(Tn, seg, nseg, xlog)
        # block 5: steering
        lx = vgx / vgo
        ly = vgy / vgo
        lz = vgz / vgo
        if tgrav > 0.0:
            f = (Tn / tgrav) ** 2
            rgx *= f
            rgy *= f
            rgz *= f
        tgrav = Tn
        slam = J / L
        if not keep_rate:
            gox, goy, goz, ldx, ldy, ldz, aims = _range_to_go(rx, ry, rz, vx, vy, vz, rdx, rdy, rdz, rgx, rgy,
                                                              rgz, rbx, rby, rbz, lx, ly, lz, Tn, S, Q, slam,
                                                              shuttle, tgt)
            if not aims:
                return False, it
        vtx, vty, vtz, ptx, pty, ptz = _thrust_gains(Tn, seg, nseg, lx, ly, lz, ldx, ldy, ldz, slam)
        vbx = vgx - vtx
        vby = vgy - vty
        vbz = vgz - vtz
        if not keep_rate:
            rbx = gox - ptx
            rby = goy - pty
            rbz = goz - ptz
        # block 7: gravity from the conic of the fictitious state
        vrx, vry, vrz, rgx, rgy, rgz = _gravity_gains(mu, rx, ry, rz, vx, vy, vz, vtx, vty, vtz, ptx, pty, ptz, Tn)
        # block 8: predicted cut-off point, r_d in the target plane, v_d, the new v_go
        rdx, rdy, rdz, vdx, vdy, vdz = _target_any(tgt, mu, tgt_r, tgt_v, tgt_fpa, rx + vx * Tn + rgx + ptx,
                                                   ry + vy * Tn + rgy + pty, rz + vz * Tn + rgz + ptz)
        vgx = vdx - vx - vrx + vbx
        vgy = vdy - vy - vry + vby
        vgz = vdz - vz - vrz + vbz
        dT = Tn - T
        ok = abs(dT) < tol
        T = Tn
        if not math.isfinite(vgx + vgy + vgz + ldx + ldy + ldz + rgx + rgy + rgz):
            return False, it
        if ok or it == maxit:
            _store(law_try, t, T, slam, lx, ly, lz, ldx, ldy, ldz, vgx, vgy, vgz, rdx, rdy, rdz, rbx, rby, rbz,
                   rgx, rgy, rgz, vx, vy, vz, gx, gy, gz, seg[0, 2] if seg[0, 0] <= 0.0 else math.nan)
            return ok, it
        # two successive ratios of the changes of T agree: jump to the limit of the slowest mode
        rho = dT / dprev
        if abs(rho - rprev) < 0.03 and 0.0 < rho < 0.95:
            c = rho / (1.0 - rho)
            vgx, vgy, vgz = _aitken(c, vgx, vgy, vgz, qgx, qgy, qgz)
            rbx, rby, rbz = _aitken(c, rbx, rby, rbz, qbx, qby, qbz)
            rgx, rgy, rgz = _aitken(c, rgx, rgy, rgz, qrx, qry, qrz)
            rdx, rdy, rdz = _aitken_target(c, rdx, rdy, rdz, qdx, qdy, qdz, tgt, mu, tgt_r, tgt_v, tgt_fpa)
            T += c * dT
            tgrav = T
            dprev = math.nan
            rprev = math.nan
        else:
            rprev = rho
            dprev = dT
    return False, maxit


@jit(inline="always")
def solve(rec, t, s, gph, gnph, gjett, tau_now, nupd, law, law_try, work):
    """One guidance cycle: :func:`peg_solve` from the state ``s`` the guidance knows, warm-started
    from the previous solution ``law`` after the first cycle (``nupd > 0``)."""
    tgt = (float(rec.tgt_kind), rec.tgt_a, rec.tgt_e, rec.tgt_h[0], rec.tgt_h[1], rec.tgt_h[2],
           rec.tgt_p[0], rec.tgt_p[1], rec.tgt_p[2], float(rec.tgt_argp_free), rec.tgt_nu)
    return peg_solve(t, s[0:3], s[3:6], rec.g_m0, gph, gnph, gjett, rec.mu, rec.tgt_r, rec.tgt_v,
                     rec.tgt_fpa, rec.maxit, rec.tol, work, law, law_try, tau_now, nupd > 0,
                     rec.peg_downrange == PEG_DOWNRANGE_SHUTTLE, tgt)
