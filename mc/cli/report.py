"""``python -m mc report DATASET [--out DIR] [--compare OTHER_DATASET] [--quiet]``: the statistical review as HTML
(``--quiet``: the "wrote" line is not printed)."""
from __future__ import annotations

from pathlib import Path

from ..errors import InputError
from .options import add_quiet


def _fraction(text):
    try:
        v = float(text)
    except ValueError:
        raise InputError("command line", "--coverage/--confidence", f"{text!r} is not a number") from None
    if v > 1:
        v /= 100.0  # given in percent
    if not 0 < v < 1:
        raise InputError("command line", "--coverage/--confidence", f"{text!r} must be in (0, 1) or (0, 100) %")
    return v


def _jobs(text):
    if text in (None, "", "auto"):
        return None
    try:
        v = int(text)
    except ValueError:
        v = 0
    if v < 1:
        raise InputError("command line", "--jobs", f"{text!r} must be 'auto' or a positive number of processes")
    return v


def _check_dataset(path, key):
    p = Path(path)
    if not p.is_dir():
        raise InputError("command line", key, f"dataset directory {str(p)!r} does not exist")
    if not (p / "manifest.json").is_file() and not (p / "runs").is_dir():
        raise InputError("command line", key, f"{str(p)!r} is not a dataset (no manifest.json, no runs/)")
    return p


def cmd_report(args):
    import matplotlib

    matplotlib.use("Agg")  # files only, no display needed
    from ..report import write_report

    ds = _check_dataset(args.dataset, "DATASET")
    other = _check_dataset(args.compare, "--compare") if args.compare else None
    coverage, confidence, workers = _fraction(args.coverage), _fraction(args.confidence), _jobs(args.jobs)
    out = Path(args.out) if args.out else ds / "report"
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise InputError("command line", "--out", f"cannot create {str(out)!r} ({e.strerror or e})") from None
    outputs = [o.strip() for o in args.outputs.split(",") if o.strip()] if args.outputs else None
    path = write_report(ds, out, other=other, outputs=outputs, coverage=coverage, confidence=confidence,
                        workers=workers)
    if not args.quiet:
        print(f"wrote {path}")
    return 0


def register(subparsers):
    s = subparsers.add_parser("report", help="statistical review of a campaign dataset: report.html, PNGs, tables")
    s.add_argument("dataset", metavar="DATASET", help="dataset directory (manifest.json, runs/)")
    s.add_argument("--out", metavar="DIR", help="output directory (default DATASET/report)")
    s.add_argument("--compare", metavar="OTHER_DATASET", help="a second dataset to compare with (e.g. another guidance law)")
    s.add_argument("--outputs", metavar="A,B", help="outputs to add to the correlation matrices (comma-separated)")
    s.add_argument("--coverage", default="0.9973", help="coverage of the tolerance bounds (default 0.9973)")
    s.add_argument("--confidence", default="0.95", help="confidence of the tolerance bounds (default 0.95)")
    s.add_argument("--jobs", default="auto", metavar="N",
                   help="processes drawing the figures: 1, 2, or auto (default: 2 where two cores are free)")
    add_quiet(s)
    s.set_defaults(func=cmd_report)
