"""The flight: the one run loop (:mod:`core.flight.loop`) and its entry points.

* :func:`simulate_batch` -- every run record in one compiled call;
* :func:`simulate_one` -- one run, optionally with its time history.

The loop's parts, one module each: the phases a run is flown through
(:mod:`core.flight.phases`), steps split at kinks of the right-hand side
(:mod:`core.flight.kinks`), the cut-off (:mod:`core.flight.cutoff`), the time
history (:mod:`core.flight.record`) and the output record
(:mod:`core.flight.outputs`).
"""
import numpy as np

from .._jit import jit
from ..params import MAX_STAGES, NTRAJ, OUT_DTYPE, RUN_DTYPE
from .loop import fly


@jit
def _batch(recs, out):
    """Every run of ``recs`` into ``out`` (:func:`core.flight.loop.fly`)."""
    dummy = np.zeros((1, NTRAJ))
    for i in range(recs.shape[0]):
        fly(recs, i, out, dummy, False)


def _check(recs):
    recs = np.ascontiguousarray(recs)
    if recs.dtype != RUN_DTYPE:
        raise TypeError("records must have dtype core.params.RUN_DTYPE")
    if recs.ndim != 1:
        recs = recs.reshape(-1)
    return recs


def simulate_batch(recs):
    """Simulate every run record (one compiled call).

    Parameters
    ----------
    recs : ndarray of :data:`core.params.RUN_DTYPE`, shape (n,)

    Returns
    -------
    ndarray of :data:`core.params.OUT_DTYPE`, shape (n,)
        One output record per run, in the order of ``recs``.
    """
    recs = _check(recs)
    out = np.zeros(recs.shape[0], dtype=OUT_DTYPE)
    _batch(recs, out)
    return out


def simulate_one(rec, trajectory=False):
    """Simulate one run; optionally return its time history.

    Parameters
    ----------
    rec : record or ndarray of shape (1,) of :data:`core.params.RUN_DTYPE`
    trajectory : bool
        Record a time history (every ``rec_every``-th step, every step of the drop, and every event).

    Returns
    -------
    out : ndarray of :data:`core.params.OUT_DTYPE`, shape (1,)
    traj : ndarray (n, NTRAJ) or None
        Columns :data:`core.params.TRAJ_COLUMNS`.
    """
    recs = _check(np.atleast_1d(rec))[:1]
    out = np.zeros(1, dtype=OUT_DTYPE)
    if trajectory:
        r = recs[0]
        nmax = int((r["tmax"] + r["drop"]) / r["dt"] / max(1, r["rec_every"])) + 64
        nmax += int((r["tmax"] + 1.0) / r["upd"]) + 4 * MAX_STAGES
        nmax += int(r["drop"] / r["dt"]) + 2  # the drop records every step
        traj = np.zeros((nmax, NTRAJ))
        n = fly(recs, 0, out, traj, True)
        return out, traj[:n].copy()
    fly(recs, 0, out, np.zeros((1, NTRAJ)), False)
    return out, None
