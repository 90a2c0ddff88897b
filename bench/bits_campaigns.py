"""Every shipped scenario and campaign flown by this checkout and another, compared bit for bit.

    python bench/bits_campaigns.py OTHER_CHECKOUT [--runs 150] [--only TEXT] [--compare]

Through the command line only (so that two checkouts with different module layouts compare), each
checkout, with its own interpreter and kernels:

* flies every scenario file of ``campaigns/`` (``mc simulate FILE --json --trajectory T``): every
  output and every row of the time history;
* runs every campaign file of ``campaigns/`` and ``campaigns/envelope/`` (``mc run FILE --runs N
  --jobs 1``; a grid campaign, whose size is its grid's, at its own size; a Saltelli or Morris
  design at 32 base samples or 4 trajectories): every Parquet file of the dataset (the runs, the
  samples, the recorded trajectories), row by row and column by column;
* with ``--compare``, ``mc compare`` on the thesis's Table 4.1 case (IGM, PEG, E guidance and the
  optimum): its tables.

The optimum's envelope studies (``optimum-*``: ``mc reach``, minutes of Ipopt) are left out;
``--compare`` checks the optimum itself.  Prints one line per file (the fields that differ, with
the largest difference of the float ones) and exits 1 if any differs.  NaN equals NaN; columns
only this checkout writes (new outputs) are named and not compared.
"""
import argparse
import json
import re
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd


def _kind(path):
    data = tomllib.loads(path.read_text())
    if "scenario" in data:
        return "campaign"
    if "vehicle" in data:
        return "scenario"
    return None


def _reduced(checkout, rel, out):
    """A copy of a design campaign (Saltelli, Morris: ``--runs`` does not apply) at a small size:
    ``base_samples`` 32, ``trajectories`` 4, its scenario by absolute path; None if not one."""
    text = (checkout / rel).read_text()
    new = re.sub(r"(?m)^base_samples\s*=\s*\d+", "base_samples = 32", text)
    new = re.sub(r"(?m)^trajectories\s*=\s*\d+", "trajectories = 4", new)
    if new == text:
        return None
    scen = tomllib.loads(text)["scenario"]
    new = re.sub(r'(?m)^scenario\s*=\s*"[^"]*"', f'scenario = "{(checkout / rel).parent / scen}"', new)
    path = out / "reduced.toml"
    out.mkdir(parents=True, exist_ok=True)
    path.write_text(new)
    return str(path)


def _fly(checkout, rel, kind, out, runs):
    """Run one file in ``checkout``; return (ok, what it wrote or printed)."""
    py = checkout / ".venv" / "bin" / "python"
    py = str(py) if py.is_file() else sys.executable
    if kind == "scenario":
        cmd = [py, "-m", "mc", "simulate", rel, "--json", "--trajectory", str(out / "traj.parquet")]
    elif kind == "campaign":
        cmd = [py, "-m", "mc", "run", rel, "--out", str(out / "ds"), "--jobs", "1", "--quiet"]
        if runs:
            cmd += ["--runs", str(runs)]
    else:
        cmd = [py, "-m", "mc", "compare", rel, "--out", str(out / "cmp"), "--quiet"]
    out.mkdir(parents=True, exist_ok=True)
    p = subprocess.run(cmd, cwd=checkout, capture_output=True, text=True)
    if p.returncode != 0 and kind == "campaign" and runs and "runs" in (p.stderr + p.stdout):
        small = _reduced(checkout, rel, out)  # a Saltelli or Morris design: at a small size
        return _fly(checkout, small or rel, kind, out, None)  # else a grid campaign: its own size
    (out / "stdout.txt").write_text(p.stdout)
    return p.returncode == 0, p.stderr.strip().splitlines()[-1:] if p.returncode else []


