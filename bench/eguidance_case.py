"""E guidance on the thesis's Table 4.1 case, beside IGM and the thesis's Tables 4.3-4.5.

Usage: python bench/eguidance_case.py [--campaign-runs N]

Prints, for campaigns/thesis-comparison.toml (IGM) and campaigns/thesis-comparison-e-guidance.toml:

* the Nelder-Mead designs of a0..a2 (eq 3.17) from the thesis's Table 4.3, unconstrained (the
  thesis's search) and within the stage loads, with their cost, time and flight;
* the flights: time of flight, propellant, total impulse, int |a_T| dt, the commanded thrust range,
  the errors in xyz (Table 4.4) and in klm, beside IGM's and the thesis's numbers;
* the Table 4.3 coefficients flown as printed (y1 in tf - t), and read with t from ignition;
* optionally (``--campaign-runs N``) the thesis's Table 4.10 dispersions flown with E guidance.
"""
import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from core.flight import simulate_batch  # noqa: E402
from mc.studies.eguidance_design import design_e_guidance, e_guidance_scenario, fly  # noqa: E402
from mc.inputs.scenario import load_scenario  # noqa: E402
from mc.dataset import outputs_dict  # noqa: E402

TABLE_4_3 = (352.56, -4.02, 0.117)
XYZ = ("eps_rx", "eps_ry", "eps_rz", "eps_vx", "eps_vy", "eps_vz")


