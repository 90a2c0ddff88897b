"""Benchmark of the numba flight core on the Monte Carlo nominal (campaigns/thesis-mc-nominal.toml).

Prints, in one run:

* ms per run of ``core.sim.simulate_batch`` over N identical records after compilation
  (best of several repeats, one thread);
* compile time (a subprocess with a fresh, empty ``NUMBA_CACHE_DIR``) and cached-load time
  (a second subprocess with the same cache dir): import and first call;
* the same model in plain numpy + scipy.integrate.solve_ivp (bench/scipy_baseline.py):
  ms per run, its insertion errors and the kernel's, their distance to a tight-tolerance
  solve_ivp reference, and the speed ratio.

Usage::

    PYTHONPATH=. python bench/bench_core.py [--runs 2000] [--repeats 5] [--scipy-runs 3]
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
SCENARIO = ROOT / "campaigns" / "thesis-mc-nominal.toml"

_CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
sys.path.insert(0, {root!r})
from mc.scenario import load_scenario
from core.sim import simulate_batch
t1 = time.perf_counter()
recs = load_scenario({scn!r}).records(1)
t2 = time.perf_counter()
out = simulate_batch(recs)
t3 = time.perf_counter()
print(json.dumps(dict(imp=t1 - t0, first=t3 - t2, status=int(out["status"][0]))))
"""


def child_timing(cache_dir):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache_dir), PYTHONPATH=str(ROOT))
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-c", _CHILD.format(root=str(ROOT), scn=str(SCENARIO))],
                       capture_output=True, text=True, env=env, timeout=900)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise RuntimeError(p.stderr)
    d = json.loads(p.stdout.strip().splitlines()[-1])
    d["wall"] = wall
    return d


def errs(d):
    return (d["eps_rl"], d["eps_rm"], d["eps_vk"], d["eps_vl"], d["eps_vm"])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--scipy-runs", type=int, default=3)
    a = ap.parse_args()

    import numba

    from core.sim import simulate_batch
    from mc.scenario import load_scenario

    from bench.scipy_baseline import simulate_scipy

    sc = load_scenario(SCENARIO)
    rec1 = sc.records(1)
    print(f"scenario {SCENARIO.relative_to(ROOT)}  step {rec1['dt'][0]} s  guidance cycle {rec1['upd'][0]} s"
          f"  numba {numba.__version__}  threads used: 1 (simulate_batch is serial)")

    # ---- compile and cached load, in fresh processes
    with tempfile.TemporaryDirectory(prefix="nbcache-") as cache:
        cold = child_timing(cache)
        warm = child_timing(cache)
    print(f"compile (empty NUMBA_CACHE_DIR): import {cold['imp']:.2f} s + first call {cold['first']:.2f} s"
          f" (process wall {cold['wall']:.2f} s)")
    print(f"cached load (same cache dir):    import {warm['imp']:.2f} s + first call {warm['first']:.3f} s"
          f" (process wall {warm['wall']:.2f} s)")

    # ---- numba: ms per run
    simulate_batch(rec1)  # load / compile in this process
    recs = sc.records(a.runs)
    best = math.inf
    for _ in range(a.repeats):
        t0 = time.perf_counter()
        out = simulate_batch(recs)
        best = min(best, time.perf_counter() - t0)
    assert np.all(out["status"] == out["status"][0])
    ms_numba = best / a.runs * 1e3
    o = out[0]
    nb = {k: float(o[k]) for k in ("eps_rl", "eps_rm", "eps_vk", "eps_vl", "eps_vm", "time_of_flight")}
    nb_r = np.array([o["rx"], o["ry"], o["rz"]])
    nb_v = np.array([o["vx"], o["vy"], o["vz"]])
    print(f"numba:  {ms_numba:.4f} ms per run  (best of {a.repeats} x {a.runs} runs; "
          f"{int(o['n_steps'])} RK4 steps per run)")

    # ---- scipy baseline
    times = []
    for _ in range(a.scipy_runs):
        t0 = time.perf_counter()
        sp = simulate_scipy(rec1)
        times.append(time.perf_counter() - t0)
    ms_scipy = min(times) * 1e3
    print(f"scipy:  {ms_scipy:.1f} ms per run  (best of {a.scipy_runs}; solve_ivp DOP853 rtol 1e-10, "
          f"{sp['nrhs']} RHS evaluations, pure-Python IGM)")
    ref = simulate_scipy(rec1, rtol=1e-13, atol=1e-9)
    t0 = time.perf_counter()
    rk45 = simulate_scipy(rec1, method="RK45")
    ms_rk45 = (time.perf_counter() - t0) * 1e3
    print(f"        (for information: RK45 rtol 1e-10 {ms_rk45:.0f} ms per run, {rk45['nrhs']} RHS evaluations;"
          f" the targets below use the faster DOP853 baseline)")

    fmt = "eps_rl {:+.5f} m  eps_rm {:+.5f} m  eps_vk {:+.6f}  eps_vl {:+.6f}  eps_vm {:+.6f} m/s"
    print("insertion errors (klm):")
    print("  numba         " + fmt.format(*errs(nb)) + f"  tof {nb['time_of_flight']:.6f} s")
    print("  scipy 1e-10   " + fmt.format(*errs(sp)) + f"  tof {sp['time_of_flight']:.6f} s")
    print("  scipy 1e-13   " + fmt.format(*errs(ref)) + f"  tof {ref['time_of_flight']:.6f} s")
    print("  scipy RK45    " + fmt.format(*errs(rk45)) + f"  tof {rk45['time_of_flight']:.6f} s")
    dn_r = np.linalg.norm(nb_r - ref["r"])
    dn_v = np.linalg.norm(nb_v - ref["v"])
    ds_r = np.linalg.norm(sp["r"] - ref["r"])
    ds_v = np.linalg.norm(sp["v"] - ref["v"])
    print(f"insertion state vs scipy rtol 1e-13: numba {dn_r * 1e3:.2f} mm {dn_v * 1e3:.3f} mm/s;"
          f"  scipy rtol 1e-10 {ds_r * 1e3:.2f} mm {ds_v * 1e3:.3f} mm/s")
    ev_nb = math.sqrt(nb["eps_vk"] ** 2 + nb["eps_vl"] ** 2 + nb["eps_vm"] ** 2)
    ev_sp = math.sqrt(sp["eps_vk"] ** 2 + sp["eps_vl"] ** 2 + sp["eps_vm"] ** 2)
    ratio = ms_scipy / ms_numba
    print(f"speed ratio scipy / numba: {ratio:.0f}x")
    equal_acc = abs(nb["eps_rl"]) <= abs(sp["eps_rl"]) + 0.01 and ev_nb <= ev_sp + 1e-3
    print("targets:")
    print(f"  numba <= 0.5 ms per run:           {'MET' if ms_numba <= 0.5 else 'NOT MET'} ({ms_numba:.4f} ms)")
    print(f"  >= 500x the scipy baseline:        {'MET' if ratio >= 500 else 'NOT MET'} ({ratio:.0f}x)")
    print(f"  equal or better insertion accuracy: {'MET' if equal_acc else 'NOT MET'} "
          f"(|eps_v| numba {ev_nb:.2e} vs scipy {ev_sp:.2e} m/s; |eps_rl| {abs(nb['eps_rl']):.4f} vs "
          f"{abs(sp['eps_rl']):.4f} m)")


if __name__ == "__main__":
    main()
