"""One ascent flown by E guidance, and the thrust/throttle outputs of every law.

E guidance's own run loop, for a throttled engine (thesis Sections 3.2, 4.1.2;
chosen by :func:`core.sim.run_one`; the constant-thrust laws fly
:func:`core.sim._run`).  It shares the flight machinery of :mod:`core.flight`:

* the release drop is flown as for IGM (:func:`core.flight._rk4`, or with an INS
  :func:`core.flight._rk4_ins`; no thrust);
* from ignition, fixed-step RK4 over the state ``r, v, m`` and the
  quadratures ``int F dt`` (total impulse) and ``int F/m dt`` (eq 3.17's
  cost).  At every evaluation of the equations of motion the thrust
  acceleration is ``a_T = a(t) - g(r)`` (:func:`core.eguidance.thrust_accel`),
  the commanded thrust ``F_c = |a_T| m`` (eq 3.40), the delivered thrust
  ``F_c`` -- or, with ``eg_clip``, ``F_c`` clipped to the engine's range
  ``[min, max] x mdot g0 Isp`` -- along ``a_T``, and the mass flow
  ``F / (g0 Isp)`` at the stage's true Isp.  The mass in eq 3.40 is the
  vehicle's: an accelerometer with the thrust known gives it (``m = F / a``),
  as flight IGM senses tau; the guidance's knowledge of the vehicle enters
  only through its stage sequence (where it flies the polynomial, where it
  coasts).  With an INS (:mod:`core.nav`) the guidance solves and commands
  ``a_T`` from the navigated state, and the vehicle points it through the
  attitude error (:func:`_rhs_at`, :func:`_rk4_eg_ins`);
* the law is re-solved (:func:`core.eguidance.solve`) every ``upd`` seconds
  from ignition and at each ignition, not once less than ``hold`` is left;
* events land on step boundaries: staging (stage timers, coasts; a stage's
  propellant running out is located inside its step by bisection), guidance
  cycles and the cut-off at the final time ``t_f``;
* failures end the run with a status: the guidance's F singular
  (``guidance_singular``), the last stage's propellant exhausted before
  ``t_f``, ground impact, non-finite state, time limit.  An earlier stage that
  runs dry flames out until its scheduled burnout (its thrust is zero).

The commanded thrust (before clipping) is sampled at every right-hand-side
evaluation of the accepted steps: its smallest and largest values, as
newtons and as fractions of the burning stage's rated thrust, whether it left
the engine's range, and for how long (RK4 quadrature of the indicator).  For
the IGM laws (:func:`thrust_outputs`) the commanded thrust is the burning
stages' rated thrust.
"""
import math

import numpy as np

from ._jit import jit, jit_noalloc
from .eguidance import EG_TF, NEG, solve, thrust_accel
from .frames import from_klm, to_klm
from .params import (
    LAW_IGM_THESIS,
    MAX_STAGES,
    NTRAJ,
    STATUS_DEPLETED,
    STATUS_GROUND,
    STATUS_NONFINITE,
    STATUS_OK,
    STATUS_SINGULAR,
    STATUS_TIMEOUT,
)
from .propulsion import NPH, PH_MDOT, PH_STAGE, PH_T0, PH_T1, PH_VEX, stage_phases
from .flight import NS, NSI, _rk4, _rk4_ins, aero_force, finish, traj_row
from .nav import (I_DR0, I_DV0, I_ON, NI, error_step, fill_to, ins_setup, node_at, node_matrices, point,
                  step_bias, vrw_step)

NE = 9  # powered state: r (3), v (3), m, int F dt, int F/m dt
RANGE_TOL = 1e-9  # relative: a command within this of a limit is in range


