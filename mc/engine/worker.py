"""The worker side of a campaign: build a task's records, fly them, write a part file.

Shared by the local backend (this process, or joblib/loky workers: :mod:`mc.engine`)
and the Dask backend's workers (:mod:`mc.engine.dask`), so that both fly the same
code and write the same bytes.  It imports neither of them (the data flow reads one
way: engine -> backends -> worker).
"""
from __future__ import annotations

import os
import sys
import time
import traceback

import numpy as np

from .. import dataset as ds


def versions():
    """Versions of Python, the libraries and the project (read without importing pandas)."""
    from importlib.metadata import PackageNotFoundError, version

    from .._version import __version__

    out = {"python": sys.version.split()[0]}
    for name in ("numpy", "scipy", "numba", "pandas", "pyarrow", "joblib"):
        mod = sys.modules.get(name)
        try:
            out[name] = getattr(mod, "__version__", None) or version(name)
        except PackageNotFoundError:
            out[name] = None
    out["project"] = __version__
    return out


# ---- worker side --------------------------------------------------------------------------
def _kernel(recs):
    """The one compiled call per chunk (a module attribute so tests can inject faults)."""
    from .single import simulate_batch

    return simulate_batch(recs)


def warm_kernels(in_worker=False, nominal=None, parent=None):
    """Load the kernels a campaign uses from numba's cache (or compile them), before its first task.

    ``nominal``: the campaign's nominal run record (shape (1,)); flying it loads
    exactly the kernels its guidance law uses (the E-guidance kernel only for E
    guidance), through :func:`core.flight.simulate_batch`'s own dispatch.  Without
    it, zero IGM runs are "flown" (types only: the IGM kernels).  Also imports
    what a worker needs to build records (:mod:`mc.inputs.scenario`, and the
    kernel it calls: :func:`mc.inputs.scenario.load_record_kernels`), so the first
    task of a worker pays no import.  In a worker it starts the watch that ends the worker with its
    ``parent`` (:func:`die_with_parent`).
    """
    from core.params import RUN_DTYPE

    from ..inputs import scenario
    from .single import simulate_batch

    if in_worker:
        die_with_parent(parent)
    simulate_batch(np.zeros(0, dtype=RUN_DTYPE) if nominal is None else nominal)
    scenario.load_record_kernels()
    fresh = not _WARMED
    _WARMED.append(True)
    if in_worker:
        # loky runs a full gc.collect() after a worker's first task and then every second or so;
        # with numba loaded the worker takes no task while it runs (docs/performance.md).  What is
        # loaded by now lives as long as the worker: move it out of the collector's sight.
        import gc

        gc.collect()
        gc.freeze()
        # (pid, whether this process started for this warm-up): joblib reuses a pool of workers across
        # campaigns of one Python process, and a reused worker's start is not a start
        return os.getpid(), fresh
    return os.getpid()


_WARMED = []  # this process has loaded its kernels once
_WATCHED = []  # the parent pid this worker watches (die_with_parent)
#: how often a worker checks that its parent is alive (s)
WATCH_PERIOD_S = 0.2


def die_with_parent(parent=None):
    """End this worker process when its parent dies (a SIGKILL leaves no orphan): a daemon thread that
    checks every :data:`WATCH_PERIOD_S` whether the process was re-parented, and exits it at once.
    The worker ignores SIGINT from then on: the parent handles Ctrl-C and stops the pool.

    A thread, not Linux's ``PR_SET_PDEATHSIG``: that signal follows the parent's *thread* that started
    the worker, and loky may start workers from a helper thread.  The kernel releases the GIL, so the
    thread runs while a chunk flies.  Idempotent; ``parent`` defaults to the current parent.
    """
    if _WATCHED:
        return
    import signal
    import threading

    # Ctrl-C is the parent's to handle (a terminal sends it to the whole process group): it stops the
    # fan-out and the pool; a worker taking it too would die mid-task and leave loky's locks behind
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent = os.getppid() if parent is None else int(parent)
    _WATCHED.append(parent)
    if os.getppid() != parent:  # already orphaned
        os._exit(1)

    def watch():
        while True:
            time.sleep(WATCH_PERIOD_S)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="mc-parent-watch", daemon=True).start()


def compiled_here():
    """True if a kernel of :mod:`core` was compiled by this process (not loaded from numba's cache)."""
    from numba.core.registry import CPUDispatcher

    for name, mod in list(sys.modules.items()):
        if name == "core" or name.startswith("core."):
            for v in list(vars(mod).values()):
                if isinstance(v, CPUDispatcher) and v.stats.cache_misses:
                    return True
    return False


#: work one compiled call may be given, in steps (a guidance cycle counts :data:`CYCLE_STEPS`): about a
#: second of kernel at the dearest measured cost (0.5 us a step, 9 us a PEG cycle) if every run flew to its
#: time limit, 0.2 s as runs end (at ~21 % of it).  Between calls the main thread sees a Ctrl-C; a call
#: holds 222 runs of the shipped scenarios, more than a part (50-125 runs): their parts are one call still
KERNEL_CALL_STEPS = 2_000_000
CYCLE_STEPS = 20


