"""Open-loop re-flight of a steering history with the simulator's own integrator.

Used to verify an optimal reference trajectory (:mod:`core.reference.optimal`): the
steering history is flown with :func:`core.dynamics.rk4_step` -- the same
right-hand side (gravity eq 2.37, drag eqs 2.31-2.32 with the tabulated 1976
atmosphere, thrust eqs 2.35-2.36) and the same RK4 step the simulator uses --
without any guidance in the loop.

A steering history is a sequence of *intervals*.  Interval ``i`` starts at
``t0[i]`` (s from ignition), lasts ``h[i]`` (s) and is flown in ``nsub[i]``
equal RK4 steps with thrust ``F[i]`` (N) and mass flow ``mdot[i]`` (kg/s)
(both zero in a coast).  In a burn, the thrust direction in the xyz frame has
pitch and yaw angles linear in time over the interval, from ``(p0, y0)`` at
its start to ``(p1, y1)`` at its end::

    u = (cos gp cos gy, sin gp cos gy, sin gy)

which is :func:`core.guidance.igm.thrust_direction` with ``Gamma = 0`` (klm = xyz), so
each interval is one steering law of the simulator's own form.  ``jett[i]``
(kg) is dropped at the start of interval ``i`` (stage jettison).  The flight
starts at ignition from a given state or, by default, after the release drop
(``rec.drop``) flown by the simulator's own run loop (:func:`ignition_state`).
"""
import math

import numpy as np

from .._jit import jit
from ..guidance.igm import NSL, SL_CG, SL_HC, SL_P0, SL_P1, SL_TS, SL_Y0, SL_Y1
from ..dynamics import NS, _gen_stage, rk4_step
from ..flight import simulate_one
from ..flight.record import traj_row as _row
from ..params import NTRAJ, RUN_DTYPE


@jit
def _replay(rec, s_ign, t0, h, nsub, F, mdot, p0, p1, y0, y1, jett, stage, s_out, traj, n, do_rec):
    """Fly every interval from the ignition state ``s_ign`` (7,); final state into ``s_out``;
    return (rows, impulse).  The rows are written from row ``n`` on (the drop's before them)."""
    s = np.zeros(NS)
    s_new = np.zeros(NS)
    for j in range(7):
        s[j] = s_ign[j]
    if do_rec and n == 0:
        n = _row(traj, n, 0.0, s, math.nan, math.nan, 0.0, -1.0, rec)
    law = np.zeros(NSL)
    law[SL_CG] = 1.0
    impulse = 0.0
    for i in range(t0.shape[0]):
        s[6] -= jett[i]
        thr = mdot[i] > 0.0
        law[SL_TS] = t0[i]
        law[SL_P0] = p0[i]
        law[SL_Y0] = y0[i]
        law[SL_P1] = (p1[i] - p0[i]) / h[i] if thr else 0.0
        law[SL_Y1] = (y1[i] - y0[i]) / h[i] if thr else 0.0
        law[SL_HC] = math.nan  # the half-step rotation cache belongs to the previous law
        hs = h[i] / nsub[i]
        for j in range(nsub[i]):
            t = t0[i] + j * hs
            rk4_step(rec, t, s, hs, F[i], mdot[i], law, thr, s_new)
            s[:] = s_new
            if thr:
                impulse += F[i] * hs
            if do_rec:
                te = t0[i] + (j + 1) * hs
                if thr:
                    gp = law[SL_P0] + law[SL_P1] * (te - t0[i])
                    gy = law[SL_Y0] + law[SL_Y1] * (te - t0[i])
                    n = _row(traj, n, te, s, gp, gy, F[i], stage[i], rec)
                else:
                    n = _row(traj, n, te, s, math.nan, math.nan, 0.0, stage[i], rec)
    for j in range(NS):
        s_out[j] = s[j]
    return n, impulse


def _drop(rec):
    """The release drop flown by the simulator's run loop: (its output record, its time history).

    The run is given a time limit of 0 s from ignition, so the loop stops at ignition (after the
    guidance's first solution there, which changes nothing of the state)."""
    r = np.array([rec]).copy()
    r["tmax"] = 0.0
    out, traj = simulate_one(r, trajectory=True)
    at0 = np.flatnonzero(traj[:, 0] == 0.0)
    return out[0], traj[:at0[0] + 1] if at0.size else traj


