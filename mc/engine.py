"""Run a campaign: draw every input, fan chunks of runs out with joblib, write the dataset.

Flow (one way): campaign file -> :class:`mc.campaign.Campaign` -> sample table
(all inputs drawn up front, stored in ``samples.parquet``) -> chunks of run
records -> workers (one :func:`core.sim.simulate_batch` call per chunk) ->
``runs/part-NNNNN.parquet`` written by the parent as chunks finish.

* Chunk ``k`` always holds run ids ``[k * chunk_size, (k + 1) * chunk_size)``;
  the chunk size belongs to the campaign, not to the number of jobs, so the
  dataset is bit-identical for any ``jobs``.
* The kernels are compiled (or loaded from numba's cache) in the parent by
  flying the nominal before any worker starts, so workers only load the cache
  and never race to write it.  Workers run with one numba/BLAS/OpenMP thread
  (joblib ``inner_max_num_threads=1``): ``jobs`` processes, ``jobs`` threads.
* Workers receive plain record arrays and return plain output arrays.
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
import datetime as _dt
import os
import sys
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .campaign import Campaign, load_campaign, parse_campaign, records
from .errors import InputError
from . import dataset as ds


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


def _now():
    return _dt.datetime.now(_dt.timezone.utc).astimezone().isoformat(timespec="seconds")


def versions():
    """Versions of Python, the libraries and the project (read without importing pandas)."""
    from importlib.metadata import PackageNotFoundError, version

    from . import __version__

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
    from core.sim import simulate_batch

    return simulate_batch(recs)


def warm_kernels():
    """Compile the chunk kernel, or load it from numba's cache (zero runs: types only)."""
    from core.params import RUN_DTYPE
    from core.sim import simulate_batch

    simulate_batch(np.zeros(0, dtype=RUN_DTYPE))
    return os.getpid()


def _failed_out(n):
    from core.params import OUT_DTYPE, STATUS_ERROR

    out = np.zeros(n, dtype=OUT_DTYPE)
    for name in OUT_DTYPE.names:
        if name != "status":
            out[name] = np.nan
    out["status"] = STATUS_ERROR
    return out


def simulate_chunk(k, recs, traj_rows=(), traj_every=1):
    """Simulate one chunk (runs in a worker process).

    Returns ``(k, out, errors, kernel_seconds, trajectories)``: the output
    records, ``{row: traceback}`` for runs that raised, the time spent in the
    kernel, and ``[(row, time history)]`` for the rows in ``traj_rows``.
    """
    t0 = time.perf_counter()
    errors = {}
    try:
        out = _kernel(recs)
    except Exception:
        # isolate the failing run(s): retry one by one, keep the others' results
        out = _failed_out(len(recs))
        for i in range(len(recs)):
            try:
                out[i] = _kernel(recs[i:i + 1])[0]
            except Exception:
                errors[i] = traceback.format_exc()
    kt = time.perf_counter() - t0
    trajs = []
    if len(traj_rows):
        from core.sim import simulate_one

        for i in traj_rows:
            if i in errors:
                continue
            r = recs[i:i + 1].copy()
            r["rec_every"] = traj_every
            trajs.append((i, simulate_one(r, trajectory=True)[1]))
    return k, out, errors, kt, trajs


# ---- parent side ----------------------------------------------------------------------------
def _same_campaign(man, camp):
    diffs = []
    if man.get("campaign_sha256") != camp.sha256:
        diffs.append(f"campaign {man.get('campaign_name')!r} (file {man.get('campaign_file')!r}, "
                     f"sha256 {str(man.get('campaign_sha256'))[:12]}...)")
    for key, mine in (("seed", camp.seed), ("n_runs", camp.runs), ("chunk_size", camp.chunk_size)):
        if man.get(key) != mine:
            diffs.append(f"{key} {man.get(key)!r} (this campaign: {mine!r})")
    return diffs


