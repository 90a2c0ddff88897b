"""Streaming campaigns: memory does not grow with the runs flown (issue 7).

Parts are flown, written and released; the parent keeps per part only its status counts, and at
most a few parts are in flight.  What is held for every run is its sampled inputs (one float64 per
input column and the seed, drawn up front).  Two measurements:

* the resident memory of the whole process tree (parent and loky workers, read from /proc) while a
  20,000-run thesis campaign runs with --jobs 2: flat from a quarter of the parts to the end;
* the parent's Python-level allocations (tracemalloc, exact) during the fan-out with one job, for
  2,000 and 10,000 runs: the difference per extra run is no more than the inputs held per run.
"""
import json
import os
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import pytest

import mc
import mc.engine.run as eng
from bench.bench_suite import process_tree, rss_bytes, without_trajectories

ROOT = Path(__file__).resolve().parents[1]
#: the thesis campaign without the time histories it records for the report (one file a run: these tests
#: measure the engine's streaming at up to 20,000 runs)
THESIS = ROOT / "campaigns" / "thesis-monte-carlo.toml"

from fixtures.session import PROCESSES

pytestmark = [pytest.mark.skipif(not Path("/proc/self/statm").exists(), reason="reads /proc (Linux)"),
              pytest.mark.xdist_group(PROCESSES)]  # a process tree measured: nothing else of ours beside it


@pytest.mark.slow
def test_process_tree_memory_is_flat_while_20000_runs_are_flown(tmp_path):
    out = tmp_path / "big"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    camp = without_trajectories(THESIS, tmp_path)
    p = subprocess.Popen([sys.executable, "-m", "mc", "run", str(camp), "--runs", "20000", "--jobs", "2",
                          "--out", str(out)], cwd=tmp_path, env=env, stdout=subprocess.PIPE,  # its summary read
                         stderr=subprocess.PIPE, text=True)
    samples = []  # (parts written, resident bytes of the process tree)
    while p.poll() is None:
        try:
            n = sum(1 for f in os.scandir(out / "runs") if f.name.startswith("part-"))
        except OSError:
            n = 0
        samples.append((n, sum(rss_bytes(q) for q in process_tree(p.pid))))
        time.sleep(0.02)
    stdout, stderr = p.communicate()
    assert p.returncode == 0, stderr
    assert "20000 runs" in stdout
    parts = 20000 // 125
    late = [m for n, m in samples if n >= parts // 4]
    early = [m for n, m in samples if parts // 4 <= n < parts // 2]
    assert len(early) >= 5 and len(late) >= 20, (len(early), len(late))
    growth = (max(late) - min(early)) / 2**20
    print(f"tree memory {min(early) / 2**20:.1f} MiB at 1/4 of the parts, at most {max(late) / 2**20:.1f} MiB after")
    # holding every run's outputs (~0.5 kB a run) would add ~7 MiB over the last 15,000 runs
    assert growth < 4.0, f"tree memory grew {growth:.1f} MiB while the last 3/4 of the parts were flown"
    assert max(m for _, m in samples) < 2**30  # and it is far below 1 GiB
    t = json.loads((out / "manifest.json").read_text())["timing"]
    assert t["max_in_flight"] <= eng.MAX_PENDING_WRITES and t["runs_simulated"] == 20000


def _fanout_peak(tmp_path, runs, monkeypatch):
    """Peak traced bytes of the parent during the fan-out (jobs 1: everything in this process)."""
    real = eng._fly_local

    def fly(*a, **k):
        tracemalloc.reset_peak()  # the inputs are drawn: from here on, what the fan-out holds
        return real(*a, **k)

    monkeypatch.setattr(eng, "_fly_local", fly)
    # records are built per block of runs (two blocks alive: one flying, the next being built); with
    # blocks smaller than both campaigns, both hold the same
    monkeypatch.setattr(eng, "BLOCK_RUNS", 500)
    eng.warm_kernels()
    tracemalloc.start()
    try:
        res = mc.run_campaign(without_trajectories(THESIS, tmp_path), tmp_path / f"n{runs}", runs=runs, jobs=1)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert res.complete and res.n_runs == runs
    return peak


def test_parent_allocations_during_the_fanout_grow_only_by_the_inputs(tmp_path, monkeypatch):
    _fanout_peak(tmp_path, 250, monkeypatch)  # first-time imports and caches, paid once per process
    a = _fanout_peak(tmp_path, 2000, monkeypatch)
    b = _fanout_peak(tmp_path, 10000, monkeypatch)
    per_run = (b - a) / 8000
    print(f"fan-out peak of traced allocations: {a / 2**20:.2f} MiB (2,000 runs), {b / 2**20:.2f} MiB "
          f"(10,000 runs): {per_run:.0f} bytes per extra run")
    # held per run: its 11 input columns (the thesis campaign) and its seed, 8 bytes each (96 B);
    # outputs, records or reasons held for every run would add 0.3-1.6 kB a run.  The peak also
    # catches transient objects alive at the moment of the peak (part tables being written, the
    # --jobs auto probe), which vary by 100-200 kB between runs of the test: over the 8,000 extra
    # runs that is up to ~25 B a run either way, seen as 100-197 B a run in practice.  The allowance
    # (96 + 150 B) keeps the test stable and still fails for anything held per run beyond the inputs.
    assert per_run < 8 * (11 + 1) + 150, f"{per_run:.0f} bytes per run"
