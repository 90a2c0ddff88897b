"""Sub-command ``budget`` of ``python -m mc`` (a module of :mod:`mc.cli`).

budget CAMPAIGN.toml --out DIR [--runs N] [--jobs N|auto] [--seed S] [--resume] [--quiet]
                     [--backend local|dask] [--scheduler ADDRESS]
    Fly the campaign all together into DIR and each error-budget group alone
    into DIR/budget/GROUP (same run ids and seeds; see :mod:`mc.studies.budget`), then
    write the budget table DIR/budget/table.csv (and .parquet) and print it (``--quiet``:
    nothing is printed, the table is in the file).
    ``mc report DIR`` shows it with a stacked figure.  Exit status as ``mc run``:
    0 complete, 2 bad input (nothing created), 130 interrupted, 1 a worker died
    (``--resume`` completes the family).
"""
from __future__ import annotations

import sys

from .options import add_quiet


def register(sub):
    r = sub.add_parser("budget", help="error budget: the campaign all together and each dispersion group alone")
    r.add_argument("campaign", help="campaign TOML file (dispersions may carry group = \"...\")")
    r.add_argument("--out", required=True, metavar="DIR", help="directory of the dataset family (created)")
    r.add_argument("--runs", type=int, metavar="N", help="number of runs (overrides the file)")
    r.add_argument("--jobs", default="auto", metavar="N|auto",
                   help="worker processes, as for mc run (auto, the default: decided for each member of the "
                        "family; -1: all cores); with --backend dask and no --scheduler, the workers of the "
                        "local cluster")
    r.add_argument("--seed", type=int, metavar="S", help="campaign seed (overrides the file)")
    r.add_argument("--resume", action="store_true", help="finish an interrupted family in DIR")
    add_quiet(r)
    r.add_argument("--backend", default="local", metavar="{local,dask}", help="as for mc run")
    r.add_argument("--scheduler", metavar="ADDRESS", help="with --backend dask: the scheduler (as for mc run)")
    r.set_defaults(func=cmd_budget)


def cmd_budget(args):
    from ..analysis.budget import format_table
    from ..studies.budget import run_budget
    from .run import interrupted_status, one_line_warnings
    from ..engine.run import CampaignInterrupted

    try:
        with one_line_warnings():  # as mc run
            res = run_budget(args.campaign, args.out, runs=args.runs, seed=args.seed, jobs=args.jobs,
                             resume=args.resume, quiet=args.quiet, backend=args.backend,
                             scheduler=args.scheduler, echo=None if args.quiet else print)
    except CampaignInterrupted as e:
        return interrupted_status(e)
    if not res.complete:
        print("error: the family is incomplete; run the same command with --resume", file=sys.stderr)
        return 1
    if not args.quiet:
        print(format_table(res.table))
        print(f"budget table -> {res.out}/budget/table.csv (mc report {res.out})")
    return 0
