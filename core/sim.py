"""One ascent from release to orbit insertion for the constant-thrust laws; the run-loop dispatch.

:func:`_run` flies every law whose engine burns at its rated thrust (IGM and
those registered in :mod:`core.guidance`) with fixed-step RK4
(:mod:`core.flight`, thesis eqs 2.27-2.29) and exact events:

* staging (burnout, coast end) and guidance cycles are scheduled times; the
  step is shortened so that each lands on a step boundary, and the stage phase
  (thrust on/off, mass flow) is held constant over every step;
* cut-off (thesis eq 4.4: the velocity-error magnitude stops decreasing) is
  located inside the step: when ``|eps_v|^2`` grows, its minimum is bracketed
  by the last three step ends and found by Brent's method on the length of a
  single RK4 step from the first of them.

The guidance law is reached only through :mod:`core.guidance` (solve at a
guidance cycle, thrust directions over a step, time to go); E guidance, which
throttles, has its own loop (:func:`core.sim_eguidance.run_eg`), chosen by
:func:`run_one`.

Failures end the run with a status code (never an exception): guidance not
converged, propellant depleted, ground impact, non-finite state, time limit.
"""
import math

import numpy as np

from ._jit import jit, jit_noalloc
from .flight import (  # noqa: F401  (aero_force, mach_at, rk4_step, traj_row: re-exported)
    NS, NSI, Z_ATMO_TOP, _kink_bounds, _resolve_kinks, _rk4, _rk4_ins, aero_force, finish, mach_at, rk4_step, step,
    traj_row,
)
from .frames import from_klm, to_klm
from .gravity import gravity
from .guidance import NLAW, NWORK, igm_angle_form, igm_law, init_law, law_outputs, senses_tau, solve, time_to_go
from .guidance import thrust_direction as law_direction
from .guidance import thrust_xyz as law_xyz
from .igm import _angle_direction, _tangent_xyz, guidance_mass
from .nav import I_DR0, I_DV0, I_ON, NI, fill_to, ins_setup
from .params import (
    LAW_E_GUIDANCE, MAX_STAGES, NTRAJ, OUT_DTYPE, STATUS_DEPLETED, STATUS_GROUND,
    STATUS_NONFINITE, STATUS_NOT_CONVERGED, STATUS_OK, STATUS_TIMEOUT,
)
from .propulsion import NPH, PH_MDOT, PH_STAGE, PH_T0, PH_T1, PH_VEX, stage_phases
from .rng import normal
from .sim_eguidance import batch as eg_batch
from .sim_eguidance import run_eg, thrust_outputs_igm


@jit_noalloc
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


@jit_noalloc
def _ev2(rec, s):
    a, b, c = velocity_error(rec, s)
    return a * a + b * b + c * c


@jit_noalloc
def _ev2o(rec, s, o):
    """:func:`_ev2` of the state held from ``s[o]`` (``o = 0``: the truth; ``NS``: the INS's view)."""
    if o == 0:
        return _ev2(rec, s)
    return _ev2(rec, s[o:])


@jit
def _brent_cutoff(rec, t0, s0, hmax, F, mdot, law, out, ins=None, W=None):
    """Minimise ``|eps_v|^2`` over a single RK4 step of length ``h`` in ``[0, hmax]``.

    Brent's method (golden section with parabolic steps; Press et al.,
    *Numerical Recipes*, 10.3).  Leaves the state at the minimum in ``out``.
    With an INS (``ins``, ``W``; states of :data:`core.flight.NSI` entries) the
    step is the truth's and the INS's together and the velocity error is the
    one the guidance sees, the INS's (its noise included).

    Returns
    -------
    h : float
        Step length to the minimum, s.
    iterations : int
    """
    cg = 0.3819660112501051
    o = out.shape[0] - NS  # where the guidance's view of the state starts
    atmo = rec.atmo_on != 0
    a = 0.0
    b = hmax
    xx = a + cg * (b - a)
    w = xx
    v = xx
    step(rec, t0, s0, xx, F, mdot, law, True, out, atmo, rec.law, ins, W)
    fx = _ev2o(rec, out, o)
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
        step(rec, t0, s0, u, F, mdot, law, True, out, atmo, rec.law, ins, W)
        fu = _ev2o(rec, out, o)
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
    step(rec, t0, s0, xx, F, mdot, law, True, out, atmo, rec.law, ins, W)
    return xx, it



@jit
def _record(traj, n, t, s, law, thrusting, F, stage, rec):
    """:func:`traj_row` with the law's klm pitch and yaw at ``t`` while thrusting."""
    if thrusting:
        _, _, _, gp, gy = law_direction(rec.law, t, law)
        return traj_row(traj, n, t, s, gp, gy, F, stage, rec)
    return traj_row(traj, n, t, s, math.nan, math.nan, 0.0, stage, rec)


