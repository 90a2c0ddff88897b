"""Run a campaign: draw every input, fan chunks of runs out (joblib, or Dask), write the dataset.

Flow (one way): campaign file -> :class:`mc.inputs.campaign.Campaign` -> sample table
(all inputs drawn up front, stored in ``samples.parquet``) -> tasks (a few runs
of one part each: their sampled values as one compact float matrix) -> workers
(build the records with :class:`mc.inputs.campaign.RecordBuilder`, one
:func:`core.flight.simulate_batch` call per task) -> ``runs/part-NNNNN.parquet``
written by a helper thread of the parent as soon as a part's tasks are back.

* Load balance: with several jobs a part is flown as several tasks (about
  :data:`mc.engine.planning.TASKS_PER_WORKER` per worker over the campaign), so the last tasks are
  short and no worker idles long while another finishes; a part is still
  written whole, from the same rows, so the dataset does not depend on the
  tasks.  With one job the records of every run are built once, in one
  vectorised call (per block of :data:`mc.engine.planning.BLOCK_RUNS`), and sliced per task; the
  helper thread writes the finished parts (the next part's file opened ahead)
  while the kernel flies (it releases the GIL), and is handed work only right
  before the kernel starts.
* A ``resume`` with nothing left to run starts no worker processes.
* Streaming: memory does not grow with the runs flown.  At most a few tasks
  are in flight (joblib ``pre_dispatch="2*n_jobs"``; with one job at most
  ``MAX_PENDING_WRITES`` part writes queued), a part is released once written,
  and the parent keeps per part only its status counts.  What is held for
  every run is its sampled inputs: one ``(runs, columns)`` float64 matrix and
  the seeds, 8 bytes per input column plus 8 per run (96 bytes per run for the
  thesis campaign: 9.6 MB at 100,000 runs); drawing them (all up front, for
  ``samples.parquet``) needs up to about 2.5 times that for a moment.
* ``backend="dask"``: the parts are tasks on a dask.distributed cluster, each
  flown and written by a worker into the shared dataset directory -- see
  :mod:`mc.engine.dask`.  The same parts, the same rows, the same bytes.
* ``timing`` in the manifest: per worker the tasks flown, busy seconds and when
  its last task ended, ``tail_idle_s`` (the first worker done waiting for the
  last) -- ``bench/bench_campaign.py`` reports them.

* Chunk ``k`` always holds run ids ``[k * chunk_size, (k + 1) * chunk_size)``;
  the chunk size belongs to the campaign, not to the number of jobs, so the
  dataset is bit-identical for any ``jobs``.
* The kernels are compiled (or loaded from numba's cache) in the parent by
  flying the nominal before any worker starts, so workers only load the cache
  and never race to write it.  Workers run with one numba/BLAS/OpenMP thread
  (joblib ``inner_max_num_threads=1``): ``jobs`` processes, ``jobs`` threads.
* Workers receive plain float arrays and return plain output arrays.
* A run that fails in flight is a row with its status and reason.  A Python
  exception around the kernel (in the chunk's code) makes the chunk retry run
  by run; the runs that still raise become ``exception`` rows holding the
  traceback.  The campaign goes on.
* Parts are written atomically; ``resume=True`` runs only the chunks whose part
  is missing, from the stored sample table, so the final dataset equals an
  uninterrupted one.  A directory that holds another campaign's dataset (other
  campaign text, seed, run count or chunk size) is refused.
"""
from __future__ import annotations

import contextlib
import os
import sys
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..inputs.campaign import Campaign, RecordBuilder, load_campaign, parse_campaign
from .. import dataset as ds
from . import jobs as jobs_mod
from .planning import (BLOCK_RUNS, block_tasks, check_out_dir, is_auto, is_complete, plan_tasks,
                       resolve_backend, resolve_jobs, runs_left)
from .worker import compiled_here, simulate_chunk, simulate_task, versions, warm_kernels, write_part


class CampaignInterrupted(RuntimeError):
    """The fan-out stopped early (Ctrl-C, a killed worker); completed chunks are on disk."""