def row(label, o):
    def f(k, fmt):
        v = o.get(k)
        return "-" if v is None else format(v, fmt)

    xyz = " | ".join(f(k, "+.2e") for k in XYZ)
    return (f"| {label} | {o['status']} | {f('time_of_flight', '.2f')} | {f('propellant_used', '.1f')} "
            f"| {o['total_impulse'] / 1e6:.3f} | {f('thrust_dv', '.0f')} | {f('thrust_cmd_min', '.0f')} "
            f"- {f('thrust_cmd_max', '.0f')} ({f('throttle_cmd_min', '.2f')} - {f('throttle_cmd_max', '.2f')}) "
            f"| {f('time_out_of_range', '.1f')} | {xyz} |")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--campaign-runs", type=int, default=0, help="also fly the Table 4.10 dispersions")
    a = ap.parse_args()
    igm_sc = load_scenario(ROOT / "campaigns" / "thesis-comparison.toml")
    eg_sc = load_scenario(ROOT / "campaigns" / "thesis-comparison-e-guidance.toml")
    simulate_batch(eg_sc.records(1))  # compile / load the kernels before timing

    print("Nelder-Mead designs from the thesis's Table 4.3 (352.56, -4.02, 0.117), tf and insertion point from IGM:")
    print("| constrain | a0, a1, a2 | a1/a0 (1/s), a2/a0 (1/s^2) | cost start -> end (m/s) | converged "
          "| iterations / flights | time (s) | flight with the real loads |")
    print("|---|---|---|---|---|---|---|---|")
    designs = {}
    for c in ("none", "loads"):
        t0 = time.perf_counter()
        d = design_e_guidance(igm_sc, start=TABLE_4_3, constrain=c)
        dt = time.perf_counter() - t0
        designs[c] = d
        co = d.coefficients
        print(f"| {c} | {co[0]:.2f}, {co[1]:.4f}, {co[2]:.6f} | {co[1] / co[0]:+.5f}, {co[2] / co[0]:+.3e} "
              f"| {d.cost_start:.1f} -> {d.cost:.1f} | {d.converged} | {d.iterations} / {d.evaluations} "
              f"| {dt:.2f} | {d.outputs['status']}, {d.outputs['propellant_used']:.1f} kg |")
    print(f"  thesis Table 4.3: a1/a0 {TABLE_4_3[1] / TABLE_4_3[0]:+.5f}, a2/a0 {TABLE_4_3[2] / TABLE_4_3[0]:+.3e}")
    print()
    print("| method | status | time of flight (s) | propellant (kg) | total impulse (MN s) | int abs(a_T) dt (m/s) "
          "| commanded thrust (N) (throttle) | outside [0, 1] x rated (s) | eps_rx | eps_ry | eps_rz (m) "
          "| eps_vx | eps_vy | eps_vz (m/s) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    print("| thesis IGM (Tables 4.2, 4.5) | ok | ~212 | 6206.4 | 24.354 | - | - | - | - | - | - | - | - | - |")
    print("| thesis E guidance (Tables 4.4, 4.5) | ok | ~212 | 5975.6 | 23.448 | - | - | - "
          "| +2.35 | -2.62 | 0.0 | +0.02 | -0.41 | 0.00 |")
    o_igm = outputs_dict(simulate_batch(igm_sc.records(1))[0])
    print(row("this code, IGM (thesis-comparison)", o_igm))
    t0 = time.perf_counter()
    o_eg = outputs_dict(simulate_batch(eg_sc.records(1))[0])
    dt = time.perf_counter() - t0
    print(row("this code, E guidance (thesis-comparison-e-guidance)", o_eg))
    unc = e_guidance_scenario(eg_sc, design=designs["none"])
    rec = unc.records(1)
    rec["st_prop"] = np.inf
    print(row("E guidance, unconstrained design, loads unlimited", outputs_dict(simulate_batch(rec)[0])))
    o43, _ = fly(eg_sc, TABLE_4_3)
    print(row("E guidance, Table 4.3 as printed", outputs_dict(o43)))
    rec = e_guidance_scenario(eg_sc, coefficients=TABLE_4_3).records(1)
    rec["st_prop"] = np.inf
    print(row("E guidance, Table 4.3, loads unlimited", outputs_dict(simulate_batch(rec)[0])))
    # Table 4.3 read with the time from ignition t in place of tf - t: y1 = a0 + a1 t + a2 t^2
    tf = float(rec["eg_tf"][0])
    a0, a1, a2 = TABLE_4_3
    c_t = (a0 + a1 * tf + a2 * tf * tf, -a1 - 2.0 * a2 * tf, a2)
    o_t, _ = fly(eg_sc, c_t)
    print(row("E guidance, Table 4.3 read with t from ignition", outputs_dict(o_t)))
    print()
    print(f"E guidance minus IGM: propellant {o_eg['propellant_used'] - o_igm['propellant_used']:+.1f} kg "
          f"({(o_eg['propellant_used'] / o_igm['propellant_used'] - 1) * 100:+.2f} %; thesis "
          f"{(5975.6 / 6206.4 - 1) * 100:+.2f} %), impulse {(o_eg['total_impulse'] - o_igm['total_impulse']) / 1e6:+.3f} MN s, "
          f"max q {o_eg['max_q'] / 1e3:.1f} kPa (IGM {o_igm['max_q'] / 1e3:.1f}), "
          f"klm errors eps_rl {o_eg['eps_rl']:+.1e} m, eps_vk {o_eg['eps_vk']:+.1e} m/s; "
          f"one E-guidance flight {dt * 1e3:.2f} ms (first call after load, {int(o_eg['n_updates'])} solutions, "
          f"{int(o_eg['n_steps'])} steps)")
    R = np.repeat(eg_sc.records(1), 500)
    best = min(_timed(R) for _ in range(5))
    print(f"E-guidance kernel: {best / 500 * 1e3:.3f} ms per run (best of 5 x 500 runs)")
    if a.campaign_runs:
        _campaign(a.campaign_runs)


def _timed(R):
    t0 = time.perf_counter()
    simulate_batch(R)
    return time.perf_counter() - t0


def _campaign(n):
    import mc

    src = (ROOT / "campaigns" / "thesis-monte-carlo.toml").read_text()
    src = src.replace('scenario = "thesis-mc-nominal.toml"', f'scenario = "{ROOT / "campaigns" / "thesis-mc-nominal.toml"}"')
    src += ('\n[overrides]\n"guidance.law" = "e-guidance"\n'
            '"guidance.e_guidance.coefficients" = [352.56, -5.453594056158754, 0.02479167421763324]\n')
    with tempfile.TemporaryDirectory() as d:
        f = Path(d) / "eg-mc.toml"
        f.write_text(src)
        mc.run_campaign(f, Path(d) / "out", runs=n, jobs=1)
        df = mc.load_dataset(Path(d) / "out")
    print(f"\nTable 4.10 dispersions (thesis-monte-carlo.toml, seed 20240501, {n} runs) flown with E guidance "
          f"(the thesis-comparison-e-guidance coefficients, tf and insertion point from IGM on thesis-mc-nominal):")
    print(df["status"].value_counts().to_string())
    ok = df[df["status"] == "ok"]
    if len(ok):
        for k in ("eps_rx", "eps_ry", "eps_vx", "eps_vy", "propellant_used", "throttle_cmd_max"):
            print(f"  {k}: min {ok[k].min():+.3g}  median {ok[k].median():+.3g}  max {ok[k].max():+.3g}")
    isp = df["vehicle.stage[1].isp_s"]
    for lo, hi in ((380, 400), (400, 430)):
        sel = df[(isp >= lo) & (isp < hi)]
        print(f"  true Isp {lo}-{hi} s: {len(sel)} runs, {int((sel['status'] != 'ok').sum())} failed")


if __name__ == "__main__":
    main()