def _equal(a, b):
    """(equal, largest float difference) of two columns (NaN equal to NaN)."""
    if a.dtype.kind == "f" and b.dtype.kind == "f":
        x = a.to_numpy(dtype=float)
        y = b.to_numpy(dtype=float)
        same = (x == y) | (np.isnan(x) & np.isnan(y))
        d = np.abs(x - y)
        return bool(same.all()), float(np.nanmax(np.where(same, 0.0, d))) if d.size else 0.0
    return bool(a.astype(str).equals(b.astype(str))), 0.0


def _tables(root):
    """{relative name: DataFrame} of every Parquet file and the simulate JSON under ``root``."""
    out = {}
    for f in sorted(root.rglob("*.parquet")):
        out[str(f.relative_to(root))] = pd.read_parquet(f)
    for f in sorted(root.rglob("*.csv")):
        out[str(f.relative_to(root))] = pd.read_csv(f)
    s = root / "stdout.txt"
    if s.is_file() and s.read_text().lstrip().startswith("{"):
        d = json.loads(s.read_text())
        out["simulate --json"] = pd.DataFrame([{k: v for k, v in d.items() if not isinstance(v, (dict, list))}])
    return out


#: columns that hold timings (mc compare's wall time, and its notes, which quote seconds): not compared
TIMINGS = {"wall_time", "note"}


def _compare(a_root, b_root):
    """Lines saying what differs between the two output trees (none: they are the same); the
    columns of :data:`TIMINGS` are left out."""
    ta, tb = _tables(a_root), _tables(b_root)
    lines = []
    for name in sorted(set(ta) | set(tb)):
        if name not in ta or name not in tb:
            lines.append(f"{name}: only in {'this' if name in ta else 'other'}")
            continue
        a, b = ta[name], tb[name]
        if len(a) != len(b) or not set(b.columns) <= set(a.columns):
            lines.append(f"{name}: columns or rows differ ({a.shape} vs {b.shape})")
            continue
        new = [c for c in a.columns if c not in b.columns]
        if new:
            print(f"      {name}: columns only in this: {', '.join(new)} (not compared)")
        bad = []
        for c in b.columns:
            if c in TIMINGS:
                continue
            eq, d = _equal(a[c], b[c])
            if not eq:
                bad.append(f"{c} ({d:.3g})" if d else c)
        if bad:
            lines.append(f"{name}: {len(bad)} fields differ: {', '.join(bad[:8])}{' ...' if len(bad) > 8 else ''}")
    return lines


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("other")
    ap.add_argument("--runs", type=int, default=150)
    ap.add_argument("--only", default="", help="only files whose path contains this text")
    ap.add_argument("--compare", action="store_true", help="also mc compare on the Table 4.1 case")
    a = ap.parse_args(argv)
    here = Path(__file__).resolve().parents[1]
    other = Path(a.other).resolve()
    files = [(str(p.relative_to(here)), _kind(p)) for p in sorted((here / "campaigns").rglob("*.toml"))]
    files = [(f, k) for f, k in files if k and a.only in f and "/optimum-" not in f]
    if a.compare:
        files.append(("campaigns/thesis-comparison.toml", "compare"))
    differ = False
    with tempfile.TemporaryDirectory() as tmp:
        for rel, kind in files:
            res = {}
            for label, d in (("this", here), ("other", other)):
                res[label] = _fly(d, rel, kind, Path(tmp) / label / rel, a.runs)
            if not res["this"][0] or not res["other"][0]:
                print(f"  {kind:8s} {rel}: failed: this {res['this'][1]}, other {res['other'][1]}")
                differ = differ or res["this"][0] != res["other"][0]
                continue
            lines = _compare(Path(tmp) / "this" / rel, Path(tmp) / "other" / rel)
            print(f"  {kind:8s} {rel}: {'identical' if not lines else 'DIFFERS'}")
            for line in lines:
                print(f"      {line}")
            differ = differ or bool(lines)
    print("every output identical" if not differ else "some outputs differ")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
