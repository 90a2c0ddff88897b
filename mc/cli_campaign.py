"""Sub-commands ``run`` and ``rerun`` of ``python -m mc`` (a plugin of :mod:`mc.cli`).

run CAMPAIGN.toml --out DIR [--runs N] [--jobs N|auto] [--seed S] [--resume] [--quiet]
                  [--backend local|dask] [--scheduler ADDRESS]
    Run a campaign into a dataset directory (see :mod:`mc.dataset`).  Prints a
    summary line: runs, failures by status, where the dataset is.  Exit status
    0 when the dataset is complete (failed runs are data, not errors), 2 for bad
    input (nothing created), 130 when interrupted and 1 when a worker died (the
    finished chunks are kept: ``--resume`` completes the dataset).
    ``--backend dask`` runs the parts on a dask.distributed cluster: the one at
    ``--scheduler`` (an address or a scheduler file), else a local cluster of
    ``--jobs`` single-threaded worker processes (see :mod:`mc.dask_support`;
    DIR must then be on a filesystem every worker sees at the same path).

rerun DATASET --run ID [--json] [--trajectory OUT.parquet]
    Re-simulate one run from the inputs stored in the dataset and check that it
    reproduces the stored outputs exactly (exit status 1 if not).
"""
from __future__ import annotations

import contextlib
import json
import math
import sys


def register(sub):
    r = sub.add_parser("run", help="run a Monte Carlo campaign file into a Parquet dataset")
    r.add_argument("campaign", help="campaign TOML file")
    r.add_argument("--out", required=True, metavar="DIR", help="dataset directory (created)")
    r.add_argument("--runs", type=int, metavar="N", help="number of runs (overrides the file)")
    r.add_argument("--jobs", default="auto", metavar="N|auto",
                   help="worker processes (-1: all cores); auto (the default): in this process while the "
                        "estimated kernel work is below what starting workers costs, on every core above it; "
                        "with --backend dask and no --scheduler, the workers of the local cluster (auto: one "
                        "per core)")
    r.add_argument("--seed", type=int, metavar="S", help="campaign seed (overrides the file)")
    r.add_argument("--resume", action="store_true", help="finish an interrupted dataset in DIR")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.add_argument("--backend", default="local", metavar="{local,dask}",
                   help="where the chunks run: local (joblib processes, the default) or dask (a dask.distributed "
                        "cluster; needs the 'dask' extra)")
    r.add_argument("--scheduler", metavar="ADDRESS",
                   help="with --backend dask: the scheduler's address (tcp://host:8786) or scheduler file; "
                        "default: a local cluster of --jobs workers")
    r.set_defaults(func=cmd_run)

    q = sub.add_parser("rerun", help="re-simulate one run of a dataset from its stored inputs")
    q.add_argument("dataset", metavar="DATASET", help="dataset directory")
    q.add_argument("--run", type=int, required=True, metavar="ID", help="run id")
    q.add_argument("--json", action="store_true", help="print the run's outputs as one JSON object")
    q.add_argument("--trajectory", metavar="OUT.parquet", help="write the run's full time history")
    q.set_defaults(func=cmd_rerun)


def _print_warning(message, category, *args, **kwargs):
    print(f"warning: {message}", file=sys.stderr)


@contextlib.contextmanager
def one_line_warnings():
    """Every :class:`mc.campaign.DomainWarning` shown, each as one ``warning: ...`` line on stderr
    (no source line), for the commands that fly a campaign (``mc run``, ``mc budget``)."""
    import warnings

    from .inputs.campaign import DomainWarning

    with warnings.catch_warnings():
        warnings.simplefilter("always", DomainWarning)
        warnings.showwarning = _print_warning
        yield


def interrupted_status(e):
    """Print a :class:`mc.engine.CampaignInterrupted` as one line; its exit status (130: Ctrl-C)."""
    print(f"error: {e}", file=sys.stderr)
    return 130 if str(e).startswith("interrupted") else 1


def cmd_run(args):
    from .engine import CampaignInterrupted, run_campaign

    try:
        with one_line_warnings():
            res = run_campaign(args.campaign, args.out, runs=args.runs, jobs=args.jobs, seed=args.seed,
                               resume=args.resume, quiet=args.quiet, backend=args.backend,
                               scheduler=args.scheduler)
    except CampaignInterrupted as e:
        return interrupted_status(e)
    print(res.summary())
    return 0 if res.complete else 1


