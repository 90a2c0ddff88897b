"""The optimal reference trajectory of a scenario (thesis Section 4.1.3), for comparisons.

A thin layer over :func:`core.optimal.solve_optimal`: it turns a scenario file
(or a loaded :class:`mc.inputs.scenario.Scenario`) into its nominal run record and
solves, warm-started from the best guidance law that reaches the orbit (or a
continuation from a lower target: :func:`core.optimal.choose_warm_start`).  The physics,
the transcription and the result object are documented in :mod:`core.optimal`.
"""
from __future__ import annotations

import os

import numpy as np

from core.params import RUN_DTYPE

from ..inputs.scenario import Scenario, load_scenario


def solve_optimal_reference(scenario, n_intervals=105, step=None, insertion="orbit", tol=1e-10,
                            max_iter=500, print_level=0, warm=None, propellant="relaxed"):
    """Minimum-propellant ascent of a scenario's nominal, verified by re-flight.

    Parameters
    ----------
    scenario : str, os.PathLike, Scenario or run record
        A scenario TOML file, a loaded scenario, or one record of
        :data:`core.params.RUN_DTYPE`.
    n_intervals : int
        Multiple-shooting intervals over the flight from ignition (default
        105: about 2 s each on the thesis case; the steering is piecewise linear
        over them).
    step : float, optional
        Longest RK4 step inside an interval, s (default: the scenario's
        ``simulation.step_s``).
    insertion : {"orbit", "igm"} or float
        ``"orbit"``: the five insertion conditions the simulator's IGM targets
        (radius, speed, flight-path angle, orbit plane), downrange free.
        ``"igm"``: also the insertion point of the scenario's guidance run
        (the thesis's "same end conditions").  A float: that range angle, rad.
    tol, max_iter, print_level
        Ipopt's tolerance, iteration limit and output level.
    warm : (out, traj) or core.optimal.OptimalResult, optional
        The guidance run to start from (:func:`core.flight.simulate_one` of the
        same record with ``trajectory=True`` and one row per step), or another
        optimum; when not given, :func:`core.optimal.choose_warm_start` takes
        the best law that reaches the orbit, or continues from a lower target
        (the scenario's own law need not fly).
    propellant : {"relaxed", "loaded"}
        Whether the last burn may outlast the last stage's load (default: it
        may, and the result says whether the orbit is within the vehicle's
        propellant: ``within_propellant``, ``propellant_margin``, ``verdict()``).

    Returns
    -------
    core.optimal.OptimalResult
        ``converged``, ``iterations``, ``solve_time``, ``time_of_flight``,
        ``propellant_used``, ``total_impulse``, ``residuals`` (klm insertion
        errors, m and m/s), the node histories (``t``, ``position``,
        ``velocity``, ``mass``, ``pitch``, ``yaw``), ``replay`` (the same
        steering flown open-loop by the simulator's integrator, with its time
        history in :data:`core.params.TRAJ_COLUMNS` and its distance to the NLP's
        final state) and ``summary()`` (a flat dict for a table row).

    Raises
    ------
    mc.errors.InputError
        The scenario file is missing or invalid (names the file and the key).
    ValueError, TypeError
        Bad solver arguments.

    Examples
    --------
    >>> from mc.studies.optimal_reference import solve_optimal_reference
    >>> res = solve_optimal_reference("campaigns/thesis-comparison.toml")  # doctest: +SKIP
    >>> res.converged, round(res.propellant_used, 1)  # doctest: +SKIP
    (True, 6085.7)
    """
    from core.reference.optimal import solve_optimal

    if isinstance(scenario, (str, os.PathLike)):
        scenario = load_scenario(scenario)
    if isinstance(scenario, Scenario):
        rec = scenario.records(1)
    else:
        rec = np.atleast_1d(np.asarray(scenario))
        if rec.dtype != RUN_DTYPE or rec.size != 1:
            raise TypeError("scenario must be a scenario file, a Scenario or one RUN_DTYPE record")
        rec = rec.reshape(1).copy()
    rec["rec_every"] = 1  # the warm start reads one row per step
    return solve_optimal(rec[0], n_intervals=n_intervals, step=step, insertion=insertion, warm=warm,
                         tol=tol, max_iter=max_iter, print_level=print_level, propellant=propellant)


def steering_angles_xyz(rec, traj):
    """The thrust direction's pitch and yaw in xyz estimated from a time history's motion, at step
    midpoints (:func:`core.optimal.steering_angles_xyz`: the same estimate for every method)."""
    from core.reference.optimal import steering_angles_xyz as angles

    return angles(rec, traj)