def check_out_dir(out, camp, resume):
    """Decide what to do with ``out`` before anything is created; raise InputError if refused.

    Returns ``"new"`` or ``"resume"``.
    """
    out = Path(out)
    key = "--out"
    if out.exists():
        if not out.is_dir():
            raise InputError("command line", key, f"{str(out)!r} exists and is not a directory")
        entries = [e for e in out.iterdir()]
        if not entries:
            if not os.access(out, os.W_OK | os.X_OK):
                raise InputError("command line", key, f"directory {str(out)!r} is not writable")
            return "new"
        mf = out / ds.MANIFEST
        if not mf.is_file():
            raise InputError("command line", key, f"{str(out)!r} is not empty and holds no campaign dataset; "
                                                  "choose a new or empty directory")
        try:
            man = ds.read_manifest(out)
        except (OSError, ValueError) as e:
            raise InputError("command line", key, f"{str(mf)!r} is unreadable ({e})") from None
        diffs = _same_campaign(man, camp)
        if diffs:
            raise InputError("command line", key, f"{str(out)!r} holds the dataset of another campaign: "
                                                  + "; ".join(diffs) + ". Choose another directory")
        if not os.access(out, os.W_OK | os.X_OK):
            raise InputError("command line", key, f"directory {str(out)!r} is not writable")
        if not resume:
            what = "a complete" if man.get("complete") else "an incomplete"
            hint = "choose another directory" if man.get("complete") else "pass --resume to finish it"
            raise InputError("command line", key, f"{str(out)!r} already holds {what} dataset of this "
                                                  f"campaign; {hint}")
        return "resume"
    # a new directory: the nearest existing ancestor must be a writable directory
    p = out.absolute().parent
    while not p.exists():
        p = p.parent
    if not p.is_dir():
        raise InputError("command line", key, f"cannot create {str(out)!r}: {str(p)!r} is not a directory")
    if not os.access(p, os.W_OK | os.X_OK):
        raise InputError("command line", key, f"cannot create {str(out)!r}: {str(p)!r} is not writable")
    return "new"


def _samples_table(camp, values, seeds):
    import pyarrow as pa

    inputs = camp.inputs()
    cols = [ds.num_array(np.arange(camp.runs, dtype=np.int64), np.int64)]
    cols += [ds.num_array(values[i["column"]]) for i in inputs]
    cols.append(ds.num_array(seeds, np.int64))
    return pa.Table.from_arrays(cols, schema=ds.samples_schema(inputs))


def _read_samples(out, camp):
    import pyarrow.parquet as pq

    t = pq.read_table(Path(out) / ds.SAMPLES)
    values = {i["column"]: t.column(i["column"]).to_numpy() for i in camp.inputs()}
    return values, t.column("seed").to_numpy()


def _chunk_codes(out, k):
    """Status codes stored in part ``k`` (read back for chunks finished by an earlier process)."""
    import pyarrow.parquet as pq

    t = pq.read_table(ds.part_path(out, k), columns=["status_code"])
    return np.asarray(t.column(0).combine_chunks().to_numpy(zero_copy_only=False), dtype=np.int64)


def _count(codes_by_chunk):
    from core.params import STATUS

    allc = np.concatenate(list(codes_by_chunk.values())) if codes_by_chunk else np.zeros(0, np.int64)
    return {s: int(np.count_nonzero(allc == c)) for c, s in STATUS.items()}


def _progress(total, initial, quiet):
    from tqdm import tqdm

    disable = bool(quiet) or not sys.stderr.isatty()
    return tqdm(total=total, initial=initial, unit="run", disable=disable, dynamic_ncols=True,
                desc="runs", smoothing=0.1)


def _resolve_jobs(jobs):
    if not isinstance(jobs, int) or isinstance(jobs, bool) or jobs == 0 or jobs < -1:
        raise InputError("command line", "--jobs", f"must be a positive integer or -1 (all cores), got {jobs!r}")
    return (os.cpu_count() or 1) if jobs == -1 else jobs