def rerun(dataset, run_id, trajectory=False):
    """Re-simulate one stored run.

    Returns ``(stored_row, out_record, traj, mismatches, reason)``; ``mismatches``
    lists the outputs whose re-simulated value differs from the stored one
    (bitwise; NaN equals NaN); ``reason`` is the broken rule of a run whose
    stored inputs are outside the scenario's domain (``invalid_input``: not
    flown, no time history), else None.
    """
    from pathlib import Path

    import numpy as np

    from core.sim import simulate_batch, simulate_one

    from . import dataset as ds
    from .inputs.campaign import RecordBuilder, scenario_from_manifest
    from .errors import InputError

    d = Path(dataset)
    if not (d / ds.MANIFEST).is_file():
        raise InputError("command line", "DATASET", f"{str(d)!r} holds no campaign dataset (no manifest.json)")
    man = ds.read_manifest(d)
    n = man["n_runs"]
    if not 0 <= run_id < n:
        raise InputError("command line", "--run", f"run id {run_id} is not in [0, {n})")
    row = ds.read_run(d, run_id, man["chunk_size"])
    if row is None:
        raise InputError("command line", "--run", f"run {run_id} is not in the dataset yet (incomplete: --resume)")
    sc = scenario_from_manifest(man)
    inputs = man["inputs"]
    X = np.array([[row[i["column"]] for i in inputs]], dtype=np.float64).reshape(1, len(inputs))
    build = RecordBuilder(sc, inputs)
    rec = build(X, np.array([row["seed"]], dtype=np.int64))
    invalid = build.invalid(X)  # the engine's check: an impossible input is not flown
    if invalid:
        from core.params import STATUS_INVALID

        out = ds.failed_rows(1, STATUS_INVALID)[0]
        trajectory = False
    else:
        out = simulate_batch(rec)[0]  # the engine's code path: one batch call
    reason = invalid.get(0)
    traj = None
    if trajectory:
        r = rec.copy()
        r["rec_every"] = 1
        o2, traj = simulate_one(r, trajectory=True)
    mism = []
    if int(out["status"]) != int(row["status_code"]):
        mism.append("status")
    for name, _, _ in ds.OUTPUT_COLUMNS:
        a, b = float(out[name]), row[name]
        b = math.nan if b is None else float(b)
        if not (np.float64(a).tobytes() == np.float64(b).tobytes() or (math.isnan(a) and math.isnan(b))):
            mism.append(name)
    if trajectory:
        for name, _, _ in ds.OUTPUT_COLUMNS:
            a, b = float(o2[0][name]), float(out[name])
            if not (a == b or (math.isnan(a) and math.isnan(b))):
                mism.append(f"{name} (trajectory run)")
    if reason is not None and row.get("reason") != reason:
        mism.append("reason")
    return row, out, traj, mism, reason


def cmd_rerun(args):
    from .cli import _check_writable
    from .dataset import outputs_dict, write_trajectory

    if args.trajectory:
        _check_writable(args.trajectory)
    row, out, traj, mism, reason = rerun(args.dataset, args.run, trajectory=bool(args.trajectory))
    if args.trajectory and traj is not None:
        write_trajectory(traj, args.trajectory, run_id=args.run)
    d = outputs_dict(out)
    if reason is not None:
        d["reason"] = reason
    if args.json:
        print(json.dumps({"run_id": args.run, **d, "reproduced": not mism}))
    else:
        print(f"run {args.run}: {d['status']}" + (f" ({d['reason']})" if d["reason"] else ""))
        for k in ("time_of_flight", "eps_rl", "eps_vk", "eps_vl", "perigee_alt", "apogee_alt", "final_mass"):
            v = d[k]
            print(f"  {k:16s} {'-' if v is None else f'{v:.6g}'}")
        if args.trajectory:
            print(f"  time history ({len(traj)} samples) -> {args.trajectory}" if traj is not None
                  else "  no time history: the run is not flown")
    if mism:
        print(f"error: run {args.run} did not reproduce its stored outputs: {', '.join(mism)}", file=sys.stderr)
        return 1
    if not args.json:
        print("  reproduces the stored row exactly (status and every output, bit for bit)")
    return 0