@dataclass
class CampaignResult:
    """What :func:`run_campaign` returns."""

    out: Path
    name: str
    n_runs: int
    status_counts: dict
    complete: bool
    chunks_run: int
    chunks_reused: int
    timing: dict = field(default_factory=dict)
    failure_reasons: dict = field(default_factory=dict)

    @property
    def n_failed(self):
        return self.n_runs - self.status_counts.get("ok", 0)

    def summary(self):
        """One line: runs, failures by status, where the dataset is."""
        fails = ", ".join(f"{c} {s}" for s, c in self.status_counts.items() if s != "ok" and c)
        line = (f"{self.name}: {self.n_runs} runs, {self.status_counts.get('ok', 0)} ok, "
                f"{self.n_failed} failed" + (f" ({fails})" if fails else ""))
        if self.chunks_reused:
            line += f"; resumed: {self.chunks_reused} chunks kept, {self.chunks_run} run"
        return line + f" -> {self.out}/runs (pandas.read_parquet)"

    def __str__(self):
        return self.summary()


class Balance:
    """Load balance of a fan-out, accumulated task by task (memory: one entry per worker).

    ``add(worker, start, end)`` with the task's clock stamps; :meth:`summary`
    gives per worker the tasks flown, busy seconds and when its last task ended
    (from ``t0``), and ``tail_idle_s``: how long the first worker to finish
    waited for the last one.
    """

    def __init__(self, t0):
        self.t0 = t0
        self.workers = {}

    def add(self, worker, start, end):
        d = self.workers.setdefault(str(worker), {"tasks": 0, "busy_s": 0.0, "last_end_s": 0.0})
        d["tasks"] += 1
        d["busy_s"] += end - start
        d["last_end_s"] = max(d["last_end_s"], end - self.t0)

    def summary(self):
        ends = [d["last_end_s"] for d in self.workers.values()]
        return {"workers": self.workers, "tail_idle_s": (max(ends) - min(ends)) if ends else 0.0,
                "last_task_end_s": max(ends) if ends else 0.0}


# ---- parent side ----------------------------------------------------------------------------
def _progress(total, initial, quiet):
    from tqdm import tqdm

    disable = bool(quiet) or not sys.stderr.isatty()
    return tqdm(total=total, initial=initial, unit="run", disable=disable, dynamic_ncols=True,
                desc="runs", smoothing=0.1)


#: with one job, the helper thread is handed at most this many part writes before the kernel waits
#: for the oldest (a slow disk then slows the campaign instead of holding finished parts in memory)
MAX_PENDING_WRITES = 4


