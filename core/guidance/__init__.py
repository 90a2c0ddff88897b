"""The guidance seam: the one place where the run loop reaches a guidance law.

Every guidance law lives in a module of its own in this package
(:mod:`core.guidance.igm` for ``igm-thesis`` and ``igm-flight``,
:mod:`core.guidance.peg` for ``peg``, :mod:`core.guidance.eguidance` for
``e-guidance``) and is known to the run loop (:mod:`core.flight.loop`) by its
integer id (field ``law`` of :data:`core.params.RUN_DTYPE`; names in
:data:`core.params.LAWS`).  The loop talks to a law only through the functions
below; each one branches on the law id and calls the law module's function.

The interface (``law`` is the *law state*: a float array of :data:`NLAW`
entries whose layout the law defines; ``work`` a ``(2 MAX_STAGES + 1, NWORK)``
work array)::

    init_law(rec, lid, law, law_try)                state before the first solution
    solve(rec, lid, t, s, gph, gnph, gjett, tau_now, nupd, law, law_try, work)
        -> (converged, iterations)                  one guidance cycle: law_try from the
                                                    state s the guidance knows (r = s[0:3],
                                                    v = s[3:6]), warm-started from law
    time_to_go(lid, t, law) -> float                time to go at t (s): arms the cut-off
                                                    and stops re-solving (hold)
    law_outputs(lid, law) -> (gamma, tgo, tau)      what the run's output record reports
    record_angles(rec, lid, t, s, law) -> (pitch, yaw)   the time history's thrust angles (rad)

and, for the held-thrust laws, whose direction is a function of time alone::

    step_directions(lid, t, h, law) -> 9 floats     unit thrust vectors (xyz) at t, t+h/2, t+h
    thrust_direction(lid, t, law) -> (ux, uy, uz, pitch, yaw)
    thrust_xyz(lid, t, law) -> (ux, uy, uz)         the direction alone (sensed acceleration)

The open-loop law (``open-loop``, vehicle description 2) never solves: the run flies the
open-loop steering (:func:`core.dynamics.open_loop_direction`) to burnout.  What a law asks of the
loop is said by its properties: :func:`commands_thrust`
(E guidance commands the thrust's magnitude too, from the state: the loop
integrates it with :func:`core.dynamics.advance`'s commanded-thrust step),
:func:`resolves_at_ignition`, :func:`cutoff_mode` (the minimum of the velocity
error located inside the step, thesis eq 4.4; the predicted one; or the law's
final time) and :func:`failure_status`.

``gph``, ``gnph``, ``gjett``: the guidance's knowledge of the stage sequence
(:func:`core.models.propulsion.stage_phases` of the ``g_*`` fields) and its jettison
masses; ``tau_now``: the burning stage's ``m / mdot`` (s) estimated from the
sensed acceleration, or ``nan`` to take it from the guidance's mass model
(:func:`senses_tau` says which laws do).  See ``docs/adding-a-guidance-law.md``.

The dispatch functions are inlined into their callers at numba's IR level
(``inline="always"``): the loop calls each law's function directly.
"""
import math

from .._jit import jit
from .igm import NSL, SEG_COLS, SL_FORM
from .igm import init_law as igm_init_law
from .igm import law_outputs as igm_law_outputs
from .igm import solve as igm_solve_cycle
from .igm import step_directions as igm_step_directions
from .igm import thrust_direction as igm_thrust_direction
from .igm import thrust_xyz as igm_thrust_xyz
from .igm import time_to_go as igm_time_to_go
from ..params import (CUT_NONE, LAW_E_GUIDANCE, LAW_IGM_FLIGHT, LAW_IGM_THESIS, LAW_OPEN_LOOP, LAW_PEG,
                      STATUS_NOT_CONVERGED, STATUS_SINGULAR)
from .eguidance import NEG
from .eguidance import init_law as eg_init_law
from .eguidance import law_outputs as eg_law_outputs
from .eguidance import record_angles as eg_record_angles
from .eguidance import solve_cycle as eg_solve_cycle
from .eguidance import time_to_go as eg_time_to_go
from .peg import NPEG
from .peg import init_law as peg_init_law
from .peg import law_outputs as peg_law_outputs
from .peg import solve as peg_solve_cycle
from .peg import step_directions as peg_step_directions
from .peg import thrust_direction as peg_thrust_direction
from .peg import thrust_xyz as peg_thrust_xyz
from .peg import time_to_go as peg_time_to_go

NLAW = max(NSL, NPEG, NEG)  # entries of the law-state array: the largest any law needs
NWORK = SEG_COLS  # columns of the work array: the most any law needs (PEG uses IGM's burn segments)


@jit(inline="always")
def senses_tau(rec):
    """True if the law takes the burning stage's tau from the sensed acceleration (flight IGM)."""
    return rec.law == LAW_IGM_FLIGHT or (rec.law == LAW_PEG and rec.peg_sense_tau != 0)


@jit(inline="always")
def igm_law(lid):
    """True for the IGM laws (igm-thesis, igm-flight)."""
    return lid == LAW_IGM_THESIS or lid == LAW_IGM_FLIGHT


