"""The Delta III ascent optimum (Betts 2010, Ex. 6.15) by core.reference.ascent: figures for the docs.

Usage: python bench/delta_iii_optimum.py [--n N] [--step S] [--grid] [--yapss]

Prints the phase-boundary masses against the benchmark's (they follow from the data), the optimum
on the default grid (60 intervals, RK4 steps of at most 4 s) against the published one (SOCS
7529.712412 kg, 924.139 s), its terminal residuals, the elements it reaches and the independent
replay (scipy DOP853 on the numpy equations), and the rocket-equation check of the transcription's
integrator.  ``--grid`` adds a grid study (intervals, RK4 step), ``--yapss`` solves yapss's own
Delta III example (``pip install yapss``; not a dependency of the project) and prints the two side
by side.
"""
import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from core.reference.ascent import (DELTA_III_PUBLISHED, Environment, Phase, Start, boundary_masses,  # noqa: E402
                                   delta_iii_problem, fly_intervals, solve_ascent)

#: the benchmark's phase table (notes, section 1): mass at each phase's start (after its drop) and end, kg
NOTES_MASSES = [(301_454.0, 171_863.885), (158_183.885, 79_623.770), (72_783.770, 32_294.000), (23_464.000, None)]
ANGLES = ("i", "raan", "argp")


def phase_table(prob):
    print("## Phase-boundary masses (kg; they follow from the data)\n")
    print("| phase | duration (s) | thrust (N) | mass flow (kg/s) | start | end | notes start -> end | to 3 decimals |")
    print("|---|---|---|---|---|---|---|---|")
    bm = boundary_masses(prob["phases"], prob["start"].mass_kg)
    for k, (p, (ms, me)) in enumerate(zip(prob["phases"], NOTES_MASSES)):
        dur = f"<= {p.max_duration:.1f} (free)" if p.free else f"{p.duration_s:.1f}"
        end = "free" if me is None else f"{me:.3f}"
        same = round(bm[k, 1], 3) == ms and (me is None or round(bm[k, 2], 3) == me)
        shown_end = f"{bm[k, 2]:.3f} (at 700 s)" if p.free else f"{bm[k, 2]:.3f}"
        print(f"| {k + 1} {p.name} | {dur} | {p.thrust_n:.0f} | {p.mass_flow_kg_s:.6f} | {bm[k, 1]:.3f} "
              f"| {shown_end} | {ms:.3f} -> {end} | {'equal' if same else 'DIFFERENT'} |")
    print()


def show(res, label):
    pub = DELTA_III_PUBLISHED
    print(f"## {label}\n")
    print(f"- converged: {res.converged} ({res.status}), {res.iterations} Ipopt iterations "
          f"({', '.join(res.passes)}); build {res.build_time:.2f} s, Ipopt {res.solve_time:.2f} s, "
          f"replay {res.replay_time:.2f} s")
    print(f"- final mass {res.final_mass:.4f} kg (published {pub['final_mass']:.6f}: "
          f"{res.final_mass - pub['final_mass']:+.4f} kg); t_f {res.time_of_flight:.4f} s "
          f"({res.time_of_flight - pub['time_of_flight']:+.4f} s)")
    print(f"- stage 2 burns {res.last_duration:.4f} s of 700 and leaves {res.residual_propellant:.4f} kg")
    print(f"- grid: {res.n_intervals} intervals, RK4 steps of at most {res.step:.3f} s; lowest altitude above "
          f"the floor over the RK4 step ends (after lift-off) {res.floor_margin:.1f} m")
    print("- terminal residuals: " + ", ".join(f"{k} {v:+.2e}" for k, v in res.residuals.items())
          + " (m^2/s, -)")
    el = res.elements
    alt = np.linalg.norm(res.position[-1]) - res.problem["environment"].re
    print(f"- NLP's final state: a {el['a']:.3f} m, e {el['e']:.8f}, i {math.degrees(el['i']):.8f}, "
          f"RAAN {math.degrees(el['raan']):.8f}, argp {math.degrees(el['argp']):.8f} deg; insertion true anomaly "
          f"{math.degrees(el['nu']):.3f} deg, altitude {alt / 1e3:.2f} km")
    rp = res.replay
    if rp is not None:
        ee = rp.element_errors
        print(f"- replay ({rp.method}, rtol {rp.rtol:g}, {rp.nfev} evaluations): final state "
              f"{rp.position_diff:.4f} m, {rp.velocity_diff:.2e} m/s, {rp.mass_diff:+.1e} kg from the NLP's; "
              f"elements off by a {ee['a']:+.3f} m, e {ee['e']:+.2e}, "
              + ", ".join(f"{k} {math.degrees(ee[k]):+.1e} deg" for k in ANGLES)
              + f"; lowest altitude {rp.min_altitude:.2f} m")
    print()


