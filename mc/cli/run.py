"""Sub-commands ``run`` and ``rerun`` of ``python -m mc`` (a module of :mod:`mc.cli`).

run CAMPAIGN.toml --out DIR [--runs N] [--jobs N|auto] [--seed S] [--resume] [--quiet]
                  [--backend local|dask] [--scheduler ADDRESS]
    Run a campaign into a dataset directory (see :mod:`mc.dataset`).  Prints a
    summary line: runs, failures by status, where the dataset is (``--quiet``: nothing,
    and no progress bar).  Exit status
    0 when the dataset is complete (failed runs are data, not errors), 2 for bad
    input (nothing created), 130 when interrupted and 1 when a worker died (the
    finished chunks are kept: ``--resume`` completes the dataset).
    ``--backend dask`` runs the parts on a dask.distributed cluster: the one at
    ``--scheduler`` (an address or a scheduler file), else a local cluster of
    ``--jobs`` single-threaded worker processes (see :mod:`mc.engine.dask`;
    DIR must then be on a filesystem every worker sees at the same path).

rerun DATASET --run ID [--json] [--trajectory OUT.parquet] [--quiet]
    Re-simulate one run from the inputs stored in the dataset and check that it
    reproduces the stored outputs exactly (exit status 1 if not; ``--quiet``: only that
    status and, if it did not, the error line).
"""
from __future__ import annotations

import contextlib
import json
import sys

from .options import add_quiet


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
    add_quiet(r)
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
    add_quiet(q)
    q.set_defaults(func=cmd_rerun)


def _print_warning(message, category, *args, **kwargs):
    print(f"warning: {message}", file=sys.stderr)


@contextlib.contextmanager
def one_line_warnings():
    """Every :class:`mc.inputs.campaign.DomainWarning` shown, each as one ``warning: ...`` line on stderr
    (no source line), for the commands that fly a campaign (``mc run``, ``mc budget``)."""
    import warnings

    from ..dataset import DamagedPartWarning
    from ..inputs.campaign import DomainWarning

    with warnings.catch_warnings():
        warnings.simplefilter("always", DomainWarning)
        warnings.simplefilter("always", DamagedPartWarning)  # a resume repairing a hand-damaged part
        warnings.showwarning = _print_warning
        yield


def interrupted_status(e):
    """Print a :class:`mc.engine.run.CampaignInterrupted` as one line; its exit status (130: Ctrl-C)."""
    print(f"error: {e}", file=sys.stderr)
    return 130 if str(e).startswith("interrupted") else 1


def cmd_run(args):
    from ..engine.run import CampaignInterrupted, run_campaign

    try:
        with one_line_warnings():
            res = run_campaign(args.campaign, args.out, runs=args.runs, jobs=args.jobs, seed=args.seed,
                               resume=args.resume, quiet=args.quiet, backend=args.backend,
                               scheduler=args.scheduler)
    except CampaignInterrupted as e:
        return interrupted_status(e)
    if not args.quiet:
        print(res.summary())
    return 0 if res.complete else 1


def cmd_rerun(args):
    from .simulate import check_writable
    from ..engine.rerun import rerun
    from ..dataset import outputs_dict, write_trajectory

    if args.trajectory:
        check_writable(args.trajectory)
    row, out, traj, mism, reason = rerun(args.dataset, args.run, trajectory=bool(args.trajectory))
    if args.trajectory and traj is not None:
        write_trajectory(traj, args.trajectory, run_id=args.run)
    d = outputs_dict(out)
    if reason is not None:
        d["reason"] = reason
    if args.json:
        print(json.dumps({"run_id": args.run, **d, "reproduced": not mism}))
    elif not args.quiet:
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
    if not args.json and not args.quiet:
        print("  reproduces the stored row exactly (status and every output, bit for bit)")
    return 0