def ignition_state(rec):
    """State at ignition after the release drop, as the simulator computes it (its own run loop).

    Parameters
    ----------
    rec : record of :data:`core.params.RUN_DTYPE`

    Returns
    -------
    ndarray (7,)
        Position (m), velocity (m/s) in xyz and mass (kg) at ``t = 0``.
    """
    out, _ = _drop(_one(rec))
    return np.array([out["rx"], out["ry"], out["rz"], out["vx"], out["vy"], out["vz"], out["final_mass"]])


def _one(rec):
    """The one :data:`core.params.RUN_DTYPE` record in ``rec`` (a record or an array of one);
    TypeError for another dtype, ValueError for another count."""
    arr = np.atleast_1d(np.asarray(rec))
    if arr.dtype != RUN_DTYPE:
        raise TypeError("rec must be a core.params.RUN_DTYPE record")
    if arr.size != 1:
        raise ValueError(f"one run record expected, got {arr.size}")
    return arr.reshape(-1)[0]


def replay(rec, intervals, s0=None, trajectory=True):
    """Fly a steering history open-loop with :func:`core.dynamics.rk4_step`.

    Parameters
    ----------
    rec : record of :data:`core.params.RUN_DTYPE`
        The true vehicle and environment (its ``drop`` and ``dt`` set the
        release drop, flown first).
    intervals : mapping
        Arrays of equal length, one entry per interval (see the module
        docstring): ``t0`` (s), ``h`` (s), ``nsub`` (int >= 1), ``F`` (N),
        ``mdot`` (kg/s), ``p0``, ``p1``, ``y0``, ``y1`` (rad), ``jett`` (kg),
        ``stage`` (stage index, for the time history).
    s0 : array-like (7,), optional
        Position (m), velocity (m/s) and mass (kg) at ignition (``t = 0``).
        Default: fly the release drop from ``rec`` first (:func:`ignition_state`).
    trajectory : bool
        Also return the time history (every RK4 step).

    Returns
    -------
    final : ndarray (7,)
        Position (m), velocity (m/s) and mass (kg) at the end of the last interval.
    impulse : float
        Integral of thrust from ignition, N s.
    traj : ndarray (n, NTRAJ) or None
        Columns :data:`core.params.TRAJ_COLUMNS` (pitch and yaw in xyz).
    """
    rec = _one(rec)
    keys = ("t0", "h", "nsub", "F", "mdot", "p0", "p1", "y0", "y1", "jett", "stage")
    missing = [k for k in keys if k not in intervals]
    if missing:
        raise ValueError(f"intervals lack {', '.join(missing)}")
    a = {k: np.ascontiguousarray(intervals[k], dtype=np.int64 if k == "nsub" else np.float64)
         for k in keys}
    n = a["t0"].shape[0]
    if any(v.shape != (n,) for v in a.values()):
        raise ValueError("interval arrays must be one-dimensional and of equal length")
    if n == 0 or np.any(a["nsub"] < 1) or np.any(~(a["h"] > 0.0)):
        raise ValueError("need at least one interval, every h > 0 and nsub >= 1")
    if not all(np.all(np.isfinite(v)) for k, v in a.items() if k not in ("p0", "p1", "y0", "y1")):
        raise ValueError("interval times, thrusts, mass flows and jettison masses must be finite")
    drop_rows = np.zeros((0, NTRAJ))
    if s0 is None:
        out, drop_rows = _drop(rec)
        s_ign = np.array([out["rx"], out["ry"], out["rz"], out["vx"], out["vy"], out["vz"], out["final_mass"]])
        if not trajectory:
            drop_rows = np.zeros((0, NTRAJ))
    else:
        s_ign = np.array(s0, dtype=np.float64).reshape(-1)
        if s_ign.shape != (7,) or not np.all(np.isfinite(s_ign)) or not s_ign[6] > 0.0:
            raise ValueError("s0 must be 7 finite numbers: position (m), velocity (m/s), mass (kg) > 0")
    rows = drop_rows.shape[0] + 2 + int(a["nsub"].sum())
    traj = np.zeros((rows if trajectory else 1, NTRAJ))
    traj[:drop_rows.shape[0]] = drop_rows
    s = np.zeros(NS)
    nrow, impulse = _replay(rec, s_ign, a["t0"], a["h"], a["nsub"], a["F"], a["mdot"], a["p0"], a["p1"],
                            a["y0"], a["y1"], a["jett"], a["stage"], s, traj, drop_rows.shape[0], trajectory)
    return s[:7].copy(), float(impulse), (traj[:nrow].copy() if trajectory else None)


