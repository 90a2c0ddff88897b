"""Sub-command ``reach`` of ``python -m mc``: the free optimum at every point of a grid campaign.

reach CAMPAIGN.toml --out DIR [--jobs N] [--resume] [--intervals N] [--max-iter N] [--quiet]
    :func:`mc.studies.reach.run_reach`; prints one line of the points within reach (``--quiet``:
    nothing, and no progress line).
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

from ..studies.reach import MAX_ITER, N_INTERVALS, run_reach
from .options import add_quiet


def cmd_reach(args):
    t0 = time.perf_counter()

    def progress(done, total):
        if not args.quiet:
            print(f"\r{done}/{total} points ({time.perf_counter() - t0:.0f} s)", end="", file=sys.stderr, flush=True)

    try:
        counts = run_reach(args.campaign, args.out, jobs=args.jobs, resume=args.resume, n_intervals=args.intervals,
                           max_iter=args.max_iter, progress=progress)
    except KeyboardInterrupt:
        from .. import dataset as ds

        n = len(ds.done_chunks(args.out)) if Path(args.out).is_dir() else 0
        print(("\n" if not args.quiet else "") + f"error: mc reach: interrupted: {n} points are written in "
              f"{args.out!r}; run the same command with --resume to finish", file=sys.stderr)
        return 130
    if args.quiet:
        return 0
    print(file=sys.stderr)
    n = sum(counts.values())
    print(f"{Path(args.out).name}: the optimum at {n} grid points, {counts.get('ok', 0)} within reach"
          + "".join(f", {v} {k}" for k, v in counts.items() if k != "ok" and v)
          + f" ({time.perf_counter() - t0:.0f} s) -> {args.out}")
    return 0


def register(subparsers):
    s = subparsers.add_parser("reach", help="the free optimum at every point of a grid campaign "
                                            "(the performance limit), as a dataset mc report can map")
    s.add_argument("campaign", metavar="CAMPAIGN.toml", help="a campaign with sampling = \"grid\"")
    s.add_argument("--out", required=True, metavar="DIR", help="dataset directory")
    s.add_argument("--jobs", type=int, default=1, metavar="N", help="points solved at once (default 1)")
    s.add_argument("--resume", action="store_true", help="solve only the points missing from DIR")
    s.add_argument("--intervals", type=int, default=N_INTERVALS, metavar="N",
                   help=f"multiple-shooting intervals per solve (default {N_INTERVALS})")
    s.add_argument("--max-iter", type=int, default=MAX_ITER, metavar="N",
                   help=f"Ipopt's iteration limit per point (default {MAX_ITER})")
    add_quiet(s)
    s.set_defaults(func=cmd_reach)