def run_campaign(campaign, out, runs=None, jobs="auto", seed=None, resume=False, quiet=True, task_runs=None,
                 backend="local", scheduler=None):
    """Run (or resume) a campaign and write its dataset.

    Parameters
    ----------
    campaign : path of a campaign TOML file, or a :class:`mc.inputs.campaign.Campaign`
    out : path of the dataset directory (created; see :mod:`mc.dataset`).  With
        the Dask backend it must be a path that every worker sees as the same
        directory (a shared POSIX filesystem: local disk for a local cluster,
        NFS or similar for a cluster; object storage is not supported).
    runs, seed : int, optional
        Override the file's ``runs`` / ``seed`` (part of the dataset's identity).
    jobs : int or "auto", optional
        Local backend: worker processes (1: in this process; -1: all cores);
        ``"auto"`` (the default, also ``None``): in this process while the
        estimated kernel work is below what starting the workers costs, on
        every core above it (:mod:`mc.engine.jobs`).  Dask backend without
        ``scheduler``: the number of workers of the local cluster (processes of
        one thread each; ``"auto"``: one per core).
    resume : bool
        Finish an interrupted dataset of the same campaign in ``out`` (with any backend).
    quiet : bool
        No progress bar (it is also off when stderr is not a terminal).
    task_runs : int, optional
        Local backend: runs per fan-out task (default: a whole part with one
        job, about :data:`mc.engine.planning.TASKS_PER_WORKER` tasks per worker otherwise); never
        changes the dataset.  The Dask backend flies one part per task.
    backend : {"local", "dask"}
        ``"local"``: joblib (loky) processes on this machine.  ``"dask"``: the
        parts are tasks on a dask.distributed cluster (see :mod:`mc.engine.dask`).
    scheduler : str or distributed.Client, optional
        Dask backend: the scheduler's address (``tcp://host:8786``), a scheduler
        file (JSON, as written by ``dask scheduler --scheduler-file``) or a
        connected client.  None: a ``LocalCluster`` of ``jobs`` worker processes
        is started for the campaign and closed after it.

    Returns
    -------
    CampaignResult

    Raises
    ------
    InputError
        Bad campaign or options (or no Dask scheduler at the address, workers
        of another version, an output directory the workers cannot see);
        nothing has been created.
    CampaignInterrupted
        The fan-out stopped (Ctrl-C, a dead local worker, a failed Dask task);
        finished chunks are kept, ``resume=True`` completes the dataset.
    """
    t_begin = time.perf_counter()
    auto = is_auto(jobs)
    resolve_backend(backend, scheduler, None if auto else jobs)
    if backend == "dask":
        from .dask import DaskPlan

        jobs = jobs_mod.cores() if auto else resolve_jobs(jobs)
        # the kernels are loaded in _run, while the cluster starts
        return _run(campaign, out, runs, jobs, seed, resume, quiet, t_begin, None, None, None, task_runs,
                    DaskPlan(scheduler, jobs))
    if not auto:
        jobs = resolve_jobs(jobs)
    with contextlib.ExitStack() as stack:
        camp = _load(campaign, runs, seed)
        mode = check_out_dir(out, camp, resume)
        left = runs_left(out, camp, mode)
        # the campaign's kernels loaded (or compiled) in this process first, by flying its nominal: only
        # the kernels its law uses, and the workers only load numba's cache (no race to write it)
        cpu0 = time.process_time()
        t0 = time.perf_counter()
        nominal = camp.scenario.records(1)
        warm_kernels(nominal=nominal)
        t_warm = time.perf_counter() - t0
        choice = None
        cpu_load = time.process_time() - cpu0
        per_run = jobs_mod.per_run_cost(nominal) if left and (auto or jobs > 1) else None
        if auto:
            j = jobs_mod.cores()
            start = jobs_mod.logged_start(j, per_run)
            source = "recorded worker starts on this host"
            if start is None:
                start = jobs_mod.own_start_cost(cpu0, cpu_load, compiled_here())
                source = "this process's own start"
            jobs, choice = jobs_mod.choose(left, per_run or 0.0, start, j)
            choice["worker_start_from"] = source
        par = warm = None
        t_pool = None
        if jobs > 1 and left:  # a resume with nothing left to run starts no workers (nor tasks to cancel)
            # start the workers now: they load the cached kernels while this process draws the inputs
            from joblib import Parallel, delayed, parallel_config

            t_pool = time.perf_counter()
            stack.enter_context(parallel_config(backend="loky", inner_max_num_threads=1))
            par = stack.enter_context(Parallel(n_jobs=jobs, return_as="generator_unordered",
                                               max_nbytes=None, batch_size=1, pre_dispatch="2*n_jobs"))
            warm = par(delayed(warm_kernels)(True, nominal, os.getpid()) for _ in range(jobs))
        try:
            return _run(camp, out, None, jobs, None, resume, quiet, t_begin, t_warm, par, warm, task_runs,
                        auto=choice, t_pool=t_pool, per_run=per_run)
        except BaseException:
            if warm is not None:
                _close_quietly(warm)  # stopped before the fan-out (bad input): the warm-up is moot
            raise


def _load(campaign, runs, seed):
    if isinstance(campaign, Campaign):
        return campaign if runs is None and seed is None else parse_campaign(
            campaign.text, campaign.file, runs=runs, seed=seed)
    return load_campaign(campaign, runs=runs, seed=seed)