@jit_noalloc
def _sensed_accel(rec, t, s, F, law, thrusting):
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
    """:func:`_sensed_accel` while an IGM linear-tangent law thrusts."""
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
    """:func:`_sensed_accel` while thrusting, for any steering law (:func:`core.guidance.thrust_xyz`)."""
    dx, dy, dz, q, mach = aero_force(rec, s[0], s[1], s[2], s[3], s[4], s[5])
    m = s[6]
    ux, uy, uz = law_xyz(rec.law, t, law)
    fm = F / m
    ax = dx / m + fm * ux
    ay = dy / m + fm * uy
    az = dz / m + fm * uz
    return math.sqrt(ax * ax + ay * ay + az * az), q



@jit
def _finish(rec, out, i, status, t, s, m_ign, jettisoned, impulse, maxq, maxa,
            nupd, itmax, itlast, law, cut_it, nsteps, tcut, tau_true):
    """:func:`core.flight.finish` with the law's Gamma, time to go and tau (:func:`core.guidance.law_outputs`)."""
    gam, tgo, tau = law_outputs(rec.law, law)
    finish(rec, out, i, status, t, s, m_ign, jettisoned, impulse, maxq, maxa, nupd, itmax, itlast,
           gam, tgo, tau, cut_it, nsteps, tcut, tau_true)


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


@jit_noalloc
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



@jit
def _run(recs, i, out, traj, do_rec):
    """Simulate run ``i`` of ``recs`` into ``out[i]``; return the number of trajectory rows."""
    rec = recs[i]
    nst = rec.n_stages
    big = 2 * MAX_STAGES + 1
    lid = rec.law
    sense_tau = senses_tau(rec)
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
    work = np.zeros((big, NWORK))
    law = np.zeros(NLAW)
    init_law(lid, law)
    law_try = np.zeros(NLAW)
    # the INS (core.nav): with one, the state carries its view beside the truth (core.flight.NSI) and
    # the guidance is given that view, from o = NS; with perfect navigation o = 0 (the truth)
    ins = np.empty(NI)
    W = ins_setup(rec, ins)
    nav_on = ins[I_ON] != 0.0
    o = NS if nav_on else 0
    n_s = NSI if nav_on else NS
    horizon = fill_to(ins, W, rec.seed, -rec.drop) if nav_on else math.inf  # noise nodes filled up to here
    s = np.zeros(n_s)
    s_new = np.zeros(n_s)
    s_a = np.zeros(n_s)
    s_b = np.zeros(n_s)
    s_x = np.zeros(n_s)
    s_y = np.zeros(n_s)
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
        if t + h >= horizon:
            horizon = fill_to(ins, W, rec.seed, t + h)
        if nav_on:
            _, _, _, _, m4 = _rk4_ins(rec, t, s, h, 0.0, 0.0, law, False, s_new, atmo, lid, ins, W)
        else:
            _, _, _, _, m4 = _rk4(rec, t, s, h, 0.0, 0.0, law, False, s_new, atmo, lid)
        # a NaN or inf in the fall (e.g. a drag scale of 1e300) is the run's failure, as in powered flight
        if not math.isfinite(s_new[0] + s_new[1] + s_new[2] + s_new[3] + s_new[4] + s_new[5]):
            _finish(rec, out, i, STATUS_NONFINITE, t, s, rec.m0, 0.0, 0.0, maxq, maxa,
                    0, 0, 0, law, 0, nsteps, math.nan, tau_true)
            return nrec
        if atmo:
            z1 = math.sqrt(s_new[0] * s_new[0] + s_new[1] * s_new[1] + s_new[2] * s_new[2]) - rec.re
            if not (zlo <= z1 < zhi and mlo <= m4 < mhi):
                nsteps += _resolve_kinks(rec, t, s, h, 0.0, 0.0, law, False, s_new, s_x, s_y, lid, ins, W)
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
                s[o + 6] = s[6]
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
            tgo_est = time_to_go(lid, t, law)
            tau_now = math.nan
            if sense_tau and nupd > 0:
                gk = _guidance_phase(gph, gnph, t)
                gmdot = gph[gk, PH_MDOT]
                window = t - t_cyc
                if gmdot > 0.0 and window > eps_t:
                    vexg = gph[gk, PH_VEX]
                    tau_nom = guidance_mass(t, rec.g_m0, gph, gnph, gjett) / gmdot
                    t_ign = gph[gk, PH_T0]
                    tau_now = tau_nom
                    if t - window >= t_ign - eps_t:
                        a_m = sensed_mean_accel(rec, s[o + 7] - c_cyc[0], s[o + 8] - c_cyc[1],
                                                s[o + 9] - c_cyc[2], window, nupd)
                        tau_s = tau_from_dv(a_m * window, window, vexg)
                        w = 0.0
                        if rec.blend > 0.0:
                            w = min(1.0, max(0.0, 1.0 - (t - t_ign) / rec.blend))
                        tau_now = w * tau_nom + (1.0 - w) * tau_s
            t_cyc = t
            c_cyc[0] = s[o + 7]
            c_cyc[1] = s[o + 8]
            c_cyc[2] = s[o + 9]
            if nupd == 0 or tgo_est >= rec.hold:
                ok, nit = solve(rec, lid, t, s[o:], gph, gnph, gjett, tau_now, nupd, law, law_try, work)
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
        if t + h >= horizon:
            horizon = fill_to(ins, W, rec.seed, t + h)
        # the truth's RK4 or the INS's step, each called here: through the dispatcher core.flight.step
        # (numba keeps it out of line) perfect navigation ran 1.4x slower (core.flight._rk4_ins: the INS's)
        if nav_on:
            sax, say, saz, sq, m4 = _rk4_ins(rec, t, s, h, F, mdot, law, thrusting, s_new, atmo, lid, ins, W)
        else:
            sax, say, saz, sq, m4 = _rk4(rec, t, s, h, F, mdot, law, thrusting, s_new, atmo, lid)
        nsteps += 1
        r1 = math.sqrt(s_new[0] * s_new[0] + s_new[1] * s_new[1] + s_new[2] * s_new[2])  # |r| at the step end
        if atmo and zlo < Z_ATMO_TOP:
            z1 = r1 - rec.re
            if not (zlo <= z1 < zhi and (mlo <= m4 < mhi or z1 >= Z_ATMO_TOP)):
                nsteps += _resolve_kinks(rec, t, s, h, F, mdot, law, thrusting, s_new, s_x, s_y, lid, ins, W)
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
        tgo_now = time_to_go(lid, tn, law)
        if thrusting and kph == last_burn and tgo_now < rec.arm and rec.cut_mode == 0:
            armed += 1
            if armed == 1:
                fb = _ev2o(rec, s, o)
            fc = _ev2o(rec, s_new, o)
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
                hc, cit = _brent_cutoff(rec, t0, s_b, tn - t0, F, mdot, law, s_new, ins, W)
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
                a_m = sensed_mean_accel(rec, s_new[o + 7] - s[o + 7], s_new[o + 8] - s[o + 8],
                                        s_new[o + 9] - s[o + 9], h, 1000000000 + nsteps)
                tau_e = tau_from_dv(a_m * h, h, vexg)
                dtc = predict_cutoff(rec, s_new[o:], tau_e, vexg)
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
def _run_ct(recs, i, out, traj, do_rec):
    """:func:`_run` and the thrust outputs that follow from the stage sequence
    (:func:`core.sim_eguidance.thrust_outputs_igm`): one run of a constant-thrust law."""
    n = _run(recs, i, out, traj, do_rec)
    thrust_outputs_igm(recs[i], out, i)
    return n


