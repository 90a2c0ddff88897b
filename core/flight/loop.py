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

from .._jit import jit, jit_noalloc
from ..dynamics import I_CNT, I_IMP, NS, NSI, advance, aero_force, rhs_cmd, sensed_accel, step
from ..guidance import (
    NLAW, NWORK, commands_thrust, cutoff_mode, failure_status, final_time, init_law,
    law_outputs, resolves_at_ignition, senses_tau, solve, time_to_go,
)
from ..guidance.igm import guidance_mass
from ..models.propulsion import NPH, PH_F, PH_MASK, PH_MDOT, PH_MODEL, PH_STAGE, PH_T0, PH_T1, PH_VEX
from ..nav.accelerometer import sensed_mean_accel, tau_from_dv
from ..nav.ins import I_DR0, I_DV0, I_ON, NI, fill_to, ins_setup
from ..params import (CUT_MINIMUM, CUT_NONE, CUT_PREDICTED, EV_DROP, EV_GUIDE, LAW_OPEN_LOOP, MAX_EVENTS, MAX_GROUPS,
                      STATUS_DEPLETED,
                      STATUS_GROUND, STATUS_NONFINITE, STATUS_OK, STATUS_TIMEOUT, TR_ALTITUDE, TR_Q)
from .cutoff import _ev2o, brent_cutoff, guidance_phase, predict_cutoff
from .kinks import Z_ATMO_TOP, kink_bounds, resolve_kinks
from .outputs import finish, limits, out_of_range, thrust_outputs_commanded, thrust_outputs_held, thrust_outputs_sets
from .phases import NPHASES, flight_phases, guidance_phases
from .sequence import NPHASES_V2, condition_events, guidance_start, sequence_phases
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


@jit_noalloc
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


@jit_noalloc
def _deplete(rec, lid, t, s, h, thr, law, m_stage0, prop, out, atmo, ins, W, t_ign):
    """Length of the commanded-thrust step from ``(t, s)`` at whose end the stage has burned
    ``prop`` (bisection, ~1e-10 s); the step of that length is left in ``out``."""
    lo = 0.0
    hi = h
    for _ in range(60):
        if hi - lo <= 1e-10 * (1.0 + h):
            break
        mid = 0.5 * (lo + hi)
        step(rec, lid, t, s, mid, thr, law, out, atmo, ins, W, t_ign)
        if m_stage0 - out[6] > prop:
            hi = mid
        else:
            lo = mid
    step(rec, lid, t, s, lo, thr, law, out, atmo, ins, W, t_ign)
    return lo


@jit
def _thrust_at(rec, law, t, s, o, F, cmd, vex, fmin, fmax, clip):
    """The thrust (N) delivered at ``(t, s)`` for the time history: held, ``F``; commanded, from
    the navigated position (:func:`core.dynamics.rhs_cmd`)."""
    if not cmd:
        return F
    return rhs_cmd(rec, law, t, s[o], s[o + 1], s[o + 2], s[3], s[4], s[5], s[6], True, vex, fmin, fmax, clip)[7]