def _close_quietly(gen):
    """Close a joblib result generator without its "tasks ... have been cancelled" warning."""
    import warnings

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r".*(have been cancelled|executed +but not used)",
                                category=UserWarning)
        gen.close()


def _peak_rss_mb():
    """Peak resident memory of this process so far (MiB; Linux ``ru_maxrss`` is in KiB)."""
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _run(campaign, out, runs, jobs, seed, resume, quiet, t_begin, t_warm, par, warm, task_runs, plan=None,
         auto=None, t_pool=None, per_run=None):
    t0 = time.perf_counter()
    camp = _load(campaign, runs, seed)
    out = Path(out)
    mode = check_out_dir(out, camp, resume)
    t_parse = time.perf_counter() - t0
    try:
        if plan is not None:
            if not (mode == "resume" and is_complete(out, camp)):
                # connect to the scheduler / start the local cluster while this process loads the kernels
                # and draws the inputs; the workers load the kernels once this process has them (cache)
                plan.start()
            t0 = time.perf_counter()
            try:
                warm_kernels()
            finally:
                plan.kernels_ready()
            t_warm = time.perf_counter() - t0
        return _run_started(camp, out, jobs, resume, quiet, t_begin, t_warm, par, warm, task_runs, plan,
                            mode, t_parse, auto, t_pool, per_run)
    finally:
        if plan is not None:
            plan.close()


