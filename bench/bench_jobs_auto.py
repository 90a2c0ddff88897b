"""Benchmark: ``--jobs auto`` (the default) against ``--jobs 1`` and ``--jobs 2``, whole process.

    python bench/bench_jobs_auto.py [--repeat 5] [--runs 500,20000] [--campaign campaigns/thesis-monte-carlo.toml]

Each measurement is a fresh ``python -m mc run ... --quiet`` process (interpreter
start, imports, kernels loaded from numba's cache, sampling, fan-out, Parquet
written), timed from outside.  For every run count the three settings are
interleaved in each repeat (jobs 1, jobs 2, auto, in a rotating order) so a burst
of load from elsewhere on the machine hits all three; the median of ``--repeat``
is compared.  Target: auto's median within 10 % of the faster of the other two.
Also printed: what auto chose in each repeat and the estimate it chose from
(the manifest's ``timing["jobs_auto"]``: measured per-run kernel cost, worker
start, predicted in-process and on-workers seconds).  A campaign that records time histories
(the thesis campaign's, for the report) is flown from a copy that records none
(``bench_suite.without_trajectories``): what is measured is the engine.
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

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_suite import without_trajectories  # noqa: E402


def one(campaign, jobs, runs, tmp):
    out = Path(tmp) / f"ds-{jobs}-{time.monotonic_ns()}"
    cmd = [sys.executable, "-m", "mc", "run", str(campaign), "--out", str(out), "--runs", str(runs), "--quiet"]
    if jobs != "default":
        cmd += ["--jobs", str(jobs)]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    t = time.perf_counter()
    p = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t
    if p.returncode != 0:
        raise SystemExit(f"campaign failed ({p.returncode}): {p.stderr}")
    timing = json.loads((out / "manifest.json").read_text())["timing"]
    shutil.rmtree(out)
    return wall, timing


def median(xs):
    xs = sorted(xs)
    n = len(xs)
    return xs[n // 2] if n % 2 else 0.5 * (xs[n // 2 - 1] + xs[n // 2])


def load():
    try:
        return os.getloadavg()[0]
    except OSError:  # pragma: no cover
        return float("nan")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--runs", default="500,20000")
    ap.add_argument("--campaign", default=str(ROOT / "campaigns" / "thesis-monte-carlo.toml"))
    a = ap.parse_args(argv)
    sizes = [int(x) for x in a.runs.split(",")]
    settings = ["1", "2", "default"]
    print(f"campaign  {a.campaign}; {os.cpu_count()} logical cores; load average {load():.2f} at start")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        a.campaign = str(without_trajectories(a.campaign, tmp))
        one(a.campaign, "1", 50, tmp)  # numba's cache filled, files in the page cache
        for n in sizes:
            walls = {s: [] for s in settings}
            chosen = []
            for r in range(a.repeat):
                order = settings[r % 3:] + settings[:r % 3]
                for s in order:
                    w, t = one(a.campaign, s, n, tmp)
                    walls[s].append(w)
                    if s == "default":
                        chosen.append(t.get("jobs_auto", {}))
            m = {s: median(walls[s]) for s in settings}
            best = min(m["1"], m["2"])
            ratio = m["default"] / best
            rows.append((n, m, ratio))
            print(f"\n{n} runs, {a.repeat} repeats (median; all walls in s)")
            for s, label in (("1", "--jobs 1"), ("2", "--jobs 2"), ("default", "auto (default)")):
                print(f"  {label:15s} median {m[s]:6.2f}   runs: " + " ".join(f"{x:.2f}" for x in walls[s]))
            print(f"  auto / faster of 1 and 2: {ratio:.3f}  -> {'within 10 %' if ratio <= 1.10 else 'NOT within 10 %'}")
            for c in chosen:
                print(f"    auto chose --jobs {c.get('jobs')}: kernel {c.get('per_run_s', 0) * 1e3:.3f} ms/run, "
                      f"worker start {c.get('worker_start_s', 0):.2f} s ({c.get('worker_start_from')}); predicted "
                      f"in process {c.get('in_process_s', 0):.2f} s, on {c.get('cores')} workers "
                      f"{c.get('on_workers_s', 0):.2f} s")
    print(f"\nload average {load():.2f} at end")
    print("\n| runs | --jobs 1 (s) | --jobs 2 (s) | auto (s) | auto / faster | |")
    print("|---|---|---|---|---|---|")
    for n, m, ratio in rows:
        print(f"| {n:,} | {m['1']:.2f} | {m['2']:.2f} | {m['default']:.2f} | {ratio:.3f} | "
              f"{'met' if ratio <= 1.10 else 'NOT MET'} |")


if __name__ == "__main__":
    main()
