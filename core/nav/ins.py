"""Inertial navigation errors: the INS whose estimate the guidance flies on.

The vehicle is a point mass, so the inertial navigation system is modelled by
its errors (navigation notes; Titterton & Weston, *Strapdown Inertial
Navigation Technology*, 2nd ed. 2004, ch. 12; Groves, *Principles of GNSS,
Inertial, and Multisensor Integrated Navigation Systems*, 2nd ed. 2013,
ch. 4-5).  Every vector is resolved on the inertial ``xyz`` axes of the
simulation; the IMU's errors are given on the same axes (a platform-like
unit: the axes do not turn with the vehicle's pitch).

* **Attitude error** ``phi`` (rad), the small rotation from the true to the
  navigated frame, measured from the release (``tau = t - t_release``)::

      phi(tau) = phi0 + b_g tau + N_a W_a(tau)

  ``phi0``: the alignment error at release (transfer alignment under the
  carrier: tilt about the horizontal ``x``, ``z`` axes, heading about the
  vertical ``y``); ``b_g`` the gyro bias (rad/s); ``N_a`` the angle random walk
  (rad/sqrt(s)) and ``W_a`` a standard Wiener process per axis.
* **Convention**: ``x_nav = R(phi)^T x_true ~ (I - [phi x]) x_true``, with
  ``R(phi)`` the exact rotation of the vector ``phi`` (Rodrigues; :func:`rotation`).
* **Thrust pointing**: the vehicle steers the thrust along the command in its
  navigated frame, so ``u_true = R(phi) u_cmd ~ (I + [phi x]) u_cmd``.
* **Sensed specific force** in the navigated frame::

      f_nav = R(phi)^T A f_true + b_a (+ velocity random walk)
      A = I + diag(k_a) + M

  ``f_true`` = (thrust + drag) / m, what an accelerometer feels; ``k_a`` the
  per-axis scale-factor errors, ``M`` the misalignment (off-diagonal, rad),
  ``b_a`` the bias (m/s^2).  The exact rotation makes ``R^T R = I``: with a
  tilt alone and perfect sensors ``f_nav`` is the commanded thrust (exactly
  at a step's midpoint, to 2e-7 of it at the step's ends: :func:`point_step`),
  and the guidance believes it is on target while the true velocity is off
  by about ``phi x dV_sensed``.
* **Navigated state**: integrated from the hand-over state
  ``r0 + dr0, v0 + dv0`` with the INS's own inverse-square gravity,
  ``dr_nav/dt = v_nav``, ``dv_nav/dt = f_nav + g_ins(r_nav)``, in the same
  RK4 step as the truth (:func:`core.dynamics._rk4_ins`: carried as its
  difference from the truth, with the attitude's rotation and error matrix
  of the noise-node interval of the step's midpoint, held over each interval
  at their exact values at its midpoint (:func:`node_matrices`), the pointing
  error of the step's midpoint held over the step (:func:`point_step`), and
  the INS's gravity to first order about the truth's; the run loop,
  :func:`core.flight.loop.fly`).

Noise processes: ``W_a`` and the accelerometer's white noise (velocity random
walk ``N_v`` m/s/sqrt(s): ``delta v = N_v W_v``) are Wiener processes sampled at
nodes every :data:`NOISE_DT` seconds from the release and linearly
interpolated between them (a node's value has exactly the variance ``N^2 tau``;
between nodes the interpolation drops the Brownian bridge, at most
``N^2 NOISE_DT / 4``).  Inside an interval between two nodes the
interpolated velocity walk grows at a constant rate: a constant specific-force
error added to the accelerometer bias, integrated exactly by the RK4 step
(:func:`vrw_slope`); a step across a node adds the walk's increments in closed
form instead (:func:`vrw_step` with :func:`vrw_terms`: ``+ N_v (W_v(t1) -
W_v(t0))`` on the velocity and the sensed-velocity counter, ``+ N_v
int_t0^t1 (W_v - W_v(t0))`` on the position, exact for the interpolated ``W_v``).
Either way it is inside the step, whatever takes it (a plain step, one split at
a kink, Brent's cut-off).  The nodes are generated as the flight
goes (:func:`fill_to`, called by the run loop before a step that needs new
ones) and read without a branch; every node also holds, for the interval
from it to the next, the attitude's rotation ``R(phi)`` and error matrix
``R^T A - I`` at the interval's midpoint (with noise or without), which the
steps in the interval read instead of computing them.  Every draw comes from the run's seed through the counter-based generator
(:mod:`core.models.rng`): the constant errors at fixed counters per component
(Box-Muller, :func:`constant_errors`), each noise node's six normals from the
node's own stream (ziggurat, :func:`core.models.rng.zig_next`: no logarithm or
trigonometry in almost every draw), so a run replays bit-identically and one
component's draw does not depend on the others' sigmas.

Not modelled: gyro scale factor and g-sensitivity (their product with the
~1 rad of steering over the ascent is a few 1e-4 rad for a tactical unit: add
it to the tilt sigma), the Earth's rotation in the INS mechanisation (the
simulation frame is inertial), and errors of the INS's gravity model beyond its
own ``mu``.
"""
import math

