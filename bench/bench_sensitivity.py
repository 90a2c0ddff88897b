"""Sobol' indices with bootstrap intervals: SALib's ``analyze`` beside ``mc.analysis.sensitivity.sobol_indices``.

    python bench/bench_sensitivity.py [--sizes 4096,16384] [--ours 65536] [--d 9] [--resamples 1000]
                                      [--repeat 3]

For each base sample N of ``--sizes``, on a Saltelli design of ``--d`` factors (SALib's
``sample.sobol``, outputs of a 9-input Ishigami-like function, no model flown), both
computations run side by side in fresh processes, alternating within each repeat: SALib's
``analyze.sobol.analyze(..., calc_second_order=False, num_resamples=R, seed=...)`` and this
project's :func:`mc.analysis.sensitivity.sobol_indices` (SALib's estimators, the bootstrap by resample
weights in chunks).  Printed per N: median and best wall time of the computation (the design and
outputs made before the clock starts), the process's peak resident memory, the ratio of the
medians, and the largest difference of the point estimates (0: the same estimators) and of the
interval half-widths (two independent bootstraps: a few per cent).  ``--ours`` adds sizes for
this project's code alone (SALib's analyze holds N x R arrays: 4 GB and more at N = 65536).

The machine is shared: the figures are provisional unless measured on a quiet machine.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import json, resource, sys, time
sys.path.insert(0, {root!r})
import numpy as np
from SALib.sample import sobol as ss
n, d, R, which = {n}, {d}, {R}, {which!r}
problem = {{"num_vars": d, "names": [f"x{{i}}" for i in range(d)], "bounds": [[-np.pi, np.pi]] * d}}
X = ss.sample(problem, n, calc_second_order=False, seed=np.random.default_rng(1))
y = np.sin(X[:, 0]) + 7 * np.sin(X[:, 1]) ** 2 + 0.1 * X[:, 2] ** 4 * np.sin(X[:, 0]) + X[:, 3:].sum(axis=1) * 0.3
t = time.perf_counter()
if which == "salib":
    from SALib.analyze import sobol as sa
    S = sa.analyze(problem, y, calc_second_order=False, num_resamples=R, seed=7)
    out = {{k: list(map(float, S[k])) for k in ("S1", "S1_conf", "ST", "ST_conf")}}
else:
    from mc.analysis.sensitivity import sobol_indices
    S = sobol_indices(y, d, False, 0.95, R, 7)
    out = {{k: list(map(float, S[k])) for k in ("S1", "S1_conf", "ST", "ST_conf")}}
wall = time.perf_counter() - t
out["wall_s"] = wall
out["peak_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
print(json.dumps(out))
"""


def run(which, n, d, resamples):
    code = CHILD.format(root=str(ROOT), n=n, d=d, R=resamples, which=which)
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    if p.returncode != 0:
        raise SystemExit(f"{which} N={n} failed:\n{p.stderr}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", default="4096,16384")
    ap.add_argument("--ours", default="65536")
    ap.add_argument("--d", type=int, default=9)
    ap.add_argument("--resamples", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args(argv)
    import numpy as np

    sizes = [int(x) for x in a.sizes.split(",") if x]
    ours = [int(x) for x in a.ours.split(",") if x]
    print(f"Sobol' indices, D = {a.d}, {a.resamples} bootstrap resamples, {a.repeat} repeats "
          f"({time.strftime('%Y-%m-%d %H:%M')}, provisional: shared machine)")
    print(f"{'N':>7} {'runs':>8}  {'SALib analyze':>22}  {'mc.analysis.sensitivity':>22}  {'ratio':>6}  "
          f"{'max |dS|':>9} {'max rel d(conf)':>15}")
    for n in sizes + ours:
        res = {"salib": [], "ours": []}
        for _ in range(a.repeat):
            for which in (("salib", "ours") if n in sizes else ("ours",)):
                res[which].append(run(which, n, a.d, a.resamples))

        def fmt(rs):
            if not rs:
                return f"{'-':>22}"
            w = sorted(r["wall_s"] for r in rs)
            return f"{np.median(w):7.2f} s ({w[0]:.2f}) {max(r['peak_mb'] for r in rs):6.0f} MB"
        ratio = dS = dC = "-"
        if res["salib"]:
            ms, mo = (np.median([r["wall_s"] for r in res[k]]) for k in ("salib", "ours"))
            ratio = f"{ms / mo:5.1f}x"
            s, o = res["salib"][0], res["ours"][0]
            dS = f"{max(abs(np.array(s[k]) - np.array(o[k])).max() for k in ('S1', 'ST')):.1e}"
            rel = [(abs(np.array(s[k]) - np.array(o[k])) / np.array(s[k])).max() for k in ("S1_conf", "ST_conf")]
            dC = f"{max(rel):.3f}"
        print(f"{n:>7} {n * (a.d + 2):>8}  {fmt(res['salib'])}  {fmt(res['ours'])}  {ratio:>6}  {dS:>9} {dC:>15}")


if __name__ == "__main__":
    main()
