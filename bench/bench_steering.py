"""Kernel speed per run: linear-tangent against linear-angle IGM steering, side by side in one run.

For each case (the thesis MC nominal, the Table 4.1 case; both IGM laws) the same N records are
flown with ``steering = linear-angle`` and ``linear-tangent`` by :func:`core.flight.simulate_batch`,
alternating the two forms over the repeats (A B A B ...) so that the machine's load falls on both
alike.  Printed: best and median ms per run of each form, RK4 steps and guidance solutions per
run, and the tangent / angle ratio of the best and of the medians (target: within 10 %).  The two
forms fly slightly different trajectories (a few steps more or fewer); the ratio per step is
printed too.

Usage::

    python bench/bench_steering.py [--runs 1000] [--repeats 7]
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from core.params import LAW_IGM_FLIGHT, STATUS, STEERINGS  # noqa: E402
from core.flight import simulate_batch  # noqa: E402
from mc.inputs.scenario import load_scenario  # noqa: E402

CASES = [("thesis-mc-nominal", "igm-thesis"), ("thesis-comparison", "igm-thesis"),
         ("thesis-mc-nominal-flight", "igm-flight")]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=7)
    a = ap.parse_args()
    print(f"{a.runs} identical records per batch, {a.repeats} alternating repeats per form; one thread")
    print("| case | law | form | status | best ms/run | median ms/run | RK4 steps | solutions | us/step |")
    print("|---|---|---|---|---|---|---|---|---|")
    worst = 0.0
    for name, law in CASES:
        sc = load_scenario(ROOT / "campaigns" / f"{name}.toml")
        recs = {}
        for form in STEERINGS:
            r = sc.records(a.runs)
            r["steering"] = STEERINGS[form]
            assert (r["law"] == LAW_IGM_FLIGHT).all() == (law == "igm-flight")
            simulate_batch(r[:1])  # compiled / loaded
            recs[form] = r
        times = {f: [] for f in STEERINGS}
        outs = {}
        for _ in range(a.repeats):
            for form in STEERINGS:
                t0 = time.perf_counter()
                outs[form] = simulate_batch(recs[form])
                times[form].append((time.perf_counter() - t0) / a.runs * 1e3)
        res = {}
        for form in STEERINGS:
            o = outs[form][0]
            best = min(times[form])
            med = statistics.median(times[form])
            steps = int(o["n_steps"])
            res[form] = (best, med, steps)
            print(f"| {name} | {law} | {form} | {STATUS[int(o['status'])]} | {best:.4f} | {med:.4f} | {steps} "
                  f"| {int(o['n_updates'])} | {best / steps * 1e3:.3f} |")
        (ba, ma, sa), (bt, mt, st) = res["linear-angle"], res["linear-tangent"]
        rb, rm, rs = bt / ba, mt / ma, (bt / st) / (ba / sa)
        worst = max(worst, rb, rm)
        print(f"| {name} | {law} | tangent / angle | | {rb:.3f} | {rm:.3f} | | | {rs:.3f} |")
    print(f"target: linear-tangent within 10 % of linear-angle per run: "
          f"{'MET' if worst <= 1.10 else 'NOT MET'} (worst ratio {worst:.3f}; provisional on a shared machine)")


if __name__ == "__main__":
    main()
