"""The Dask backend: a campaign's parts as tasks on a dask.distributed cluster.

``mc.run_campaign(..., backend="dask", scheduler=ADDRESS)`` or
``python -m mc run CAMPAIGN --out DIR --backend dask [--scheduler ADDRESS]``.

What happens
------------
* The parent process (the Dask *client*) validates the campaign, draws every
  input up front (as with the local backend), connects to the scheduler -- or,
  with no address, starts a ``LocalCluster`` of ``jobs`` worker processes with
  one thread each -- and writes the manifest and ``samples.parquet``.
* Every worker loads the compiled kernels once, when it joins
  (:class:`WarmKernels`, a worker plugin: also run on a worker that replaces a
  dead one).  A check on every worker compares its versions (Python, numpy,
  numba, pyarrow, the project and a hash of its ``core/`` and ``mc/`` sources)
  with the client's; a mismatch is refused before anything is written.
* A task (:func:`fly_parts`) flies a few consecutive parts (part ``k``: run
  ids ``[k * chunk_size, (k + 1) * chunk_size)``): it receives their sampled
  values, builds the records, flies them part by part, and **writes each part
  file itself** into ``DIR/runs`` (temporary name, then rename: atomic) with
  the same :func:`mc.engine.worker.write_part` as the local backend, so the dataset is
  the same, byte for byte.  Only a few numbers per part go back to the client.
  Tasks are large while much is left and single parts at the end
  (:func:`group_parts`, guided scheduling).
* At most ``2 x (worker threads)`` tasks are in flight: the client submits the
  next as one comes back, so neither the client nor the scheduler holds the
  whole campaign.
* A worker lost mid-campaign: the scheduler runs its tasks again on the other
  workers (or its replacement); a part is written whole or not at all (and a
  part already written is read back, not flown again), so the dataset is
  complete and identical.  A part whose workers keep dying
  (``distributed.scheduler.allowed-failures``, default 3) stops the campaign:
  the finished parts are kept and ``--resume`` (with either backend) finishes it.

Where the results go
--------------------
The workers write into the dataset directory themselves: ``DIR`` must be the
same directory for the client and every worker -- a local path for a local
cluster, a shared POSIX filesystem (NFS, Lustre, GPFS, CephFS, ...) mounted at
the same path on every host for a cluster.  This is checked before the first
task (each worker must read a probe file the client wrote there).  Object
storage (``s3://``, ``gs://``) is not supported: parts are made atomic by a
rename, which object stores do not provide.
"""
from __future__ import annotations

import hashlib
import logging
import os
import shutil
import socket
import sys
import threading
import time
import traceback
import uuid
from pathlib import Path

import numpy as np

from ..errors import InputError

try:
    from distributed.diagnostics.plugin import WorkerPlugin
except ImportError as _e:  # dask is an optional dependency: the local backend does not need it
    WorkerPlugin = object
    _IMPORT_ERROR = _e
else:
    _IMPORT_ERROR = None

#: preload script of the local cluster's worker processes (run in their main thread as they start)
_IGNORE_SIGINT = "import signal; signal.signal(signal.SIGINT, signal.SIG_IGN)"
#: the local cluster's housekeeping, made rarer: its processes share the cores with the kernels (a
#: 2-core machine runs 2 workers); nothing here shows the dashboard's profiles or live plots
_LOCAL_CLUSTER_CONFIG = {
    "distributed.worker.profile.enabled": False,  # the statistical profiler samples every thread every 10 ms
    "distributed.admin.tick.interval": "1s",  # event-loop health check, 20 ms by default, in every process
    "distributed.admin.system-monitor.interval": "2s",  # psutil samples for the dashboard, 500 ms
    "distributed.worker.memory.monitor-interval": "1s",  # the nannies' memory checks, 100 ms
}
#: seconds to wait for a first worker at a scheduler that has none
WORKER_WAIT_S = 60.0
#: parts in flight per worker thread (one running, one queued on the worker, the rest on the client)
IN_FLIGHT_PER_THREAD = 2
#: versions that must be equal on the client and every worker (the same numbers, bit for bit)
SAME_VERSIONS = ("python", "numpy", "numba", "pyarrow", "project", "source")


