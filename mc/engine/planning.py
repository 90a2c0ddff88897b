"""Planning a campaign's fan-out before anything flies: the output directory, the options, the tasks.

* :func:`check_out_dir` decides what to do with the dataset directory (a new dataset, or the resume
  of this campaign's) before anything is created, and refuses another campaign's directory;
* :func:`resolve_jobs`, :func:`is_auto`, :func:`resolve_backend` validate ``--jobs`` and
  ``--backend`` / ``--scheduler``;
* :func:`plan_tasks` splits the parts to run into tasks, :func:`block_tasks` groups tasks whose
  records are built in one call.  Neither changes the dataset: a task never spans two parts, and a
  part is written whole from the same rows whichever tasks flew it.
"""
from __future__ import annotations

import os
from pathlib import Path

from .. import dataset as ds
from ..errors import InputError
from . import jobs as jobs_mod


#: with several jobs, parts are flown as about this many tasks per worker (load balance at the end)
TASKS_PER_WORKER = 8
#: with one job, the records of this many runs (at most; at least one task) are built in one call
BLOCK_RUNS = 4096


def plan_tasks(camp, todo, jobs, task_runs=None):
    """Split the parts to run into tasks ``(k, lo, hi)``: run ids ``[lo, hi)`` of part ``k``.

    A task never spans two parts, so a part's rows are the same whichever tasks
    flew them (each run's outputs depend on its own record only): the dataset is
    identical for any ``jobs``.  One task per part with one job; with several,
    about ``TASKS_PER_WORKER`` tasks per worker so that no worker is left with a
    long last task while the others idle.
    """
    parts = [(k, camp.chunk_ids(k)) for k in todo]
    if task_runs is None:
        total = sum(len(ids) for _, ids in parts)
        task_runs = camp.chunk_size if jobs == 1 else max(1, -(-total // (jobs * TASKS_PER_WORKER)))
    task_runs = max(1, min(int(task_runs), camp.chunk_size))
    out = []
    for k, ids in parts:
        lo0, hi0 = int(ids[0]), int(ids[-1]) + 1
        m = -(-(hi0 - lo0) // task_runs)
        edges = [lo0 + (hi0 - lo0) * i // m for i in range(m + 1)]  # m nearly equal tasks
        out += [(k, a, b) for a, b in zip(edges, edges[1:])]
    return out


def block_tasks(tasks, block_runs=BLOCK_RUNS):
    """Group consecutive tasks into blocks of at most ``block_runs`` runs (at least one task each)."""
    out, n = [], 0
    for t in tasks:
        m = t[2] - t[1]
        if not out or n + m > block_runs:
            out.append([])
            n = 0
        out[-1].append(t)
        n += m
    return out


def _same_campaign(man, camp):
    diffs = []
    if man.get("campaign_sha256") != camp.sha256:
        diffs.append(f"campaign {man.get('campaign_name')!r} (file {man.get('campaign_file')!r}, "
                     f"sha256 {str(man.get('campaign_sha256'))[:12]}...)")
    for key, mine in (("seed", camp.seed), ("n_runs", camp.runs), ("chunk_size", camp.chunk_size)):
        if man.get(key) != mine:
            diffs.append(f"{key} {man.get(key)!r} (this campaign: {mine!r})")
    group = getattr(camp, "budget_group", None)  # a member of an error-budget family (mc.studies.budget)
    if man.get("budget_group") != group:
        diffs.append(f"error-budget group {man.get('budget_group')!r} (this one: {group!r})")
    # the same campaign file flown by a version of the code with other per-run outputs: its parts
    # and new ones would not share a schema
    have = [o.get("name") for o in man.get("outputs", [])]
    want = [o["name"] for o in ds.manifest_outputs()["outputs"]]
    if have != want:
        added = [n for n in want if n not in have]
        dropped = [n for n in have if n not in want]
        diffs.append("outputs written by another version of the code ("
                     + (f"this version adds {', '.join(added)}" if added else "")
                     + ("; " if added and dropped else "")
                     + (f"drops {', '.join(dropped)}" if dropped else "")
                     + ("" if added or dropped else "in another order") + ")")
    return diffs


def check_out_dir(out, camp, resume):
    """Decide what to do with ``out`` before anything is created; raise InputError if refused.

    Returns ``"new"`` or ``"resume"``.
    """
    out = Path(out)
    key = "--out"
    ds.check_names(out, key)  # a name too long cannot even be looked at
    if out.exists():
        if not out.is_dir():
            raise InputError("command line", key, f"{str(out)!r} exists and is not a directory")
        if not any(out.iterdir()):
            if not os.access(out, os.W_OK | os.X_OK):
                raise InputError("command line", key, f"directory {str(out)!r} is not writable")
            return "new"
        mf = out / ds.MANIFEST
        if not mf.is_file():
            raise InputError("command line", key, f"{str(out)!r} is not empty and holds no campaign dataset; "
                                                  "choose a new or empty directory")
        # a damaged manifest is one line saying so (mc.dataset.DatasetError): resume cannot repair it
        man = ds.check_manifest(out, ds.read_manifest(out), ("n_runs", "chunk_size", "inputs", "seed"))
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
    # a new directory: names that fit, the nearest existing ancestor a writable directory that accepts one
    ds.check_creatable(out, key)
    return "new"


def resolve_jobs(jobs):
    """A job count (``"auto"`` is resolved by the caller); ``-1``: all cores."""
    if isinstance(jobs, str) and jobs.strip().lstrip("-").isdigit():
        jobs = int(jobs)
    if not isinstance(jobs, int) or isinstance(jobs, bool) or jobs == 0 or jobs < -1:
        raise InputError("command line", "--jobs", f"must be auto, a positive integer or -1 (all cores), "
                                                   f"got {jobs!r}")
    return jobs_mod.cores() if jobs == -1 else jobs


def is_auto(jobs):
    return jobs is None or (isinstance(jobs, str) and jobs.strip().lower() == "auto")


def runs_left(out, camp, mode):
    """Runs of the parts not yet in ``out``."""
    if mode != "resume":
        return camp.runs
    done = ds.done_chunks(out)
    return int(sum(len(camp.chunk_ids(k)) for k in range(camp.n_chunks) if k not in done))


#: backends of :func:`mc.engine.run.run_campaign`
BACKENDS = ("local", "dask")


def resolve_backend(backend, scheduler, jobs):
    """Validate ``backend`` / ``scheduler`` / ``jobs``; for Dask, check that it is importable."""
    if backend not in BACKENDS:
        raise InputError("command line", "--backend", f"must be one of {', '.join(map(repr, BACKENDS))} "
                                                       f"(got {backend!r})")
    if backend == "local":
        if scheduler is not None:
            raise InputError("command line", "--scheduler", "is for --backend dask only")
        return
    from . import dask as dask_backend

    dask_backend.require_dask()
    if scheduler is not None and jobs is not None:
        raise InputError("command line", "--jobs", "not used with --scheduler: the cluster's workers run the "
                                                   "chunks (--jobs sets the size of the local cluster started "
                                                   "when no scheduler is given)")


def is_complete(out, camp):
    """Every part of the campaign is in ``out`` (and its samples): nothing to run."""
    return (Path(out, ds.SAMPLES).is_file()
            and len(ds.done_chunks(out) & set(range(camp.n_chunks))) == camp.n_chunks)