#: the loop's state that its helpers share (one record per run; the values every step touches --
#: the time, the step count, the extrema, the impulse, the kink bounds -- stay locals of :func:`fly`)
LOOP = np.dtype([
    ("kph", "i8"),  # the phase being flown (row of the phase table)
    ("m_ign", "f8"),  # mass at ignition, kg
    ("m_stage0", "f8"),  # mass at the burning stage's ignition, kg
    ("jettisoned", "f8"),  # mass dropped so far, kg
    ("nupd", "i8"),  # guidance solutions so far
    ("itmax", "i8"),  # largest iteration count of a solution
    ("itlast", "i8"),  # iteration count of the last solution
    ("next_guid", "f8"),  # time of the next guidance cycle, s
    ("t_cyc", "f8"),  # time of the previous guidance cycle, s
    ("c_cyc", "f8", (3,)),  # the sensed-velocity counter at the previous cycle, m/s
    ("tau_true", "f8"),  # the true m / mdot at the last solution, s
    ("t_cut", "f8"),  # the cut-off's time when known (the law's final time, the predicted one), s
    ("solve_now", "b1"),  # solve at the next pass whatever the cycle (an ignition)
    ("ignited", "b1"),  # a stage has just ignited
    ("dry", "b1"),  # the burning stage ran out of propellant before its burnout time (commanded thrust)
    ("armed", "i8"),  # armed step ends seen (the cut-off's bracket)
    ("fb", "f8"),  # |eps_v|^2 at the bracket's first point
    ("ta", "f8"),  # time of the bracket's first point, s
    ("status", "i8"),  # the run's status (core.params.STATUS)
    ("tof", "f8"),  # time of flight (cut-off), s
    ("cut_it", "i8"),  # iterations of the cut-off's location
    ("nrec", "i8"),  # time-history rows written
    ("acc", "f8", (5,)),  # commanded thrust: smallest, largest (N), as fractions of rated; time out of range (s)
    ("dvt", "f8"),  # int F/m dt over the held-thrust steps of a vehicle of description 2, m/s
    ("ncond", "i8"),  # events located in flight (description 2)
    ("cond", "i8", (MAX_EVENTS,)),  # their indices
    ("cfired", "i8", (MAX_EVENTS,)),  # 1: fired
    ("carmed", "i8", (MAX_EVENTS,)),  # 1: a dynamic-pressure event armed (q reached its value)
    ("pending", "i8"),  # the event located in the step just taken, to fire at its end (-1: none)
])


@jit_noalloc
def _phase_ends(rec, lid, ph, jett, nph, t, s, o, L):
    """The phase ends due at ``t``: a burn's jettison, the drop's end (ignition at ``t = 0``), the
    next stage's ignition.  Returns the time (``0.0`` exactly at the drop's end)."""
    while L.kph < nph and t >= ph[L.kph, PH_T1] - EPS_T:
        k = L.kph
        if jett[k] != 0.0:  # what the phase's end drops (a burnt-out stage, a set of boosters, a fairing)
            s[6] -= jett[k]
            s[o + 6] = s[6]
            L.jettisoned += jett[k]
        if k == 0:  # the end of the drop: ignition of the first stage
            t = 0.0
            L.m_ign = s[6]
        L.kph = k + 1
        L.armed = 0
        L.dry = False
        if k + 1 < nph and ph[k + 1, PH_MDOT] > 0.0:
            L.m_stage0 = s[6]
            L.solve_now = resolves_at_ignition(lid)
            L.ignited = True
    return t


@jit
def _cut_at_time(rec, lid, cmd, ph, nph, t, s, law, traj, do_rec, L, maxa):
    """The cut-off at a known time (the law's final time, or the predicted one) reached at ``t``;
    returns the maximum sensed acceleration with the cut-off state's."""
    stage = ph[min(L.kph, nph - 1), PH_STAGE]
    if cmd:  # after the step that reached it: the engine is off
        if do_rec:
            L.nrec = record(rec, lid, traj, L.nrec, t, s, law, False, 0.0, stage)
        return maxa
    F = ph[L.kph, PH_MDOT] * ph[L.kph, PH_VEX]
    aa, qq = sensed_accel(rec, t, s, F, law, True)
    if do_rec:
        L.nrec = record(rec, lid, traj, L.nrec, t, s, law, True, F, stage)
    return max(maxa, aa)


@jit_noalloc
def _guidance_cycle(rec, lid, cmd, t, s, o, gph, gnph, gjett, law, law_try, work, mdot, thrusting, L):
    """A guidance cycle at ``t``: tau sensed for a law that senses it, the solution (not once less
    than ``rec.hold`` is left), the next cycle's time.  Returns False if the solution failed."""
    tgo_est = time_to_go(lid, t, law)
    tau_now = math.nan
    if senses_tau(rec) and L.nupd > 0:
        tau_now = _sensed_tau(rec, t, s, o, gph, gnph, gjett, L.t_cyc, L.c_cyc, L.nupd)
    L.t_cyc = t
    for j in range(3):
        L.c_cyc[j] = s[o + I_CNT + j]
    if L.nupd == 0 or tgo_est >= rec.hold:
        ok, nit = solve(rec, lid, t, s[o:], gph, gnph, gjett, tau_now, L.nupd, law, law_try, work)
        L.nupd += 1
        L.itlast = nit
        L.itmax = max(L.itmax, nit)
        for j in range(law.shape[0]):
            law[j] = law_try[j]
        if not cmd:
            L.tau_true = s[6] / mdot if thrusting else math.nan
        if not ok:
            L.status = failure_status(lid)
            return False
    while L.next_guid <= t + EPS_T:
        L.next_guid += rec.upd
    L.solve_now = False
    return True


