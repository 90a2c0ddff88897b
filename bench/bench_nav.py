"""Kernel time per run with and without the INS, side by side in one run.

For each guidance law, the same records are flown (one thread, after compilation):

* ``perfect``: ``navigation.model = "perfect"`` (the guidance knows the true state);
* ``ins``: a tactical-grade INS under transfer alignment, every error drawn from the run's
  seed (campaigns/flight-igm-navigation.toml's navigation), including both noise processes;
* ``ins, zero errors``: the INS integrated beside the truth with every error zero;
* with ``--breakdown`` also ``ins, no VRW`` and ``ins, no walks``: the tactical INS without its
  velocity random walk, and without either random walk (what the noise processes cost).

The three variants are timed in turn, ``--repeats`` times (the order reversed every other time), by
the CPU time of this process (on a shared, loaded machine the wall time also counts the time slices
given to others); the best and the median of each are printed with the ratios to ``perfect`` (the
issue's target: the INS adds at most 30 % to the kernel time per run), and the paired ratio: the
median over the repeats of each repeat's time over that repeat's ``perfect`` (timed within a
second of it, so that a machine whose speed drifts, under a neighbour's load, spoils it less than
the ratio of two bests).  The first calls' wall time is printed too: with a fresh
``NUMBA_CACHE_DIR`` it is the kernels' compile time.  The records are the Monte Carlo nominal with the thesis's release
dispersions drawn once (so that the runs differ), identical in every variant.

Usage::

    PYTHONPATH=. python bench/bench_nav.py [--runs 300] [--repeats 7] [--laws igm-thesis,igm-flight,e-guidance]
    NUMBA_CACHE_DIR=$(mktemp -d) PYTHONPATH=. python bench/bench_nav.py ...   # with the compile time
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

NAV = {"navigation.model": "ins", "navigation.grade": "tactical", "navigation.alignment_tilt_mrad": 0.3,
       "navigation.alignment_heading_mrad": 2.0, "navigation.handover_position_m": 7.5,
       "navigation.handover_velocity_m_s": 0.075}
FLIGHT = {"guidance.law": "igm-flight", "guidance.update_period_s": 2.0, "guidance.hold_time_to_go_s": 1.0,
          "guidance.cutoff": "predicted"}


def scenario(law, nav):
    import tomllib

    from mc.inputs.scenario import load_scenario

    base = ROOT / "campaigns" / ("thesis-comparison-e-guidance.toml" if law == "e-guidance" else "thesis-mc-nominal.toml")
    ov = dict(FLIGHT) if law == "igm-flight" else {}
    if law == "e-guidance":  # its scenario has no grade presets: the nominal's
        ov["navigation.grades"] = tomllib.loads((ROOT / "campaigns" / "thesis-mc-nominal.toml").read_text())["navigation"]["grades"]
    if nav is not None:
        ov.update(NAV if nav != "zero" else {"navigation.model": "ins"})
    if nav in ("no-vrw", "no-noise"):  # --breakdown: the tactical INS without its random walks
        ov["navigation.velocity_random_walk_m_s_rt_h"] = 0.0
    if nav == "no-noise":
        ov["navigation.angle_random_walk_deg_rt_h"] = 0.0
    return load_scenario(base, ov)


def records(law, nav, n):
    sc = scenario(law, nav)
    rng = np.random.default_rng(1)
    truth = {}
    p = sc.parameters()
    if "release.velocity_m_s.x" in p:
        truth["release.velocity_m_s.x"] = p["release.velocity_m_s.x"] + rng.uniform(-30, 30, n)
        truth["release.altitude_m"] = p["release.altitude_m"] + rng.uniform(-200, 200, n)
    else:
        truth["release.speed_m_s"] = p["release.speed_m_s"] + rng.uniform(-3, 3, n)
    seeds = np.arange(1, n + 1, dtype=np.int64) * 7919
    return sc.records(n, truth=truth, seeds=seeds)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--laws", default="igm-thesis,igm-flight,e-guidance")
    ap.add_argument("--breakdown", action="store_true",
                    help="also the tactical INS without its velocity random walk, and without either random walk")
    a = ap.parse_args(argv)
    import numba

    numba.set_num_threads(1)
    from core.flight import simulate_batch

    print(f"kernel CPU time per run, {a.runs} runs, best and median of {a.repeats} (machine possibly loaded: provisional)")
    print(f"{'law':<12} {'variant':<18} {'best ms/run':>12} {'median':>9} {'best ratio':>11} {'median ratio':>13} "
          f"{'paired ratio':>13} {'ok':>5}")
    first = {}
    for law in a.laws.split(","):
        n = a.runs if law != "e-guidance" else max(10, a.runs // 10)
        variants = {"perfect": records(law, None, n), "ins": records(law, "ins", n),
                    "ins, zero errors": records(law, "zero", n)}
        if a.breakdown:
            variants["ins, no VRW"] = records(law, "no-vrw", n)
            variants["ins, no walks"] = records(law, "no-noise", n)
        times = {k: [] for k in variants}
        oks = {}
        t0 = time.perf_counter()
        for k, R in variants.items():
            oks[k] = int((simulate_batch(R[:2])["status"] >= 0).sum())  # compile
        first[law] = time.perf_counter() - t0
        order = list(variants.items())
        for rep in range(a.repeats):
            for k, R in (order if rep % 2 == 0 else order[::-1]):  # interleaved, the order alternating
                t0 = time.process_time()  # CPU time of this process: the kernel's, whatever else the machine runs
                o = simulate_batch(R)
                times[k].append((time.process_time() - t0) / n * 1e3)
                oks[k] = int((o["status"] == 0).sum())
        b0, m0 = min(times["perfect"]), statistics.median(times["perfect"])
        for k, ts in times.items():
            b, m = min(ts), statistics.median(ts)
            paired = statistics.median(t / p for t, p in zip(ts, times["perfect"]))
            print(f"{law:<12} {k:<18} {b:>12.3f} {m:>9.3f} {b / b0:>11.3f} {m / m0:>13.3f} {paired:>13.3f} {oks[k]:>5}")
    # the first calls compile the batch kernels (or load them from numba's cache): with a fresh
    # NUMBA_CACHE_DIR, the compile time CI pays (igm-flight reuses igm-thesis's kernel)
    print("first calls (compile, or load from the cache), wall s: "
          + ", ".join(f"{law} {s:.1f}" for law, s in first.items()))


if __name__ == "__main__":
    main()
