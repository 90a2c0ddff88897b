"""Step-size convergence study of the flight core.

For each thesis scenario, flies the nominal with RK4 steps from 0.01 s to 1 s and compares
the insertion state (position, velocity at cut-off), the cut-off time and the insertion
errors with a dt = 0.005 s reference, and with the solve_ivp baseline (bench/scipy_baseline.py,
DOP853 at rtol 2.5e-14, atol 1e-12, on the kernel's atmosphere table) as an independent reference.

Usage::

    PYTHONPATH=. python bench/convergence.py [--no-scipy]
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

CASES = ("thesis-comparison", "thesis-scenario-1", "thesis-scenario-2", "thesis-mc-nominal")
STEPS = (0.01, 0.02, 0.05, 0.1, 0.2, 0.25, 0.5, 1.0)
DT_REF = 0.005


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--no-scipy", action="store_true")
    a = ap.parse_args()

    from core.params import STATUS
    from core.flight import simulate_batch
    from mc.inputs.scenario import load_scenario

    for name in CASES:
        sc = load_scenario(ROOT / "campaigns" / f"{name}.toml")
        base = sc.records(1)
        dts = (DT_REF,) + STEPS
        recs = np.concatenate([base.copy() for _ in dts])
        recs["dt"] = dts
        out = simulate_batch(recs)
        ref = out[0]
        r_ref = np.array([ref["rx"], ref["ry"], ref["rz"]])
        v_ref = np.array([ref["vx"], ref["vy"], ref["vz"]])
        sp = None
        if not a.no_scipy:
            from bench.scipy_baseline import simulate_scipy

            sp = simulate_scipy(base, rtol=2.5e-14, atol=1e-12, atmosphere="table")
        print(f"\n{name}  (default step {base['dt'][0]} s; reference dt = {DT_REF} s: tof {ref['time_of_flight']:.6f} s)")
        hdr = (f"{'dt s':>6} {'status':>7} {'steps':>6} {'|dr| mm':>9} {'|dv| mm/s':>10} {'dtof ms':>8} "
               f"{'eps_rl m':>9} {'eps_rm m':>9} {'eps_vk m/s':>11} {'eps_vl m/s':>11} {'eps_vm m/s':>11}")
        if sp is not None:
            hdr += f" {'|dr| scipy mm':>14} {'|dv| scipy mm/s':>16}"
        print(hdr)
        for dt, o in zip(dts, out):
            r = np.array([o["rx"], o["ry"], o["rz"]])
            v = np.array([o["vx"], o["vy"], o["vz"]])
            line = (f"{dt:6.3f} {STATUS[int(o['status'])][:7]:>7} {int(o['n_steps']):6d} "
                    f"{np.linalg.norm(r - r_ref) * 1e3:9.3f} {np.linalg.norm(v - v_ref) * 1e3:10.4f} "
                    f"{(o['time_of_flight'] - ref['time_of_flight']) * 1e3:8.4f} "
                    f"{o['eps_rl']:+9.4f} {o['eps_rm']:+9.4f} {o['eps_vk']:+11.6f} {o['eps_vl']:+11.6f} "
                    f"{o['eps_vm']:+11.6f}")
            if sp is not None:
                line += (f" {np.linalg.norm(r - sp['r']) * 1e3:14.3f}"
                         f" {np.linalg.norm(v - sp['v']) * 1e3:16.4f}")
            print(line)
        if sp is not None:
            print(f"{'scipy':>6} {sp['status'][:7]:>7} {'':6} {np.linalg.norm(sp['r'] - r_ref) * 1e3:9.3f} "
                  f"{np.linalg.norm(sp['v'] - v_ref) * 1e3:10.4f} "
                  f"{(sp['time_of_flight'] - ref['time_of_flight']) * 1e3:8.4f} "
                  f"{sp['eps_rl']:+9.4f} {sp['eps_rm']:+9.4f} {sp['eps_vk']:+11.6f} {sp['eps_vl']:+11.6f} "
                  f"{sp['eps_vm']:+11.6f}   (DOP853 rtol 2.5e-14 atol 1e-12)")


if __name__ == "__main__":
    main()