@jit_noalloc
def _sample_thrust(acc, h, F, fmin, fmax, f1, f2, f3, f4):
    """The commanded thrust's extrema and time out of the engine's range, with a step's four
    right-hand-side evaluations (``F``: the rated thrust; RK4 quadrature of the indicator)."""
    acc[0] = min(acc[0], f1, f2, f3, f4)
    acc[1] = max(acc[1], f1, f2, f3, f4)
    acc[2] = min(acc[2], min(f1, f2, f3, f4) / F)
    acc[3] = max(acc[3], max(f1, f2, f3, f4) / F)
    acc[4] += h / 6.0 * (out_of_range(f1, fmin, fmax) + 2.0 * out_of_range(f2, fmin, fmax)
                         + 2.0 * out_of_range(f3, fmin, fmax) + out_of_range(f4, fmin, fmax))


@jit_noalloc
def _minimum_cutoff(rec, t, tn, s, s_new, s_a, s_b, o, thr, law, ins, W, L, t_ign):
    """The cut-off at the minimum of ``|eps_v|`` (thesis eq 4.4), once armed: a step end where it
    grew brackets the minimum by the last three step ends (or ``[t, tn]`` on the first armed pair),
    located inside the step (:func:`core.flight.cutoff.brent_cutoff`) into ``s_new``.  Returns the
    cut-off's time, or nan while it still decreases."""
    L.armed += 1
    if L.armed == 1:
        L.fb = _ev2o(rec, s, o)
    fc = _ev2o(rec, s_new, o)
    if L.armed >= 2 and fc > L.fb:
        if L.armed >= 3:
            t0 = L.ta
            for j in range(s_b.shape[0]):
                s_b[j] = s_a[j]
        else:
            t0 = t
            for j in range(s_b.shape[0]):
                s_b[j] = s[j]
        hc, cit = brent_cutoff(rec, t0, s_b, tn - t0, thr, law, s_new, ins, W, t_ign)
        L.cut_it = cit
        return t0 + hc
    # still decreasing: this step's start becomes the bracket's first point
    for j in range(s_a.shape[0]):
        s_a[j] = s[j]
    L.ta = t
    L.fb = fc
    return math.nan


@jit
def _at_minimum(rec, lid, traj, do_rec, tcut, s, s_new, law, F, stage, L, maxa):
    """The run cut off at the minimum located at ``tcut`` (its state in ``s_new``, copied to ``s``):
    the time history's rows past it dropped and its row written, the time of flight set; returns
    the maximum sensed acceleration with the cut-off state's (the thrust still on)."""
    while do_rec and L.nrec > 0 and traj[L.nrec - 1, 0] > tcut:
        L.nrec -= 1
    for j in range(s.shape[0]):
        s[j] = s_new[j]
    aa, qq = sensed_accel(rec, tcut, s, F, law, True)
    if do_rec:
        L.nrec = record(rec, lid, traj, L.nrec, tcut, s, law, True, F, stage)
    L.tof = tcut
    return max(maxa, aa)


@jit_noalloc(inline="always")
def _minor_loop(rec, tn, h, s, s_new, o, gph, gnph, nsteps, tgo_now):
    """Flight IGM's minor loop (``cut_mode = "predicted"``): the cut-off's time from the sensed
    acceleration of the step just taken when it falls within the next step, else inf."""
    gk = guidance_phase(gph, gnph, tn)
    if gk == gnph - 1 and tgo_now < rec.arm:
        vexg = gph[gk, PH_VEX]
        a_m = sensed_mean_accel(rec, s_new[o + I_CNT] - s[o + I_CNT], s_new[o + I_CNT + 1] - s[o + I_CNT + 1],
                                s_new[o + I_CNT + 2] - s[o + I_CNT + 2], h, 1000000000 + nsteps)
        tau_e = tau_from_dv(a_m * h, h, vexg)
        dtc = predict_cutoff(rec, s_new, o, tau_e, vexg)
        if dtc <= rec.dt:
            return tn + dtc
    return math.inf