import numpy as np

from .._jit import jit, jit_noalloc
from ..params import NAV_NFIX, NAV_NSIG
from ..models.rng import normal_pair, stream_base, zig_next

#: spacing of the noise processes' nodes, s (from the release): the guidance's cycle (2 s for flight IGM);
#: the walks' content above 0.25 Hz is left out (their values at the nodes are exact)
NOISE_DT = 2.0
#: counters of the run's constant draws (Box-Muller pairs: uniform counters 2^40 .. 2^40 + 23) and of the
#: noise nodes' streams (node ``j``: ``NOISE_COUNTER + j``; :func:`core.models.rng.stream_base`), disjoint from
#: each other and from the accelerometer model's (core.nav.accelerometer: below 2^36)
CONST_COUNTER = 1 << 39
NOISE_COUNTER = 3 << 40
DRAW_ALL = (1 << 10) - 1  # the nav_draw mask that draws every source

# ---- layout of the per-run INS parameter array (``ins``, float64, :data:`NI` entries) -----------
I_ON = 0  # 1.0: an INS (the guidance flies on the navigated state); 0.0: perfect navigation
I_PHI0 = 1  # 3: alignment error at release, rotation vector true -> navigated, rad
I_BG = 4  # 3: gyro bias (drift rate of phi), rad/s
I_BA = 7  # 3: accelerometer bias, m/s^2
I_A = 10  # 9: accelerometer matrix A = I + diag(k_a) + M, row-major
I_ARW = 19  # angle random walk, rad/sqrt(s)
I_VRW = 20  # velocity random walk, m/s/sqrt(s)
I_MU = 21  # the INS's gravitational parameter, m^3/s^2
I_DR0 = 22  # 3: hand-over position error, m
I_DV0 = 25  # 3: hand-over velocity error, m/s
I_T0 = 28  # release time, s from ignition (-drop)
I_NFILL = 29  # noise nodes generated so far
I_NMAX = 30  # capacity of the node array
I_NOISE = 31  # 1.0 if either random walk is non-zero
I_MUR = 32  # mu_ins / mu - 1 (the INS's gravity against the truth's)
NI = 33

# ---- layout of the noise node array (``W``, shape (nodes, NW)) ------------------------------------
W_A = 0  # 3: N_a W_a at the node, rad
W_V = 3  # 3: N_v W_v at the node, m/s
W_I = 6  # 3: N_v int_0^tau W_v, m
W_R = 9  # 9: R(phi) at the midpoint of the interval from this node to the next (row-major, :func:`rotation`)
W_D = 18  # 9: D = R^T A - I at the same midpoint (row-major): the sensed force's error matrix
W_S = 27  # 3: N_v (W_v(next node) - W_v(this node)) / NOISE_DT, m/s^2: the walk's slope in the interval
NW = 30