def run_campaign(campaign, out, runs=None, jobs=1, seed=None, resume=False, quiet=True):
    """Run (or resume) a campaign and write its dataset.

    Parameters
    ----------
    campaign : path of a campaign TOML file, or a :class:`mc.campaign.Campaign`
    out : path of the dataset directory (created; see :mod:`mc.dataset`)
    runs, seed : int, optional
        Override the file's ``runs`` / ``seed`` (part of the dataset's identity).
    jobs : int
        Worker processes (1: in this process; -1: all cores).
    resume : bool
        Finish an interrupted dataset of the same campaign in ``out``.
    quiet : bool
        No progress bar (it is also off when stderr is not a terminal).

    Returns
    -------
    CampaignResult

    Raises
    ------
    InputError
        Bad campaign or options; nothing has been created.
    CampaignInterrupted
        The fan-out stopped (Ctrl-C or a dead worker); finished chunks are kept,
        ``resume=True`` completes the dataset.
    """
    t_begin = time.perf_counter()
    jobs = _resolve_jobs(jobs)
    with contextlib.ExitStack() as stack:
        # kernels compiled / loaded in this process first (numba cache: no race between workers)
        t0 = time.perf_counter()
        warm_kernels()
        t_warm = time.perf_counter() - t0
        par = warm = None
        if jobs > 1:
            # start the workers now: they load the cached kernels while this process validates
            # the campaign and draws the inputs
            from joblib import Parallel, delayed, parallel_config

            stack.enter_context(parallel_config(backend="loky", inner_max_num_threads=1))
            par = stack.enter_context(Parallel(n_jobs=jobs, return_as="generator_unordered",
                                               max_nbytes=None, batch_size=1, pre_dispatch="2*n_jobs"))
            warm = par(delayed(warm_kernels)() for _ in range(jobs))
        return _run(campaign, out, runs, jobs, seed, resume, quiet, t_begin, t_warm, par, warm)