@jit_noalloc
def _condition_value(rec, e, x):
    """How far a state ``x`` is past the condition of event ``e``: the altitude less its value (m),
    or the dynamic pressure's value less the pressure (Pa); the condition is met at >= 0."""
    r = math.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2])
    if rec.ev_trig[e] == TR_ALTITUDE:
        return r - rec.re - rec.ev_value[e]
    q = aero_force(rec, x[0], x[1], x[2], x[3], x[4], x[5])[3]
    return rec.ev_value[e] - q


@jit_noalloc
def _locate_condition(rec, lid, t, s, h, thr, law, s_new, s_x, atmo, ins, W, t_ign, L):
    """The events of description 2 met in flight, checked over the step ``(t, s) -> s_new`` of
    length ``h``: an altitude reached, or the dynamic pressure fallen below its value after reaching
    it.  The earliest one met is located inside the step (bisection on the step's length, ~1e-9 s)
    and the step re-taken to it into ``s_new``; ``L.pending`` is its index (-1 if none).  Returns
    the step's length."""
    L.pending = -1
    first = -1
    for c in range(L.ncond):
        e = L.cond[c]
        if L.cfired[c] != 0:
            continue
        if rec.ev_trig[e] == TR_Q and L.carmed[c] == 0:
            if _condition_value(rec, e, s_new) <= 0.0:
                L.carmed[c] = 1  # q has reached its value: from now on its fall below it is the event
            continue
        if _condition_value(rec, e, s_new) >= 0.0:
            first = c if first < 0 else first
    if first < 0:
        return h
    e = L.cond[first]
    lo = 0.0
    hi = h
    for _ in range(60):
        if hi - lo <= 1e-9 * (1.0 + h):
            break
        mid = 0.5 * (lo + hi)
        step(rec, lid, t, s, mid, thr, law, s_x, atmo, ins, W, t_ign)
        if _condition_value(rec, e, s_x) >= 0.0:
            hi = mid
        else:
            lo = mid
    step(rec, lid, t, s, hi, thr, law, s_new, atmo, ins, W, t_ign)
    L.cfired[first] = 1
    L.pending = e
    return hi


@jit_noalloc
def _fire(rec, e, t, s, o, L):
    """The action of event ``e`` located in flight, at ``t``: a mass dropped from ``s``, or the
    closed-loop guidance started (its first cycle at ``t``)."""
    if rec.ev_kind[e] == EV_DROP:
        s[6] -= rec.ev_mass[e]
        s[o + 6] = s[6]
        L.jettisoned += rec.ev_mass[e]
    elif rec.ev_kind[e] == EV_GUIDE:
        L.next_guid = t


@jit
def _setup(rec, cmd):
    """A run's tables, law state, INS and loop state at release:
    ``(ph, jett, nph, gph, gjett, gnph, work, law, law_try, ins, W, s, L, t_ign)``.

    The phases of the stages (:func:`core.flight.phases.flight_phases`) or, for a vehicle of
    description 2, of its engine sets and events (:func:`core.flight.sequence.sequence_phases`),
    the truth's and the guidance's; ``t_ign``: each engine set's ignition time (s)."""
    rows = NPHASES_V2 if rec.v2 != 0 else NPHASES
    ph = np.zeros((rows, NPH))
    jett = np.zeros(rows)
    gph = np.zeros((rows, NPH))
    gjett = np.zeros(rows)
    t_ign = np.zeros(MAX_GROUPS)
    if rec.v2 != 0:
        t_bo = np.zeros(MAX_GROUPS)
        nph = sequence_phases(rec, rec.gr_prop, rec.gr_mdot, rec.gr_tvac, rec.gr_dry, True, ph, jett, t_ign, t_bo)
        g_ign = np.zeros(MAX_GROUPS)
        gnph = sequence_phases(rec, rec.g_gr_prop, rec.g_gr_mdot, rec.g_gr_tvac, rec.g_gr_dry, False, gph, gjett,
                               g_ign, t_bo)
    else:
        nph = flight_phases(rec, not cmd, ph, jett)
        gnph = guidance_phases(rec, gph, gjett)
    work = np.zeros((rows, NWORK))
    law = np.zeros(NLAW)
    law_try = np.zeros(NLAW)
    init_law(rec, rec.law, law, law_try)
    ins = np.empty(NI)
    W = ins_setup(rec, ins)
    s = _initial_state(rec, ins, ins[I_ON] != 0.0)
    Ls = np.zeros(1, dtype=LOOP)
    L = Ls[0]
    L.m_ign = rec.m0
    L.m_stage0 = rec.m0
    L.tau_true = math.nan
    L.t_cut = final_time(rec, rec.law)
    L.status = STATUS_OK
    L.tof = math.nan
    L.acc[0] = math.inf
    L.acc[1] = -math.inf
    L.acc[2] = math.inf
    L.acc[3] = -math.inf
    L.pending = -1
    if rec.v2 != 0:
        L.next_guid = guidance_start(rec) if rec.law != LAW_OPEN_LOOP else math.inf
        L.ncond = condition_events(rec, L.cond)
    return ph, jett, nph, gph, gjett, gnph, work, law, law_try, ins, W, s, Ls, t_ign


