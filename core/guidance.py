"""The registry of guidance laws: one dispatch place for the run loops.

Every guidance law lives in a module of its own (:mod:`core.igm` for
``igm-thesis`` and ``igm-flight``, :mod:`core.eguidance` for ``e-guidance``)
and is known to the run loops by its integer id (field ``law`` of
:data:`core.params.RUN_DTYPE`; names in :data:`core.params.LAWS`).  A law whose
engine burns at its rated thrust is flown by the common run loop
:func:`core.sim._run`, which talks to it only through the functions below;
each one branches on the law id and calls the law module's function of the
same name.  E guidance throttles the engine and has a run loop of its own
(:func:`core.sim_eguidance.run_eg`), chosen in :func:`core.sim.run_one`.

The interface a constant-thrust law implements (``law`` is its *law state*:
a float array of :data:`NLAW` entries whose layout the law defines; ``work``
a ``(2 MAX_STAGES + 1, NWORK)`` work array)::

    init_law(law)                                   state before the first solution
    solve(rec, t, s, gph, gnph, gjett, tau_now, nupd, law, law_try, work)
        -> (converged, iterations)                  one guidance cycle: law_try from the
                                                    state s the guidance knows (r = s[0:3],
                                                    v = s[3:6]), warm-started from law
    step_directions(t, h, law) -> 9 floats          unit thrust vectors (xyz) at t, t+h/2, t+h
    thrust_direction(t, law) -> (ux, uy, uz, pitch, yaw)
                                                    one direction and its klm angles (rad)
    thrust_xyz(t, law) -> (ux, uy, uz)              the direction alone (sensed acceleration)
    time_to_go(t, law) -> float                     time to go at t (s): arms the cut-off
                                                    and stops re-solving (hold)
    law_outputs(law) -> (gamma, tgo, tau)           what the run's output record reports

``gph``, ``gnph``, ``gjett``: the guidance's knowledge of the stage sequence
(:func:`core.propulsion.stage_phases` of the ``g_*`` fields) and its jettison
masses; ``tau_now``: the burning stage's ``m / mdot`` (s) estimated from the
sensed acceleration, or ``nan`` to take it from the guidance's mass model
(:func:`senses_tau` says which laws do).  The cut-off (the minimum of the
velocity error located inside the step, thesis eq 4.4, or the predicted one)
is the run loop's, common to every law.  See ``docs/adding-a-guidance-law.md``.

The dispatch functions are inlined into their callers at numba's IR level
(``inline="always"``): a plain call through two layers passing the state and
work arrays cost ~200 ns per guidance solution (3-7 % of a run); inlined, the
run loop's time per run is within 1 % of the loop that called IGM directly.
"""
from ._jit import jit
from .igm import NSL, SEG_COLS, SL_FORM
from .igm import init_law as igm_init_law
from .igm import law_outputs as igm_law_outputs
from .igm import solve as igm_solve_cycle
from .igm import step_directions as igm_step_directions
from .igm import thrust_direction as igm_thrust_direction
from .igm import thrust_xyz as igm_thrust_xyz
from .igm import time_to_go as igm_time_to_go
from .params import LAW_IGM_FLIGHT, LAW_IGM_THESIS, LAW_PEG
from .peg import NPEG
from .peg import init_law as peg_init_law
from .peg import law_outputs as peg_law_outputs
from .peg import solve as peg_solve_cycle
from .peg import step_directions as peg_step_directions
from .peg import thrust_direction as peg_thrust_direction
from .peg import thrust_xyz as peg_thrust_xyz
from .peg import time_to_go as peg_time_to_go

NLAW = max(NSL, NPEG)  # entries of the law-state array: the largest any law needs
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


@jit(inline="always")
def init_law(lid, law):
    """Law state of law ``lid`` before its first solution (``law`` zeroed by the caller)."""
    if lid == LAW_PEG:
        peg_init_law(law)
    else:
        igm_init_law(law)


@jit(inline="always")
def solve(rec, lid, t, s, gph, gnph, gjett, tau_now, nupd, law, law_try, work):
    """One guidance cycle of law ``lid`` into ``law_try``; returns ``(converged, iterations)``."""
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
    """Time to go (s) of law ``lid`` at ``t`` (s from ignition)."""
    if lid == LAW_PEG:
        return peg_time_to_go(t, law)
    return igm_time_to_go(t, law)


@jit(inline="always")
def law_outputs(lid, law):
    """Gamma (rad), time to go (s) and tau (s) of law ``lid``'s last solution, for the output record."""
    if lid == LAW_PEG:
        return peg_law_outputs(law)
    return igm_law_outputs(law)