def call_runs(recs):
    """Runs per compiled call for ``recs`` (at least 1): :data:`KERNEL_CALL_STEPS` over the dearest run's
    budget of steps and guidance cycles (its time limit and drop over its step and cycle)."""
    if len(recs) <= 1:
        return 1
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        work = (recs["tmax"] + recs["drop"]) / recs["dt"] + CYCLE_STEPS * recs["tmax"] / recs["upd"]
    worst = float(np.max(work))
    if not worst > 0:
        return len(recs)
    return max(1, int(KERNEL_CALL_STEPS // worst)) if np.isfinite(worst) else 1


def _bounded(recs):
    """The kernel on ``recs`` in calls of at most :func:`call_runs` runs (the outputs are per run: the
    same rows as one call)."""
    per = call_runs(recs)
    if per >= len(recs):
        return _kernel(recs)
    return np.concatenate([_kernel(recs[a:a + per]) for a in range(0, len(recs), per)])


def _fly(recs):
    """The kernel on some records: ``(out, {row: traceback})`` (a run that raises is isolated and retried alone)."""
    errors = {}
    try:
        out = _bounded(recs)
    except Exception:
        # isolate the failing run(s): retry one by one, keep the others' results
        out = ds.failed_rows(len(recs))
        for i in range(len(recs)):
            try:
                out[i] = _kernel(recs[i:i + 1])[0]
            except Exception:
                errors[i] = traceback.format_exc()
    return out, errors


def simulate_chunk(k, recs, traj_rows=(), traj_every=1, invalid=None):
    """Simulate one chunk (runs in a worker process).

    ``invalid``: ``{row: reason}`` of the runs whose sampled inputs are outside
    the scenario's domain (:meth:`mc.inputs.campaign.RecordBuilder.invalid`): they are
    not flown and become ``invalid_input`` rows.

    Returns ``(k, out, reasons, kernel_seconds, trajectories)``: the output
    records, ``{row: reason text}`` that replaces the reason derived from the
    status (a traceback for runs that raised, the broken rule for invalid
    inputs), the time spent in the kernel, and ``[(row, time history)]`` for
    the rows in ``traj_rows``.
    """
    t0 = time.perf_counter()
    if invalid:
        from core.params import STATUS_INVALID

        fly = np.array([i for i in range(len(recs)) if i not in invalid], dtype=np.int64)
        out = ds.failed_rows(len(recs), STATUS_INVALID)
        errors = dict(invalid)
        if fly.size:
            o, e = _fly(recs[fly])
            out[fly] = o
            errors.update({int(fly[i]): tb for i, tb in e.items()})
    else:
        out, errors = _fly(recs)
    kt = time.perf_counter() - t0
    trajs = []
    if len(traj_rows):
        from .single import simulate_one

        for i in traj_rows:
            if i in errors:
                continue
            r = recs[i:i + 1].copy()
            r["rec_every"] = traj_every
            trajs.append((i, simulate_one(r, trajectory=True)[1]))
    return k, out, errors, kt, trajs


def simulate_task(k, lo, build, X, seeds, traj_rows=(), traj_every=1, parent=None):
    """Build the records of some runs of part ``k`` from their sampled values and fly them (in a worker).

    ``X`` is the ``(n, n_columns)`` float64 matrix of the runs' sampled inputs
    and ``seeds`` their noise seeds; ``build`` a :class:`mc.inputs.campaign.RecordBuilder`.
    Returns ``(k, lo, out, errors, kernel_seconds, trajectories, (pid, start, end))``
    (``time.perf_counter`` stamps: one clock for every process on Linux).  ``parent``: the pid of the
    process that sent the task, which this worker ends with (:func:`die_with_parent`).
    """
    t0 = time.perf_counter()
    if parent is not None:  # a worker of that process: it ends with it (started by the warm-up, if it had one)
        die_with_parent(parent)
    try:
        recs = build(X, seeds)
    except Exception:
        # the records could not be built: every run of the task is an exception row
        tb = traceback.format_exc()
        n = len(seeds)
        return k, lo, ds.failed_rows(n), {i: tb for i in range(n)}, 0.0, [], (os.getpid(), t0, time.perf_counter())
    _, out, errors, kt, trajs = simulate_chunk(k, recs, traj_rows, traj_every, build.invalid(X))
    return k, lo, out, errors, kt, trajs, (os.getpid(), t0, time.perf_counter())


def write_part(out, k, inputs, ids, values, seeds, out_rows, errors, trajs, writer=None):
    """Write part ``k`` of the dataset in ``out`` (atomically) from its runs' inputs and outputs.

    The one writer of part files, used by the parent's helper thread (local
    backend) and by the Dask workers, so both write the same bytes.

    Parameters
    ----------
    out : dataset directory
    k : part number
    inputs : manifest ``inputs`` list
    ids : int64 array (n,), the part's run ids
    values : dict column -> float64 array (n,), the part's sampled inputs
    seeds : int64 array (n,)
    out_rows : ndarray of core.params.OUT_DTYPE (n,), the runs' output rows
    errors : dict row -> reason text replacing the one derived from the status (the traceback of
        an ``exception`` row, the broken rule of an ``invalid_input`` row)
    trajs : list of (row, time history) to store under ``trajectories/``
    writer : ds.PartWriter, optional
        The part's file opened ahead (else opened here).
    """
    reasons = ds.reasons(out_rows)
    for i, tb in errors.items():
        reasons[i] = tb
    for i, tr in trajs:
        ds.write_trajectory(tr, ds.trajectory_path(out, ids[i]))
    table = ds.runs_table(inputs, ids, values, seeds, out_rows, reasons)
    w = writer or ds.PartWriter(ds.part_path(out, k), ds.runs_schema(inputs))
    w.finish(table)
