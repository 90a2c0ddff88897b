"""PEG (core/peg.py) on the thesis's cases, above the IGM's reach, and its predictor: the tables of docs/peg.md.

Prints three Markdown tables:

1. the thesis's nominal cases (Table 4.1 case, scenarios 1 and 2, the MC nominal) flown by PEG
   (both uses of the free downrange) beside the IGM's two steering forms and the free optimum
   (``--optimum``: solved here by core.optimal; else the figures of docs/steering.md);
2. the targets above the IGM angle form's reach from the Table 4.1 release (350-450 km, with and
   without the 5 s drop), with the optimum's propellant where docs/steering.md gives it;
3. the predictor: PEG's predicted cut-off state against DOP853 flying its own steering law over
   its own time to go (vacuum Table 4.1 case), at several times of the flight.

Usage::

    python bench/peg_cases.py [--optimum] [--intervals 105]
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
for p in (ROOT, ROOT / "tests"):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))

from core.params import LAWS, PEG_DOWNRANGES, STATUS, STEERINGS  # noqa: E402
from core.flight import simulate_batch, simulate_one  # noqa: E402
from mc.inputs.scenario import load_scenario  # noqa: E402

CASES = ["thesis-comparison", "thesis-scenario-1", "thesis-scenario-2", "thesis-mc-nominal"]
#: the free optimum (core.optimal, 105 intervals; docs/steering.md), s / kg
OPT = {"thesis-comparison": (207.86, 6085.7), "thesis-scenario-1": (205.19, 6005.7),
       "thesis-scenario-2": (203.92, 5967.7), "thesis-mc-nominal": (204.50, 5984.9)}
REACH = [(350, 5.0, 6236.9), (380, 5.0, 6287.7), (400, 5.0, 6319.0), (400, 0.0, 6304.0), (420, 0.0, None),
         (450, 0.0, "37.5 kg beyond the load"), (450, 5.0, None)]


def rec_of(name, law, **fields):
    R = load_scenario(ROOT / "campaigns" / f"{name}.toml").records(1)
    R["law"] = LAWS[law]
    for k, v in fields.items():
        R[k] = v
    return R


def cell(o):
    if STATUS[int(o["status"])] != "ok":
        return STATUS[int(o["status"])]
    ev = math.sqrt(o["eps_vk"] ** 2 + o["eps_vl"] ** 2 + o["eps_vm"] ** 2)
    return f"{o['time_of_flight']:.2f} s / {o['propellant_used']:.1f} kg ({o['eps_rl']:+.3f} m, {ev:.0e} m/s)"


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--optimum", action="store_true", help="solve the free optimum here (core.optimal)")
    ap.add_argument("--intervals", type=int, default=105)
    a = ap.parse_args(argv)

    print("Nominal cases: time of flight / propellant (eps_rl, |eps_v|)\n")
    print("| case | IGM linear-angle | IGM linear-tangent | PEG (shuttle downrange) | PEG (default) | free optimum |"
          " PEG - optimum |")
    print("|---|---|---|---|---|---|---|")
    for name in CASES:
        rows = [rec_of(name, "igm-thesis"), rec_of(name, "igm-thesis", steering=STEERINGS["linear-tangent"]),
                rec_of(name, "peg", peg_downrange=PEG_DOWNRANGES["shuttle"]), rec_of(name, "peg")]
        outs = simulate_batch(np.concatenate(rows))
        if a.optimum:
            from core.reference.optimal import solve_optimal

            res = solve_optimal(rows[0][0], n_intervals=a.intervals)
            opt = (res.time_of_flight, res.propellant_used) if res.converged else (math.nan, math.nan)
        else:
            opt = OPT[name]
        d = outs[3]["propellant_used"] - opt[1]
        print(f"| {name} | " + " | ".join(cell(o) for o in outs)
              + f" | {opt[0]:.2f} s / {opt[1]:.1f} kg | {d:+.1f} kg ({100 * d / opt[1]:+.2f} %) |")

    print("\nAbove the IGM angle form's reach (Table 4.1 release): PEG, and the free optimum (docs/steering.md)\n")
    print("| target | PEG | margin (kg) | free optimum (kg) |")
    print("|---|---|---|---|")
    for alt, drop, opt in REACH:
        R = rec_of("thesis-comparison", "peg")
        R["tgt_r"] = R["re"] + alt * 1e3
        R["tgt_v"] = np.sqrt(R["mu"] / R["tgt_r"])
        R["drop"] = drop
        o = simulate_batch(R)[0]
        ot = "-" if opt is None else (opt if isinstance(opt, str) else f"{opt:.1f}")
        print(f"| {alt} km, drop {drop:g} s | {cell(o)} | {o['propellant_margin']:.1f} | {ot} |")

    print("\nPredictor: PEG's predicted cut-off state against DOP853 on its own steering (vacuum, Table 4.1 case)\n")
    from test_peg import _fly_open_loop, _solve_at

    from core.guidance import peg
    from core.models.frames import from_klm

    R = rec_of("thesis-comparison", "peg", atmo_on=0, rec_every=1)
    out, traj = simulate_one(R, trajectory=True)
    rec = R[0]
    print("| solution at (s from ignition) | time to go (s) | iterations (cold start) | position miss (m) |"
          " velocity miss (m/s) |")
    print("|---|---|---|---|---|")
    for ts in (0.0, 50.0, 100.0, 150.0, 170.0, 190.0, 200.0):
        i = int(np.argmin(np.abs(traj[:, 0] - ts)))
        t0, r, v = traj[i, 0], traj[i, 1:4], traj[i, 4:7]
        ok, it, law = _solve_at(rec, t0, r, v)
        y = _fly_open_loop(rec, t0, r, v, law)
        vd = np.array(from_klm(law[peg.PL_GAM], rec["tgt_v"] * math.cos(rec["tgt_fpa"]),
                               rec["tgt_v"] * math.sin(rec["tgt_fpa"]), 0.0))
        dr = np.linalg.norm(y[:3] - law[peg.PL_RD:peg.PL_RD + 3])
        dv = np.linalg.norm(y[3:] - vd)
        print(f"| {t0:.1f} | {law[peg.PL_TGO]:.2f} | {it} | {dr:.3g} | {dv:.3g} |")


if __name__ == "__main__":
    main()
