"""Benchmark: the thesis 500-run campaign end to end from the command line, --jobs 1 and 2.

    python bench/bench_campaign.py [--repeat 3] [--campaign campaigns/thesis-monte-carlo.toml]

Each measurement is a fresh ``python -m mc run ... --quiet`` process: interpreter
start, imports, numba kernels loaded from the cache, sampling, fan-out, Parquet
parts and manifest written.  One warm-up run first fills numba's cache.  The
best of ``--repeat`` runs is reported (the machine may be shared).

Reported:

* wall seconds of the whole command, jobs 1 and 2;
* kernel time: seconds inside ``core.sim.simulate_batch`` (summed over the chunks,
  measured in the workers; from the manifest's ``timing``);
* engine overhead per run, jobs 1: time of the fan-out loop (building records,
  calling the kernel, building and writing the Parquet parts) minus the kernel
  time, plus sampling, divided by the number of runs -- against the kernel's
  own time per run.  Fixed start-up (interpreter, imports, cache load) is
  reported separately: it does not grow with the number of runs;
* parallel efficiency of the fan-out, ``T_fanout(1) / (2 T_fanout(2))``, and of
  the whole command, ``T_wall(1) / (2 T_wall(2))``.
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


def one(campaign, jobs, tmp, runs=None):
    out = Path(tmp) / f"ds-{jobs}-{time.monotonic_ns()}"
    cmd = [sys.executable, "-m", "mc", "run", str(campaign), "--out", str(out), "--jobs", str(jobs), "--quiet"]
    if runs:
        cmd += ["--runs", str(runs)]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    t = time.perf_counter()
    p = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t
    if p.returncode != 0:
        raise SystemExit(f"campaign failed ({p.returncode}): {p.stderr}")
    man = json.loads((out / "manifest.json").read_text())
    shutil.rmtree(out)
    return wall, man["timing"], man["status_counts"], p.stdout.strip()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--campaign", default=str(ROOT / "campaigns" / "thesis-monte-carlo.toml"))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--runs", type=int, default=None, help="override the campaign's run count")
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        one(a.campaign, 1, tmp, a.runs)  # fills numba's cache if needed
        res = {}
        for jobs in (1, 2):
            best = None
            for _ in range(a.repeat):
                r = one(a.campaign, jobs, tmp, a.runs)
                if best is None or r[0] < best[0]:
                    best = r
            res[jobs] = best
    w1, t1, counts, summary = res[1]
    w2, t2, _, _ = res[2]
    n = t1["runs_simulated"]
    k_run = t1["kernel_s"] / n
    over = (t1["fanout_s"] - t1["kernel_s"] + t1["sample_s"]) / n
    fixed1 = w1 - t1["fanout_s"] - t1["sample_s"]
    eff_fan = t1["fanout_s"] / (2 * t2["fanout_s"])
    eff_wall = w1 / (2 * w2)
    print(f"campaign            {a.campaign} ({n} runs), best of {a.repeat}, {os.cpu_count()} cores")
    print(f"result              {summary}")
    print(f"wall, --jobs 1      {w1:6.2f} s   (target --jobs 2 <= 3 s)")
    print(f"wall, --jobs 2      {w2:6.2f} s   {'ok' if w2 <= 3 else 'MISSED'}")
    print(f"kernel time         {t1['kernel_s']:6.3f} s  = {1e3 * k_run:.3f} ms/run (jobs 1); "
          f"{t2['kernel_s']:.3f} s summed over 2 workers")
    print(f"engine overhead     {1e3 * over:.4f} ms/run = {100 * over / k_run:.1f} % of the kernel's time "
          f"(target <= 5 %) {'ok' if over / k_run <= 0.05 else 'MISSED'}")
    print(f"  of which writing  {1e3 * t1['write_s'] / n:.4f} ms/run (Parquet parts)")
    print(f"fixed start-up      {fixed1:6.2f} s   (interpreter, imports, kernel cache load, manifest), jobs 1")
    print(f"  jobs 2            warm-up wait for workers {t2['worker_wait_s']:.2f} s, parse {t2['parse_s']:.2f} s")
    print(f"fan-out             {t1['fanout_s']:.3f} s (jobs 1), {t2['fanout_s']:.3f} s (jobs 2)")
    print(f"parallel efficiency fan-out {100 * eff_fan:5.1f} %  (target >= 90 %) "
          f"{'ok' if eff_fan >= 0.9 else 'MISSED'};  whole command {100 * eff_wall:5.1f} %")
    print(f"status counts       {json.dumps({k: v for k, v in counts.items() if v})}")


if __name__ == "__main__":
    main()
