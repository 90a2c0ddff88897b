"""``--jobs auto``: fly a campaign in this process, or on every core, whichever the estimate says is faster.

The model (all its inputs are measured; none is a run count tuned to a machine)::

    in this process:   T1 = n c
    on J workers:      TJ = s + n c / J

``n`` is the number of runs left to fly, ``c`` the kernel's cost per run,
measured by flying a few copies of the campaign's nominal run in this process
(its own guidance law and step, so an E-guidance or 0.1 s-step campaign is
costed as such), ``J`` the cores this process may use, and ``s`` the wall time
to start the ``J`` workers (each starts an interpreter, imports numpy, numba,
joblib and the project and loads the kernels from numba's cache, in parallel).
The campaign goes to the workers when ``TJ < T1``, i.e. when
``n c (1 - 1/J) > s``.  Everything else a campaign does (sampling, writing the
parts) is the same either way and does not enter the choice.

``s`` is measured too:

* after every campaign flown on local workers, the engine logs how long
  they took to be ready (from the pool's start to the last worker's kernels
  loaded) in ``worker-start.json`` next to numba's cache of :mod:`core`
  (one line per host and worker count), together with the per-run kernel cost
  ``c`` measured at the same time.  What is used is the median of the last five
  ratios ``s / c`` times the ``c`` measured now: a start logged while the
  machine was loaded (both slow) is scaled back when it is quiet (both fast),
  so the log does not keep the choice where the load of one day put it;
* before any such log, it is what this process itself spent to get where a
  worker must get: its CPU time since it started, up to its kernels loaded (a
  command-line process has done exactly a worker's work, plus parsing the
  campaign).  If this process compiled the kernels (a fresh installation), the
  workers will only load them: the compile time is replaced by the imports'
  cost.  In a long-running Python session (a notebook) the process's CPU time
  overstates ``s`` until the first parallel campaign has been logged: pass
  ``jobs`` explicitly there.

The choice, and the figures it was made from, are in the manifest's
``timing["jobs_auto"]``.  It never changes the dataset: the runs are
bit-identical for any number of jobs.
"""
from __future__ import annotations

import json
import os
import socket
import time
from pathlib import Path

#: copies of the nominal flown to measure the per-run cost (a few milliseconds)
PROBE_RUNS = 16
#: measured worker starts logged per host and worker count
KEEP = 5


def cores():
    """Cores this process may run on (its CPU affinity where the OS tells it)."""
    try:
        return len(os.sched_getaffinity(0)) or 1
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def per_run_cost(nominal):
    """Seconds per run of the kernel on ``nominal`` (a (1,) record array), its kernels already loaded."""
    import numpy as np

    from .single import simulate_batch

    recs = np.repeat(nominal, PROBE_RUNS)
    t0 = time.perf_counter()
    simulate_batch(recs)
    return (time.perf_counter() - t0) / PROBE_RUNS


def _store():
    import core

    return Path(core.__file__).resolve().parent / "__pycache__" / "worker-start.json"


def _key(j):
    return f"{socket.gethostname()}/{j}"


def logged_start(j, per_run_s):
    """Worker start expected now (s): median of the logged ``s / c`` of ``j`` local workers on this host
    times the per-run cost ``per_run_s`` measured now; None without a log (:func:`log_start`)."""
    try:
        got = json.loads(_store().read_text()).get(_key(j), [])
    except (OSError, ValueError):
        return None
    ratios = sorted(float(s) / float(c) for s, c in (x for x in got if isinstance(x, list) and len(x) == 2)
                    if float(c) > 0)
    if not ratios or not (per_run_s or 0.0) > 0:
        return None
    n = len(ratios)
    med = ratios[n // 2] if n % 2 else 0.5 * (ratios[n // 2 - 1] + ratios[n // 2])
    return med * per_run_s


def log_start(j, seconds, per_run_s):
    """Log a measured start of ``j`` local workers, with the per-run cost measured with it, in
    ``worker-start.json`` (the last :data:`KEEP` per host and worker count; best effort: a read-only
    cache is left alone)."""
    if not ((seconds or 0.0) > 0 and (per_run_s or 0.0) > 0):
        return
    p = _store()
    try:
        try:
            data = json.loads(p.read_text())
        except (OSError, ValueError):
            data = {}
        lst = [x for x in data.get(_key(j), []) if isinstance(x, list) and len(x) == 2][-(KEEP - 1):]
        data[_key(j)] = lst + [[round(float(seconds), 4), float(per_run_s)]]
        tmp = p.with_name(f".{p.name}.{os.getpid()}")
        tmp.write_text(json.dumps(data, sort_keys=True))
        os.replace(tmp, p)
    except OSError:
        pass


def own_start_cost(cpu_before_load, cpu_load, compiled):
    """What this process spent to get where a worker must get (CPU s), see the module docstring."""
    return cpu_before_load + (min(cpu_load, cpu_before_load) if compiled else cpu_load)


def choose(n_runs, per_run_s, start_s, j):
    """``(jobs, figures)``: 1 or ``j``, and the estimate behind the choice."""
    serial = n_runs * per_run_s
    parallel = start_s + serial / j if j > 1 else serial
    jobs = j if (j > 1 and parallel < serial) else 1
    return jobs, {"jobs": jobs, "cores": j, "runs": int(n_runs), "per_run_s": per_run_s,
                  "worker_start_s": start_s, "in_process_s": serial, "on_workers_s": parallel}
