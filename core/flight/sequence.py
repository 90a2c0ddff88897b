"""The phases of a vehicle described by engine sets and an event sequence (vehicle description 2).

A vehicle of description 2 (field ``v2`` of :data:`core.params.RUN_DTYPE`) is a list of
*engine sets* (fields ``gr_*``: a stage's engines, a set of strap-on boosters: ``n`` engines of
one kind with their thrust and mass flow, or a thrust table over burn time, a nozzle exit area,
the set's propellant and the mass it drops when jettisoned) and a list of *events* (fields
``ev_*``): a set ignites, a set is jettisoned, a mass is dropped (a fairing), closed-loop
guidance starts.  Each event fires at a time, some seconds after another event, some seconds
after a set burns out, or when a condition is first met in flight (an altitude reached, the
dynamic pressure fallen below a value after its maximum).

:func:`sequence_phases` resolves every event whose time follows from the data (all but the
conditions; a set burns out when its propellant is gone: ``prop / (n mdot)`` after its
ignition, or at its thrust table's end) and cuts the time axis at every ignition, burnout,
jettison and timed drop: between two cuts the engine sets that burn do not change, and that
interval is a phase (a row of the phase table, the layout of
:mod:`core.models.propulsion`): its total vacuum thrust and mass flow, the exhaust velocity
``F / mdot``, the exit area, the sets burning (a bit each), whether its thrust must come from
the engine model at each RK4 step (an exit area, a thrust table), and the mass dropped at its
end.  Events met by a condition are the run loop's (:func:`condition_events`): they may only
drop a mass or start the guidance, which changes no phase.

The same function gives the guidance's knowledge of the phases (the ``g_gr_*`` fields, no drop
row, vacuum thrust): what the guidance laws integrate.  Kernels never validate: the scenario
layer (:mod:`mc.inputs.scenario`) refuses a sequence with a cycle, an event naming a missing
set, a jettison before an ignition, an empty or negative thrust table.
"""
import math

import numpy as np

from .._jit import jit
from ..models.propulsion import (
    PH_AE, PH_DEPLETE, PH_F, PH_MASK, PH_MDOT, PH_MODEL, PH_STAGE, PH_T0, PH_T1, PH_VEX,
)
from ..params import (
    EV_DROP, EV_GUIDE, EV_IGNITE, EV_JETTISON, MAX_EVENTS, MAX_GROUPS, MAX_TAB, TR_AFTER, TR_BURNOUT, TR_TIME,
)

#: rows a phase table of description 2 needs at most: the drop, and a row between every two cuts
NPHASES_V2 = 2 * MAX_GROUPS + MAX_EVENTS + MAX_GROUPS * MAX_TAB + 2


@jit
def burn_duration(rec, g, prop, mdot):
    """Burn time (s) of engine set ``g`` from ignition to burnout: its propellant ``prop`` (kg) at
    ``n`` times the mass flow ``mdot`` (kg/s) per engine, or its thrust table's last time."""
    if rec.gr_ntab[g] > 0:
        return rec.gr_tab_t[g, rec.gr_ntab[g] - 1]
    return prop / (rec.gr_n[g] * mdot)


@jit
def event_times(rec, prop, mdot, t_ev, t_ign, t_bo):
    """Fire times (s from lift-off) of the events that follow from the data into ``t_ev`` (nan for
    the conditions, and what follows them), and each set's ignition and burnout into ``t_ign``,
    ``t_bo`` (nan if it never ignites).  ``prop``, ``mdot``: each set's propellant (kg) and mass
    flow per engine (kg/s): the truth's or the guidance's."""
    ne = rec.ev_count
    for e in range(ne):
        t_ev[e] = math.nan
    for g in range(MAX_GROUPS):
        t_ign[g] = math.nan
        t_bo[g] = math.nan
    for _ in range(ne + 1):  # every pass resolves at least one event of a chain (no cycles: validated)
        changed = False
        for e in range(ne):
            if not math.isnan(t_ev[e]):
                continue
            trig = rec.ev_trig[e]
            t = math.nan
            if trig == TR_TIME:
                t = rec.ev_value[e]
            elif trig == TR_AFTER:
                t = t_ev[rec.ev_ref[e]] + rec.ev_value[e]
            elif trig == TR_BURNOUT:
                t = t_bo[rec.ev_ref[e]] + rec.ev_value[e]
            if math.isnan(t):
                continue
            t_ev[e] = t
            changed = True
            if rec.ev_kind[e] == EV_IGNITE:
                g = rec.ev_group[e]
                t_ign[g] = t
                t_bo[g] = t + burn_duration(rec, g, prop[g], mdot[g])
        if not changed:
            break