# ---- the record's navigation fields -------------------------------------------------------------
#: ``nav_sigma`` (1-sigma, SI): what each entry scales; also the bit of each source in the ``nav_draw`` mask
SIG_TILT, SIG_HEADING, SIG_GYRO, SIG_ARW, SIG_ACC_BIAS, SIG_ACC_SCALE, SIG_ACC_MIS, SIG_VRW, SIG_DR0, SIG_DV0 = range(10)
NSIG = NAV_NSIG
#: ``nav_fixed`` (SI): phi0 (3), b_g (3), b_a (3), k_a (3), M off-diagonals xy, xz, yx, yz, zx, zy (6), dr0 (3), dv0 (3)
FX_PHI0, FX_BG, FX_BA, FX_KA, FX_MIS, FX_DR0, FX_DV0 = 0, 3, 6, 9, 12, 18, 21
NFIX = NAV_NFIX
#: (row, column) of A for each misalignment entry, in the order of ``nav_fixed[FX_MIS:FX_MIS + 6]``
MIS_IJ = ((0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1))
#: the sigma of each of the 24 constant components (index into ``nav_sigma``), in ``nav_fixed`` order
COMP_SIGMA = (SIG_TILT, SIG_HEADING, SIG_TILT, SIG_GYRO, SIG_GYRO, SIG_GYRO, SIG_ACC_BIAS, SIG_ACC_BIAS,
              SIG_ACC_BIAS, SIG_ACC_SCALE, SIG_ACC_SCALE, SIG_ACC_SCALE, SIG_ACC_MIS, SIG_ACC_MIS, SIG_ACC_MIS,
              SIG_ACC_MIS, SIG_ACC_MIS, SIG_ACC_MIS, SIG_DR0, SIG_DR0, SIG_DR0, SIG_DV0, SIG_DV0, SIG_DV0)
_COMP_SIGMA = np.array(COMP_SIGMA, dtype=np.int64)