# ---------------------------------------------------------------------------------------------
# The multi-phase optimum (core.reference.ascent) re-flown by the simulator's own RK4 stage
# ---------------------------------------------------------------------------------------------
@jit
def _replay_gen(rec, s0, t0, h, nsub, w0, w1, mask, drop, t_ign, t_shift, s_out):
    """Fly the intervals from ``s0`` (xyz, 7) with :func:`core.dynamics._gen_stage` (the engine
    model's thrust, the simulator's gravity and drag) and the interval's normalised linear
    direction; ``drop[i]`` (kg) leaves at interval ``i``'s start; the engine model's time is
    ``t - t_shift`` (s from lift-off).  Returns the lowest altitude over the step ends."""
    s = np.empty(7)
    for j in range(7):
        s[j] = s0[j]
    law = np.zeros(1)
    dirs = np.zeros(12)
    atmo = rec.atmo_on != 0
    hmin = math.sqrt(s[0] ** 2 + s[1] ** 2 + s[2] ** 2) - rec.re
    for i in range(t0.shape[0]):
        s[6] -= drop[i]
        hs = h[i] / nsub[i]
        for j in range(nsub[i]):
            ta = j * hs
            for q in range(4):
                f = (ta + (0.0, 0.5, 0.5, 1.0)[q] * hs) / h[i]
                wx = w0[i, 0] + (w1[i, 0] - w0[i, 0]) * f
                wy = w0[i, 1] + (w1[i, 1] - w0[i, 1]) * f
                wz = w0[i, 2] + (w1[i, 2] - w0[i, 2]) * f
                wn = math.sqrt(wx * wx + wy * wy + wz * wz)
                if not wn > 0.0:
                    wn = 1.0
                    wx = wy = wz = 0.0
                dirs[3 * q] = wx / wn
                dirs[3 * q + 1] = wy / wn
                dirs[3 * q + 2] = wz / wn
            t = t0[i] + ta - t_shift
            k1 = _gen_stage(rec, 0, law, mask[i], t_ign, False, t, s[0], s[1], s[2], s[3], s[4], s[5], s[6],
                            dirs, 0, atmo)
            a = 0.5 * hs
            k2 = _gen_stage(rec, 0, law, mask[i], t_ign, False, t + a, s[0] + a * k1[0], s[1] + a * k1[1],
                            s[2] + a * k1[2], s[3] + a * k1[3], s[4] + a * k1[4], s[5] + a * k1[5],
                            s[6] + a * k1[6], dirs, 1, atmo)
            k3 = _gen_stage(rec, 0, law, mask[i], t_ign, False, t + a, s[0] + a * k2[0], s[1] + a * k2[1],
                            s[2] + a * k2[2], s[3] + a * k2[3], s[4] + a * k2[4], s[5] + a * k2[5],
                            s[6] + a * k2[6], dirs, 2, atmo)
            k4 = _gen_stage(rec, 0, law, mask[i], t_ign, False, t + hs, s[0] + hs * k3[0], s[1] + hs * k3[1],
                            s[2] + hs * k3[2], s[3] + hs * k3[3], s[4] + hs * k3[4], s[5] + hs * k3[5],
                            s[6] + hs * k3[6], dirs, 3, atmo)
            for c in range(7):
                s[c] += hs / 6.0 * (k1[c] + 2.0 * k2[c] + 2.0 * k3[c] + k4[c])
            alt = math.sqrt(s[0] ** 2 + s[1] ** 2 + s[2] ** 2) - rec.re
            if alt < hmin:
                hmin = alt
    for j in range(7):
        s_out[j] = s[j]
    return hmin