def _run_started(camp, out, jobs, resume, quiet, t_begin, t_warm, par, warm, task_runs, plan, mode, t_parse,
                 auto=None, t_pool=None, per_run=None):
    # --- everything drawn up front ------------------------------------------------------------
    t0 = time.perf_counter()
    got = _stored_samples(out, camp) if mode == "resume" and (out / ds.SAMPLES).is_file() else None
    if got is not None:
        values, seeds = got
        fresh = False
    else:
        values, seeds = camp.sample()
        fresh = True
    t_sample = time.perf_counter() - t0
    from .single import simulate_batch

    nominal = ds.outputs_dict(simulate_batch(camp.scenario.records(1))[0])

    inputs = camp.inputs()
    import pyarrow.parquet  # noqa: F401  (a fixed cost, paid before the timed fan-out)

    session = None
    t_cluster = 0.0
    if plan is not None and plan.started:
        # a scheduler that cannot be reached, or workers of another version: bad input, nothing created
        t0 = time.perf_counter()
        session = plan.session()
        t_cluster = time.perf_counter() - t0
    created = not out.exists()
    try:
        (out / ds.RUNS).mkdir(parents=True, exist_ok=True)
        if mode == "resume":
            man = ds.read_manifest(out)
            man.setdefault("resumed", []).append(ds.now())
            man["finished"] = None
            man["complete"] = False
            ds.remove_temporaries(out)
            _remove_damaged_parts(out, camp, inputs)  # flown again
        else:
            man = {"dataset_version": ds.DATASET_VERSION, **camp.manifest_fields(), **ds.manifest_outputs(),
                   "nominal": nominal, "versions": versions(), "started": ds.now(), "finished": None,
                   "resumed": [], "status_counts": {}, "complete": False, "timing": {}}
        ds.write_manifest(out, man)
        if fresh:
            ds.write_table(ds.samples_table(camp.inputs(), values, seeds), out / ds.SAMPLES)
        # the inputs are held once, as one (runs, columns) matrix; the per-column arrays are released
        cols = [i["column"] for i in inputs]
        X = np.column_stack([values[c] for c in cols]) if cols else np.zeros((camp.runs, 0))
        del values
    except BaseException:
        if mode == "new":  # stopped before any run flew (a full disk, Ctrl-C, no memory): nothing is left
            _remove_created(out, created)
        raise
    if session is not None:
        # every worker must see this directory (a shared filesystem): checked before any task
        session.check_out_dir(out, remove_on_failure=created if mode == "new" else None)

    done = ds.done_chunks(out)
    todo = [k for k in range(camp.n_chunks) if k not in done]
    reused = camp.n_chunks - len(todo)
    n_done_runs = sum(len(camp.chunk_ids(k)) for k in done if k < camp.n_chunks)
    traj_mode = camp.output["trajectories"]
    traj_every = camp.output["every"]
    traj_sel = set(camp.output["runs"])

    def traj_rows(ids):
        if traj_mode == "decimated":
            return list(range(len(ids)))
        if traj_mode == "selected":
            return [i for i, r in enumerate(ids) if int(r) in traj_sel]
        return []

    build = RecordBuilder(camp.scenario, inputs)
    bar = _progress(camp.runs, n_done_runs, quiet)
    counts = {}  # part k -> {status code: runs}, for the summary (not the runs' rows)
    stats = {"kernel_s": 0.0, "write_s": 0.0, "failures": 0, "max_in_flight": 0}
    t_wait = 0.0
    worker_pids = []
    t_fan = time.perf_counter()
    if session is not None:
        balance = Balance(time.time())  # stamps of tasks on other hosts: wall clock
        try:
            for res in session.fly(todo, camp, build, X, seeds, traj_rows, traj_every, str(out.absolute()),
                                   inputs, stats):
                k, cnt, n_rows, n_fail, kt, wt, stamp = res
                counts[k] = cnt
                stats["kernel_s"] += kt
                stats["write_s"] += wt
                balance.add(*stamp)
                if not bar.disable:
                    stats["failures"] += n_fail
                    bar.update(n_rows)
                    bar.set_postfix(failed=stats["failures"], refresh=False)
        except KeyboardInterrupt:
            bar.close()
            session.close()  # parts still being written by the local cluster's workers are finished first
            session.remove_probe(out)
            raise CampaignInterrupted(_stopped(out, camp, "interrupted", set(counts))) from None
        except Exception as e:  # a task that raised, a task whose workers kept dying, a lost scheduler, ...
            bar.close()
            session.close()
            session.remove_probe(out)
            raise CampaignInterrupted(_stopped(out, camp, _why(e), set(counts))) from e
        worker_pids = session.workers_warmed
        tasks = range(getattr(session, "n_tasks", 0))
        extra = {"backend": "dask", "scheduler": session.address, "cluster_s": t_cluster,
                 "dask_workers": len(session.workers_warmed), "dask_key_prefix": session.prefix,
                 "dask_threads": getattr(session, "threads", 0)}
    else:
        balance = Balance(t_fan)
        tasks, worker_pids, t_wait, t_fan = _fly_local(
            camp, out, jobs, par, warm, task_runs, todo, inputs, build, X, seeds, traj_rows, traj_every, bar,
            counts, stats, balance)
        extra = {"backend": "local" if plan is None else "dask"}
        if t_pool is not None and worker_pids and stats.get("workers_fresh"):
            # the workers' start, measured (pool started -> every worker's kernels loaded): the figure
            # --jobs auto weighs the next campaign's work against
            extra["worker_start_s"] = t_fan - t_pool
            if per_run:
                jobs_mod.log_start(jobs, t_fan - t_pool, per_run)
        if auto is not None:
            extra["jobs_auto"] = auto
    bar.close()
    t_fan = time.perf_counter() - t_fan  # the fan-out: from the workers ready to the last part written
    if session is not None:
        session.remove_probe(out)
        ds.remove_temporaries(out)  # temporaries of workers killed mid-write (their parts were flown again)

    t0 = time.perf_counter()
    # parts written by this process or its workers are known from their results (a shared filesystem may
    # list a directory late); the others were finished by an earlier process
    finished = (ds.done_chunks(out) | set(counts)) & set(range(camp.n_chunks))
    for k in finished:
        if k not in counts:
            counts[k] = ds.part_status_counts(out, k)
    total = ds.status_totals(counts)
    complete = len(finished) == camp.n_chunks
    timing = {"total_s": time.perf_counter() - t_begin, "parse_s": t_parse, "sample_s": t_sample, "warm_s": t_warm,
              "worker_wait_s": t_wait, "fanout_s": t_fan, "kernel_s": stats["kernel_s"], "write_s": stats["write_s"],
              "finalize_s": time.perf_counter() - t0, "jobs": jobs,
              "workers_warmed": len(worker_pids), "runs_simulated": int(sum(len(camp.chunk_ids(k)) for k in todo)),
              "tasks": len(tasks), "max_in_flight": stats["max_in_flight"], **extra, **balance.summary(),
              "peak_rss_parent_mb": _peak_rss_mb()}
    man["status_counts"] = total
    man["complete"] = complete
    man["finished"] = ds.now() if complete else None
    man["timing"] = timing
    try:
        ds.write_manifest(out, man)
    except OSError as e:  # the directory became read-only, the disk full: every finished part is kept
        why = f"stopped: cannot write {str(out / ds.MANIFEST)!r} ({e.strerror or e})"
        raise CampaignInterrupted(_stopped(out, camp, why, set(counts))
                                  .replace("to finish", "to finish once it can be written")) from None
    return CampaignResult(out, camp.name, camp.runs, total, complete, len(todo), reused, timing)


