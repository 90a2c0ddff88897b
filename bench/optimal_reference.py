"""The optimal reference trajectory beside IGM (thesis Section 4.1.3, Table 4.5): figures for the README.

Usage: python bench/optimal_reference.py [SCENARIO.toml ...] [--grid]

For each scenario (default: the thesis comparison case) prints IGM's and the
optimum's time of flight, propellant, total impulse and insertion errors, the
solve times, and the re-flight of the optimal steering with the simulator's
integrator (same step, and 4x finer).  The optimum is solved twice: with the
insertion point free (the five conditions IGM targets) and with it fixed at
IGM's insertion point (the thesis's "same end conditions").  ``--grid`` adds a
grid study (intervals, RK4 step) of the propellant.
"""
import argparse
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from core.reference.optimal import replay_optimal  # noqa: E402
from core.flight import simulate_one  # noqa: E402
from mc.studies.optimal_reference import solve_optimal_reference  # noqa: E402
from mc.inputs.scenario import load_scenario  # noqa: E402

EPS = ("eps_rl", "eps_rm", "eps_vk", "eps_vl", "eps_vm")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scenarios", nargs="*", default=[str(ROOT / "campaigns" / "thesis-comparison.toml")])
    ap.add_argument("--grid", action="store_true", help="also a grid study of the propellant")
    args = ap.parse_args()
    for path in args.scenarios:
        sc = load_scenario(path)
        rec = sc.records(1)
        rec["rec_every"] = 1
        simulate_one(rec)  # compile / load the kernels before timing
        t0 = time.perf_counter()
        warm = simulate_one(rec, trajectory=True)
        t_igm = time.perf_counter() - t0
        out = warm[0][0]
        print(f"\n## {sc.name}\n")
        print("| method | time of flight (s) | propellant (kg) | impulse (MN s) | eps_rl (m) | eps_rm (m) "
              "| eps_vk (m/s) | eps_vl (m/s) | eps_vm (m/s) | range angle (deg) | wall time (s) |")
        print("|---|---|---|---|---|---|---|---|---|---|---|")
        e = " | ".join(f"{out[k]:+.2e}" for k in EPS)
        print(f"| IGM ({sc.data['guidance']['law']}, step {rec['dt'][0]:g} s) | {out['time_of_flight']:.3f} "
              f"| {out['propellant_used']:.2f} | {out['total_impulse'] / 1e6:.4f} | {e} "
              f"| {math.degrees(math.atan2(out['rx'], out['ry'])):.3f} | {t_igm:.3f} |")
        sols = {}
        for ins, label in (("orbit", "optimal, insertion point free"), ("igm", "optimal, IGM's insertion point")):
            res = solve_optimal_reference(sc, insertion=ins, warm=warm)
            sols[ins] = res
            e = " | ".join(f"{res.residuals[k]:+.2e}" for k in EPS)
            print(f"| {label} | {res.time_of_flight:.3f} | {res.propellant_used:.2f} "
                  f"| {res.total_impulse / 1e6:.4f} | {e} | {math.degrees(res.final_range_angle):.3f} "
                  f"| {res.build_time:.2f} + {res.solve_time:.2f} |")
        print("\n(wall time of an optimum: building the NLP + Ipopt)\n")
        print("| optimum | converged | Ipopt iterations | intervals | RK4 step (s) | IGM - optimum (kg) "
              "| re-flight, same step: dr (m), dv (m/s) | re-flight, step / 4: dr (m), dv (m/s) |")
        print("|---|---|---|---|---|---|---|---|")
        for ins, res in sols.items():
            fine = replay_optimal(rec[0], res, refine=4)
            print(f"| {ins} | {res.converged} ({res.status}) | {res.iterations} | {res.n_intervals} "
                  f"| {res.step:.3f} | {out['propellant_used'] - res.propellant_used:.2f} "
                  f"| {res.replay.position_diff:.1e}, {res.replay.velocity_diff:.1e} "
                  f"| {fine.position_diff:.1e}, {fine.velocity_diff:.1e} |")
        if args.grid:
            print("\n| intervals | RK4 step (s) | propellant, point free (kg) | propellant, IGM's point (kg) "
                  "| Ipopt time (s) |")
            print("|---|---|---|---|---|")
            for n, h in ((42, 0.5), (105, 0.2), (210, 0.1), (420, 0.05)):
                a = solve_optimal_reference(sc, n_intervals=n, step=h, warm=warm)
                b = solve_optimal_reference(sc, n_intervals=n, step=h, insertion="igm", warm=warm)
                print(f"| {n} | {h} | {a.propellant_used:.5f} | {b.propellant_used:.5f} "
                      f"| {a.solve_time:.2f}, {b.solve_time:.2f} |")


if __name__ == "__main__":
    main()
