"""Speed of drawing a campaign's inputs up front: the unit hypercube and the per-run seeds.

    python bench/bench_sampling.py [--runs 100000] [--dims 20] [--repeat 5]

Prints the median wall time of ``mc.inputs.sampling.unit_cube`` (random, lhs, sobol) and of
``mc.inputs.sampling.run_seeds`` for the given number of runs and dimensions.  The engine draws every
input before the first run flies, so this time is paid once per campaign.
"""
import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mc.inputs.sampling import run_seeds, unit_cube  # noqa: E402


def _median(f, repeat):
    walls = []
    for _ in range(repeat):
        t = time.perf_counter()
        f()
        walls.append(time.perf_counter() - t)
    return statistics.median(walls)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=100_000)
    ap.add_argument("--dims", type=int, default=20)
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args(argv)
    names = [f"p{j}" for j in range(a.dims)]
    ids = np.arange(a.runs, dtype=np.uint64)
    print(f"{a.runs} runs x {a.dims} dimensions, median of {a.repeat}:")
    for method in ("random", "lhs", "sobol"):
        t = _median(lambda: unit_cube(method, 1, names, a.runs), a.repeat)
        print(f"  unit_cube({method!r}): {t * 1e3:8.1f} ms")
    t = _median(lambda: run_seeds(1, ids), a.repeat)
    print(f"  run_seeds:            {t * 1e3:8.1f} ms")


if __name__ == "__main__":
    main()