def _stored_samples(out, camp):
    """The stored sample table of a resumed dataset, or None (and a warning) if it is damaged: then the
    inputs are drawn again (the same campaign draws the same values) and the file rewritten."""
    import warnings

    try:
        values, seeds = ds.read_samples(out, camp.inputs())
        if len(seeds) == camp.runs and all(len(v) == camp.runs for v in values.values()):
            return values, seeds
        why = f"holds {len(seeds)} runs, the campaign {camp.runs}"
    except Exception as e:  # not Parquet, truncated, a column missing
        why = f"cannot be read ({next((x for x in str(e).splitlines() if x.strip()), type(e).__name__)})"
    warnings.warn(ds.DamagedPartWarning(f"{str(out / ds.SAMPLES)!r} {why}: the inputs are drawn again"),
                  stacklevel=2)
    return None


def _remove_damaged_parts(out, camp, inputs):
    """Resume: part files that are not readable parts of this campaign (hand-damaged: the engine writes
    parts whole) are removed, each with a warning line, and their runs flown again."""
    import warnings

    names = ds.runs_schema(inputs).names
    for k, why in ds.damaged_parts(out, camp.n_chunks, lambda k: len(camp.chunk_ids(k)), names).items():
        p = ds.part_path(out, k)
        warnings.warn(ds.DamagedPartWarning(f"{str(p)!r} {why}: its {len(camp.chunk_ids(k))} runs are flown again"),
                      stacklevel=2)
        p.unlink(missing_ok=True)


def _remove_created(out, created):
    """Undo the start of a new dataset (the directory if this run created it, else what it put in it)."""
    import shutil

    if created:
        shutil.rmtree(out, ignore_errors=True)
        return
    for name in (ds.MANIFEST, ds.SAMPLES):
        (out / name).unlink(missing_ok=True)
    ds.remove_temporaries(out)
    shutil.rmtree(out / ds.RUNS, ignore_errors=True)