@jit(inline="always")
def _rhs_at(rec, law, t, e0, e1, e2, e3, e4, e5, m, p0, p1, p2, burning, vex, fmin, fmax, clip, pointed, R):
    """Derivatives of the powered state with the E-guidance thrust commanded from the position ``p``.

    ``p`` is where the guidance believes the vehicle is (the truth ``e0..e2`` with perfect
    navigation, the navigated position with an INS).  With ``pointed`` the command ``c``
    (in the navigated frame) is flown along ``R c`` (:func:`core.nav.point`: the rotation keeps
    its length, so the commanded thrust ``|c| m`` is unchanged).

    Returns
    -------
    tuple
        ``(dr (3), dv (3), dm, F, F/m, F_c, sensed acceleration (3), q)``: the
        derivatives of the state, the commanded thrust (N), the sensed
        (non-gravitational) acceleration (m/s^2) and the dynamic pressure (Pa).
    """
    r2 = e0 * e0 + e1 * e1 + e2 * e2
    r = math.sqrt(r2)
    kg = -rec.mu / (r2 * r)
    dx, dy, dz, q, _ = aero_force(rec, e0, e1, e2, e3, e4, e5)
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
            sx, sy, sz, q)


_NO_R = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)


@jit
def _rhs(rec, law, t, e0, e1, e2, e3, e4, e5, m, burning, vex, fmin, fmax, clip):
    """:func:`_rhs_at` with the command from the true position (perfect navigation)."""
    return _rhs_at(rec, law, t, e0, e1, e2, e3, e4, e5, m, e0, e1, e2, burning, vex, fmin, fmax, clip, False, _NO_R)


