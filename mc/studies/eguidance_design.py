"""E guidance design: the IGM reference flight, and the polynomial coefficients by Nelder-Mead.

The thesis (Section 4.1.2) flies its E guidance with the time of flight of its
IGM run and with the coefficients ``a0, a1, a2`` of ``y1`` (eq 4.5) that
minimise the integral of the thrust acceleration (eq 3.17), found with
MATLAB's ``fminsearch`` (Table 4.3).  This module does the same with
:func:`scipy.optimize.minimize` (``method="Nelder-Mead"``, the same simplex
method), each evaluation being a whole closed-loop flight of the simulator
(drag, coasts, the 1 Hz re-solutions, throttle clipping if set), so that the
cost is the flown ``int |a_T| dt`` (output ``thrust_dv``), not a model of it.

Functions (all take a validated :class:`mc.inputs.scenario.Scenario`, whatever its law):

* :func:`igm_reference` -- the scenario flown with ``igm-thesis``: time of
  flight and insertion range angle (what ``"from IGM"`` means);
* :func:`design_e_guidance` -- coefficients, time of flight, cost, converged;
* :func:`e_guidance_scenario` -- the scenario set to fly E guidance with a
  design (or given coefficients);
* :func:`fly` -- one E-guidance flight of a scenario with given coefficients.

Only the ratios ``a1/a0``, ``a2/a0`` shape the trajectory (scaling ``y1``
scales F, eqs 3.27-3.30, and the solved ``c`` inversely), so the search holds
``a0`` at its starting value and moves ``a1 tf / a0`` and ``a2 tf^2 / a0``
(dimensionless, of order one): the three-coefficient search of the thesis has a
flat direction along which ``fminsearch`` drifts without changing the cost.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..inputs.scenario import IGMReference, igm_reference, with_guidance  # noqa: F401  (the E-guidance API)

#: penalty cost (m/s) of a flight that does not end ``ok``
FAILED_COST = 1e9
#: design penalty per kg of propellant burned beyond a stage's load, m/s per kg (``constrain`` "loads",
#: "engine"; ten times the ~10 m/s a kg is worth at burnout, so that the optimum keeps to the loads)
PENALTY_KG = 100.0
#: design penalty per m/s of thrust velocity flown outside the engine's range (``constrain="engine"``)
PENALTY_EXCESS = 10.0

@dataclass(frozen=True)
class EGuidanceDesign:
    """Result of :func:`design_e_guidance`.

    Attributes
    ----------
    coefficients : tuple of float
        ``(a0, a1, a2)`` of ``y1`` (eq 4.5), m/s^2, m/s^3, m/s^4.
    time_of_flight : float
        Final time from ignition the design flies to, s.
    range_angle : float
        Range angle Gamma of the target insertion point, rad.
    cost : float
        :func:`design_cost` of the designed flight: ``int |a_T| dt`` (eq 3.17)
        plus its terminal miss, m/s.
    converged : bool
        Nelder-Mead's success flag (simplex within ``xatol`` and ``fatol``).
    cost_start : float
        The same cost with the starting coefficients, m/s.
    start : tuple of float
        The starting coefficients.
    iterations, evaluations : int
        Nelder-Mead iterations and flights flown.
    message : str
        The optimiser's message.
    outputs : dict
        The designed flight's outputs (:func:`mc.dataset.outputs_dict`), with
        the real propellant loads.
    """

    coefficients: tuple
    time_of_flight: float
    range_angle: float
    cost: float
    converged: bool
    cost_start: float
    start: tuple
    iterations: int
    evaluations: int
    message: str
    outputs: dict = field(repr=False)

    def __iter__(self):
        """``coefficients, time_of_flight, cost, converged = design``."""
        return iter((self.coefficients, self.time_of_flight, self.cost, self.converged))


def e_guidance_scenario(scenario, design=None, coefficients=None, time_of_flight=None, range_angle=None,
                        clip_throttle=None):
    """A copy of ``scenario`` flying E guidance.

    Parameters
    ----------
    scenario : mc.inputs.scenario.Scenario
        Any law; its ``[guidance.e_guidance]`` settings are kept unless given here.
    design : EGuidanceDesign, optional
        Take the coefficients, time of flight and range angle from it.
    coefficients : sequence of 3 floats, optional
        ``(a0, a1, a2)``.
    time_of_flight : float, optional
        Final time from ignition, s.
    range_angle : float, optional
        Range angle of the insertion point, rad.
    clip_throttle : bool, optional

    Returns
    -------
    mc.inputs.scenario.Scenario
    """
    eg = {}
    if design is not None:
        eg.update(coefficients=list(design.coefficients), time_of_flight_s=design.time_of_flight,
                  insertion_range_angle_deg=math.degrees(design.range_angle))
    if coefficients is not None:
        eg["coefficients"] = [float(c) for c in coefficients]
    if time_of_flight is not None:
        eg["time_of_flight_s"] = float(time_of_flight)
    if range_angle is not None:
        eg["insertion_range_angle_deg"] = math.degrees(float(range_angle))
    if clip_throttle is not None:
        eg["clip_throttle"] = bool(clip_throttle)
    return with_guidance(scenario, law="e-guidance", e_guidance=eg)


def fly(scenario, coefficients=None, trajectory=False):
    """One E-guidance flight of the scenario's nominal (coefficients default to the scenario's).

    Returns
    -------
    row : output row of core.params.OUT_DTYPE
    traj : ndarray or None
        Time history (columns core.params.TRAJ_COLUMNS) if ``trajectory``.
    """
    from ..engine.single import simulate_one

    sc = e_guidance_scenario(scenario, coefficients=coefficients)
    out, traj = simulate_one(sc.records(1), trajectory=trajectory)
    return out[0], traj


def _miss(row):
    """Terminal miss of a run against its target state (xyz): ``(|eps_r| m, |eps_v| m/s)``."""
    dr = math.sqrt(sum(float(row[k]) ** 2 for k in ("eps_rx", "eps_ry", "eps_rz")))
    dv = math.sqrt(sum(float(row[k]) ** 2 for k in ("eps_vx", "eps_vy", "eps_vz")))
    return dr, dv


def design_cost(row, time_of_flight):
    """The design's cost of a flown run, m/s.

    eq 3.17's ``int |a_T| dt`` (output ``thrust_dv``) plus the terminal miss
    ``|eps_v| + |eps_r| / t_f`` (zero to a few mm/s unless the throttle is
    clipped: then missing the target is not a way to save propellant), or
    :data:`FAILED_COST` if the flight did not end ``ok``.
    """
    v = float(row["thrust_dv"])
    dr, dv = _miss(row)
    c = v + dv + dr / time_of_flight
    if int(row["status"]) != 0 or not math.isfinite(c):
        return FAILED_COST
    return c


def stage_usage(rec, traj):
    """Propellant burned per stage (kg) and the thrust flown outside the engine's range, from a time history.

    Parameters
    ----------
    rec : run record (core.params.RUN_DTYPE)
    traj : ndarray (n, NTRAJ)
        A time history recorded at every step (``rec_every = 1``); events are rows.

    Returns
    -------
    used : ndarray (n_stages,)
        Propellant each stage burned, kg.
    excess : float
        ``int max(0, F - F_max, F_min - F) / m dt`` over the burns (trapezoids over the rows), m/s:
        the velocity the engine's range could not have delivered.
    """
    from core.params import MAX_STAGES
    from core.models.propulsion import (
        NPH,
        PH_MDOT,
        PH_STAGE,
        PH_T0,
        PH_T1,
        PH_VEX,
        stage_phases,
    )

    ph = np.zeros((2 * MAX_STAGES + 1, NPH))
    nph = stage_phases(int(rec["n_stages"]), rec["st_isp"], rec["st_mdot"], rec["st_burn"],
                       np.full(MAX_STAGES, np.inf), rec["st_coast"], float(rec["g0"]), ph)
    t = traj[:, 0]
    m = traj[:, 7]
    F = traj[:, 13]
    used = np.zeros(int(rec["n_stages"]))
    excess = 0.0
    t_end = t[-1]
    for k in range(nph):
        if ph[k, PH_MDOT] <= 0.0 or ph[k, PH_T0] >= t_end:
            continue
        st = int(ph[k, PH_STAGE])
        t0, t1 = ph[k, PH_T0], min(ph[k, PH_T1], t_end)
        i0 = int(np.searchsorted(t, t0, side="right")) - 1  # the last row at the ignition (after any jettison)
        i1 = int(np.searchsorted(t, t1, side="left"))  # the first row at the burnout (before its jettison)
        i1 = min(i1, len(t) - 1)
        used[st] += m[i0] - m[i1]
        rated = ph[k, PH_MDOT] * ph[k, PH_VEX]
        fmin = rec["st_thr_min"][st] * rated
        fmax = rec["st_thr_max"][st] * rated if rec["st_thr_max"][st] > 0 else np.inf
        seg = slice(i0 + 1, i1 + 1)  # rows inside the burn (the first is its ignition, still unthrusted)
        tt = t[seg]
        out = np.maximum(0.0, np.maximum(F[seg] - fmax, fmin - F[seg])) / m[seg]
        if len(tt) > 1:
            excess += float(np.sum(0.5 * (out[1:] + out[:-1]) * np.diff(tt)))
    return used, excess


def design_e_guidance(scenario, start=None, time_of_flight=None, range_angle=None, constrain="loads",
                      reserve=0.0, maxiter=400, xatol=1e-4, fatol=1e-4):
    """Choose ``a0, a1, a2`` minimising ``int |a_T| dt`` (eq 3.17) by Nelder-Mead (thesis Table 4.3).

    Each evaluation flies the scenario's nominal with E guidance (its settings
    from ``[guidance.e_guidance]``: update period, hold, throttle clipping) to
    the given final time, with the stages' propellant loads unlimited (eq 3.17
    is a kinematic cost: the law is flown as it asks).  The cost is
    :func:`design_cost`, plus, as ``constrain`` says, exact penalties:

    * ``"none"`` -- nothing more: the thesis's search.  Its optimum may need
      more propellant in a stage than the stage holds, or more thrust than
      the engine gives; the flight with the real loads (``outputs``) says so;
    * ``"loads"`` (default) -- :data:`PENALTY_KG` per kg a stage burns beyond
      its load (:func:`stage_usage`): the best E guidance this vehicle can fly;
    * ``"engine"`` -- also :data:`PENALTY_EXCESS` per m/s of thrust velocity
      commanded outside the stages' ``min_throttle`` .. ``max_throttle``.

    ``a0`` is held at its starting value (only the ratios matter, see the
    module docstring).

    Parameters
    ----------
    scenario : mc.inputs.scenario.Scenario
        Any law (e.g. the IGM scenario of a comparison).
    start : sequence of 3 floats, optional
        Starting ``(a0, a1, a2)`` (default: the scenario's ``coefficients``,
        whose default is the thesis's Table 4.3); ``a0`` must not be zero.
    time_of_flight : float, optional
        Final time from ignition, s (default: the scenario's, ``"from IGM"``
        by default -- the thesis's choice).
    range_angle : float, optional
        Range angle of the insertion point, rad (default: the scenario's).
    constrain : {"loads", "none", "engine"}
        What the design must respect besides eq 3.17 (see above).
    reserve : float
        Fraction of each stage's load the design must leave unburned
        (``"loads"``, ``"engine"``): a margin against dispersions, since the
        minimum of eq 3.17 within the loads burns the binding stage dry.
    maxiter : int
        Nelder-Mead iteration limit.
    xatol, fatol : float
        Nelder-Mead tolerances on the dimensionless ratios and on the cost (m/s).

    Returns
    -------
    EGuidanceDesign
        Unpacks as ``coefficients, time_of_flight, cost, converged``.
    """
    from scipy.optimize import minimize

    from ..engine.single import simulate_batch, simulate_one

    from ..dataset import outputs_dict

    if constrain not in ("none", "loads", "engine"):
        raise ValueError(f"constrain must be 'none', 'loads' or 'engine', got {constrain!r}")
    base = e_guidance_scenario(scenario, time_of_flight=time_of_flight, range_angle=range_angle)
    tf, gam = base.e_guidance_target()
    base = e_guidance_scenario(base, time_of_flight=tf, range_angle=gam)
    a = np.array(start if start is not None else base.data["guidance"]["e_guidance"]["coefficients"], float)
    if a.shape != (3,) or not np.all(np.isfinite(a)) or a[0] == 0.0:
        raise ValueError(f"start must be three finite numbers with a0 != 0, got {start!r}")
    rec = base.records(1)
    rec["st_prop"] = np.inf
    a0 = float(a[0])

    def coef(p):
        return np.array([a0, p[0] * a0 / tf, p[1] * a0 / tf ** 2])

    if not 0.0 <= reserve < 1.0:
        raise ValueError(f"reserve must be in [0, 1), got {reserve!r}")
    loads = base.records(1)["st_prop"][0][: int(rec["n_stages"][0])] * (1.0 - reserve)

    def run(p):
        rec["eg_coef"] = coef(p)
        return simulate_batch(rec)[0]

    def cost_of(p):
        if constrain == "none":
            return design_cost(run(p), tf)
        rec["eg_coef"] = coef(p)
        out, traj = simulate_one(rec, trajectory=True)
        c = design_cost(out[0], tf)
        used, excess = stage_usage(rec[0], traj)
        over = float(np.sum(np.maximum(0.0, used - loads)))
        return c + PENALTY_KG * over + (PENALTY_EXCESS * excess if constrain == "engine" else 0.0)

    p0 = np.array([a[1] * tf / a0, a[2] * tf ** 2 / a0])
    cost_start = cost_of(p0)
    step = np.maximum(0.1 * np.abs(p0), 0.5)
    simplex = np.array([p0, p0 + [step[0], 0.0], p0 + [0.0, step[1]]])
    res = minimize(cost_of, p0, method="Nelder-Mead",
                   options={"maxiter": maxiter, "xatol": xatol, "fatol": fatol, "initial_simplex": simplex})
    best = coef(res.x)
    cost = cost_of(res.x)
    rec["st_prop"] = base.records(1)["st_prop"]  # the real loads
    row = run(res.x)
    return EGuidanceDesign(
        coefficients=tuple(float(c) for c in best), time_of_flight=float(tf), range_angle=float(gam),
        cost=cost, converged=bool(res.success), cost_start=cost_start,
        start=tuple(float(c) for c in a), iterations=int(res.nit), evaluations=int(res.nfev) + 2,
        message=str(res.message), outputs=outputs_dict(row))