def _fly_local(camp, out, jobs, par, warm, task_runs, todo, inputs, build, X, seeds, traj_rows, traj_every, bar,
               counts, stats, balance):
    """The local fan-out (this process with one job, joblib/loky workers with more).

    Books each part's status counts in ``counts`` and the times in ``stats``
    and ``balance``; returns ``(tasks, worker_pids, worker_wait_s, fan-out start)``
    (``time.perf_counter``, once the workers have loaded the kernels).
    """
    cols = [i["column"] for i in inputs]
    tasks = plan_tasks(camp, todo, jobs, task_runs)
    n_tasks_of = {}
    for k, _, _ in tasks:
        n_tasks_of[k] = n_tasks_of.get(k, 0) + 1

    def task_args(t):
        k, lo, hi = t
        return (k, lo, build, X[lo:hi], seeds[lo:hi], traj_rows(np.arange(lo, hi)), traj_every, parent)

    pieces = {}  # part k -> [(lo, out, errors, trajs)] while its tasks come back
    parent = os.getpid()  # the workers end with this process (mc.engine.worker.die_with_parent)

    # One helper thread writes the Parquet parts (and, with one job, builds the next block of
    # records) while the kernel flies (it releases the GIL): that work overlaps the kernel instead of
    # adding to it.  With one job the main thread hands work over right before it enters the kernel
    # (never between a kernel's return and the next kernel), so the helper's Python never holds
    # the GIL when the main thread needs it.
    from concurrent.futures import ThreadPoolExecutor

    helper = ThreadPoolExecutor(max_workers=1, thread_name_prefix="mc-writer")
    helper.submit(int).result()  # the thread started now (a fixed cost): it idles on its queue until needed
    pending = []
    schema = ds.runs_schema(inputs)
    writers = {}  # part k -> its ds.PartWriter, opened ahead (used by the helper thread only)
    after = dict(zip(todo, todo[1:]))  # the part expected after part k

    def open_ahead(k):
        tw = time.perf_counter()
        if k is not None and k not in writers and k not in counts:
            writers[k] = ds.PartWriter(ds.part_path(out, k), schema)
        stats["write_s"] += time.perf_counter() - tw

    def write(k, out_rows, errors, trajs):
        tw = time.perf_counter()
        ids = camp.chunk_ids(k)
        lo, hi = int(ids[0]), int(ids[-1]) + 1
        write_part(out, k, inputs, ids, {c: X[lo:hi, j] for j, c in enumerate(cols)}, seeds[lo:hi], out_rows,
                   errors, trajs, writers.pop(k, None))
        stats["write_s"] += time.perf_counter() - tw
        open_ahead(after.get(k))  # the next part's file, opened while its runs fly

    def hand_over(job):
        while pending and (pending[0].done() or len(pending) >= MAX_PENDING_WRITES):
            pending.pop(0).result()  # re-raise a failed write here; wait if the writer fell behind
        pending.append(helper.submit(write, *job))
        stats["max_in_flight"] = max(stats["max_in_flight"], len(pending))

    def handle(res):
        """Book a task's results; return the write of its part once the part is complete (else None)."""
        k, lo, out_rows, errors, kt, trajs, stamp = res
        stats["kernel_s"] += kt
        balance.add(*stamp)
        if not bar.disable:
            stats["failures"] += int(np.count_nonzero(out_rows["status"] != 0))
            bar.update(len(out_rows))
            bar.set_postfix(failed=stats["failures"], refresh=False)
        got = pieces.setdefault(k, [])
        got.append((lo, out_rows, errors, trajs))
        if len(got) < n_tasks_of[k]:
            return None
        del pieces[k]
        got.sort(key=lambda g: g[0])
        base = int(camp.chunk_ids(k)[0])
        outk = got[0][1] if len(got) == 1 else np.concatenate([g[1] for g in got])
        errk = {g[0] - base + i: tb for g in got for i, tb in g[2].items()}
        trk = [(g[0] - base + i, tr) for g in got for i, tr in g[3]]
        counts[k] = ds.status_counts(outk["status"])
        return k, outk, errk, trk

    def build_or_fail(t):
        k, lo, hi = t
        try:
            return build(X[lo:hi], seeds[lo:hi]), None
        except Exception:
            tb = traceback.format_exc()
            return None, tb

    def build_block(group):
        """The records of a block of tasks in one call, as one ``(records, traceback)`` per task."""
        lo0, hi0 = group[0][1], group[-1][2]
        ids = (slice(lo0, hi0) if sum(hi - lo for _, lo, hi in group) == hi0 - lo0
               else np.concatenate([np.arange(lo, hi) for _, lo, hi in group]))
        try:
            recs = build(X[ids], seeds[ids])
        except Exception:
            return [build_or_fail(t) for t in group]  # per task: the failing ones become exception rows
        got, a = [], 0
        for _, lo, hi in group:
            got.append((recs[a:a + hi - lo], None))
            a += hi - lo
        return got

    worker_pids = []
    t0 = time.perf_counter()
    flights = None  # joblib's result generator, with workers
    try:
        if par is not None:
            got = list(warm)  # the workers have loaded the kernels (a Ctrl-C here stops the campaign as below)
            worker_pids = sorted({pid for pid, _ in got})
            stats["workers_fresh"] = all(fresh for _, fresh in got)
        t_wait = time.perf_counter() - t0
        balance.t0 = t_fan0 = time.perf_counter()  # the fan-out starts once the workers are ready
        if todo and par is not None:
            pending.append(helper.submit(open_ahead, todo[0]))
        if par is None:
            # every record built once per block (one vectorised call: the whole campaign unless it
            # is huge), sliced per task; the next block is built by the helper while this one flies
            blocks = block_tasks(tasks, BLOCK_RUNS)
            nxt = None
            job = None  # the finished part to write, handed over right before the next kernel
            first = bool(todo)  # the first part's file is opened while the first task flies
            for b, group in enumerate(blocks):
                built = build_block(group) if nxt is None else nxt.result()
                nxt = helper.submit(build_block, blocks[b + 1]) if b + 1 < len(blocks) else None
                for t, (recs, tb) in zip(group, built):
                    k, lo, hi = t
                    rows = traj_rows(np.arange(lo, hi))
                    if job is not None:
                        hand_over(job)
                    elif first:
                        pending.append(helper.submit(open_ahead, todo[0]))
                    first = False
                    ts = time.perf_counter()
                    if recs is None:
                        n = hi - lo
                        res = (k, lo, ds.failed_rows(n), {i: tb for i in range(n)}, 0.0, [])
                    else:
                        res = (k, lo) + simulate_chunk(k, recs, rows, traj_every, build.invalid(X[lo:hi]))[1:]
                    job = handle(res + ((os.getpid(), ts, time.perf_counter()),))
            if job is not None:
                hand_over(job)
        else:
            from joblib import delayed

            flights = par(delayed(simulate_task)(*task_args(t)) for t in tasks)
            for res in flights:
                job = handle(res)
                if job is not None:
                    hand_over(job)
        for f in pending:
            f.result()
    except KeyboardInterrupt:
        if flights is not None:  # the tasks in flight are cancelled: the one line below says what is kept
            _close_quietly(flights)
        _drain(helper, pending, writers)
        bar.close()
        raise CampaignInterrupted(_stopped(out, camp, "interrupted")) from None
    except Exception as e:  # a dead worker (loky TerminatedWorkerError), a full disk, ...
        if flights is not None:
            _close_quietly(flights)
        _drain(helper, pending, writers)
        bar.close()
        raise CampaignInterrupted(_stopped(out, camp, _why(e))) from e
    helper.shutdown()
    _discard(writers)
    return tasks, worker_pids, t_wait, t_fan0