def require_dask():
    """Raise :class:`InputError` (exit status 2 on the command line) if dask.distributed is missing."""
    if _IMPORT_ERROR is not None:
        raise InputError("command line", "--backend",
                         "'dask' needs the dask.distributed package, which is not installed "
                         f"({_IMPORT_ERROR}): pip install 'airlaunch-mc[dask]' (or 'dask[distributed]')")


# ---- worker side ----------------------------------------------------------------------------
#: in a worker process: how many times the plugin loaded the kernels, and how long the first load took
WARM = {"loads": 0, "load_s": None}


class WarmKernels(WorkerPlugin):
    """Worker plugin: load the compiled kernels (numba's on-disk cache) once per worker process.

    Dask runs :meth:`setup` on every worker when the plugin is registered and
    on every worker that joins later (a nanny's replacement for a dead one).
    ``idempotent``: registering it again (the next campaign on the same
    cluster) does not run it again.
    """

    name = "airlaunch-mc-kernels"
    idempotent = True

    def setup(self, worker):
        t0 = time.perf_counter()
        import pyarrow.parquet  # noqa: F401  (the part writer's imports, paid before the first task)

        from . import single  # noqa: F401
        from .worker import warm_kernels

        warm_kernels()
        # what is loaded by now (numba, the kernels, pyarrow) lives as long as the worker: out of the
        # cyclic collector's sight, so that its full collections do not pause the tasks (as in the
        # local backend's workers)
        import gc

        gc.collect()
        gc.freeze()
        WARM["loads"] += 1
        if WARM["load_s"] is None:
            WARM["load_s"] = time.perf_counter() - t0


def kernel_loads():
    """``(pid, loads, first load s)`` of this worker process (``client.run(kernel_loads)``: one per worker)."""
    return os.getpid(), WARM["loads"], WARM["load_s"]


def source_hash():
    """sha256 of the project's sources (every ``.py`` file of ``core/`` and ``mc/``, subpackages
    included): the code that makes the numbers."""
    import core

    h = hashlib.sha256()
    for pkg in (Path(core.__file__).resolve().parent, Path(__file__).resolve().parents[1]):
        for f in sorted(pkg.rglob("*.py")):
            h.update(f"{pkg.name}/{f.relative_to(pkg).as_posix()}".encode())
            h.update(f.read_bytes())
    return h.hexdigest()


def project_info():
    """Python (major.minor), project version and source hash of this process (the scheduler checks these)."""
    from .._version import __version__

    return {"python": ".".join(sys.version.split()[0].split(".")[:2]), "project": __version__,
            "source": source_hash()}


def worker_info():
    """What must match between the client and a worker (:data:`SAME_VERSIONS`), and where the worker is."""
    from .single import kernels_loaded
    from .worker import versions

    v = versions()
    try:
        from llvmlite import binding

        cpu = binding.get_host_cpu_name()
    except Exception:  # pragma: no cover - llvmlite comes with numba
        cpu = "?"
    return {**{k: v.get(k) for k in ("numpy", "numba", "pyarrow")}, **project_info(), "cpu": cpu,
            "host": socket.gethostname(), "pid": os.getpid(),
            "kernels_loaded": kernels_loaded()}


_SEEN = set()  # probe tokens this worker process has checked


def probe_name(token):
    return f".mc-probe-{token}"


def check_probe(out, token):
    """Return "" if ``out`` holds the client's probe file for ``token``, else what is wrong (in a worker)."""
    p = Path(out) / probe_name(token)
    try:
        if p.read_text() == token:
            _SEEN.add((out, token))
            return ""
        return f"{str(p)!r} holds another token"
    except OSError as e:
        return f"{type(e).__name__}: {e.strerror or e}"


