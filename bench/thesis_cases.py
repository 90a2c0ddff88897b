"""Fly the thesis's nominal cases and print them beside the thesis's Tables 4.2, 4.5, 4.7, 4.8.

Usage: python bench/thesis_cases.py [--flight]

``--flight`` adds the same cases flown with the flight-style IGM (issue 5).
"""
import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from core.params import CUT_PREDICTED, LAW_IGM_FLIGHT, STATUS  # noqa: E402
from core.flight import simulate_batch  # noqa: E402
from mc.inputs.scenario import load_scenario  # noqa: E402

# thesis values: (table, time of flight s, fuel kg, eps_rl, eps_rm, eps_vk, eps_vl, eps_vm)
THESIS = {
    "thesis-comparison": ("4.2, 4.5", "~212", "6206.4", -0.23, 0.0, -1.99, 1.42, 0.0),
    "thesis-scenario-1": ("4.7", "-", "-", -0.4, 0.1, -1.61, 3.13, 0.02),
    "thesis-scenario-2": ("4.8", "-", "-", -0.26, 0.02, -2.74, 2.48, 0.09),
    "thesis-mc-nominal": ("4.9 (nominal)", "200-203 (MC range)", "-", None, None, None, None, None),
}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--flight", action="store_true", help="also fly the flight-style IGM")
    args = ap.parse_args()
    print("| case | source | time of flight (s) | propellant (kg) | impulse (MN s) | eps_rl (m) | eps_rm (m) "
          "| eps_vk (m/s) | eps_vl (m/s) | eps_vm (m/s) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, ref in THESIS.items():
        sc = load_scenario(ROOT / "campaigns" / f"{name}.toml")
        tab, tof, fuel, *eps = ref
        e = " | ".join("-" if x is None else f"{x:+.2f}" for x in eps)
        imp = "24.354" if name == "thesis-comparison" else "-"
        print(f"| {name} | thesis Table {tab} | {tof} | {fuel} | {imp} | {e} |")
        variants = [("this code, thesis IGM", None)]
        if args.flight:
            variants.append(("this code, flight IGM", LAW_IGM_FLIGHT))
        for label, law in variants:
            R = sc.records(1)
            if law is not None:
                R["law"] = law
                R["cut_mode"] = CUT_PREDICTED
                R["upd"] = 2.0
                R["hold"] = 1.0
            o = simulate_batch(R)[0]
            st = STATUS[int(o["status"])]
            e = " | ".join(f"{o[k]:+.4f}" for k in ("eps_rl", "eps_rm", "eps_vk", "eps_vl", "eps_vm"))
            print(f"| {name} | {label} ({st}) | {o['time_of_flight']:.2f} | {o['propellant_used']:.1f} "
                  f"| {o['total_impulse'] / 1e6:.3f} | {e} |")


if __name__ == "__main__":
    main()