def _drain(writer, pending, writers):
    """Keep every finished chunk: let the queued part writes complete; delete the files opened ahead."""
    for f in pending:
        try:
            f.result()
        except Exception:
            pass
    writer.shutdown(wait=True)
    _discard(writers)


def _discard(writers):
    for w in writers.values():
        try:
            w.discard()
        except Exception:
            pass
    writers.clear()


def _why(e):
    """One line saying why the fan-out stopped (loky's dead-worker message spans several lines)."""
    name = type(e).__name__
    if name == "TerminatedWorkerError":
        import re

        codes = re.search(r"exit codes of the workers are (\{[^}]*\})", str(e))
        return "stopped: a worker process died" + (f" (exit codes {codes.group(1)})" if codes else "")
    if name == "KilledWorker":
        return ("stopped: Dask gave up on a part after the workers running it died "
                "(distributed.scheduler.allowed-failures times)")
    first = next((ln.strip() for ln in str(e).splitlines() if ln.strip()), "")
    return f"stopped by {name}" + (f": {first}" if first else "")


def _stopped(out, camp, why, written=()):
    """The interruption message; ``written``: parts known to be written (a shared filesystem may list them late)."""
    n = len((ds.done_chunks(out) | set(written)) & set(range(camp.n_chunks)))
    return (f"{why}: {n} of {camp.n_chunks} chunks are written in {str(out)!r}; "
            "run the same command with --resume to finish")
