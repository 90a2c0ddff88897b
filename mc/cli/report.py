"""``python -m mc report DATASET [--out DIR] [--compare OTHER_DATASET] [--quiet]``: the statistical review as HTML
(``--quiet``: the "wrote" line is not printed)."""
from __future__ import annotations

import sys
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


def _outputs(text, dataset):
    """The ``--outputs`` names, each an output or a sampled input of the dataset (else InputError)."""
    from .. import dataset as dsm

    names = [o.strip() for o in text.split(",") if o.strip()]
    outputs = [n for n, _, _ in dsm.OUTPUT_COLUMNS]
    inputs = []
    if (Path(dataset) / dsm.MANIFEST).exists():
        man = dsm.read_manifest(dataset)
        inputs = [i["column"] for i in man.get("inputs") or [] if isinstance(i, dict) and "column" in i]
    bad = [n for n in names if n not in outputs and n not in inputs]
    if bad:
        raise InputError("command line", "--outputs", f"unknown output{'s' if len(bad) > 1 else ''} "
                         f"{', '.join(map(repr, bad))} (known: the outputs {', '.join(outputs)}"
                         + (f"; the dataset's inputs {', '.join(inputs)}" if inputs else "") + ")")
    return names


def cmd_report(args):
    """``mc report``: a Ctrl-C at any moment leaves the previous report (or none) or the new one, in one line."""
    out = Path(args.out) if args.out else Path(args.dataset) / "report"
    try:
        return _report(args)
    except KeyboardInterrupt as e:  # mc.dataset.Interrupted once the report is being written
        if getattr(e, "committed", False):
            print(f"error: mc report: interrupted after the new report was renamed into place: {str(out)!r} is "
                  "complete", file=sys.stderr)
        else:
            print(f"error: mc report: interrupted: {str(out)!r} is untouched (the previous report, or none); "
                  "no partial report is left", file=sys.stderr)
        return 130


def _report(args):
    import matplotlib

    matplotlib.use("Agg")  # files only, no display needed
    from ..dataset import check_creatable, check_names
    from ..report import write_report
    from ..report.document import check_report_dir

    ds = _check_dataset(args.dataset, "DATASET")
    other = _check_dataset(args.compare, "--compare") if args.compare else None
    coverage, confidence, workers = _fraction(args.coverage), _fraction(args.confidence), _jobs(args.jobs)
    out = Path(args.out) if args.out else ds / "report"
    check_names(out, "--out")
    check_report_dir(out)  # a previous report (replaced whole), an empty directory or a new one
    if not out.exists():
        check_creatable(out, "--out")
    outputs = _outputs(args.outputs, ds) if args.outputs else None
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