@jit
def _finish_run(rec, out, i, cmd, t, s, ph, nph, law, L, maxq, maxa, impulse, nsteps, t_ign):
    """The output record of the run that ended at ``(t, s)`` (:func:`core.flight.outputs.finish`
    and the thrust outputs of its thrust model)."""
    if L.status != STATUS_GROUND and L.status != STATUS_NONFINITE:
        # the extrema with the state where the run ended (not one below the ground): its q, and its
        # drag (the thrust at a cut-off is counted where the cut-off is found)
        aa, qq = sensed_accel(rec, t, s, 0.0, law, False)
        maxq = max(maxq, qq)
        maxa = max(maxa, aa)
    gam, tgo, tau = law_outputs(rec.law, law)
    finish(rec, out, i, L.status, t, s, L.m_ign, L.jettisoned, impulse + s[I_IMP], maxq, maxa, L.nupd, L.itmax,
           L.itlast, gam, tgo, tau, L.cut_it, nsteps, L.tof, L.tau_true)
    if rec.v2 != 0:
        thrust_outputs_sets(rec, out, i, s, ph, nph, L.dvt, t_ign)
    elif cmd:
        thrust_outputs_commanded(rec, out, i, s, ph, nph, L.kph, L.m_stage0, L.acc)
    else:
        thrust_outputs_held(rec, out, i)


@jit
def fly(recs, i, out, traj, do_rec):
    """Fly run ``i`` of ``recs`` into ``out[i]`` (and its time history into ``traj`` if ``do_rec``);
    return the number of time-history rows.

    Allocates the run's arrays (:func:`_setup`), flies it (:func:`_loop`, compiled without
    reference counting: nothing in it allocates) and writes its outputs (:func:`_finish_run`).
    """
    rec = recs[i]
    cmd = commands_thrust(rec.law)
    ph, jett, nph, gph, gjett, gnph, work, law, law_try, ins, W, s, Ls, t_ign = _setup(rec, cmd)
    n = s.shape[0]
    s_new = np.zeros(n)
    s_a = np.zeros(n)
    s_b = np.zeros(n)
    s_x = np.zeros(n)
    s_y = np.zeros(n)
    s_end = np.zeros(n)
    L = Ls[0]
    t, maxq, maxa, impulse, nsteps = _loop(rec, traj, do_rec, ph, jett, nph, gph, gjett, gnph, work, law, law_try,
                                           ins, W, s, s_new, s_a, s_b, s_x, s_y, s_end, L, t_ign)
    _finish_run(rec, out, i, cmd, t, s_end, ph, nph, law, L, maxq, maxa, impulse, nsteps, t_ign)
    return L.nrec