@jit(inline="always")
def _stage(rec, law, tc, e, c, k, burning, vex, fmin, fmax, clip, pointed, R, qx, qy, qz, wx, wy, wz):
    """One later RK4 stage of :func:`_rk4_eg` / :func:`_rk4_eg_ins`: :func:`_rhs_at` at time ``tc``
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
                   n0, n1, n2, burning, vex, fmin, fmax, clip, pointed, R)


@jit
def _rk4_eg(rec, law, t, e, h, burning, vex, fmin, fmax, clip, out):
    """Classical RK4 step of the powered state ``e`` -> ``out`` (thrust re-evaluated at each stage).

    Returns
    -------
    ax, ay, az, q : float
        Sensed acceleration (m/s^2) and dynamic pressure (Pa) at the step start.
    fc1, fc2, fc3, fc4 : float
        Commanded thrust (N) at the four evaluations.
    """
    h2 = 0.5 * h
    # the stages inlined (numba's IR): as out-of-line calls of _rhs the step took 14 % longer
    a0 = e[0]
    a1 = e[1]
    a2 = e[2]
    k1 = _rhs_at(rec, law, t, a0, a1, a2, e[3], e[4], e[5], e[6], a0, a1, a2, burning, vex, fmin, fmax, clip, False, _NO_R)
    k2 = _stage(rec, law, t + h2, e, h2, k1, burning, vex, fmin, fmax, clip, False, _NO_R, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    k3 = _stage(rec, law, t + h2, e, h2, k2, burning, vex, fmin, fmax, clip, False, _NO_R, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    k4 = _stage(rec, law, t + h, e, h, k3, burning, vex, fmin, fmax, clip, False, _NO_R, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    w = h / 6.0
    for j in range(NE):
        out[j] = e[j] + w * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
    return k1[10], k1[11], k1[12], k1[13], k1[9], k2[9], k3[9], k4[9]


@jit_noalloc
def _rk4_eg_ins(rec, law, t, e, h, burning, vex, fmin, fmax, clip, out, ins, W):
    """:func:`_rk4_eg` with the INS beside the truth (its view in ``e[NE:]``, the layout of :mod:`core.flight`).

    The INS is integrated in the error form of :func:`core.flight._rk4_ins` (its difference from
    the truth, ``q = r_nav - r``, ``w = v_nav - v``, by the truth's four stage forces; the
    attitude's ``R`` and ``D`` of the noise interval of the step's midpoint, :func:`core.nav.node_matrices`, the velocity random walk in the step).
    The guidance commands each stage's thrust from the navigated position, taken as the truth's
    stage position plus ``q + c w`` (``c`` = 0, h/2, h/2, h: the RK4 stage's offset).  The INS's
    own stage positions differ from that by ``h^2 (D f + b_a + Gam) / 4`` (below 1e-4 m at a
    0.2 s step with a 1e-2 m/s^2 sensed-force error), which turns the command by 1e-10 rad.
    With every error zero the INS's view is the truth, bit for bit.  Compiled without reference
    counting (:func:`core._jit.jit_noalloc`: it allocates nothing) and called by the powered loop directly, or
    through :func:`_step` (the propellant-depletion bisection).
    """
    h2 = 0.5 * h
    kn, _xn = node_at(ins, W, t + h2)  # the attitude at the step's midpoint (core.flight._rk4_ins)
    R, D = node_matrices(W, kn)
    o = NE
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
                 burning, vex, fmin, fmax, clip, True, R)
    k2 = _stage(rec, law, t + h2, e, h2, k1, burning, vex, fmin, fmax, clip, True, R, qx, qy, qz, wx, wy, wz)
    k3 = _stage(rec, law, t + h2, e, h2, k2, burning, vex, fmin, fmax, clip, True, R, qx, qy, qz, wx, wy, wz)
    k4 = _stage(rec, law, t + h, e, h, k3, burning, vex, fmin, fmax, clip, True, R, qx, qy, qz, wx, wy, wz)
    w = h / 6.0
    for j in range(NE):
        out[j] = e[j] + w * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
    # the INS in the error form (core.nav.error_step, as core.flight._rk4_ins)
    Fwx = k1[10] + 2.0 * k2[10] + 2.0 * k3[10] + k4[10]  # the sensed-force sums of the step
    Fwy = k1[11] + 2.0 * k2[11] + 2.0 * k3[11] + k4[11]
    Fwz = k1[12] + 2.0 * k2[12] + 2.0 * k3[12] + k4[12]
    bx, by, bz, inside = step_bias(ins, W, t, h, kn)
    DWx, DWy, DWz = error_step(ins, D, bx, by, bz, x + h2 * k1[0], y + h2 * k1[1], z + h2 * k1[2],
                               qx, qy, qz, wx, wy, wz,
                               k2[3] - k2[10], k2[4] - k2[11], k2[5] - k2[12],  # the truth's gravity at stage 2
                               Fwx, Fwy, Fwz, h, out, o)
    out[o + 7] = e[o + 7] + w * (Fwx + DWx)  # the INS's sensed-velocity counter
    out[o + 8] = e[o + 8] + w * (Fwy + DWy)
    out[o + 9] = e[o + 9] + w * (Fwz + DWz)
    if not inside:  # a step across a node: the walk's increments in closed form
        vrw_step(ins, W, t, h, out, o)
    return k1[10], k1[11], k1[12], k1[13], k1[9], k2[9], k3[9], k4[9]


@jit_noalloc
def _step(rec, law, t, e, h, burning, vex, fmin, fmax, clip, out, ins, W):
    """:func:`_rk4_eg`, or :func:`_rk4_eg_ins` with an INS (perfect navigation: :func:`_rk4_eg` itself);
    for :func:`_deplete` (the powered loop calls the two itself: numba keeps this call out of line)."""
    if ins[I_ON] == 0.0:
        return _rk4_eg(rec, law, t, e, h, burning, vex, fmin, fmax, clip, out)
    return _rk4_eg_ins(rec, law, t, e, h, burning, vex, fmin, fmax, clip, out, ins, W)


@jit
def _out_of_range(fc, fmin, fmax):
    return 1.0 if (fc < fmin * (1.0 - RANGE_TOL) or fc > fmax * (1.0 + RANGE_TOL)) else 0.0


@jit
def _record(traj, n, t, s, law, burning, F, stage, rec, gam):
    """One time-history row (columns of :data:`core.params.TRAJ_COLUMNS`); pitch and yaw of
    the thrust direction in the target's klm frame (eq 3.52's angles)."""
    gp = math.nan
    gy = math.nan
    if not burning:
        return traj_row(traj, n, t, s, gp, gy, 0.0, stage, rec)
    tx, ty, tz = thrust_accel(t, s[0], s[1], s[2], law, rec.mu)
    uk, ul, um = to_klm(gam, tx, ty, tz)
    an = math.sqrt(uk * uk + ul * ul + um * um)
    if an > 0.0:
        gp = math.atan2(ul, uk)
        gy = math.asin(max(-1.0, min(1.0, um / an)))
    return traj_row(traj, n, t, s, gp, gy, F, stage, rec)


@jit
def target_errors(rec, out, i, gam):
    """Final state minus the target insertion state at range angle ``gam`` (xyz): eps_rx .. eps_vz.

    Target: ``r_f = C^T (0, r_t, 0)``, ``v_f = C^T (v_t cos fpa, v_t sin fpa, 0)`` (eq 3.58b).
    """
    rx, ry, rz = from_klm(gam, 0.0, rec.tgt_r, 0.0)
    vx, vy, vz = from_klm(gam, rec.tgt_v * math.cos(rec.tgt_fpa), rec.tgt_v * math.sin(rec.tgt_fpa), 0.0)
    out[i].eps_rx = out[i].rx - rx
    out[i].eps_ry = out[i].ry - ry
    out[i].eps_rz = out[i].rz - rz
    out[i].eps_vx = out[i].vx - vx
    out[i].eps_vy = out[i].vy - vy
    out[i].eps_vz = out[i].vz - vz


@jit
def _limits(rec, stage, rated):
    """Engine range (N) of a stage: ``[min, max] x rated`` (no upper limit when max is 0: not given)."""
    fmin = rec.st_thr_min[stage] * rated
    fmax = rec.st_thr_max[stage] * rated if rec.st_thr_max[stage] > 0.0 else math.inf
    return fmin, fmax


@jit
def _throttle_fields(out, i, fcmin, fcmax, thmin, thmax, tout, dv):
    if fcmax < fcmin:  # no burn at all
        fcmin = fcmax = thmin = thmax = math.nan
    out[i].thrust_cmd_min = fcmin
    out[i].thrust_cmd_max = fcmax
    out[i].throttle_cmd_min = thmin
    out[i].throttle_cmd_max = thmax
    out[i].throttle_out_of_range = 1.0 if tout > 0.0 else 0.0
    out[i].time_out_of_range = tout
    out[i].thrust_dv = dv


@jit
def thrust_outputs_igm(rec, out, i):
    """Thrust outputs of an IGM run from its stage sequence (the engine burns at its rated thrust).

    Every burn phase begun before the run's end (``t_event``) contributes its
    rated thrust ``mdot g0 Isp`` and ``int F/m dt = vex ln(m_a / m_b)`` over the
    part flown; the target errors are taken at the last solution's Gamma.  The
    margin (:func:`margin_fields`) is the load of the stage whose burn phase
    holds ``t_event`` less ``mdot (t_event - t_ignition)`` (the mass flow is
    constant and integrated exactly).
    """
    big = 2 * MAX_STAGES + 1
    ph = np.zeros((big, NPH))
    nph = stage_phases(rec.n_stages, rec.st_isp, rec.st_mdot, rec.st_burn, rec.st_prop,
                       rec.st_coast, rec.g0, ph)
    t_end = out[i].t_event
    m = rec.m0
    fcmin = math.inf
    fcmax = -math.inf
    thmin = math.inf
    thmax = -math.inf
    tout = 0.0
    dv = 0.0
    for k in range(nph):
        t0 = ph[k, PH_T0]
        if not (t_end > t0):
            break
        md = ph[k, PH_MDOT]
        t1 = ph[k, PH_T1]
        if md <= 0.0:
            continue
        st = int(ph[k, PH_STAGE])
        F = md * ph[k, PH_VEX]
        dur = (t1 if t1 < t_end else t_end) - t0
        m1 = m - md * dur
        if m1 > 0.0:
            dv += ph[k, PH_VEX] * math.log(m / m1)
        m = m1
        if t_end >= t1:
            m -= rec.st_jett[st]
        fcmin = min(fcmin, F)
        fcmax = max(fcmax, F)
        thmin = min(thmin, 1.0)
        thmax = max(thmax, 1.0)
        fmin, fmax = _limits(rec, st, F)
        if _out_of_range(F, fmin, fmax) > 0.0:
            tout += dur
    _throttle_fields(out, i, fcmin, fcmax, thmin, thmax, tout, dv)
    target_errors(rec, out, i, out[i].gamma)
    left = math.nan
    vex = math.nan
    for k in range(nph):
        md = ph[k, PH_MDOT]
        if md > 0.0 and ph[k, PH_T0] <= t_end <= ph[k, PH_T1] + 1e-9:
            # the burn phase the run ended in: its stage burned md (t_end - t0) of its load
            left = rec.st_prop[int(ph[k, PH_STAGE])] - md * (min(t_end, ph[k, PH_T1]) - ph[k, PH_T0])
            vex = ph[k, PH_VEX]
            break
    margin_fields(out, i, left, vex)


@jit
def margin_fields(out, i, left, vex):
    """Margin outputs: propellant left in the burning stage (kg) and its delta-v (m/s).

    ``propellant_margin = left`` (``max(0, left)``: a stage run dry has none) and
    ``dv_margin = vex ln(m / (m - left))`` with ``m`` the final mass, i.e. the
    ideal velocity the stage could still add burning the rest of its load from
    the end state (Tsiolkovsky, the stage's exhaust velocity ``vex = g0 Isp``).
    ``nan`` for both when the run did not end in a burn (``left`` is nan).
    """
    if not math.isfinite(left):
        out[i].propellant_margin = math.nan
        out[i].dv_margin = math.nan
        return
    if left < 0.0:
        left = 0.0
    m = out[i].final_mass
    out[i].propellant_margin = left
    out[i].dv_margin = vex * math.log(m / (m - left)) if m > left else math.inf


@jit
def _deplete(rec, law, t, e, h, vex, fmin, fmax, clip, m_stage0, prop, out, ins, W):
    """Length of the step from ``(t, e)`` at whose end the stage has burned ``prop`` (bisection, ~1e-10 s)."""
    lo = 0.0
    hi = h
    for _ in range(60):
        if hi - lo <= 1e-10 * (1.0 + h):
            break
        mid = 0.5 * (lo + hi)
        _step(rec, law, t, e, mid, True, vex, fmin, fmax, clip, out, ins, W)
        if m_stage0 - out[6] > prop:
            hi = mid
        else:
            lo = mid
    _step(rec, law, t, e, lo, True, vex, fmin, fmax, clip, out, ins, W)
    return lo


@jit
def _end(rec, out, i, status, t, e, m_ign, jettisoned, maxq, maxa, nupd, tgo, nsteps, tcut,
         fcmin, fcmax, thmin, thmax, tout, left):
    """Every output of an E-guidance run (:func:`core.flight.finish`: Gamma is the fixed
    ``eg_gamma``, ``tgo`` the time to go at the last solution, no tau); ``left``: (propellant
    left in the burning stage, kg, its exhaust velocity, m/s) from :func:`_stage_left`."""
    finish(rec, out, i, status, t, e, m_ign, jettisoned, e[7], maxq, maxa, nupd, 0, 0,
           rec.eg_gamma, tgo, math.nan, 0, nsteps, tcut, math.nan)
    _throttle_fields(out, i, fcmin, fcmax, thmin, thmax, tout, e[8])
    target_errors(rec, out, i, rec.eg_gamma)
    margin_fields(out, i, left[0], left[1])


@jit
def _stage_left(rec, ph, nph, kph, m_stage0, m):
    """(propellant left in the stage of phase ``kph``, kg; its exhaust velocity, m/s) for E guidance.

    The stage burned ``m_stage0 - m`` since its ignition (mass ``m_stage0``) at whatever
    throttle it flew; ``nan`` outside a burn phase (the drop, a coast, after the last phase).
    """
    if kph < 0 or kph >= nph or not ph[kph, PH_MDOT] > 0.0:
        return math.nan, math.nan
    return rec.st_prop[int(ph[kph, PH_STAGE])] - (m_stage0 - m), ph[kph, PH_VEX]


@jit
def _powered_state(s, e, nav_on):
    """The powered state ``e`` from the drop's ``s`` at ignition: r, v, m (and the INS's view, NS entries)."""
    for j in range(7):
        e[j] = s[j]
    if nav_on:
        for j in range(NS):
            e[NE + j] = s[NS + j]


@jit
def run_eg(recs, i, out, traj, do_rec):
    """Simulate run ``i`` of ``recs`` with E guidance into ``out[i]``; return the number of trajectory rows."""
    rec = recs[i]
    big = 2 * MAX_STAGES + 1
    pinf = np.full(MAX_STAGES, np.inf)
    # true sequence on the stage timers (a throttled stage's propellant is tracked as it burns)
    ph = np.zeros((big, NPH))
    nph = stage_phases(rec.n_stages, rec.st_isp, rec.st_mdot, rec.st_burn, pinf, rec.st_coast, rec.g0, ph)
    # the guidance's sequence: where it flies the polynomial and where it coasts
    gph = np.zeros((big, NPH))
    gnph = stage_phases(rec.g_n_stages, rec.g_isp, rec.g_mdot, rec.g_burn, pinf, rec.g_coast, rec.g0, gph)
    gam = rec.eg_gamma
    tf = rec.eg_tf
    rf = np.empty(3)
    vf = np.empty(3)
    rf[0], rf[1], rf[2] = from_klm(gam, 0.0, rec.tgt_r, 0.0)
    vf[0], vf[1], vf[2] = from_klm(gam, rec.tgt_v * math.cos(rec.tgt_fpa), rec.tgt_v * math.sin(rec.tgt_fpa), 0.0)
    law = np.zeros(NEG)
    law[EG_TF] = tf
    law_try = np.zeros(NEG)
    tgo_last = math.nan  # time to go at the last solution
    dummy = np.zeros(1)  # no steering-law array: the drop is flown without thrust
    # the INS (core.nav): its view beside the truth in the drop's state (from NS) and the powered one
    # (from NE), the layout of core.flight; the guidance is given it (o: where it starts, 0 if perfect)
    ins = np.empty(NI)
    W = ins_setup(rec, ins)
    nav_on = ins[I_ON] != 0.0
    o = NE if nav_on else 0
    horizon = fill_to(ins, W, rec.seed, -rec.drop) if nav_on else math.inf  # noise nodes filled up to here
    s = np.zeros(NSI if nav_on else NS)
    s_new = np.zeros(NSI if nav_on else NS)
    for j in range(3):
        s[j] = rec.r0[j]
        s[3 + j] = rec.v0[j]
    s[6] = rec.m0
    if nav_on:  # the hand-over state from the carrier
        for j in range(3):
            s[NS + j] = rec.r0[j] + ins[I_DR0 + j]
            s[NS + 3 + j] = rec.v0[j] + ins[I_DV0 + j]
        s[NS + 6] = rec.m0
    dt = rec.dt
    nrec = 0
    nsteps = 0
    maxq = 0.0
    maxa = 0.0
    eps_t = 1e-9
    fcmin = math.inf
    fcmax = -math.inf
    thmin = math.inf
    thmax = -math.inf
    tout = 0.0
    e = np.zeros(NE + NS if nav_on else NE)
    e_new = np.zeros(NE + NS if nav_on else NE)
    # ---- release drop (unpowered, as core.sim._run) ----------------------------
    t = -rec.drop
    if do_rec:
        nrec = _record(traj, nrec, t, s, law, False, 0.0, -1.0, rec, gam)
    while t < -eps_t:
        if -t <= dt * (1.0 + 1e-9):
            h = -t
            tn = 0.0
        else:
            h = dt
            tn = t + dt
        if t + h >= horizon:
            horizon = fill_to(ins, W, rec.seed, t + h)
        if nav_on:  # each step called here, not through core.flight.step (a call numba keeps out of line)
            sax, say, saz, sq, _ = _rk4_ins(rec, t, s, h, 0.0, 0.0, dummy, False, s_new, rec.atmo_on != 0,
                                            LAW_IGM_THESIS, ins, W)
        else:
            sax, say, saz, sq, _ = _rk4(rec, t, s, h, 0.0, 0.0, dummy, False, s_new, rec.atmo_on != 0,
                                        LAW_IGM_THESIS)
        s[:] = s_new
        t = tn
        nsteps += 1
        dx, dy, dz, qq, _ = aero_force(rec, s[0], s[1], s[2], s[3], s[4], s[5])
        maxq = max(maxq, qq, sq)
        maxa = max(maxa, math.sqrt(dx * dx + dy * dy + dz * dz) / s[6], math.sqrt(sax * sax + say * say + saz * saz))
        if do_rec:
            nrec = _record(traj, nrec, t, s, law, False, 0.0, -1.0, rec, gam)
        if math.sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2]) < rec.re:
            _powered_state(s, e, nav_on)
            _end(rec, out, i, STATUS_GROUND, t, e, rec.m0, 0.0, maxq, maxa, 0, tgo_last, nsteps, math.nan,
                 fcmin, fcmax, thmin, thmax, tout, (math.nan, math.nan))
            return nrec
    t = 0.0
    _powered_state(s, e, nav_on)
    m_ign = e[6]
    # ---- powered flight ---------------------------------------------------------
    kph = 0
    jettisoned = 0.0
    nupd = 0
    next_guid = 0.0
    solve_now = True
    ignited = True
    dry = False
    m_stage0 = e[6]
    upd = rec.upd
    clip = rec.eg_clip != 0
    while True:
        # staging events that are due
        while kph < nph and t >= ph[kph, PH_T1] - eps_t:
            if ph[kph, PH_MDOT] > 0.0:
                st = int(ph[kph, PH_STAGE])
                e[6] -= rec.st_jett[st]
                e[o + 6] = e[6]
                jettisoned += rec.st_jett[st]
            kph += 1
            dry = False
            if kph < nph and ph[kph, PH_MDOT] > 0.0:
                m_stage0 = e[6]
                solve_now = True  # re-solve at each ignition
                ignited = True
        if t >= tf - eps_t:
            # cut-off at the final time
            if do_rec:
                nrec = _record(traj, nrec, t, e, law, False, 0.0, ph[min(kph, nph - 1), PH_STAGE], rec, gam)
            _end(rec, out, i, STATUS_OK, t, e, m_ign, jettisoned, maxq, maxa, nupd, tgo_last, nsteps, t,
                 fcmin, fcmax, thmin, thmax, tout, _stage_left(rec, ph, nph, kph, m_stage0, e[6]))
            return nrec
        if kph >= nph:
            _end(rec, out, i, STATUS_DEPLETED, t, e, m_ign, jettisoned, maxq, maxa, nupd, tgo_last, nsteps,
                 math.nan, fcmin, fcmax, thmin, thmax, tout, _stage_left(rec, ph, nph, kph, m_stage0, e[6]))
            return nrec
        mdot = ph[kph, PH_MDOT]
        burning = mdot > 0.0 and not dry
        stage = int(ph[kph, PH_STAGE])
        vex = ph[kph, PH_VEX]
        rated = mdot * vex
        fmin, fmax = _limits(rec, stage, rated)
        # guidance cycle
        if t >= next_guid - eps_t or solve_now:
            T = tf - t
            if nupd == 0 or T >= rec.hold:
                code = solve(t, e[o:o + 3], e[o + 3:o + 6], rf, vf, tf, rec.eg_coef[0], rec.eg_coef[1], rec.eg_coef[2],
                             gph, gnph, rec.mu, law_try)
                nupd += 1
                if code != 0:
                    _end(rec, out, i, STATUS_SINGULAR, t, e, m_ign, jettisoned, maxq, maxa, nupd, tgo_last,
                         nsteps, math.nan, fcmin, fcmax, thmin, thmax, tout,
                         _stage_left(rec, ph, nph, kph, m_stage0, e[6]))
                    return nrec
                law[:] = law_try
                tgo_last = T
            while next_guid <= t + eps_t:
                next_guid += upd
            solve_now = False
        if ignited and do_rec and burning:
            # a second row at the ignition time, with the thrust now on (the jump of the history)
            fdel = _rhs(rec, law, t, e[o], e[o + 1], e[o + 2], e[3], e[4], e[5], e[6], True, vex, fmin, fmax,
                        clip)[7]
            nrec = _record(traj, nrec, t, e, law, True, fdel, stage, rec, gam)
        ignited = False
        if t >= rec.tmax - eps_t:
            _end(rec, out, i, STATUS_TIMEOUT, t, e, m_ign, jettisoned, maxq, maxa, nupd, tgo_last, nsteps,
                 math.nan, fcmin, fcmax, thmin, thmax, tout, _stage_left(rec, ph, nph, kph, m_stage0, e[6]))
            return nrec
        # next step, shortened to land on the next event
        t_ev = ph[kph, PH_T1]
        if next_guid < t_ev:
            t_ev = next_guid
        if tf < t_ev:
            t_ev = tf
        if rec.tmax < t_ev:
            t_ev = rec.tmax
        if t_ev - t <= dt * (1.0 + 1e-9):
            h = t_ev - t
            tn = t_ev
        else:
            h = dt
            tn = t + dt
        if t + h >= horizon:
            horizon = fill_to(ins, W, rec.seed, t + h)
        if nav_on:  # each step called here, not through _step (a call numba keeps out of line)
            sax, say, saz, sq, f1, f2, f3, f4 = _rk4_eg_ins(rec, law, t, e, h, burning, vex, fmin, fmax, clip, e_new, ins, W)
        else:
            sax, say, saz, sq, f1, f2, f3, f4 = _rk4_eg(rec, law, t, e, h, burning, vex, fmin, fmax, clip, e_new)
        nsteps += 1
        if not math.isfinite(e_new[0] + e_new[1] + e_new[2] + e_new[3] + e_new[4] + e_new[5] + e_new[6]):
            _end(rec, out, i, STATUS_NONFINITE, t, e, m_ign, jettisoned, maxq, maxa, nupd, tgo_last, nsteps,
                 math.nan, fcmin, fcmax, thmin, thmax, tout, _stage_left(rec, ph, nph, kph, m_stage0, e[6]))
            return nrec
        flameout = False
        if burning and m_stage0 - e_new[6] > rec.st_prop[stage]:
            # the stage runs dry inside this step: end the step there
            h = _deplete(rec, law, t, e, h, vex, fmin, fmax, clip, m_stage0, rec.st_prop[stage], e_new, ins, W)
            sax, say, saz, sq, f1, f2, f3, f4 = _step(rec, law, t, e, h, True, vex, fmin, fmax, clip, e_new, ins, W)
            tn = t + h
            flameout = True
        maxq = max(maxq, sq)
        maxa = max(maxa, math.sqrt(sax * sax + say * say + saz * saz))
        if burning and h > 0.0:
            fcmin = min(fcmin, f1, f2, f3, f4)
            fcmax = max(fcmax, f1, f2, f3, f4)
            thmin = min(thmin, min(f1, f2, f3, f4) / rated)
            thmax = max(thmax, max(f1, f2, f3, f4) / rated)
            tout += h / 6.0 * (_out_of_range(f1, fmin, fmax) + 2.0 * _out_of_range(f2, fmin, fmax)
                               + 2.0 * _out_of_range(f3, fmin, fmax) + _out_of_range(f4, fmin, fmax))
        e, e_new = e_new, e
        t = tn
        if do_rec and (nsteps % rec.rec_every == 0 or abs(t - t_ev) < eps_t or flameout):
            on = burning and not flameout
            fdel = 0.0
            if on:  # thrust delivered at this time
                fdel = _rhs(rec, law, t, e[o], e[o + 1], e[o + 2], e[3], e[4], e[5], e[6], True, vex,
                            fmin, fmax, clip)[7]
            nrec = _record(traj, nrec, t, e, law, on, fdel, stage, rec, gam)
        if flameout:
            if kph == nph - 1 or not math.isfinite(ph[kph, PH_T1]):
                _end(rec, out, i, STATUS_DEPLETED, t, e, m_ign, jettisoned, maxq, maxa, nupd, tgo_last, nsteps,
                     math.nan, fcmin, fcmax, thmin, thmax, tout,
                     _stage_left(rec, ph, nph, kph, m_stage0, e[6]))
                return nrec
            dry = True
        if math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]) < rec.re:
            _end(rec, out, i, STATUS_GROUND, t, e, m_ign, jettisoned, maxq, maxa, nupd, tgo_last, nsteps,
                 math.nan, fcmin, fcmax, thmin, thmax, tout, _stage_left(rec, ph, nph, kph, m_stage0, e[6]))
            return nrec


@jit
def batch(recs, out):
    """Every run of ``recs``, all of them E guidance (:func:`run_eg`; a mixed batch is
    :func:`core.sim._batch_mixed`'s)."""
    dummy = np.zeros((1, NTRAJ))
    for i in range(recs.shape[0]):
        run_eg(recs, i, out, dummy, False)