class PartSpec:
    """What every part task of one campaign shares (pickled with each task: a few kB)."""

    def __init__(self, out, inputs, build, token):
        self.out = out
        self.inputs = inputs
        self.columns = [i["column"] for i in inputs]
        self.build = build
        self.token = token


def _prepare(spec, k, X, seeds):
    """Before part ``k`` flies (in a worker): ``("written", counts)`` if its file is already there, else
    ``("fly", (records, {row: reason} of its invalid inputs))`` or ``("failed", traceback)`` if its
    records could not be built.

    A part whose file is already there was written by an earlier attempt of the
    same task, on a worker that died before reporting it: its file is complete
    by construction (rename), so it is read back, not flown again.
    """
    from .. import dataset as ds
    if ds.part_path(spec.out, k).is_file():
        return "written", ds.part_status_counts(spec.out, k)
    try:
        return "fly", (spec.build(X, seeds), spec.build.invalid(X))
    except Exception:
        return "failed", traceback.format_exc()


_WRITER = []  # this worker process's part-writer thread (started with its first task)


def fly_parts(spec, parts, traj_every):
    """One task (in a worker): fly and write consecutive parts ``[(k, lo, X, seeds, traj_rows), ...]``.

    As in the local backend with one job, a helper thread of the worker writes
    part ``i`` while part ``i + 1`` flies (the kernel releases the GIL), and is
    handed the write only once the next part's records are built (its Python
    never holds the GIL when this thread needs it).  The task returns once every
    part is on disk, one result per part:
    ``(k, status counts, runs, failed runs, kernel s, write s, (worker, start, end))``
    (``time.time`` stamps: hosts share no monotonic clock).
    """
    from .. import dataset as ds
    from .worker import simulate_chunk, write_part

    if (spec.out, spec.token) not in _SEEN:  # a worker that joined after the client's check
        why = check_probe(spec.out, spec.token)
        if why:
            raise RuntimeError(f"worker {socket.gethostname()}:{os.getpid()} cannot see the dataset directory "
                               f"{spec.out!r} ({why}); it must be on a filesystem shared by every worker")
    if not _WRITER:
        from concurrent.futures import ThreadPoolExecutor

        _WRITER.append(ThreadPoolExecutor(max_workers=1, thread_name_prefix="mc-part-writer"))
    me = f"{socket.gethostname()}:{os.getpid()}"
    results, writes = [], []

    def write(res, k, lo, X, seeds, out, errors, trajs):
        tw = time.perf_counter()
        ids = np.arange(lo, lo + len(seeds), dtype=np.int64)
        write_part(spec.out, k, spec.inputs, ids, {c: X[:, j] for j, c in enumerate(spec.columns)}, seeds, out,
                   errors, trajs)
        res[5] = time.perf_counter() - tw
        res[6] = (res[6][0], res[6][1], time.time())

    try:
        nxt = _prepare(spec, parts[0][0], parts[0][2], parts[0][3]) if parts else None
        job = None  # the write of the part just flown, handed over once the next part is prepared
        for i, (k, lo, X, seeds, rows) in enumerate(parts):
            t0 = time.time()
            what, got = nxt
            n = len(seeds)
            if what == "written":
                res = [k, got, n, n - got.get(0, 0), 0.0, 0.0, (me, t0, time.time())]
                out = None
            else:
                if what == "fly":
                    _, out, errors, kt, trajs = simulate_chunk(k, got[0], rows, traj_every, got[1])
                else:  # the records could not be built: every run of the part is an exception row
                    out, errors, kt, trajs = ds.failed_rows(n), {j: got for j in range(n)}, 0.0, []
                res = [k, ds.status_counts(out["status"]), n, int(np.count_nonzero(out["status"] != 0)), kt, 0.0,
                       (me, t0, None)]
            results.append(res)
            nxt = _prepare(spec, parts[i + 1][0], parts[i + 1][2], parts[i + 1][3]) if i + 1 < len(parts) else None
            if job is not None:
                writes.append(_WRITER[0].submit(write, *job))
            job = None if out is None else (res, k, lo, X, seeds, out, errors, trajs)
        if job is not None:
            writes.append(_WRITER[0].submit(write, *job))
    finally:
        for f in writes:  # every write finished (or failed) before the task ends
            f.exception()
    for f in writes:
        f.result()  # re-raise a failed write: the task fails, the part is not reported written
    return [tuple(r) for r in results]


