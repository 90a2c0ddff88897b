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
from ..dynamics import NS, rk4_step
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