def _run(campaign, out, runs, jobs, seed, resume, quiet, t_begin, t_warm, par, warm):
    t0 = time.perf_counter()
    if isinstance(campaign, Campaign):
        camp = campaign if runs is None and seed is None else parse_campaign(
            campaign.text, campaign.file, runs=runs, seed=seed)
    else:
        camp = load_campaign(campaign, runs=runs, seed=seed)
    out = Path(out)
    mode = check_out_dir(out, camp, resume)
    t_parse = time.perf_counter() - t0

    # --- everything drawn up front ------------------------------------------------------------
    t0 = time.perf_counter()
    if mode == "resume" and (out / ds.SAMPLES).is_file():
        values, seeds = _read_samples(out, camp)
        fresh = False
    else:
        values, seeds = camp.sample()
        fresh = True
    t_sample = time.perf_counter() - t0
    from core.params import OUTPUTS, STATUS
    from core.sim import simulate_batch
    from .single import outputs_dict, reason

    nominal = outputs_dict(simulate_batch(camp.scenario.records(1))[0])

    inputs = camp.inputs()
    import pyarrow.parquet  # noqa: F401  (a fixed cost, paid before the timed fan-out)

    (out / ds.RUNS).mkdir(parents=True, exist_ok=True)
    if mode == "resume":
        man = ds.read_manifest(out)
        man.setdefault("resumed", []).append(_now())
        man["finished"] = None
        man["complete"] = False
        ds.remove_temporaries(out)
    else:
        man = {"dataset_version": ds.DATASET_VERSION, **camp.manifest_fields(),
               "outputs": [{"name": n, "unit": u, "description": d} for n, u, d in OUTPUTS],
               "status_names": {str(c): s for c, s in STATUS.items()},
               "nominal": nominal, "versions": versions(), "started": _now(), "finished": None,
               "resumed": [], "status_counts": {}, "complete": False, "timing": {}}
    ds.write_manifest(out, man)
    if fresh:
        ds.write_table(_samples_table(camp, values, seeds), out / ds.SAMPLES)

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

    def prepare(k):
        ids = camp.chunk_ids(k)
        vals = {c: v[ids] for c, v in values.items()}
        return ids, vals, records(camp.scenario, inputs, vals, seeds[ids])

    kernel_s = 0.0
    write_s = 0.0
    codes = {}
    failures = 0
    bar = _progress(camp.runs, n_done_runs, quiet)

    # Parquet parts are written by one background thread while the next chunk flies (the
    # kernel releases the GIL): the writing overlaps the kernel instead of adding to it
    from concurrent.futures import ThreadPoolExecutor

    writer = ThreadPoolExecutor(max_workers=1, thread_name_prefix="mc-writer")
    pending = []

    def write(k, outrec, errors, trajs):
        nonlocal write_s
        tw = time.perf_counter()
        ids = camp.chunk_ids(k)
        reasons = [errors[i] if i in errors else reason(outrec[i]) for i in range(len(ids))]
        for i, tr in trajs:
            ds.write_trajectory(out, ids[i], tr)
        table = ds.runs_table(inputs, ids, {c: v[ids] for c, v in values.items()}, seeds[ids], outrec, reasons)
        ds.write_table(table, ds.part_path(out, k))
        write_s += time.perf_counter() - tw

    def handle(res):
        nonlocal kernel_s, failures
        k, outrec, errors, kt, trajs = res
        kernel_s += kt
        failures += int(np.count_nonzero(outrec["status"] != 0))
        codes[k] = outrec["status"].astype(np.int64)
        pending.append(writer.submit(write, k, outrec, errors, trajs))
        while pending and pending[0].done():
            pending.pop(0).result()  # re-raise a failed write here
        bar.update(len(outrec))
        bar.set_postfix(failed=failures, refresh=False)

    def tasks():
        for k in todo:
            try:
                ids, vals, recs = prepare(k)
            except Exception:
                # the records of this chunk could not be built: every run is an exception row
                tb = traceback.format_exc()
                ids = camp.chunk_ids(k)
                yield None, (k, _failed_out(len(ids)), {i: tb for i in range(len(ids))}, 0.0, [])
                continue
            yield (k, recs, traj_rows(ids), traj_every), None

    worker_pids = []
    t0 = time.perf_counter()
    if par is not None:
        worker_pids = sorted(set(warm))  # the workers have loaded the kernels
    t_wait = time.perf_counter() - t0
    t_fan = time.perf_counter()
    try:
        if par is None:
            for task, failed in tasks():
                handle(failed if task is None else simulate_chunk(*task))
        else:
            from joblib import delayed

            failed_now = []

            def dispatch():
                for task, failed in tasks():
                    if task is None:
                        failed_now.append(failed)
                    else:
                        yield delayed(simulate_chunk)(*task)

            for res in par(dispatch()):
                handle(res)
                while failed_now:
                    handle(failed_now.pop())
            while failed_now:
                handle(failed_now.pop())
        for f in pending:
            f.result()
    except KeyboardInterrupt:
        _drain(writer, pending)
        bar.close()
        raise CampaignInterrupted(_stopped(out, camp, "interrupted")) from None
    except Exception as e:  # a dead worker (loky TerminatedWorkerError), a full disk, ...
        _drain(writer, pending)
        bar.close()
        raise CampaignInterrupted(_stopped(out, camp, f"stopped by {type(e).__name__}: {e}")) from e
    writer.shutdown()
    bar.close()
    t_fan = time.perf_counter() - t_fan

    t0 = time.perf_counter()
    for k in ds.done_chunks(out) & set(range(camp.n_chunks)):
        if k not in codes:
            codes[k] = _chunk_codes(out, k)
    counts = _count(codes)
    complete = len(ds.done_chunks(out) & set(range(camp.n_chunks))) == camp.n_chunks
    timing = {"total_s": time.perf_counter() - t_begin, "parse_s": t_parse, "sample_s": t_sample, "warm_s": t_warm,
              "worker_wait_s": t_wait, "fanout_s": t_fan, "kernel_s": kernel_s, "write_s": write_s, "finalize_s": time.perf_counter() - t0, "jobs": jobs,
              "workers_warmed": len(worker_pids), "runs_simulated": int(sum(len(camp.chunk_ids(k)) for k in todo))}
    man["status_counts"] = counts
    man["complete"] = complete
    man["finished"] = _now() if complete else None
    man["timing"] = timing
    ds.write_manifest(out, man)
    return CampaignResult(out, camp.name, camp.runs, counts, complete, len(todo), reused, timing)


def _drain(writer, pending):
    """Keep every finished chunk: let the queued part writes complete."""
    for f in pending:
        try:
            f.result()
        except Exception:
            pass
    writer.shutdown(wait=True)


def _stopped(out, camp, why):
    n = len(ds.done_chunks(out) & set(range(camp.n_chunks)))
    return (f"{why}: {n} of {camp.n_chunks} chunks are written in {str(out)!r}; "
            "run the same command with --resume to finish")