@jit
def constant_errors(fixed, sigma, draw, seed, out):
    """The run's constant INS errors into ``out`` (:data:`NFIX` entries, ``nav_fixed`` order).

    ``out[j] = fixed[j] + sigma[COMP_SIGMA[j]] n_j`` with ``n_j`` the standard
    normal at counter ``CONST_COUNTER + j // 2`` of the run's seed (the two
    outputs of one Box-Muller pair serve components ``2p`` and ``2p + 1``), for
    the components whose source is drawn: bit ``COMP_SIGMA[j]`` of the mask
    ``draw`` (bit ``k`` draws the errors scaled by ``sigma[k]``; 0: the fixed
    values alone).  A component's draw does not depend on which others are drawn.
    """
    for j in range(NFIX):
        out[j] = fixed[j]
    if draw == 0:
        return
    for p in range(NFIX // 2):
        k0 = _COMP_SIGMA[2 * p]
        k1 = _COMP_SIGMA[2 * p + 1]
        d0 = (draw >> k0) & 1 != 0 and sigma[k0] != 0.0
        d1 = (draw >> k1) & 1 != 0 and sigma[k1] != 0.0
        if d0 or d1:
            n0, n1 = normal_pair(seed, CONST_COUNTER + p)
            if d0:
                out[2 * p] += sigma[k0] * n0
            if d1:
                out[2 * p + 1] += sigma[k1] * n1


@jit
def ins_setup(rec, ins):
    """Fill ``ins`` (:data:`NI`) from a run record; return the noise node array ``W``.

    Perfect navigation (``rec.nav_on == 0``) leaves ``ins[I_ON] = 0`` and does
    nothing else.
    """
    ins[:] = 0.0
    if rec.nav_on == 0:
        return np.zeros((1, NW))
    c = np.empty(NFIX)
    constant_errors(rec.nav_fixed, rec.nav_sigma, rec.nav_draw, rec.seed, c)
    ins[I_ON] = 1.0
    for j in range(3):
        ins[I_PHI0 + j] = c[FX_PHI0 + j]
        ins[I_BG + j] = c[FX_BG + j]
        ins[I_BA + j] = c[FX_BA + j]
        ins[I_DR0 + j] = c[FX_DR0 + j]
        ins[I_DV0 + j] = c[FX_DV0 + j]
        ins[I_A + 4 * j] = 1.0 + c[FX_KA + j]
    for q in range(6):
        i, j = MIS_IJ[q]
        ins[I_A + 3 * i + j] = c[FX_MIS + q]
    ins[I_ARW] = rec.nav_sigma[SIG_ARW] if (rec.nav_draw >> SIG_ARW) & 1 != 0 else 0.0
    ins[I_VRW] = rec.nav_sigma[SIG_VRW] if (rec.nav_draw >> SIG_VRW) & 1 != 0 else 0.0
    ins[I_MU] = rec.nav_mu
    ins[I_MUR] = rec.nav_mu / rec.mu - 1.0
    ins[I_T0] = -rec.drop
    noisy = ins[I_ARW] != 0.0 or ins[I_VRW] != 0.0
    ins[I_NOISE] = 1.0 if noisy else 0.0
    # a node every NOISE_DT from the release over the whole flight, noise or not: each holds the
    # walks and the attitude's rotation and error matrices of its interval, which the steps read (:func:`node_matrices`)
    n = int(math.ceil((rec.tmax + rec.drop) / NOISE_DT)) + 3
    W = np.empty((n, NW))  # a row is written when its node is generated (fill_to), and read only then
    for c in range(W_R):
        W[0, c] = 0.0
    ins[I_NFILL] = 1.0
    ins[I_NMAX] = n
    return W


@jit(inline="always")
def _node_matrices(ins, W, j):
    """The attitude's matrices of the interval that ends at node ``j`` (``j > 0``, its walks filled), into
    row ``j - 1``, with the velocity walk's slope over that interval.

    ``R = rotation(phi_m)`` with ``phi_m`` the attitude error at the interval's midpoint
    (:func:`attitude_error` there: ``phi0 + b_g tau_m + N_a W_a(tau_m)``, the angle walk's value the mean of
    its two nodes'), ``D = R^T A - I``; a step reads them from one row (:func:`node_matrices`).
    """
    tau = (j - 0.5) * NOISE_DT
    R = rotation(ins[I_PHI0] + ins[I_BG] * tau + 0.5 * (W[j - 1, W_A] + W[j, W_A]),
                 ins[I_PHI0 + 1] + ins[I_BG + 1] * tau + 0.5 * (W[j - 1, W_A + 1] + W[j, W_A + 1]),
                 ins[I_PHI0 + 2] + ins[I_BG + 2] * tau + 0.5 * (W[j - 1, W_A + 2] + W[j, W_A + 2]))
    k = j - 1
    for a in range(3):
        for b in range(3):
            W[k, W_R + 3 * a + b] = R[3 * a + b]
            W[k, W_D + 3 * a + b] = (R[a] * ins[I_A + b] + R[3 + a] * ins[I_A + 3 + b] + R[6 + a] * ins[I_A + 6 + b]
                                     - (1.0 if a == b else 0.0))
    for c in range(3):
        W[k, W_S + c] = (W[j, W_V + c] - W[k, W_V + c]) * (1.0 / NOISE_DT)


@jit_noalloc
def fill_to(ins, W, seed, t):
    """Generate the nodes the look-ups up to time ``t`` (s from ignition) need; return the time
    (s from ignition) up to which the nodes are filled.

    The run loop calls it before a step that ends beyond the returned time:
    :func:`node_matrices`, :func:`attitude_error` and :func:`vrw_terms` read the nodes without
    a check.  Nodes are generated in order from the run's seed, so the values do not depend on
    when they are asked for.  Without noise the walks stay zero and only the attitude's matrices
    are computed (alignment and gyro bias).
    """
    n = W.shape[0]
    k = int(max(t - ins[I_T0], 0.0) / NOISE_DT) + 2
    if k > n - 1:
        k = n - 1
    nf = int(ins[I_NFILL])
    noisy = ins[I_NOISE] != 0.0
    sq = math.sqrt(NOISE_DT)
    na = ins[I_ARW] * sq
    nv = ins[I_VRW] * sq
    for j in range(nf, k + 1):
        if noisy:
            # the node's six normals, in this order, from its own stream (ziggurat: core.models.rng.zig_next)
            base = stream_base(seed, NOISE_COUNTER + j)
            a0, q = zig_next(base, 0)
            a1, q = zig_next(base, q)
            a2, q = zig_next(base, q)
            v0, q = zig_next(base, q)
            v1, q = zig_next(base, q)
            v2, q = zig_next(base, q)
            W[j, W_A] = W[j - 1, W_A] + na * a0
            W[j, W_A + 1] = W[j - 1, W_A + 1] + na * a1
            W[j, W_A + 2] = W[j - 1, W_A + 2] + na * a2
            W[j, W_V] = W[j - 1, W_V] + nv * v0
            W[j, W_V + 1] = W[j - 1, W_V + 1] + nv * v1
            W[j, W_V + 2] = W[j - 1, W_V + 2] + nv * v2
            for i in range(3):
                W[j, W_I + i] = W[j - 1, W_I + i] + 0.5 * NOISE_DT * (W[j - 1, W_V + i] + W[j, W_V + i])
        else:
            for c in range(W_R):
                W[j, c] = 0.0
        _node_matrices(ins, W, j)
    if k + 1 > nf:
        ins[I_NFILL] = k + 1
        nf = k + 1
    if nf >= n:
        return math.inf  # every node: the walks and the attitude hold their last value beyond
    return ins[I_T0] + (nf - 2) * NOISE_DT


@jit(inline="always")
def _node(ins, W, tau):
    """Node index ``k`` and fraction ``x`` in [0, 1] of ``tau`` (s from the release), without a branch.

    Before the release the walks are zero (``k = 0, x = 0``); past the last
    node they hold its value.
    """
    q = max(tau, 0.0) * (1.0 / NOISE_DT)
    k = min(int(q), W.shape[0] - 2)
    return k, min(q - k, 1.0)


@jit(inline="always")
def node_at(ins, W, t):
    """:func:`_node` of time ``t`` (s from ignition)."""
    return _node(ins, W, t - ins[I_T0])


@jit(inline="always")
def node_matrices(W, k):
    """The attitude's rotation ``R`` and error matrix ``D = R^T A - I`` (row-major, 9 values each) over
    node interval ``k`` (:func:`node_at`): their exact values at the interval's midpoint, held over it.

    The vehicle's attitude error turns by ``dphi`` over an interval (``NOISE_DT``): 4e-5 rad for a
    tactical gyro (bias 1 deg/h and angle random walk 0.1 deg/sqrt(h) over 2 s).  Held at its midpoint
    value, it is off by at most ``|dphi| / 2`` inside the interval and by nothing on average where the
    force is smooth (the interval's force integral is then off by ``~ |dphi| |df/dt| NOISE_DT^2 / 12``);
    where the force jumps inside an interval (an ignition, a cut-off), by up to ``|dphi| / 2`` times the
    jump's impulse over half the interval.  That is the order by which any interpolation between the
    nodes departs from the continuous walk (the Brownian bridge it drops: ``N_a sqrt(NOISE_DT) / 2``,
    3e-5 rad for a tactical unit; ``docs/navigation.md``).  Wherever the attitude is constant (alignment
    alone) the values are exact; with every error zero ``R = I`` and ``D = 0`` exactly.  One row of look-ups
    instead of a rotation (trigonometry or its series) and a matrix product per step, and no
    interpolation.
    """
    return ((W[k, W_R], W[k, W_R + 1], W[k, W_R + 2], W[k, W_R + 3], W[k, W_R + 4], W[k, W_R + 5],
             W[k, W_R + 6], W[k, W_R + 7], W[k, W_R + 8]),
            (W[k, W_D], W[k, W_D + 1], W[k, W_D + 2], W[k, W_D + 3], W[k, W_D + 4], W[k, W_D + 5],
             W[k, W_D + 6], W[k, W_D + 7], W[k, W_D + 8]))


@jit(inline="always")
def attitude_error(ins, W, t):
    """Attitude error ``phi`` (rad, 3) at time ``t`` (s from ignition): ``phi0 + b_g tau + N_a W_a(tau)``.

    The nodes up to ``t`` must be filled (:func:`fill_to`).
    """
    tau = t - ins[I_T0]
    k, x = _node(ins, W, tau)
    return (ins[I_PHI0] + ins[I_BG] * tau + (W[k, W_A] + x * (W[k + 1, W_A] - W[k, W_A])),
            ins[I_PHI0 + 1] + ins[I_BG + 1] * tau + (W[k, W_A + 1] + x * (W[k + 1, W_A + 1] - W[k, W_A + 1])),
            ins[I_PHI0 + 2] + ins[I_BG + 2] * tau + (W[k, W_A + 2] + x * (W[k + 1, W_A + 2] - W[k, W_A + 2])))


@jit(inline="always")
def vrw_terms(ins, W, t):
    """Velocity-random-walk terms of the INS's outputs at ``t`` (s from ignition; nodes filled: :func:`fill_to`).

    Returns ``(dvx, dvy, dvz, drx, dry, drz)``: ``N_v W_v(tau)`` (m/s, added to the
    navigated velocity and to the sensed-velocity counter) and its time integral
    ``N_v int_0^tau W_v`` (m, added to the navigated position), exact for the
    linearly interpolated ``W_v``.
    """
    tau = t - ins[I_T0]
    k, x = _node(ins, W, tau)
    h = 0.5 * x * NOISE_DT
    a0 = W[k, W_V]
    a1 = W[k, W_V + 1]
    a2 = W[k, W_V + 2]
    w0 = a0 + x * (W[k + 1, W_V] - a0)
    w1 = a1 + x * (W[k + 1, W_V + 1] - a1)
    w2 = a2 + x * (W[k + 1, W_V + 2] - a2)
    return (w0, w1, w2, W[k, W_I] + h * (a0 + w0), W[k, W_I + 1] + h * (a1 + w1), W[k, W_I + 2] + h * (a2 + w2))


@jit(inline="always")
def vrw_slope(ins, W, t, h, k):
    """The velocity random walk over the step ``[t, t + h]`` as a constant specific force (m/s^2, 3), and
    whether the step lies inside one interval of the nodes (the slope is then exact).

    ``k``: the node interval of the step's midpoint (:func:`node_at`).  On the linearly interpolated
    walk, inside a node interval ``[t0 + k NOISE_DT, t0 + (k+1) NOISE_DT]`` ``N_v W_v`` grows at the
    constant rate ``(W_v(k+1) - W_v(k)) / NOISE_DT`` (stored with node ``k``: :func:`_node_matrices`):
    a constant force added to ``b_a``, which the RK4 step integrates exactly (``h`` times it on the
    velocity, ``h^2/2`` on the position).  A step across a node (False) is given zero here and the
    walk's increments in closed form instead (:func:`vrw_step`).  Reads the nodes only (filled up to
    ``t + h``: :func:`fill_to`).
    """
    lo = ins[I_T0] + k * NOISE_DT
    if t >= lo - 1e-9 and t + h <= lo + NOISE_DT + 1e-9:
        return W[k, W_S], W[k, W_S + 1], W[k, W_S + 2], True
    return 0.0, 0.0, 0.0, False


@jit(inline="always")
def step_bias(ins, W, t, h, k):
    """The accelerometer bias over the step ``[t, t + h]`` (m/s^2, 3) with the velocity random walk's
    slope added inside a node interval, and whether the step lies inside one (:func:`vrw_slope`;
    False: the caller adds the walk in closed form after the step, :func:`vrw_step`).  ``k``: the
    node interval of the step's midpoint (:func:`node_at`)."""
    bx = ins[I_BA]
    by = ins[I_BA + 1]
    bz = ins[I_BA + 2]
    inside = True
    if ins[I_VRW] != 0.0:
        sx, sy, sz, inside = vrw_slope(ins, W, t, h, k)
        bx += sx
        by += sy
        bz += sz
    return bx, by, bz, inside


@jit(inline="always")
def error_step(ins, D, bx, by, bz, xm, ym, zm, qx, qy, qz, wx, wy, wz, gx, gy, gz,
               Fwx, Fwy, Fwz, h, out, o):
    """RK4 of the INS's error state over one step, from the truth's stage forces
    (:func:`core.dynamics._rk4_ins` derives it; E guidance's step, :func:`core.dynamics._rk4_cmd_ins`, takes it too).

    ``xm, ym, zm``: the truth's second RK4 stage position, ``r + v h/2`` (the step's midpoint to
    ``O(h^2)``), and ``g`` the truth's gravity there (m/s^2); ``q, w``: the INS's position and velocity
    minus the truth's at the step's start; ``Fw = f1 + 2 f2 + 2 f3 + f4``: the sum of the truth's
    sensed forces; ``D`` (:func:`node_matrices`) and ``b`` (:func:`step_bias`)
    over the step.  Writes the INS's position, velocity and mass (``out[o:o + 7]``, the truth's already
    in ``out[0:7]``) and ``out[o + 10] = 0``; returns ``D Fw + 6 b`` (m/s^2), from which the caller
    advances the INS's sensed-velocity counter.

    The gravity difference ``Gam`` (linear in the error state) is taken once, at the error state's
    midpoint ``q + w h/2``, with the truth's gravity and its gradient ``K`` at the truth's midpoint:
    ``Gam = mur g_m + K_m (q + w h/2)`` (``mur = mu_ins/mu - 1``), for the velocity (RK4's ``h/6 (Gam_1 +
    2 Gam_2 + 2 Gam_3 + Gam_4)`` of a ``Gam`` linear over the step is exactly that) and the position
    (RK4's ``h^2/6 (Gam_1 + Gam_2 + Gam_3)`` is ``h^2/2 Gam(q + w h/3)``: off by ``h^3 K w / 12``,
    1e-7 m a step at 10 m/s of velocity error).  Both are within ``O(h^3)`` of the exact integrals per
    step: second order over the flight (``bench/nav_convergence.py``).  The position's force term,
    RK4's ``h^2/6 (D (f1 + f2 + f3) + 3 b)``, is taken as ``h^2/12 (D Fw + 6 b)``: the same for a
    constant force, off by ``h^3 D (f1 - f4) / 12 ~ h^3 D df/dt / 12`` a step (7e-7 m at ``|D|`` =
    2e-3 and 0.5 m/s^3; second order too), and one matrix product a step fewer.  ``g`` and ``K`` at the step's
    start instead would leave a first-order term, ``h/2 int dK/dt q`` (``docs/navigation.md``).
    """
    d00, d01, d02, d10, d11, d12, d20, d21, d22 = D
    w = h / 6.0
    h2 = 0.5 * h
    # Gam at the error state's midpoint, q + w h/2, with g and K at the truth's midpoint
    ir2 = 1.0 / (xm * xm + ym * ym + zm * zm)
    kg = (gx * xm + gy * ym + gz * zm) * ir2  # -mu / r_m^3
    mur = ins[I_MUR]
    px = qx + h2 * wx
    py = qy + h2 * wy
    pz = qz + h2 * wz
    c = 3.0 * (xm * px + ym * py + zm * pz) * ir2
    Gx = mur * gx + kg * (px - c * xm)
    Gy = mur * gy + kg * (py - c * ym)
    Gz = mur * gz + kg * (pz - c * zm)
    # D (f1 + 2 f2 + 2 f3 + f4) + 6 b: the sensed-velocity counter's error
    DWx = d00 * Fwx + d01 * Fwy + d02 * Fwz + 6.0 * bx
    DWy = d10 * Fwx + d11 * Fwy + d12 * Fwz + 6.0 * by
    DWz = d20 * Fwx + d21 * Fwy + d22 * Fwz + 6.0 * bz
    hw = h * w
    out[o] = out[0] + (qx + h * wx + hw * (0.5 * DWx + 3.0 * Gx))
    out[o + 1] = out[1] + (qy + h * wy + hw * (0.5 * DWy + 3.0 * Gy))
    out[o + 2] = out[2] + (qz + h * wz + hw * (0.5 * DWz + 3.0 * Gz))
    out[o + 3] = out[3] + (wx + w * (DWx + 6.0 * Gx))
    out[o + 4] = out[4] + (wy + w * (DWy + 6.0 * Gy))
    out[o + 5] = out[5] + (wz + w * (DWz + 6.0 * Gz))
    out[o + 6] = out[6]
    out[o + 10] = 0.0
    return DWx, DWy, DWz


@jit(inline="always")
def vrw_step(ins, W, t, h, out, o):
    """Add the velocity random walk's exact increments over a step ``[t, t + h]`` across a node to the
    INS's view in ``out`` (from ``out[o]``): velocity and sensed-velocity counter
    ``+ N_v (W_v(t + h) - W_v(t))``, position ``+ N_v int_t^(t+h) (W_v - W_v(t))``
    (:func:`vrw_terms`, exact for the interpolated walk).
    """
    va, vb, vc, ra, rb, rc = vrw_terms(ins, W, t)
    wa, wb, wc, sa, sb, sc = vrw_terms(ins, W, t + h)
    out[o] += sa - ra - h * va
    out[o + 1] += sb - rb - h * vb
    out[o + 2] += sc - rc - h * vc
    out[o + 3] += wa - va
    out[o + 4] += wb - vb
    out[o + 5] += wc - vc
    out[o + 7] += wa - va
    out[o + 8] += wb - vb
    out[o + 9] += wc - vc


@jit(inline="always")
def rotation(px, py, pz):
    """Rotation matrix ``R`` (row-major, 9 values) of the rotation vector ``phi`` (rad).

    Rodrigues: ``R = I + a [phi x] + b [phi x]^2``, ``a = sin(th) / th``,
    ``b = (1 - cos th) / th^2``, ``th = |phi|``; for ``th^2 < 1e-4`` the two
    series to ``th^4`` (truncation below 3e-16).  ``R ~ I + [phi x]``, and
    ``R^T R = I`` to rounding.
    """
    t2 = px * px + py * py + pz * pz
    if t2 < 1e-4:
        a = 1.0 - t2 / 6.0 * (1.0 - t2 / 20.0)
        b = 0.5 - t2 / 24.0 * (1.0 - t2 / 30.0)
    else:
        th = math.sqrt(t2)
        a = math.sin(th) / th
        b = (1.0 - math.cos(th)) / t2
    # [phi x]^2 = phi phi^T - th^2 I
    r00 = 1.0 + b * (px * px - t2)
    r11 = 1.0 + b * (py * py - t2)
    r22 = 1.0 + b * (pz * pz - t2)
    bxy = b * px * py
    bxz = b * px * pz
    byz = b * py * pz
    return (r00, bxy - a * pz, bxz + a * py,
            bxy + a * pz, r11, byz - a * px,
            bxz - a * py, byz + a * px, r22)


@jit(inline="always")
def point(R, ux, uy, uz):
    """True thrust direction ``R u_cmd`` of a command ``u_cmd`` in the navigated frame."""
    return (R[0] * ux + R[1] * uy + R[2] * uz,
            R[3] * ux + R[4] * uy + R[5] * uz,
            R[6] * ux + R[7] * uy + R[8] * uz)


@jit(inline="always")
def point_step(R, ux0, uy0, uz0, ux1, uy1, uz1, ux2, uy2, uz2):
    """True thrust directions of one RK4 step's three commands (start ``u0``, midpoint ``u1``, end ``u2``):
    each command plus the midpoint's pointing error ``e = R u1 - u1``.

    ``e`` is held over the step.  The exact ``R u`` differs from ``u + e`` by ``(R - I)(u - u1)``, at
    most ``|phi| |u - u1|``: 2e-3 rad of heading error times the ~1e-4 rad the command turns in half a
    0.2 s step, 2e-7 of the thrust, and opposite at the step's two ends, so that the step's integral
    of the force is off by a third-order term (below 1e-9 m/s a step).  At the midpoint (RK4's two
    middle stages) the direction is exact.  One matrix product a step instead of three.
    """
    vx, vy, vz = point(R, ux1, uy1, uz1)
    ex = vx - ux1
    ey = vy - uy1
    ez = vz - uz1
    return ux0 + ex, uy0 + ey, uz0 + ez, vx, vy, vz, ux2 + ex, uy2 + ey, uz2 + ez


@jit
def sense(ins, R, fx, fy, fz):
    """Sensed specific force in the navigated frame, ``R^T A f_true + b_a`` (m/s^2, no noise).

    The steps use :func:`sense_d` with the nodes' error matrix (:func:`node_matrices`) instead.
    """
    a = ins
    gx = a[I_A] * fx + a[I_A + 1] * fy + a[I_A + 2] * fz
    gy = a[I_A + 3] * fx + a[I_A + 4] * fy + a[I_A + 5] * fz
    gz = a[I_A + 6] * fx + a[I_A + 7] * fy + a[I_A + 8] * fz
    return (R[0] * gx + R[3] * gy + R[6] * gz + a[I_BA],
            R[1] * gx + R[4] * gy + R[7] * gz + a[I_BA + 1],
            R[2] * gx + R[5] * gy + R[8] * gz + a[I_BA + 2])


@jit(inline="always")
def sense_d(D, fx, fy, fz, bx, by, bz):
    """:func:`sense` from the error matrix ``D = R^T A - I`` (:func:`node_matrices`) and a bias ``b``
    (``b_a`` plus the velocity random walk's slope, :func:`vrw_slope`): ``f + D f + b``.

    With every error zero (``D = 0``, ``b = 0``) the sensed force is ``f`` exactly.
    """
    return (fx + (D[0] * fx + D[1] * fy + D[2] * fz) + bx,
            fy + (D[3] * fx + D[4] * fy + D[5] * fz) + by,
            fz + (D[6] * fx + D[7] * fy + D[8] * fz) + bz)


@jit
def ins_gravity(ins, x, y, z):
    """The INS's gravity model at its navigated position: ``-mu_ins r / |r|^3`` (m/s^2)."""
    r2 = x * x + y * y + z * z
    k = -ins[I_MU] / (r2 * math.sqrt(r2))
    return k * x, k * y, k * z
