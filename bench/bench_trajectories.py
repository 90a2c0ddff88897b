"""What recording the decimated time histories costs the thesis campaign: ``mc run`` time and disk, with and without.

    python bench/bench_trajectories.py [--repeat 5] [--jobs auto]

Each measurement is a fresh ``python -m mc run campaigns/thesis-monte-carlo.toml --out TMP --quiet``
process (the README's main job: interpreter, imports, kernels from numba's cache, 500 runs, the
Parquet parts and, with trajectories, the 500 files of ``trajectories/``), alternating with the same
campaign copied with ``[output] trajectories = "none"`` (its scenario by absolute path), so that
load from elsewhere on a shared machine hits both alike.  One warm-up run of each first.  Printed:
median, best and worst wall of ``--repeat`` runs, the manifest's ``write_s`` (writing parts and
time histories, a helper thread) and the trajectories' files and bytes (their contents, and the
blocks allocated on disk); the runs tables of the two are compared (identical rows).
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_suite import without_trajectories  # noqa: E402
THESIS = ROOT / "campaigns" / "thesis-monte-carlo.toml"


def one(campaign, out, jobs):
    shutil.rmtree(out, ignore_errors=True)
    cmd = [sys.executable, "-m", "mc", "run", str(campaign), "--out", str(out), "--jobs", jobs, "--quiet"]
    t = time.perf_counter()
    subprocess.run(cmd, cwd=ROOT, env=dict(os.environ, PYTHONPATH=str(ROOT)), check=True)
    wall = time.perf_counter() - t
    return wall, json.loads((Path(out) / "manifest.json").read_text())["timing"]


def disk(path):
    n = size = alloc = 0
    for f in Path(path).rglob("*"):
        if f.is_file():
            st = f.stat()
            n, size, alloc = n + 1, size + st.st_size, alloc + st.st_blocks * 512
    return n, size, alloc


def _med(xs):
    xs = sorted(xs)
    return xs[len(xs) // 2] if len(xs) % 2 else 0.5 * (xs[len(xs) // 2 - 1] + xs[len(xs) // 2])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--jobs", default="auto")
    a = ap.parse_args(argv)
    load0 = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        camps = {"with trajectories": THESIS, "without": without_trajectories(THESIS, tmp)}
        for name, c in camps.items():  # warm-up
            one(c, Path(tmp) / name.replace(" ", "-"), a.jobs)
        res = {k: [] for k in camps}
        for _ in range(a.repeat):
            for name, c in camps.items():
                res[name].append(one(c, Path(tmp) / name.replace(" ", "-"), a.jobs))
        w, wo = Path(tmp) / "with-trajectories", Path(tmp) / "without"
        same = pd.read_parquet(w / "runs").equals(pd.read_parquet(wo / "runs"))
        nt, st, at = disk(w / "trajectories")
        nw, sw, aw = disk(w)
        n0, s0, a0 = disk(wo)
    print(f"bench_trajectories: {THESIS.relative_to(ROOT)}, 500 runs, --jobs {a.jobs}, {a.repeat} repeats, "
          f"{os.cpu_count()} cores, load average {load0[0]:.2f} at start, {os.getloadavg()[0]:.2f} at end")
    base = None
    for name, xs in res.items():
        walls = [x[0] for x in xs]
        med = _med(walls)
        base = med if base is None else base
        print(f"  {name:18s} wall {med:5.2f} s median ({min(walls):.2f} - {max(walls):.2f}); "
              f"writing parts{' and histories' if name.startswith('with') else ''} {_med([x[1]['write_s'] for x in xs]):.2f} s")
    print(f"  difference        {_med([x[0] for x in res['with trajectories']]) - _med([x[0] for x in res['without']]):+.2f} s")
    print(f"  disk              trajectories/: {nt} files, {st / 2**20:.1f} MiB of contents, {at / 2**20:.1f} MiB "
          f"allocated; the whole dataset {aw / 2**20:.1f} MiB allocated with them, {a0 / 2**20:.2f} MiB without")
    print(f"  runs tables       {'identical' if same else 'DIFFER'}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
