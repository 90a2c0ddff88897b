"""The phases a run is flown through: the release drop, then the stage sequence.

A phase is a row of a phase table (columns :data:`core.models.propulsion.PH_T0`
.. ``PH_DEPLETE``): an interval of time from ignition with its mass flow and
exhaust velocity (a coast has none) and the stage it belongs to.  Row 0 of a
run's table is the unpowered drop from the release, ``[-drop, 0]`` (stage
``-1``); rows 1 and on are :func:`core.models.propulsion.stage_phases` of the
true vehicle.  Every phase end is an event the run loop lands a step on.
"""
import numpy as np

from .._jit import jit
from ..models.propulsion import PH_DEPLETE, PH_MDOT, PH_STAGE, PH_T0, PH_T1, PH_VEX, stage_phases
from ..params import MAX_STAGES

#: rows a phase table needs: the drop, and a burn and a coast per stage
NPHASES = 2 * MAX_STAGES + 2


@jit
def flight_phases(rec, scheduled_depletion, ph, jett):
    """Fill ``ph`` (``NPHASES`` rows) with the run's phases and ``jett`` with the mass each drops at its end.

    Parameters
    ----------
    rec : record of :data:`core.params.RUN_DTYPE`
    scheduled_depletion : bool
        True for a held mass flow: a stage's burn ends when its propellant is gone if that
        comes before its burn time (``prop / mdot``), known in advance.  False when the mass
        flow is commanded (E guidance): the burns follow the stage timers and the loop locates
        a depletion inside its step.
    ph : ndarray (NPHASES, NPH)
    jett : ndarray (NPHASES,)
        The jettison mass of each burn phase's stage (kg; 0 for the drop and the coasts).

    Returns
    -------
    int
        Number of phases (the drop included).
    """
    ph[0, PH_T0] = -rec.drop
    ph[0, PH_T1] = 0.0
    ph[0, PH_MDOT] = 0.0
    ph[0, PH_VEX] = 0.0
    ph[0, PH_STAGE] = -1.0
    ph[0, PH_DEPLETE] = 0.0
    prop = np.full(MAX_STAGES, np.inf)
    if scheduled_depletion:
        for k in range(MAX_STAGES):
            prop[k] = rec.st_prop[k]
    n = stage_phases(rec.n_stages, rec.st_isp, rec.st_mdot, rec.st_burn, prop, rec.st_coast, rec.g0, ph[1:])
    jett[0] = 0.0
    for k in range(1, n + 1):
        jett[k] = rec.st_jett[int(ph[k, PH_STAGE])] if ph[k, PH_MDOT] > 0.0 else 0.0
    return n + 1


@jit
def guidance_phases(rec, gph, gjett):
    """The guidance's knowledge of the stage sequence (the ``g_*`` fields) into ``gph`` and its
    jettison masses into ``gjett``; returns the number of phases.  The guidance does not model
    depletion (its propellant is unlimited) and its table has no drop row: time 0 is ignition."""
    ginf = np.full(MAX_STAGES, np.inf)
    n = stage_phases(rec.g_n_stages, rec.g_isp, rec.g_mdot, rec.g_burn, ginf, rec.g_coast, rec.g0, gph)
    for k in range(n):
        gjett[k] = rec.g_jett[int(gph[k, PH_STAGE])] if gph[k, PH_MDOT] > 0.0 else 0.0
    return n
