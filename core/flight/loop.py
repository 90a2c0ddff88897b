"""The run loop: one ascent from release to orbit insertion, for every guidance law.

:func:`fly` integrates a run through its phases (:mod:`core.flight.phases`: the
release drop, then the burns and coasts of the stage sequence) with fixed-step
RK4 (:func:`core.dynamics.advance`, thesis eqs 2.27-2.29) and exact events:

* phase ends (burnout, jettison, coast end, ignition), guidance cycles and
  scheduled cut-offs are times; the step is shortened so that each lands on a
  step boundary, and the phase's thrust is held or commanded over every step;
* events inside a step are located: a step that crossed a kink of the
  right-hand side is re-taken in parts (:func:`core.flight.kinks.resolve_kinks`);
  under commanded thrust a stage's propellant running out (bisection,
  :func:`_deplete`); the minimum of the velocity error (thesis eq 4.4,
  :func:`core.flight.cutoff.brent_cutoff`) or the cut-off predicted from the
  sensed acceleration (:func:`core.flight.cutoff.predict_cutoff`).

The guidance law is reached only through :mod:`core.guidance` (a solution at a
guidance cycle; the thrust direction, and with E guidance the thrust's
magnitude, over a step; the time to go; what it reports).  The loop is the
same for every law: a law that commands its thrust (E guidance) is integrated
with the commanded-thrust step, its stages' depletion located in flight, its
thrust extrema sampled (:func:`core.flight.outputs.thrust_outputs_commanded`).

Failures end the run with a status code (never an exception): guidance not
converged (or singular), propellant depleted, ground impact, non-finite state,
time limit.  The run's outputs are written once, at its end
(:func:`core.flight.outputs.finish`).
"""
import math

import numpy as np

from .._jit import jit
from ..dynamics import I_CNT, NS, NSI, aero_force, rhs_cmd, sensed_accel, step
from ..guidance import (
    NLAW, NWORK, commands_thrust, cutoff_mode, failure_status, final_time, init_law,
    law_outputs, resolves_at_ignition, senses_tau, solve, time_to_go,
)
from ..guidance.igm import guidance_mass
from ..models.propulsion import NPH, PH_MDOT, PH_STAGE, PH_T0, PH_T1, PH_VEX
from ..nav.accelerometer import sensed_mean_accel, tau_from_dv
from ..nav.ins import I_DR0, I_DV0, I_ON, NI, fill_to, ins_setup
from ..params import CUT_MINIMUM, CUT_PREDICTED, STATUS_DEPLETED, STATUS_GROUND, STATUS_NONFINITE, STATUS_OK, STATUS_TIMEOUT
from .cutoff import _ev2o, brent_cutoff, guidance_phase, predict_cutoff
from .kinks import Z_ATMO_TOP, kink_bounds, resolve_kinks
from .outputs import finish, limits, out_of_range, thrust_outputs_commanded, thrust_outputs_held
from .phases import NPHASES, flight_phases, guidance_phases
from .record import record

EPS_T = 1e-9  # s: an event this close to a step's end is at it


@jit
def _initial_state(rec, ins, nav_on):
    """The state at release: the truth from the record, and with an INS its view from the
    carrier's hand-over (the truth plus the hand-over errors)."""
    s = np.zeros(NSI if nav_on else NS)
    for j in range(3):
        s[j] = rec.r0[j]
        s[3 + j] = rec.v0[j]
    s[6] = rec.m0
    if nav_on:
        for j in range(3):
            s[NS + j] = rec.r0[j] + ins[I_DR0 + j]
            s[NS + 3 + j] = rec.v0[j] + ins[I_DV0 + j]
        s[NS + 6] = rec.m0
    return s


