"""Benchmark: the thesis 500-run campaign end to end from the command line, --jobs 1 and 2.

    python bench/bench_campaign.py [--repeat 5] [--campaign campaigns/thesis-monte-carlo.toml]

Each measurement is a fresh ``python -m mc run ... --quiet`` process: interpreter
start, imports, numba kernels loaded from the cache, sampling, fan-out, Parquet
parts and manifest written.  A campaign that records time histories (the thesis campaign's, for
the report) is flown from a copy that records none (``bench_suite.without_trajectories``): what
is measured is the engine; ``bench/bench_trajectories.py`` measures what the histories add.  One warm-up run first fills numba's cache.  The
best and the median of ``--repeat`` runs are reported (the machine may be shared;
jobs 1 and 2 are interleaved so a burst of load from elsewhere hits both).

Reported:

* wall seconds of the whole command, jobs 1 and 2;
* kernel time: seconds inside ``core.flight.simulate_batch`` (summed over the chunks,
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
sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_suite import without_trajectories  # noqa: E402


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


def _stats(xs):
    xs = sorted(xs)
    return xs[0], xs[len(xs) // 2] if len(xs) % 2 else 0.5 * (xs[len(xs) // 2 - 1] + xs[len(xs) // 2])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--campaign", default=str(ROOT / "campaigns" / "thesis-monte-carlo.toml"))
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--runs", type=int, default=None, help="override the campaign's run count")
    a = ap.parse_args(argv)
    load0 = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        a.campaign = str(without_trajectories(a.campaign, tmp))  # the engine's work (bench_trajectories.py: theirs)
        one(a.campaign, 1, tmp, a.runs)  # fills numba's cache if needed
        res = {1: [], 2: []}
        for _ in range(a.repeat):  # interleaved: a burst of load from elsewhere hits both
            for jobs in (1, 2):
                res[jobs].append(one(a.campaign, jobs, tmp, a.runs))
    t1s = [r[1] for r in res[1]]
    t2s = [r[1] for r in res[2]]
    n = t1s[0]["runs_simulated"]
    counts, summary = res[1][0][2], res[1][0][3]
    w1 = _stats([r[0] for r in res[1]])
    w2 = _stats([r[0] for r in res[2]])
    kern1 = _stats([t["kernel_s"] for t in t1s])
    kern2 = _stats([t["kernel_s"] for t in t2s])
    # engine overhead per run (one job): the fan-out window minus the kernel's own time, plus sampling
    over = _stats([(t["fanout_s"] - t["kernel_s"] + t["sample_s"]) / t["kernel_s"] for t in t1s])
    over_ms = _stats([(t["fanout_s"] - t["kernel_s"] + t["sample_s"]) / n * 1e3 for t in t1s])
    fan1 = _stats([t["fanout_s"] for t in t1s])
    fan2 = _stats([t["fanout_s"] for t in t2s])
    eff_best = fan1[0] / (2 * fan2[0])
    eff_med = fan1[1] / (2 * fan2[1])
    tail = _stats([t["fanout_s"] - t.get("last_task_end_s", t["fanout_s"]) for t in t2s])
    idle = _stats([t.get("tail_idle_s", 0.0) for t in t2s])
    ok = lambda c: "ok" if c else "MISSED"  # noqa: E731
    print(f"campaign            {a.campaign} ({n} runs), {a.repeat} repeats (best / median), {os.cpu_count()} cores, "
          f"load average {load0[0]:.2f} at start, {os.getloadavg()[0]:.2f} at end")
    print(f"result              {summary}")
    print(f"wall, --jobs 1      {w1[0]:6.2f} s / {w1[1]:.2f} s")
    print(f"wall, --jobs 2      {w2[0]:6.2f} s / {w2[1]:.2f} s   (target <= 3 s) {ok(w2[0] <= 3)}")
    print(f"kernel time         {1e3 * kern1[0]:6.1f} ms / {1e3 * kern1[1]:.1f} ms = {1e3 * kern1[0] / n:.3f} ms/run (jobs 1); "
          f"{1e3 * kern2[0]:.1f} / {1e3 * kern2[1]:.1f} ms summed over the 2 workers "
          f"(kernel alone in 2 processes: {100 * kern1[0] / kern2[0]:.0f} % as fast)")
    print(f"engine overhead     {over_ms[0]:.4f} / {over_ms[1]:.4f} ms/run = {100 * over[0]:.1f} % / {100 * over[1]:.1f} % "
          f"of the kernel's time (target <= 5 %) {ok(over[0] <= 0.05)}")
    print("  defined as        (fan-out wall - kernel + sampling) / runs, jobs 1; fan-out = records, kernel, "
          "Parquet parts on disk")
    print(f"  engine CPU        {1e3 * _stats([t['write_s'] for t in t1s])[0] / n:.4f} ms/run writing parts "
          f"(overlapped with the kernel by a helper thread)")
    print(f"fixed start-up      {_stats([r[0] - r[1]['fanout_s'] - r[1]['sample_s'] for r in res[1]])[0]:6.2f} s   "
          f"(interpreter, imports, kernel cache load, samples, manifest), jobs 1")
    print(f"  jobs 2            warm-up wait for workers {_stats([t['worker_wait_s'] for t in t2s])[0]:.2f} s")
    print(f"fan-out             {1e3 * fan1[0]:.1f} / {1e3 * fan1[1]:.1f} ms (jobs 1), "
          f"{1e3 * fan2[0]:.1f} / {1e3 * fan2[1]:.1f} ms (jobs 2, {t2s[0].get('tasks', '?')} tasks)")
    w = t2s[0].get("workers", {})
    print(f"  load balance      tasks per worker {sorted(d['tasks'] for d in w.values())}; first worker done waits "
          f"{1e3 * idle[0]:.1f} / {1e3 * idle[1]:.1f} ms for the last; last part written "
          f"{1e3 * tail[0]:.1f} / {1e3 * tail[1]:.1f} ms after the last task")
    print(f"parallel efficiency {100 * eff_best:5.1f} % / {100 * eff_med:.1f} %  (target >= 90 %) {ok(eff_best >= 0.9)}")
    print("  defined as        T_fanout(jobs 1) / (2 x T_fanout(jobs 2)): kernel + engine time with one job "
          "over twice the fan-out wall with two")
    print(f"  whole command     {100 * w1[0] / (2 * w2[0]):5.1f} %")
    print(f"status counts       {json.dumps({k: v for k, v in counts.items() if v})}")


if __name__ == "__main__":
    main()