def replay_ascent_record(rec, result, refine=1):
    """The optimum of :func:`core.reference.ascent.ascent_problem` ``(rec)`` re-flown open-loop by
    the simulator's own equations and RK4 stage (:func:`core.dynamics._gen_stage`: the engine
    sets' thrust at the ambient pressure, the run's gravity, atmosphere and drag), its control the
    optimum's (the normalised linear direction of every interval), ``refine`` RK4 steps for each of
    the transcription's.

    With ``refine = 1`` the steps are the transcription's own, so what differs from the NLP's final
    state is the two codes' arithmetic of one model; with ``refine > 1``, the transcription's
    error (RK4 at its 4 s steps) as well.

    Parameters
    ----------
    rec : record of :data:`core.params.RUN_DTYPE` (``v2 == 1``)
        The run whose problem was solved.
    result : core.reference.ascent.AscentResult
        Its solution (``result.intervals``).
    refine : int
        RK4 steps per transcription step.

    Returns
    -------
    dict
        ``final`` (7: ECI position m, velocity m/s, mass kg), ``elements`` and ``element_errors``
        (:func:`core.reference.ascent.rv_to_elements`, :func:`~core.reference.ascent.element_errors`),
        ``position_diff`` (m), ``velocity_diff`` (m/s), ``mass_diff`` (kg) against the NLP's final
        state, ``min_altitude`` (m, over the step ends).
    """
    from ..flight.sequence import NPHASES_V2, sequence_phases
    from ..models.frames import axes_eci
    from ..models.propulsion import NPH, PH_MASK, PH_T0, PH_T1
    from ..params import MAX_GROUPS
    from .ascent import element_errors, rv_to_elements

    r = _one(rec)
    if refine < 1 or int(refine) != refine:
        raise ValueError(f"refine must be an integer >= 1, got {refine!r}")
    ph = np.zeros((NPHASES_V2, NPH))
    jett = np.zeros(NPHASES_V2)
    t_ign = np.zeros(MAX_GROUPS)
    t_bo = np.zeros(MAX_GROUPS)
    n = sequence_phases(r, r["gr_prop"], r["gr_mdot"], r["gr_tvac"], r["gr_dry"], True, ph, jett, t_ign, t_bo)
    # the optimum's phases are the table's rows of positive duration (ascent_problem), after the
    # release drop when there is one (a coast of its own)
    rows = [k for k in range(1, n) if ph[k, PH_T1] - ph[k, PH_T0] > 0.0]
    phases = result.problem["phases"]
    lead = len(phases) - len(rows)  # 1 with the drop as a phase, else 0
    masks = [0] * lead + [int(ph[k, PH_MASK]) for k in rows]
    iv = result.intervals
    ax = axes_eci(float(r["lat"]), float(r["lon"]), float(r["azimuth"]))  # rows: xyz in ECI
    pk = iv["phase"].astype(np.int64)
    first = np.r_[True, pk[1:] != pk[:-1]]
    drop = np.where(first, [phases[p].mass_drop_kg for p in pk], 0.0)
    w0 = np.nan_to_num(iv["w0"] @ ax.T)
    w1 = np.nan_to_num(iv["w1"] @ ax.T)
    start = result.problem["start"]
    st = np.asarray(start.state, dtype=float)
    s0 = np.r_[ax @ st[:3], ax @ st[3:6], start.mass_kg]
    out = np.empty(7)
    t_shift = float(r["drop"]) if lead else 0.0
    hmin = _replay_gen(r, s0, iv["t0"].astype(float), iv["h"].astype(float), iv["nsub"].astype(np.int64) * int(refine),
                       w0, w1, np.array([masks[p] for p in pk], dtype=np.int64), drop, t_ign, t_shift, out)
    rf, vf = ax.T @ out[:3], ax.T @ out[3:6]
    mu = float(r["mu"])
    el = rv_to_elements(rf, vf, mu)
    return {"final": np.r_[rf, vf, out[6]], "elements": el,
            "element_errors": element_errors(el, result.problem["target"]),
            "position_diff": float(np.linalg.norm(rf - result.position[-1])),
            "velocity_diff": float(np.linalg.norm(vf - result.velocity[-1])),
            "mass_diff": float(out[6] - result.mass[-1]), "min_altitude": float(hmin)}