@jit_noalloc
def _loop(rec, traj, do_rec, ph, jett, nph, gph, gjett, gnph, work, law, law_try, ins, W, s, s_new, s_a, s_b,
          s_x, s_y, s_end, L, t_ign):
    """The run from release to its end: the state at the end into ``s_end``, the loop's state in
    ``L``; returns ``(t, max q, max sensed acceleration, impulse, steps)`` at the end."""
    lid = rec.law
    cmd = commands_thrust(lid)
    cmode = cutoff_mode(rec, lid)
    # with an INS the state carries its view beside the truth, from o = NS, which the guidance is
    # given; with perfect navigation o = 0 (the truth)
    nav_on = ins[I_ON] != 0.0
    o = NS if nav_on else 0
    horizon = fill_to(ins, W, rec.seed, -rec.drop) if nav_on else math.inf  # noise nodes filled up to here
    atmo = rec.atmo_on != 0
    clip = rec.eg_clip != 0
    v2 = rec.v2 != 0  # a vehicle of engine sets and events (core.flight.sequence)
    # the altitude zone and Cd-slope interval of the state: a step that leaves them may have crossed
    # a kink of the right-hand side (resolve_kinks)
    zlo, zhi, mlo, mhi = kink_bounds(rec, s)
    nsteps = 0
    maxq = 0.0
    maxa = 0.0
    impulse = 0.0
    t = -rec.drop
    if do_rec:
        L.nrec = record(rec, lid, traj, L.nrec, t, s, law, False, 0.0, -1.0)
    while True:
        if L.kph < nph and t >= ph[L.kph, PH_T1] - EPS_T:
            t = _phase_ends(rec, lid, ph, jett, nph, t, s, o, L)
        kph = L.kph
        if t >= L.t_cut - EPS_T:
            maxa = _cut_at_time(rec, lid, cmd, ph, nph, t, s, law, traj, do_rec, L, maxa)
            L.tof = t
            break
        if kph >= nph:  # the last phase is over: the propellant is gone
            if cmode == CUT_NONE:  # the open-loop law burns to the end: that is its cut-off
                L.tof = t
            else:
                L.status = STATUS_DEPLETED
            break
        mdot = ph[kph, PH_MDOT]
        thrusting = mdot > 0.0 and not L.dry
        vex = ph[kph, PH_VEX]
        F = ph[kph, PH_F]
        stage = int(ph[kph, PH_STAGE])
        fmin = 0.0
        fmax = 0.0
        if cmd and mdot > 0.0:
            fmin, fmax = limits(rec, stage, F)
        # the thrust model: the engine model's at each RK4 stage (description 2: an exit area, a
        # thrust table), and the open-loop steering before the guidance's first solution
        gen = False
        open_loop = False
        mask = 0
        if v2:
            gen = ph[kph, PH_MODEL] != 0.0
            open_loop = thrusting and L.nupd == 0
            mask = int(ph[kph, PH_MASK])
        held = not cmd and not (thrusting and (gen or open_loop))
        thr = (F, mdot, vex, fmin, fmax, thrusting, cmd, clip, gen, open_loop, mask)
        if t >= L.next_guid - EPS_T or L.solve_now:
            if not _guidance_cycle(rec, lid, cmd, t, s, o, gph, gnph, gjett, law, law_try, work, mdot, thrusting, L):
                break
        if cmd and L.ignited and do_rec and thrusting:  # a second row at ignition, the thrust on
            L.nrec = record(rec, lid, traj, L.nrec, t, s, law, True,
                            _thrust_at(rec, law, t, s, o, F, cmd, vex, fmin, fmax, clip), stage)
        L.ignited = False
        if t >= rec.tmax - EPS_T:
            L.status = STATUS_TIMEOUT
            break
        # ---- the next step, shortened to land on the next event ------------------------------
        t_ev = min(ph[kph, PH_T1], L.next_guid, rec.tmax, L.t_cut)
        if t_ev - t <= rec.dt * (1.0 + 1e-9):
            h = t_ev - t
            tn = t_ev
        else:
            h = rec.dt
            tn = t + rec.dt
        if t + h >= horizon:
            horizon = fill_to(ins, W, rec.seed, t + h)
        sax, say, saz, sq, m4, f1, f2, f3, f4 = advance(rec, lid, t, s, h, thr, law, s_new, atmo, nav_on, ins, W,
                                                        t_ign)
        nsteps += 1
        if not math.isfinite(s_new[0] + s_new[1] + s_new[2] + s_new[3] + s_new[4] + s_new[5] + s_new[6]):
            # a NaN or inf anywhere (e.g. a drag scale of 1e300) is the run's failure
            maxq = max(maxq, sq)
            maxa = max(maxa, math.sqrt(sax * sax + say * say + saz * saz))
            L.status = STATUS_NONFINITE
            break
        flameout = cmd and thrusting and L.m_stage0 - s_new[6] > rec.st_prop[stage]
        if flameout:  # the stage runs dry inside this step: end the step there
            h = _deplete(rec, lid, t, s, h, thr, law, L.m_stage0, rec.st_prop[stage], s_new, atmo, ins, W, t_ign)
            sax, say, saz, sq, m4, f1, f2, f3, f4 = step(rec, lid, t, s, h, thr, law, s_new, atmo, ins, W, t_ign)
            tn = t + h
        if v2 and L.ncond > 0:  # events of description 2 met in flight: the step ends at the first
            h = _locate_condition(rec, lid, t, s, h, thr, law, s_new, s_x, atmo, ins, W, t_ign, L)
            tn = t + h
        r1 = math.sqrt(s_new[0] * s_new[0] + s_new[1] * s_new[1] + s_new[2] * s_new[2])  # |r| at the step end
        if atmo and zlo < Z_ATMO_TOP:
            z1 = r1 - rec.re
            if not (zlo <= z1 < zhi and (mlo <= m4 < mhi or z1 >= Z_ATMO_TOP)):
                nsteps += resolve_kinks(rec, lid, t, s, h, thr, law, s_new, s_x, s_y, ins, W, t_ign)
                zlo, zhi, mlo, mhi = kink_bounds(rec, s_new)
                r1 = math.sqrt(s_new[0] * s_new[0] + s_new[1] * s_new[1] + s_new[2] * s_new[2])
        maxq_prev = maxq  # kept in case the cut-off turns out to lie before this step's start
        maxa_prev = maxa
        maxq = max(maxq, sq)  # at the step's start (its first RK4 stage)
        maxa = max(maxa, math.sqrt(sax * sax + say * say + saz * saz))
        if cmd and thrusting and h > 0.0:
            _sample_thrust(L.acc, h, F, fmin, fmax, f1, f2, f3, f4)
        # ---- the cut-off: the minimum of |eps_v|, armed in the last burn when the time to go is short
        tgo_now = time_to_go(lid, tn, law)
        if thrusting and kph == nph - 1 and tgo_now < rec.arm and cmode == CUT_MINIMUM:
            tcut = _minimum_cutoff(rec, t, tn, s, s_new, s_a, s_b, o, thr, law, ins, W, L, t_ign)
            if not math.isnan(tcut):
                impulse += F * (tcut - t)  # negative when the cut-off is before t
                if tcut < t:  # the step end at t was never reached: forget it
                    maxq = maxq_prev
                    maxa = maxa_prev
                maxa = _at_minimum(rec, lid, traj, do_rec, tcut, s, s_new, law, F, ph[kph, PH_STAGE], L, maxa)
                t = tcut
                break
        else:
            L.armed = 0
        if cmode == CUT_PREDICTED and thrusting and h > EPS_T and math.isinf(L.t_cut):
            L.t_cut = _minor_loop(rec, tn, h, s, s_new, o, gph, gnph, nsteps, tgo_now)
        if held:
            impulse += F * h
            if v2 and thrusting:
                L.dvt += vex * math.log(s[6] / s_new[6])
        s, s_new = s_new, s
        t = tn
        if v2 and L.pending >= 0:
            _fire(rec, L.pending, t, s, o, L)
        if do_rec and (kph == 0 or nsteps % rec.rec_every == 0 or abs(t - t_ev) < EPS_T or flameout):
            on = thrusting and not flameout
            L.nrec = record(rec, lid, traj, L.nrec, t, s, law, on,
                            _thrust_at(rec, law, t, s, o, F, cmd, vex, fmin, fmax, clip) if on else 0.0,
                            ph[kph, PH_STAGE])
        if flameout:
            if kph == nph - 1 or not math.isfinite(ph[kph, PH_T1]):
                L.status = STATUS_DEPLETED
                break
            L.dry = True
        if r1 < rec.re:
            L.status = STATUS_GROUND
            break
    for j in range(s.shape[0]):
        s_end[j] = s[j]
    return t, maxq, maxa, impulse, nsteps
