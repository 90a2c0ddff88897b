"""The nominal cases with both IGM steering forms, beside the thesis and the independent figures.

Prints two Markdown tables (docs/steering.md):

1. the thesis's nominal cases (Table 4.1 case, scenarios 1 and 2, the MC nominal) flown by
   ``igm-thesis`` and ``igm-flight`` with ``steering = linear-angle`` and ``linear-tangent``, beside
   the thesis's figures and those of an independent scipy implementation written from the thesis
   (shared/notes/steering-laws.md); with ``--optimum`` also the free optimum (core.optimal);
2. the targets above the angle form's reach from the Table 4.1 release (350, 380 km with the 5 s
   drop; 400 km with and without it), with ``--optimum`` the optimum's verdict on each (within the
   vehicle's propellant or not, and by how much).

Usage::

    python bench/steering_cases.py [--optimum] [--intervals 105]
"""
from __future__ import annotations

import argparse
import copy
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from core.params import CUTOFFS, LAWS, STATUS, STEERINGS  # noqa: E402
from core.flight import simulate_batch  # noqa: E402
from mc.inputs.scenario import Scenario, load_scenario  # noqa: E402

# thesis (tof, kg) and the independent code's (tof s, kg) for the angle and the tangent form
CASES = {
    "thesis-comparison": ("~212 s / 6206.4 kg (Tables 4.2, 4.5)", (210.326, 6159.8), (208.782, 6113.5)),
    "thesis-scenario-1": ("- (Table 4.7: errors only)", (206.356, 6040.7), (206.013, 6030.4)),
    "thesis-scenario-2": ("- (Table 4.8: errors only)", (205.589, 6017.7), (204.625, 5988.7)),
    "thesis-mc-nominal": ("200-203 s (Table 4.9, MC range)", (205.448, 6013.5), None),
}
REACH = [(350.0, 5.0, (214.003, 6270.1)), (380.0, 5.0, (215.712, 6321.4)), (400.0, 5.0, "needs 6353.8 kg"),
         (400.0, 0.0, (216.18, 6335.5))]


def fly(sc, law, steering):
    R = sc.records(1)
    R["law"] = LAWS[law]
    R["steering"] = STEERINGS[steering]
    if law == "igm-flight":  # as thesis-mc-nominal-flight.toml flies it
        R["cut_mode"] = CUTOFFS["predicted"]
        R["upd"] = 2.0
        R["hold"] = 1.0
    return simulate_batch(R)[0]


def cell(o):
    if int(o["status"]) != 0:
        return STATUS[int(o["status"])]
    return f"{o['time_of_flight']:.3f} s / {o['propellant_used']:.1f} kg"


def ind(x):
    return "-" if x is None else (x if isinstance(x, str) else f"{x[0]:.3f} s / {x[1]:.1f} kg")


def optimum(sc, n):
    from mc.studies.optimal_reference import solve_optimal_reference

    res = solve_optimal_reference(sc, n_intervals=n)
    txt = f"{res.time_of_flight:.3f} s / {res.propellant_used:.1f} kg" if res.converged else "not converged"
    return txt, res


def with_target(sc, alt_km, drop):
    d = copy.deepcopy(sc.data)
    d["target"]["altitude_m"] = alt_km * 1e3
    d["release"]["drop_s"] = drop
    return Scenario(d, sc.file, sc.text)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--optimum", action="store_true", help="also solve the free optimum (CasADi; minutes)")
    ap.add_argument("--intervals", type=int, default=105)
    a = ap.parse_args()
    print("| case | thesis | independent, angle | igm-thesis angle | igm-flight angle | independent, tangent "
          "| igm-thesis tangent | igm-flight tangent |" + (" free optimum |" if a.optimum else ""))
    print("|---|---|---|---|---|---|---|---|" + ("---|" if a.optimum else ""))
    for name, (thesis, ia, it) in CASES.items():
        sc = load_scenario(ROOT / "campaigns" / f"{name}.toml")
        cells = [cell(fly(sc, law, form)) for form in ("linear-angle", "linear-tangent")
                 for law in ("igm-thesis", "igm-flight")]
        row = f"| {name} | {thesis} | {ind(ia)} | {cells[0]} | {cells[1]} | {ind(it)} | {cells[2]} | {cells[3]} |"
        if a.optimum:
            row += f" {optimum(sc, a.intervals)[0]} |"
        print(row, flush=True)
    print()
    print("| target (Table 4.1 release) | igm-thesis angle | igm-flight angle | independent, tangent "
          "| igm-thesis tangent | igm-flight tangent |" + (" free optimum | verdict |" if a.optimum else ""))
    print("|---|---|---|---|---|---|" + ("---|---|" if a.optimum else ""))
    base = load_scenario(ROOT / "campaigns" / "thesis-comparison.toml")
    for alt, drop, it in REACH:
        sc = with_target(base, alt, drop)
        cells = [cell(fly(sc, law, form)) for form in ("linear-angle", "linear-tangent")
                 for law in ("igm-thesis", "igm-flight")]
        row = (f"| {alt:.0f} km, drop {drop:g} s | {cells[0]} | {cells[1]} | {ind(it)} | {cells[2]} "
               f"| {cells[3]} |")
        if a.optimum:
            txt, res = optimum(sc, a.intervals)
            row += f" {txt} | {res.verdict()} |"
        print(row, flush=True)


if __name__ == "__main__":
    main()