#: guided scheduling: a task takes 1/(GUIDED x threads) of the parts not yet submitted, at most
#: MAX_PARTS_PER_TASK of them: large tasks (few round trips through the scheduler) while much is
#: left, single parts at the end (no worker idles long while another finishes its last task)
GUIDED = 2
MAX_PARTS_PER_TASK = 32


def group_parts(todo, threads):
    """The parts ``todo`` as tasks of consecutive part numbers, for ``threads`` worker threads.

    Task sizes shrink with what is left (guided scheduling); a gap in ``todo``
    (parts kept by a resume) starts a new task.  A function of ``todo`` and
    ``threads`` only; the dataset does not depend on it.
    """
    out, i, n = [], 0, len(todo)
    while i < n:
        g = max(1, min(MAX_PARTS_PER_TASK, (n - i) // max(1, GUIDED * threads)))
        group = [todo[i]]
        while len(group) < g and i + len(group) < n and todo[i + len(group)] == group[-1] + 1:
            group.append(todo[i + len(group)])
        out.append(group)
        i += len(group)
    return out


def task_key(prefix, group):
    return f"{prefix}-parts-{group[0]:05d}-{group[-1]:05d}"


# ---- client side ----------------------------------------------------------------------------
class DaskPlan:
    """How to reach the cluster; :meth:`start` connects in a thread, :meth:`session` waits for it.

    Parameters
    ----------
    scheduler : None, address (``tcp://host:port``), scheduler file path, or a ``distributed.Client``
    jobs : workers of the local cluster started when ``scheduler`` is None
    """

    def __init__(self, scheduler, jobs):
        self.scheduler = scheduler
        self.jobs = jobs
        self.started = False
        self._thread = None
        self._result = None
        self._session = None
        self._ready = threading.Event()

    def start(self):
        self.started = True
        self._thread = threading.Thread(target=self._connect, name="mc-dask-connect", daemon=True)
        self._thread.start()

    def kernels_ready(self):
        """This process has compiled or loaded the kernels: the workers may load them from numba's cache."""
        self._ready.set()

    def _connect(self):
        try:
            self._result = DaskSession.connect(self.scheduler, self.jobs, self._ready)
        except BaseException as e:  # handed to the main thread by session()
            self._result = e

    def session(self):
        """The connected, checked session; raises :class:`InputError` if the cluster cannot be used."""
        self._thread.join()
        if isinstance(self._result, BaseException):
            raise self._result
        self._session = self._result
        return self._session

    def close(self):
        if not self.started:
            return
        self._thread.join()
        s = self._result if isinstance(self._result, DaskSession) else None
        if s is not None:
            s.close()


class DaskSession:
    """A client connected to a scheduler with warmed workers (and the local cluster it owns, if any)."""

    def __init__(self, client, cluster, owns_client, where):
        self.client = client
        self.cluster = cluster
        self.owns_client = owns_client
        self.where = where
        self.address = client.scheduler.address
        self.workers_warmed = []
        self.prefix = f"mc-{uuid.uuid4().hex[:8]}"
        self.token = None
        self._futures = set()
        self._closed = False

    @classmethod
    def connect(cls, scheduler, jobs, kernels_ready=None):
        """Connect (or start a local cluster), check the versions and warm every worker.

        ``kernels_ready``: a :class:`threading.Event` set once the client has the
        kernels (compiled into numba's cache if it was empty), waited for before
        the workers load them, so that no two processes compile at once.
        """
        from distributed import Client, LocalCluster

        if scheduler is None:
            # one single-threaded process per worker: no GIL sharing, no numba/BLAS oversubscription
            one = {k: "1" for k in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                                    "NUMBA_NUM_THREADS")}
            # no dashboard; the scheduler's HTTP endpoints (health, metrics) on a free port, not 8787.
            # The worker processes ignore Ctrl-C (a terminal sends it to the whole process group): this
            # process stops the campaign and closes the cluster, with one line, not a traceback per worker.
            # Its logs are silenced (a heartbeat racing the shutdown is logged as an error); failures of
            # the campaign's tasks reach this process as exceptions.  No statistical profiler in the
            # workers (it samples every thread every 10 ms; nothing here shows its profiles).
            import dask

            with dask.config.set(_LOCAL_CLUSTER_CONFIG):
                cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True,
                                       dashboard_address=None, scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                                       silence_logs=logging.CRITICAL, env=one, preload=[_IGNORE_SIGINT])
            s = cls(Client(cluster), cluster, True, "a local cluster")
        elif isinstance(scheduler, Client):
            s = cls(scheduler, None, False, f"the scheduler at {scheduler.scheduler.address}")
        else:
            where = str(scheduler)
            try:
                if os.path.isfile(where):
                    client = Client(scheduler_file=where)
                else:
                    client = Client(where)
            except (OSError, TimeoutError, ValueError) as e:
                raise InputError("command line", "--scheduler",
                                 f"cannot connect to the Dask scheduler at {where!r} "
                                 f"({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''})") from None
            s = cls(client, None, True, f"the scheduler at {where}")
        try:
            try:
                s.client.wait_for_workers(1, timeout=WORKER_WAIT_S)
            except TimeoutError:
                raise InputError("command line", "--scheduler",
                                 f"no worker joined {s.where} within {WORKER_WAIT_S:.0f} s") from None
            s.check_versions()  # before any worker loads (or compiles) anything
            # every worker loads the kernels now, and every worker that joins later when it joins
            if kernels_ready is not None:
                kernels_ready.wait()
            try:
                s.client.register_plugin(WarmKernels())
            except Exception as e:
                first = next((ln for ln in str(e).splitlines() if ln.strip()), "")
                raise InputError("command line", "--scheduler",
                                 f"a worker could not load the kernels ({type(e).__name__}: {first})") from None
            s.workers_warmed = sorted(s.client.nthreads())
        except BaseException:
            s.close()
            raise
        return s

    def check_versions(self):
        """Refuse a scheduler or workers whose versions differ from this process's (their numbers could differ).

        The scheduler unpickles the tasks (so it must import this project); the
        workers fly them (so their numpy, numba and pyarrow must match too).
        """
        mine = worker_info()
        try:
            sched = self.client.run_on_scheduler(project_info)
        except Exception as e:
            first = next((ln for ln in str(e).splitlines() if ln.strip()), "")
            raise InputError("command line", "--scheduler",
                             f"the Dask scheduler cannot import this project ({type(e).__name__}: {first}): it "
                             "unpickles the tasks, so install airlaunch-mc (the same version) where it runs "
                             "too") from None
        theirs = {"the scheduler": sched, **{f"worker {w}": i for w, i in sorted(self.client.run(worker_info).items())}}
        for who, info in theirs.items():
            diff = [f"{k} {info.get(k)!r} (this process: {mine[k]!r})" for k in SAME_VERSIONS
                    if k in info and info.get(k) != mine[k]]
            if diff:
                raise InputError("command line", "--scheduler",
                                 f"{who} runs other versions: {'; '.join(diff)[:400]}. Install the same "
                                 "version of airlaunch-mc and its libraries on the scheduler and every worker")
        theirs.pop("the scheduler")
        cpus = sorted({info.get("cpu") for info in theirs.values()} - {mine["cpu"]})
        if cpus:
            print(f"warning: workers have other CPUs ({', '.join(map(str, cpus))}) than this process "
                  f"({mine['cpu']}): numba compiles for each CPU, so the last bits of the results may differ "
                  "from a run on this machine", file=sys.stderr)

    def check_out_dir(self, out, remove_on_failure=None):
        """Every worker must see ``out`` as this process does (a probe file); else refuse and clean up.

        ``remove_on_failure``: True -- delete ``out`` (this run created it);
        False -- delete what this run wrote in it (it existed, empty); None -- a resume: keep it.
        """
        out = Path(out).absolute()
        self.token = uuid.uuid4().hex
        probe = out / probe_name(self.token)
        probe.write_text(self.token)
        got = self.client.run(check_probe, str(out), self.token)
        bad = {w: why for w, why in got.items() if why}
        if not bad:
            return
        probe.unlink(missing_ok=True)
        if remove_on_failure is True:
            shutil.rmtree(out, ignore_errors=True)
        elif remove_on_failure is False:
            from .. import dataset as ds

            for name in (ds.MANIFEST, ds.SAMPLES):
                (out / name).unlink(missing_ok=True)
            shutil.rmtree(out / ds.RUNS, ignore_errors=True)
        w, why = next(iter(sorted(bad.items())))
        raise InputError("command line", "--out",
                         f"the Dask worker {w} cannot see {str(out)!r} ({why}): with --backend dask the "
                         "dataset directory must be on a filesystem shared by this process and every worker, "
                         "at the same path (NFS or another shared POSIX filesystem; object storage is not "
                         "supported)")

    def remove_probe(self, out):
        if self.token:
            (Path(out) / probe_name(self.token)).unlink(missing_ok=True)

    def _limit(self):
        threads = sum(self.client.nthreads().values())
        return max(2, IN_FLIGHT_PER_THREAD * threads)

    def fly(self, todo, camp, build, X, seeds, traj_rows, traj_every, out, inputs, stats):
        """Fly the parts ``todo``; yield each part's result as its task comes back.

        Consecutive parts are grouped into tasks (:func:`group_parts`); at
        most ``2 x threads`` tasks are in flight, the next submitted as one
        comes back.
        """
        from distributed import as_completed

        spec = PartSpec(out, inputs, build, self.token)
        threads = sum(self.client.nthreads().values())
        groups = group_parts(todo, threads)
        self.threads = threads
        self.n_tasks = len(groups)
        it = iter(groups)
        ac = as_completed(with_results=True)

        def submit_next():
            group = next(it, None)
            if group is None:
                return False
            parts = []
            for k in group:
                ids = camp.chunk_ids(k)
                lo, hi = int(ids[0]), int(ids[-1]) + 1
                parts.append((k, lo, X[lo:hi], seeds[lo:hi], traj_rows(ids)))
            f = self.client.submit(fly_parts, spec, parts, traj_every, key=task_key(self.prefix, group), pure=False)
            self._futures.add(f)
            ac.add(f)
            stats["max_in_flight"] = max(stats["max_in_flight"], len(self._futures))
            return True

        limit = max(2, IN_FLIGHT_PER_THREAD * threads)
        for _ in range(limit):
            if not submit_next():
                break
        n_back = 0
        for f, res in ac:  # re-raises what a task raised (a KilledWorker if its workers kept dying)
            self._futures.discard(f)
            f.release()
            n_back += 1
            if n_back % 32 == 0:
                limit = self._limit()  # workers may have joined or left
            while len(self._futures) < limit and submit_next():
                pass
            yield from res

    def cancel(self):
        try:
            if self._futures:
                self.client.cancel(list(self._futures))
        except Exception:
            pass
        self._futures.clear()

    def close(self):
        """Close the client and the local cluster this session started (not a cluster it was given)."""
        if self._closed:
            return
        self._closed = True
        self.cancel()
        try:
            if self.owns_client:
                self.client.close()
        finally:
            if self.cluster is not None:
                self.cluster.close()