@jit
def run_one(recs, i, out, traj, do_rec):
    """Fly run ``i`` of ``recs`` into ``out[i]`` with its law's run loop; return the trajectory rows.

    The run-loop dispatch: E guidance (throttled) has its own loop
    (:func:`core.sim_eguidance.run_eg`, which fills its thrust outputs); every
    other law flies :func:`_run` at the rated thrust (:func:`_run_ct`).  A
    batch of one kind only takes that kind's kernel (:func:`_batch`,
    :func:`core.sim_eguidance.batch`), so that a process loads only the kernels
    its campaign uses.
    """
    if recs[i].law == LAW_E_GUIDANCE:
        return run_eg(recs, i, out, traj, do_rec)
    return _run_ct(recs, i, out, traj, do_rec)


@jit
def _batch(recs, out):
    """Every run of ``recs``, none of them E guidance (:func:`_run_ct`)."""
    dummy = np.zeros((1, NTRAJ))
    for i in range(recs.shape[0]):
        _run_ct(recs, i, out, dummy, False)


@jit
def _batch_mixed(recs, out):
    """Every run of ``recs``, E guidance among them (:func:`run_one`)."""
    dummy = np.zeros((1, NTRAJ))
    for i in range(recs.shape[0]):
        run_one(recs, i, out, dummy, False)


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
    eg = recs["law"] == LAW_E_GUIDANCE
    if eg.all() and eg.size:
        eg_batch(recs, out)
    elif eg.any():
        _batch_mixed(recs, out)
    else:
        _batch(recs, out)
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
    run = run_eg if recs[0]["law"] == LAW_E_GUIDANCE else _run_ct  # the kernel of its law only
    if trajectory:
        r = recs[0]
        nmax = int((r["tmax"] + r["drop"]) / r["dt"] / max(1, r["rec_every"])) + 64
        nmax += int((r["tmax"] + 1.0) / r["upd"]) + 4 * MAX_STAGES
        traj = np.zeros((nmax, NTRAJ))
        n = run(recs, 0, out, traj, True)
        return out, traj[:n].copy()
    run(recs, 0, out, np.zeros((1, NTRAJ)), False)
    return out, None
