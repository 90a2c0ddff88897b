"""Benchmark of the numba flight core on the Monte Carlo nominal (campaigns/thesis-mc-nominal.toml).

Prints, in one run:

* ms per run of ``core.flight.simulate_batch`` over N identical records after compilation
  (best of several repeats, one thread);
* compile time (a subprocess with a fresh, empty ``NUMBA_CACHE_DIR``) and cached-load time
  (a second subprocess with the same cache dir): import and first call;
* the same model in plain numpy + scipy.integrate.solve_ivp (bench/scipy_baseline.py) with
  RK45 and DOP853 at rtol 1e-6 .. 3e-13 (three points per decade where it matters): ms per run,
  insertion errors, and the distance of each insertion state to a DOP853 reference at rtol
  2.5e-14, atol 1e-12 (a looser atol, 1e-9, leaves the reference itself 0.1 mm off);
  the kernel likewise at dt 0.1, the scenario's step and 0.5 s;
* the speed ratio at equal or better accuracy: for each kernel step, the fastest solve_ivp run
  whose insertion state is at least as close to the reference (0.1 mm and 1e-7 m/s at the
  least: nothing is asked beyond that).

The baseline flies the kernel's own atmosphere model (the 1976 equations tabulated every 5 m,
``--atmosphere table``, the default): the same model, so that the distances measure the
integration alone.  ``--atmosphere exact`` flies the baseline's own implementation of the
standard's equations instead: the table's ~1e-7 in density then shows as a ~0.1 mm model
difference in every kernel distance; both ratios are printed with ``--atmosphere both``.

Usage::

    PYTHONPATH=. python bench/bench_core.py [--runs 2000] [--repeats 5] [--scipy-runs 3]
                                            [--atmosphere table|exact|both]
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
from mc.inputs.scenario import load_scenario
from core.flight import simulate_batch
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
    ap.add_argument("--atmosphere", choices=("table", "exact", "both"), default="both")
    a = ap.parse_args()

    import numba

    from core.flight import simulate_batch
    from mc.inputs.scenario import load_scenario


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

    # ---- numba: ms per run at the scenario's step and at other steps
    simulate_batch(rec1)  # load / compile in this process

    def numba_at(dt):
        recs = sc.records(a.runs)
        recs["dt"] = dt
        best = math.inf
        for _ in range(a.repeats):
            t0 = time.perf_counter()
            out = simulate_batch(recs)
            best = min(best, time.perf_counter() - t0)
        assert np.all(out["status"] == out["status"][0])
        o = out[0]
        d = {k: float(o[k]) for k in ("eps_rl", "eps_rm", "eps_vk", "eps_vl", "eps_vm", "time_of_flight")}
        d["ms"] = best / a.runs * 1e3
        d["steps"] = int(o["n_steps"])
        d["r"] = np.array([o["rx"], o["ry"], o["rz"]])
        d["v"] = np.array([o["vx"], o["vy"], o["vz"]])
        return d

    dt0 = float(rec1["dt"][0])
    nbs = {dt: numba_at(dt) for dt in sorted({0.1, dt0, 0.5})}
    nb = nbs[dt0]
    ms_numba = nb["ms"]
    print(f"numba:  {ms_numba:.4f} ms per run at dt {dt0} s (best of {a.repeats} x {a.runs} runs;"
          f" {nb['steps']} RK4 steps per run)")
    fmt = "eps_rl {:+.5f} m  eps_rm {:+.5f} m  eps_vk {:+.6f}  eps_vl {:+.6f}  eps_vm {:+.6f} m/s"
    atmos = ("table", "exact") if a.atmosphere == "both" else (a.atmosphere,)
    headline = {}
    for atm in atmos:
        headline[atm] = sweep(a, rec1, atm, nbs, dt0, fmt)
    ev_nb = math.sqrt(nb["eps_vk"] ** 2 + nb["eps_vl"] ** 2 + nb["eps_vm"] ** 2)
    ratio, dr = headline[atmos[0]]
    print("targets (at the scenario's step, the project default; baseline on the kernel's atmosphere"
          " model)" if atmos[0] == "table" else "targets (baseline on its own exact atmosphere):")
    print(f"  numba <= 0.5 ms per run:                      {'MET' if ms_numba <= 0.5 else 'NOT MET'}"
          f" ({ms_numba:.4f} ms)")
    print(f"  >= 500x the scipy baseline at equal accuracy: {'MET' if ratio >= 500 else 'NOT MET'} ({ratio:.0f}x)")
    if len(atmos) > 1:
        r2, _ = headline[atmos[1]]
        print(f"  (against the baseline on its exact atmosphere, a model ~0.1 mm apart: {r2:.0f}x)")
    print(f"  insertion accuracy: numba state {dr * 1e3:.3f} mm from the reference, |eps_v| {ev_nb:.2e} m/s")


REF_RTOL, REF_ATOL = 2.5e-14, 1e-12
RTOLS = (1e-6, 1e-8, 1e-10, 3e-11, 1e-11, 5e-12, 3e-12, 2e-12, 1e-12, 5e-13, 3e-13)


def sweep(a, rec1, atm, nbs, dt0, fmt):
    """solve_ivp over methods and tolerances on one atmosphere model; print, return (ratio, dr)."""
    from bench.scipy_baseline import simulate_scipy

    # the reference: DOP853 at the tightest tolerances double precision allows (rtol 2.5e-14,
    # atol 1e-12; ~75,000 right-hand sides), checked against a second, looser solution
    ref = simulate_scipy(rec1, rtol=REF_RTOL, atol=REF_ATOL, atmosphere=atm)
    chk = simulate_scipy(rec1, rtol=1e-13, atol=1e-11, atmosphere=atm)
    ref_unc = float(np.linalg.norm(chk["r"] - ref["r"]))
    sps = {}
    for method in ("RK45", "DOP853"):
        for rtol in RTOLS:
            times = []
            for _ in range(a.scipy_runs):
                t0 = time.perf_counter()
                sp = simulate_scipy(rec1, method=method, rtol=rtol, atol=rtol * 1e3, atmosphere=atm)
                times.append(time.perf_counter() - t0)
            sp["ms"] = min(times) * 1e3
            sp["method"] = method
            sp["rtol"] = rtol
            sp["dr"] = float(np.linalg.norm(sp["r"] - ref["r"]))
            sp["dv"] = float(np.linalg.norm(sp["v"] - ref["v"]))
            sps[(method, rtol)] = sp
    print(f"--- baseline atmosphere: {atm}"
          + ("  (the kernel's model: 1976 equations tabulated every 5 m)" if atm == "table"
             else "  (the baseline's own implementation of the 1976 equations)"))
    print(f"insertion errors (klm) and distance of the insertion state to solve_ivp DOP853 rtol {REF_RTOL:.1e}"
          f" atol {REF_ATOL:.0e} (the reference; DOP853 rtol 1e-13 atol 1e-11 is {ref_unc * 1e3:.4f} mm from it):")
    print("  scipy DOP853 reference  " + fmt.format(*errs(ref)) + f"  tof {ref['time_of_flight']:.6f} s")
    dists = {}
    for dt, d in nbs.items():
        dr = float(np.linalg.norm(d["r"] - ref["r"]))
        dv = float(np.linalg.norm(d["v"] - ref["v"]))
        dists[dt] = (dr, dv)
        print(f"  numba dt {dt:<5}          " + fmt.format(*errs(d)) + f"  state {dr * 1e3:8.4f} mm"
              f" {dv * 1e3:.5f} mm/s  {d['ms']:.4f} ms/run")
    for (method, rtol), sp in sps.items():
        print(f"  scipy {method:6} {rtol:.0e}   " + fmt.format(*errs(sp)) + f"  state {sp['dr'] * 1e3:8.4f} mm"
              f" {sp['dv'] * 1e3:.5f} mm/s  {sp['ms']:.1f} ms/run ({sp['nrhs']} RHS)")
    print("speed ratio at equal or better insertion accuracy (the fastest scipy run whose insertion state is"
          " at least as close to the reference as the numba run's, or within 0.1 mm and 1e-7 m/s):")
    ratios = {}
    for dt, d in nbs.items():
        dr, dv = dists[dt]
        ok = [sp for sp in sps.values() if sp["dr"] <= max(dr, 1e-4) and sp["dv"] <= max(dv, 1e-7)]
        if not ok:
            print(f"  numba dt {dt}: no scipy run in the sweep is as accurate")
            continue
        fast = min(ok, key=lambda x: x["ms"])
        ratios[dt] = fast["ms"] / d["ms"]
        print(f"  numba dt {dt}: {ratios[dt]:.0f}x  (scipy {fast['method']} rtol {fast['rtol']:.0e},"
              f" {fast['ms']:.1f} ms vs {d['ms']:.4f} ms)")
    return ratios.get(dt0, float("nan")), dists[dt0][0]


if __name__ == "__main__":
    main()