@jit
def _table_thrust(rec, g, tau):
    """Vacuum thrust per engine (N) of set ``g``'s table ``tau`` s after its ignition (linear between
    its points, clamped at its ends)."""
    nt = rec.gr_ntab[g]
    tt = rec.gr_tab_t[g]
    ff = rec.gr_tab_f[g]
    if tau <= tt[0]:
        return ff[0]
    if tau >= tt[nt - 1]:
        return ff[nt - 1]
    lo = 0
    while tt[lo + 1] < tau:
        lo += 1
    return ff[lo] + (tau - tt[lo]) * (ff[lo + 1] - ff[lo]) / (tt[lo + 1] - tt[lo])


@jit
def sequence_phases(rec, prop, mdot, tvac, dry, drop_row, ph, jett, t_ign, t_bo):
    """Fill the phase table ``ph`` and the masses dropped at each phase's end ``jett`` from the
    engine sets and the events; return the number of phases.

    Parameters
    ----------
    rec : record of :data:`core.params.RUN_DTYPE` (``v2 == 1``)
    prop, mdot, tvac, dry : ndarray (MAX_GROUPS,)
        Each set's propellant (kg), mass flow and vacuum thrust per engine (kg/s, N) and jettisoned
        mass (kg): the truth's (``gr_*``) or the guidance's knowledge (``g_gr_*``).
    drop_row : bool
        Row 0 is the release drop ``[-drop, 0]`` (the run loop's table); else the table starts at
        lift-off (the guidance's).
    ph : ndarray (NPHASES_V2, NPH)
    jett : ndarray (NPHASES_V2,)
    t_ign, t_bo : ndarray (MAX_GROUPS,)
        Each set's ignition and burnout times (s), filled.

    Returns
    -------
    int
        Number of phases (the last ends at the last burnout: the run's propellant is gone).
    """
    t_ev = np.empty(MAX_EVENTS)
    event_times(rec, prop, mdot, t_ev, t_ign, t_bo)
    ng = rec.gr_count
    ne = rec.ev_count
    # the cuts: every ignition and burnout, every point of a thrust table (its thrust is linear
    # between them: the steps land on them), every timed jettison and drop, the guidance's start
    cuts = np.empty(2 * MAX_GROUPS + MAX_EVENTS + MAX_GROUPS * MAX_TAB)
    nc = 0
    for g in range(ng):
        if not math.isnan(t_ign[g]):
            cuts[nc] = t_ign[g]
            cuts[nc + 1] = t_bo[g]
            nc += 2
            for j in range(1, rec.gr_ntab[g] - 1):
                cuts[nc] = t_ign[g] + rec.gr_tab_t[g, j]
                nc += 1
    for e in range(ne):
        if not math.isnan(t_ev[e]) and rec.ev_kind[e] != EV_IGNITE:
            cuts[nc] = t_ev[e]
            nc += 1
    cuts[:nc] = np.sort(cuts[:nc])
    # the time each set is jettisoned (inf: never)
    t_jet = np.full(MAX_GROUPS, np.inf)
    for e in range(ne):
        if rec.ev_kind[e] == EV_JETTISON and not math.isnan(t_ev[e]):
            t_jet[rec.ev_group[e]] = min(t_jet[rec.ev_group[e]], t_ev[e])
    k = 0
    if drop_row:
        ph[0, :] = 0.0
        ph[0, PH_T0] = -rec.drop
        ph[0, PH_T1] = 0.0
        ph[0, PH_STAGE] = -1.0
        jett[0] = 0.0
        k = 1
    t0 = 0.0
    last = cuts[nc - 1] if nc > 0 else 0.0
    j = 0
    while t0 < last:
        while j < nc and cuts[j] <= t0:
            j += 1
        t1 = cuts[j] if j < nc else last
        F = 0.0
        md = 0.0
        ae = 0.0
        mask = 0
        model = 0.0
        main = -1
        for g in range(ng):
            if not math.isnan(t_ign[g]) and t_ign[g] <= t0 and t_bo[g] >= t1 and t_jet[g] >= t1:
                n = rec.gr_n[g]
                mask |= 1 << g
                main = g
                ae += n * rec.gr_ae[g]
                if rec.gr_ntab[g] > 0:
                    # a table's mean thrust and mass flow over the phase (linear in between: the mean
                    # of its ends), the guidance's model; the flight's thrust is the engine model's
                    fa = _table_thrust(rec, g, t0 - t_ign[g])
                    fb = _table_thrust(rec, g, t1 - t_ign[g])
                    F += n * 0.5 * (fa + fb)
                    md += n * 0.5 * (fa + fb) / (rec.gr_isp[g] * rec.g0)
                    model = 1.0
                else:
                    md += n * mdot[g]
                    F += n * tvac[g]
                if rec.gr_ae[g] > 0.0:
                    model = 1.0
        ph[k, :] = 0.0
        ph[k, PH_T0] = t0
        ph[k, PH_T1] = t1
        ph[k, PH_MDOT] = md
        ph[k, PH_VEX] = F / md if md > 0.0 else 0.0
        ph[k, PH_F] = F
        ph[k, PH_AE] = ae
        ph[k, PH_MASK] = mask
        ph[k, PH_MODEL] = model
        ph[k, PH_STAGE] = main
        # what is dropped at t1: the sets jettisoned then (their dry mass and any propellant left),
        # the timed drops
        m = 0.0
        for g in range(ng):
            if t_jet[g] == t1:
                left = prop[g]
                if not math.isnan(t_ign[g]):
                    left = prop[g] * max(0.0, (t_bo[g] - min(t1, t_bo[g]))) / (t_bo[g] - t_ign[g])
                m += dry[g] + left
        for e in range(ne):
            if rec.ev_kind[e] == EV_DROP and t_ev[e] == t1:
                m += rec.ev_mass[e]
        jett[k] = m
        k += 1
        t0 = t1
    if k > 0:
        ph[k - 1, PH_DEPLETE] = 1.0 if ph[k - 1, PH_MDOT] > 0.0 else 0.0
    return k


@jit
def guidance_start(rec):
    """Time (s from lift-off) closed-loop guidance starts: its event's when that follows from the
    data, inf when a condition starts it (the run loop fires it), 0 if no event names it."""
    t_ev = np.empty(MAX_EVENTS)
    t_ign = np.empty(MAX_GROUPS)
    t_bo = np.empty(MAX_GROUPS)
    event_times(rec, rec.gr_prop, rec.gr_mdot, t_ev, t_ign, t_bo)
    for e in range(rec.ev_count):
        if rec.ev_kind[e] == EV_GUIDE:
            return math.inf if math.isnan(t_ev[e]) else t_ev[e]
    return 0.0


@jit
def condition_events(rec, out):
    """Indices of the events the run loop locates in flight (altitude, dynamic pressure) into
    ``out``; returns how many."""
    n = 0
    for e in range(rec.ev_count):
        if rec.ev_trig[e] != TR_TIME and rec.ev_trig[e] != TR_AFTER and rec.ev_trig[e] != TR_BURNOUT:
            out[n] = e
            n += 1
    return n