@jit
def _sensed_tau(rec, t, s, o, gph, gnph, gjett, t_cyc, c_cyc, nupd):
    """The burning stage's tau (s) for a law that senses it (flight IGM): from the accelerometer's
    mean over the last guidance cycle (:func:`core.nav.accelerometer.tau_from_dv`), blended with
    the nominal ``m / mdot`` over ``rec.blend`` seconds after ignition; the nominal one for a
    window that began before the ignition; nan in a coast or at the first cycle."""
    tau_now = math.nan
    gk = guidance_phase(gph, gnph, t)
    gmdot = gph[gk, PH_MDOT]
    window = t - t_cyc
    if gmdot > 0.0 and window > EPS_T:
        vexg = gph[gk, PH_VEX]
        tau_nom = guidance_mass(t, rec.g_m0, gph, gnph, gjett) / gmdot
        t_ign = gph[gk, PH_T0]
        tau_now = tau_nom
        if t - window >= t_ign - EPS_T:
            a_m = sensed_mean_accel(rec, s[o + I_CNT] - c_cyc[0], s[o + I_CNT + 1] - c_cyc[1],
                                    s[o + I_CNT + 2] - c_cyc[2], window, nupd)
            tau_s = tau_from_dv(a_m * window, window, vexg)
            w = 0.0
            if rec.blend > 0.0:
                w = min(1.0, max(0.0, 1.0 - (t - t_ign) / rec.blend))
            tau_now = w * tau_nom + (1.0 - w) * tau_s
    return tau_now


@jit
def _deplete(rec, lid, t, s, h, vex, fmin, fmax, clip, law, m_stage0, prop, out, atmo, ins, W):
    """Length of the commanded-thrust step from ``(t, s)`` at whose end the stage has burned
    ``prop`` (bisection, ~1e-10 s); the step of that length is left in ``out``."""
    lo = 0.0
    hi = h
    for _ in range(60):
        if hi - lo <= 1e-10 * (1.0 + h):
            break
        mid = 0.5 * (lo + hi)
        step(rec, lid, t, s, mid, 0.0, 0.0, True, True, vex, fmin, fmax, clip, law, out, atmo, ins, W)
        if m_stage0 - out[6] > prop:
            hi = mid
        else:
            lo = mid
    step(rec, lid, t, s, lo, 0.0, 0.0, True, True, vex, fmin, fmax, clip, law, out, atmo, ins, W)
    return lo


@jit
def _thrust_at(rec, law, t, s, o, F, cmd, vex, fmin, fmax, clip):
    """The thrust (N) delivered at ``(t, s)`` for the time history: held, ``F``; commanded, from
    the navigated position (:func:`core.dynamics.rhs_cmd`)."""
    if not cmd:
        return F
    return rhs_cmd(rec, law, t, s[o], s[o + 1], s[o + 2], s[3], s[4], s[5], s[6], True, vex, fmin, fmax, clip)[7]


