"""``python -m mc compare SCENARIO.toml --out DIR``: IGM (both steering forms), PEG, E guidance and the
optimal reference on one scenario."""
from __future__ import annotations

import sys

from ..errors import InputError


def cmd_compare(args):
    from ..studies.compare_methods import METHODS, check_out, compare_methods, write
    from ..inputs.scenario import load_scenario

    methods = tuple(m.strip() for m in args.methods.split(",") if m.strip())
    bad = [m for m in methods if m not in METHODS]
    if bad or not methods:
        raise InputError("command line", "--methods",
                         f"{', '.join(bad) or 'nothing'}: choose from {', '.join(METHODS)}")
    if args.intervals < 4:
        raise InputError("command line", "--intervals", f"{args.intervals} is too few (at least 4)")
    sc = load_scenario(args.scenario)
    check_out(args.out)

    def say(msg):
        if not args.quiet:
            print(msg, file=sys.stderr, flush=True)

    results = compare_methods(sc, methods=methods, e_constrain=args.e_constrain, n_intervals=args.intervals,
                      progress=say)
    _, text = write(results, args.out, delivered=sc.data["schema_version"] == 2)
    print(text)
    print(f"written: {args.out}/comparison.csv, comparison.parquet, trajectories.parquet, "
          "position.png, velocity.png, steering.png, thrust.png, comparison.txt")
    return 0


def register(sub):
    s = sub.add_parser("compare", help="IGM, PEG, E guidance and the optimal reference on one scenario (thesis 4.1)")
    s.add_argument("scenario", help="scenario TOML file")
    s.add_argument("--out", required=True, help="output directory (must not exist, or be empty)")
    s.add_argument("--methods", default="igm,peg,e-guidance,optimal",
                   help="comma-separated subset of igm, peg, e-guidance, optimal (both IGM rows, angles and tangents "
                        "linear in time, are always flown: E guidance and the IGM-point optimum take the first "
                        "that reaches the orbit, the free optimum starts from the one of least propellant)")
    s.add_argument("--e-constrain", choices=("loads", "none", "engine"), default="loads",
                   help="what the E-guidance design must respect besides eq 3.17: the stages' propellant loads "
                        "(default), nothing (the thesis's search), or also the engine's throttle range")
    s.add_argument("--intervals", type=int, default=105, help="multiple-shooting intervals of the optimum")
    s.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    s.set_defaults(func=cmd_compare)