@jit(inline="always")
def igm_angle_form(lid, law):
    """True for an IGM law flying the linear-angle form (the run loop keeps its code path for it)."""
    return (lid == LAW_IGM_THESIS or lid == LAW_IGM_FLIGHT) and law[SL_FORM] == 0.0


#: cut-off at the law's final time (E guidance: field ``eg_tf``), beside core.params.CUTOFFS
CUT_FINAL_TIME = 2


@jit(inline="always")
def commands_thrust(lid):
    """True if the law commands the thrust's magnitude (E guidance), not only its direction."""
    return lid == LAW_E_GUIDANCE


@jit(inline="always")
def resolves_at_ignition(lid):
    """True if the law solves again at every ignition, whatever its cycle (E guidance)."""
    return lid == LAW_E_GUIDANCE


@jit(inline="always")
def cutoff_mode(rec, lid):
    """How the run is cut off: ``CUT_FINAL_TIME`` (E guidance), ``CUT_NONE`` (the open-loop law: to
    burnout), else the run's ``cut_mode`` (:data:`core.params.CUT_MINIMUM` or
    :data:`core.params.CUT_PREDICTED`)."""
    if lid == LAW_E_GUIDANCE:
        return CUT_FINAL_TIME
    if lid == LAW_OPEN_LOOP:
        return CUT_NONE
    return rec.cut_mode


@jit(inline="always")
def final_time(rec, lid):
    """The law's cut-off time from ignition (s; inf for a law that decides it in flight)."""
    if lid == LAW_E_GUIDANCE:
        return rec.eg_tf
    return math.inf


@jit(inline="always")
def failure_status(lid):
    """The status of a run whose guidance solution failed (:data:`core.params.STATUS`)."""
    if lid == LAW_E_GUIDANCE:
        return STATUS_SINGULAR
    return STATUS_NOT_CONVERGED


@jit(inline="always")
def init_law(rec, lid, law, law_try):
    """Law state of law ``lid`` before its first solution (``law``, ``law_try`` zeroed by the caller)."""
    if lid == LAW_PEG:
        peg_init_law(law)
    elif lid == LAW_E_GUIDANCE:
        eg_init_law(rec, law, law_try)
    else:
        igm_init_law(law)


@jit(inline="always")
def solve(rec, lid, t, s, gph, gnph, gjett, tau_now, nupd, law, law_try, work):
    """One guidance cycle of law ``lid`` into ``law_try``; returns ``(converged, iterations)``."""
    if lid == LAW_E_GUIDANCE:
        return eg_solve_cycle(rec, t, s, gph, gnph, law, law_try)
    if lid == LAW_PEG:
        return peg_solve_cycle(rec, t, s, gph, gnph, gjett, tau_now, nupd, law, law_try, work)
    return igm_solve_cycle(rec, t, s, gph, gnph, gjett, tau_now, nupd, law, law_try, work)


@jit(inline="always")
def step_directions(lid, t, h, law):
    """Unit thrust vectors (xyz) of law ``lid`` at ``t``, ``t + h/2`` and ``t + h`` (one RK4 step)."""
    if lid == LAW_PEG:
        return peg_step_directions(t, h, law)
    return igm_step_directions(t, h, law)


@jit(inline="always")
def thrust_direction(lid, t, law):
    """Unit thrust vector (xyz) of law ``lid`` at ``t`` and its pitch and yaw in the law's klm frame (rad)."""
    if lid == LAW_PEG:
        return peg_thrust_direction(t, law)
    return igm_thrust_direction(t, law)


@jit(inline="always")
def thrust_xyz(lid, t, law):
    """Unit thrust vector (xyz) of law ``lid`` at ``t`` (for the sensed acceleration)."""
    if lid == LAW_PEG:
        return peg_thrust_xyz(t, law)
    return igm_thrust_xyz(t, law)


@jit(inline="always")
def time_to_go(lid, t, law):
    """Time to go (s) of law ``lid`` at ``t`` (s from ignition; the open-loop law: inf)."""
    if lid == LAW_OPEN_LOOP:
        return math.inf
    if lid == LAW_E_GUIDANCE:
        return eg_time_to_go(t, law)
    if lid == LAW_PEG:
        return peg_time_to_go(t, law)
    return igm_time_to_go(t, law)


@jit(inline="always")
def law_outputs(lid, law):
    """Gamma (rad), time to go (s) and tau (s) of law ``lid``'s last solution, for the output record
    (the open-loop law has none: nan)."""
    if lid == LAW_OPEN_LOOP:
        return math.nan, math.nan, math.nan
    if lid == LAW_E_GUIDANCE:
        return eg_law_outputs(law)
    if lid == LAW_PEG:
        return peg_law_outputs(law)
    return igm_law_outputs(law)


@jit(inline="always")
def record_angles(rec, lid, t, s, law):
    """Pitch and yaw (rad) of the thrust at ``t`` for the time history (the state ``s``: the
    truth's, which E guidance's direction depends on)."""
    if lid == LAW_E_GUIDANCE:
        return eg_record_angles(rec, t, s, law)
    _, _, _, gp, gy = thrust_direction(lid, t, law)
    return gp, gy