def grid_study(prob):
    print("## Grid study\n")
    print("| intervals | RK4 step (s) | final mass (kg) | t_f (s) | stage-2 residual (kg) | iterations | wall (s) "
          "| replay |r| diff (m) | replay a error (m) |")
    print("|---|---|---|---|---|---|---|---|---|")
    rows = []
    for n, s in ((30, 4.0), (60, 4.0), (60, 2.0), (120, 4.0), (120, 2.0), (240, 2.0)):
        t0 = time.perf_counter()
        r = solve_ascent(**prob, n_intervals=n, step=s)
        wall = time.perf_counter() - t0
        rows.append((n, s, r))
        print(f"| {n} | {s:g} | {r.final_mass:.5f} | {r.time_of_flight:.5f} | {r.residual_propellant:.4f} "
              f"| {r.iterations} | {wall:.1f} | {r.replay.position_diff:.4f} | {r.replay.element_errors['a']:+.3f} |")
    m = {(n, s): r.final_mass for n, s, r in rows}
    if (120, 2.0) in m and (240, 2.0) in m:
        d1, d2 = m[(60, 2.0)] - m[(120, 2.0)], m[(120, 2.0)] - m[(240, 2.0)]
        order = math.log2(abs(d1 / d2)) if d2 != 0 else math.nan
        rich = m[(240, 2.0)] + (m[(240, 2.0)] - m[(120, 2.0)]) / (2.0 ** order - 1.0)
        print(f"\nobserved order in the intervals {order:.2f}; extrapolated final mass {rich:.5f} kg\n")
    return rows


def yapss_side_by_side(res):
    try:
        import matplotlib

        matplotlib.use("Agg")
        from yapss.examples import delta_iii_ascent as y
    except ImportError:
        print("## yapss\n\nyapss is not installed (pip install yapss; not a dependency of the project)\n")
        return
    import yapss

    ocp = y.setup()
    ocp.ipopt_options.print_level = 0
    t0 = time.perf_counter()
    sol = ocp.solve()
    wall = time.perf_counter() - t0
    x = sol.phase[3].state
    tf = float(sol.phase[3].time[-1])
    pub = DELTA_III_PUBLISHED
    print(f"## Side by side with yapss {yapss.__version__} (its example, LGL, 4 phases x 5 segments x 5 points)\n")
    print("| solver | final mass (kg) | t_f (s) | stage-2 burn (s) | stage-2 residual (kg) | wall (s) |")
    print("|---|---|---|---|---|---|")
    print(f"| SOCS (Betts 2010, published) | {pub['final_mass']:.6f} | {pub['time_of_flight']:.3f} | 663.139 | - | - |")
    print(f"| yapss | {float(sol.objective):.6f} | {tf:.6f} | {tf - 261.0:.6f} | {float(x[6, -1]) - 6644.0:.6f} "
          f"| {wall:.1f} |")
    print(f"| core.reference.ascent ({res.n_intervals} intervals, {res.step:.2f} s) | {res.final_mass:.6f} "
          f"| {res.time_of_flight:.6f} | {res.last_duration:.6f} | {res.residual_propellant:.6f} "
          f"| {res.build_time + res.solve_time:.1f} |")
    print()


def rocket_equation():
    """Stage 2 alone, no gravity, no air, a fixed direction: dv = vex ln(m0/m1) (notes, section 5, check 2)."""
    prob = delta_iii_problem()
    s2 = prob["phases"][-1]
    env = Environment(mu=0.0, re=6_378_145.0)
    start = Start((7.0e6, 0.0, 0.0), (0.0, 0.0, 0.0), 23_464.0, None)
    vex = s2.thrust_n / s2.mass_flow_kg_s
    print("## Rocket equation (stage 2 alone, mu = 0, vacuum; the NLP's RK4 at 1 s)\n")
    for D in (700.0, (23_464.0 - 7529.71) / s2.mass_flow_kg_s):
        ph = [Phase(duration_s=D, thrust_n=s2.thrust_n, mass_flow_kg_s=s2.mass_flow_kg_s)]
        fin = fly_intervals(ph, env, start, [np.array([0.0, 1.0, 0.0])], n_intervals=[int(D // 10) + 1], step=1.0)
        m1 = 23_464.0 - s2.mass_flow_kg_s * D
        dv = vex * math.log(23_464.0 / m1)
        print(f"- {D:.2f} s to {m1:.2f} kg: dv {np.linalg.norm(fin[3:6]):.6f} m/s, vex ln(m0/m1) {dv:.6f} m/s "
              f"(relative {np.linalg.norm(fin[3:6]) / dv - 1.0:+.1e}); vex {vex:.4f} m/s")
    print()


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=60, help="shooting intervals (default 60)")
    ap.add_argument("--step", type=float, default=4.0, help="longest RK4 step, s (default 4)")
    ap.add_argument("--grid", action="store_true", help="also a grid study")
    ap.add_argument("--yapss", action="store_true", help="also yapss's Delta III example, side by side")
    args = ap.parse_args()
    prob = delta_iii_problem()
    phase_table(prob)
    t0 = time.perf_counter()
    res = solve_ascent(**prob, n_intervals=args.n, step=args.step)
    print(f"(solve_ascent, all in: {time.perf_counter() - t0:.1f} s)\n")
    show(res, f"The optimum ({args.n} intervals, RK4 step <= {args.step:g} s)")
    rocket_equation()
    if args.grid:
        grid_study(prob)
    if args.yapss:
        best = res
        if args.grid:
            best = solve_ascent(**prob, n_intervals=240, step=2.0)
        yapss_side_by_side(best)


if __name__ == "__main__":
    main()