@jit
def fly(recs, i, out, traj, do_rec):
    """Fly run ``i`` of ``recs`` into ``out[i]`` (and its time history into ``traj`` if ``do_rec``);
    return the number of time-history rows."""
    rec = recs[i]
    lid = rec.law
    cmd = commands_thrust(lid)
    cmode = cutoff_mode(rec, lid)
    sense_tau = senses_tau(rec)
    ph = np.zeros((NPHASES, NPH))
    jett = np.zeros(NPHASES)
    nph = flight_phases(rec, not cmd, ph, jett)
    last_burn = nph - 1
    gph = np.zeros((NPHASES, NPH))
    gjett = np.zeros(NPHASES)
    gnph = guidance_phases(rec, gph, gjett)
    work = np.zeros((NPHASES, NWORK))
    law = np.zeros(NLAW)
    law_try = np.zeros(NLAW)
    init_law(rec, lid, law, law_try)
    # the INS (core.nav.ins): with one, the state carries its view beside the truth and the
    # guidance is given that view, from o = NS; with perfect navigation o = 0 (the truth)
    ins = np.empty(NI)
    W = ins_setup(rec, ins)
    nav_on = ins[I_ON] != 0.0
    o = NS if nav_on else 0
    horizon = fill_to(ins, W, rec.seed, -rec.drop) if nav_on else math.inf  # noise nodes filled up to here
    s = _initial_state(rec, ins, nav_on)
    n_s = s.shape[0]
    s_new = np.zeros(n_s)
    s_a = np.zeros(n_s)
    s_b = np.zeros(n_s)
    s_x = np.zeros(n_s)
    s_y = np.zeros(n_s)
    dt = rec.dt
    atmo = rec.atmo_on != 0
    # bounds of the current altitude zone and Cd-slope interval (a step that leaves them may
    # have crossed a kink of the right-hand side: resolve_kinks)
    zlo, zhi, mlo, mhi = kink_bounds(rec, s)
    acc = np.array([math.inf, -math.inf, math.inf, -math.inf, 0.0])  # commanded thrust's extrema (outputs)
    nrec = 0
    nsteps = 0
    maxq = 0.0
    maxa = 0.0
    tau_true = math.nan
    kph = 0
    m_ign = rec.m0
    m_stage0 = rec.m0
    jettisoned = 0.0
    impulse = 0.0
    nupd = 0
    itmax = 0
    itlast = 0
    next_guid = 0.0
    solve_now = False
    ignited = False
    dry = False  # the burning stage ran out of propellant before its burnout time (commanded thrust)
    armed = 0  # armed step ends seen (the cut-off's bracket)
    fb = 0.0
    ta = 0.0
    t_cyc = 0.0  # time of the previous guidance cycle
    c_cyc = np.zeros(3)  # sensed-velocity counter at the previous guidance cycle
    t_cut = final_time(rec, lid)  # the cut-off's time, when known (E guidance; the predicted cut-off)
    status = STATUS_OK
    tof = math.nan
    cut_it = 0
    t = -rec.drop
    if do_rec:
        nrec = record(rec, lid, traj, nrec, t, s, law, False, 0.0, -1.0)
    while True:
        # ---- phase ends that are due: jettison, ignition ---------------------------------
        while kph < nph and t >= ph[kph, PH_T1] - EPS_T:
            if ph[kph, PH_MDOT] > 0.0:
                s[6] -= jett[kph]
                s[o + 6] = s[6]
                jettisoned += jett[kph]
            if kph == 0:  # the end of the drop: ignition of the first stage
                t = 0.0
                m_ign = s[6]
            kph += 1
            armed = 0
            dry = False
            if kph < nph and ph[kph, PH_MDOT] > 0.0:
                m_stage0 = s[6]
                solve_now = resolves_at_ignition(lid)
                ignited = True
        # ---- the run's end at t ---------------------------------------------------------
        if t >= t_cut - EPS_T:  # the cut-off at a time: the law's final time, or the predicted one
            stage = ph[min(kph, nph - 1), PH_STAGE]
            if cmd:  # after the step that reached it: the engine is off
                if do_rec:
                    nrec = record(rec, lid, traj, nrec, t, s, law, False, 0.0, stage)
            else:
                F = ph[kph, PH_MDOT] * ph[kph, PH_VEX]
                aa, qq = sensed_accel(rec, t, s, F, law, True)
                maxa = max(maxa, aa)
                if do_rec:
                    nrec = record(rec, lid, traj, nrec, t, s, law, True, F, stage)
            tof = t
            break
        if kph >= nph:
            status = STATUS_DEPLETED
            break
        mdot = ph[kph, PH_MDOT]
        thrusting = mdot > 0.0 and not dry
        vex = ph[kph, PH_VEX]
        F = mdot * vex
        stage = int(ph[kph, PH_STAGE])
        fmin = 0.0
        fmax = 0.0
        if cmd and mdot > 0.0:
            fmin, fmax = limits(rec, stage, F)
        # ---- guidance cycle ----------------------------------------------------------------
        if t >= next_guid - EPS_T or solve_now:
            tgo_est = time_to_go(lid, t, law)
            tau_now = math.nan
            if sense_tau and nupd > 0:
                tau_now = _sensed_tau(rec, t, s, o, gph, gnph, gjett, t_cyc, c_cyc, nupd)
            t_cyc = t
            for j in range(3):
                c_cyc[j] = s[o + I_CNT + j]
            if nupd == 0 or tgo_est >= rec.hold:
                ok, nit = solve(rec, lid, t, s[o:], gph, gnph, gjett, tau_now, nupd, law, law_try, work)
                nupd += 1
                itlast = nit
                itmax = max(itmax, nit)
                law[:] = law_try
                if not cmd:
                    tau_true = s[6] / mdot if thrusting else math.nan
                if not ok:
                    status = failure_status(lid)
                    break
            while next_guid <= t + EPS_T:
                next_guid += rec.upd
            solve_now = False
        if cmd and ignited and do_rec and thrusting:
            # a second row at the ignition time, with the thrust now on (the jump of the history)
            nrec = record(rec, lid, traj, nrec, t, s, law, True,
                          _thrust_at(rec, law, t, s, o, F, cmd, vex, fmin, fmax, rec.eg_clip != 0), stage)
        ignited = False
        if t >= rec.tmax - EPS_T:
            status = STATUS_TIMEOUT
            break
        # ---- the next step, shortened to land on the next event -----------------------------------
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
        clip = rec.eg_clip != 0
        sax, say, saz, sq, m4, f1, f2, f3, f4 = step(rec, lid, t, s, h, F, mdot, thrusting, cmd, vex, fmin, fmax,
                                                     clip, law, s_new, atmo, ins, W)
        nsteps += 1
        if not math.isfinite(s_new[0] + s_new[1] + s_new[2] + s_new[3] + s_new[4] + s_new[5] + s_new[6]):
            # a NaN or inf anywhere (e.g. a drag scale of 1e300) is the run's failure
            maxq = max(maxq, sq)
            maxa = max(maxa, math.sqrt(sax * sax + say * say + saz * saz))
            status = STATUS_NONFINITE
            break
        flameout = False
        if cmd and thrusting and m_stage0 - s_new[6] > rec.st_prop[stage]:
            # the stage runs dry inside this step: end the step there
            h = _deplete(rec, lid, t, s, h, vex, fmin, fmax, clip, law, m_stage0, rec.st_prop[stage], s_new,
                         atmo, ins, W)
            sax, say, saz, sq, m4, f1, f2, f3, f4 = step(rec, lid, t, s, h, F, mdot, True, True, vex, fmin, fmax,
                                                         clip, law, s_new, atmo, ins, W)
            tn = t + h
            flameout = True
        r1 = math.sqrt(s_new[0] * s_new[0] + s_new[1] * s_new[1] + s_new[2] * s_new[2])  # |r| at the step end
        if atmo and zlo < Z_ATMO_TOP and not cmd:
            z1 = r1 - rec.re
            if not (zlo <= z1 < zhi and (mlo <= m4 < mhi or z1 >= Z_ATMO_TOP)):
                nsteps += resolve_kinks(rec, lid, t, s, h, F, mdot, thrusting, cmd, vex, fmin, fmax, clip, law,
                                        s_new, s_x, s_y, ins, W)
                zlo, zhi, mlo, mhi = kink_bounds(rec, s_new)
                r1 = math.sqrt(s_new[0] * s_new[0] + s_new[1] * s_new[1] + s_new[2] * s_new[2])
        # q and sensed acceleration at the step start (from k1); the values before this step are
        # kept in case the cut-off turns out to lie before its start
        maxq_prev = maxq
        maxa_prev = maxa
        if kph == 0:
            # the drop: the state at the step's end (E guidance: and at its start)
            if cmd:
                dx, dy, dz, qq, _ = aero_force(rec, s_new[0], s_new[1], s_new[2], s_new[3], s_new[4], s_new[5])
                maxq = max(maxq, qq, sq)
                maxa = max(maxa, math.sqrt(dx * dx + dy * dy + dz * dz) / s_new[6],
                           math.sqrt(sax * sax + say * say + saz * saz))
            else:
                aa, qq = sensed_accel(rec, tn, s_new, 0.0, law, False)
                maxq = max(maxq, qq)
                maxa = max(maxa, aa)
        else:
            maxq = max(maxq, sq)
            maxa = max(maxa, math.sqrt(sax * sax + say * say + saz * saz))
        if cmd and thrusting and h > 0.0:
            acc[0] = min(acc[0], f1, f2, f3, f4)
            acc[1] = max(acc[1], f1, f2, f3, f4)
            acc[2] = min(acc[2], min(f1, f2, f3, f4) / F)
            acc[3] = max(acc[3], max(f1, f2, f3, f4) / F)
            acc[4] += h / 6.0 * (out_of_range(f1, fmin, fmax) + 2.0 * out_of_range(f2, fmin, fmax)
                                 + 2.0 * out_of_range(f3, fmin, fmax) + out_of_range(f4, fmin, fmax))
        # ---- the cut-off: the minimum of |eps_v| (armed in the last burn when the time to go is short)
        tgo_now = time_to_go(lid, tn, law)
        if thrusting and kph == last_burn and tgo_now < rec.arm and cmode == CUT_MINIMUM:
            armed += 1
            if armed == 1:
                fb = _ev2o(rec, s, o)
            fc = _ev2o(rec, s_new, o)
            if armed >= 2 and fc > fb:
                # thesis eq 4.4: the minimum of |eps_v| is bracketed in [ta, tn] by the last three
                # step ends (or in [t, tn] on the first armed pair); locate it inside the step
                if armed >= 3:
                    t0 = ta
                    s_b[:] = s_a
                else:
                    t0 = t
                    s_b[:] = s
                hc, cit = brent_cutoff(rec, t0, s_b, tn - t0, F, mdot, law, s_new, ins, W)
                tcut = t0 + hc
                impulse += F * (tcut - t)  # negative when the cut-off is before t
                if tcut < t:
                    # the step end at t was never reached: forget it
                    maxq = maxq_prev
                    maxa = maxa_prev
                    while do_rec and nrec > 0 and traj[nrec - 1, 0] > tcut:
                        nrec -= 1
                s[:] = s_new
                aa, qq = sensed_accel(rec, tcut, s, F, law, True)
                maxa = max(maxa, aa)
                if do_rec:
                    nrec = record(rec, lid, traj, nrec, tcut, s, law, True, F, ph[kph, PH_STAGE])
                t = tcut
                tof = tcut
                cut_it = cit
                break
            # still decreasing: this step's start becomes the bracket's first point
            s_a[:] = s
            ta = t
            fb = fc
        else:
            armed = 0
        if cmode == CUT_PREDICTED and thrusting and h > EPS_T and math.isinf(t_cut):
            gk = guidance_phase(gph, gnph, tn)
            if gk == gnph - 1 and tgo_now < rec.arm:
                # minor loop: time the cut-off from the sensed acceleration of this step
                vexg = gph[gk, PH_VEX]
                a_m = sensed_mean_accel(rec, s_new[o + I_CNT] - s[o + I_CNT], s_new[o + I_CNT + 1] - s[o + I_CNT + 1],
                                        s_new[o + I_CNT + 2] - s[o + I_CNT + 2], h, 1000000000 + nsteps)
                tau_e = tau_from_dv(a_m * h, h, vexg)
                dtc = predict_cutoff(rec, s_new[o:], tau_e, vexg)
                if dtc <= dt:
                    t_cut = tn + dtc
        if not cmd:
            impulse += F * h
        s, s_new = s_new, s
        t = tn
        if do_rec and (kph == 0 or nsteps % rec.rec_every == 0 or abs(t - t_ev) < EPS_T or flameout):
            on = thrusting and not flameout
            nrec = record(rec, lid, traj, nrec, t, s, law, on,
                          _thrust_at(rec, law, t, s, o, F, cmd, vex, fmin, fmax, clip) if on else 0.0, ph[kph, PH_STAGE])
        if flameout:
            if kph == nph - 1 or not math.isfinite(ph[kph, PH_T1]):
                status = STATUS_DEPLETED
                break
            dry = True
        if r1 < rec.re:
            status = STATUS_GROUND
            break
    gam, tgo, tau = law_outputs(lid, law)
    finish(rec, out, i, status, t, s, m_ign, jettisoned, impulse + s[10], maxq, maxa, nupd, itmax, itlast,
           gam, tgo, tau, cut_it, nsteps, tof, tau_true)
    if cmd:
        thrust_outputs_commanded(rec, out, i, s, ph, nph, kph, m_stage0, acc)
    else:
        thrust_outputs_held(rec, out, i)
    return nrec
