"""Flight-style IGM terminal logic: what dropping the position constraints and freezing the steering cost.

Flies campaigns/thesis-mc-nominal-flight.toml with the true mass flow swept over
28.5 .. 32 kg/s (guidance knowledge 30 kg/s) for several thresholds of
``guidance.drop_position_constraints_s`` (K1..K4 set to zero below this time to
go, as Saturn IGM did at about 30 s) and ``guidance.hold_time_to_go_s`` (steering
frozen), and prints the worst insertion errors of each setting.

Usage: python bench/flight_terminal.py
"""
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from core.flight import simulate_batch  # noqa: E402
from mc.inputs.scenario import load_scenario  # noqa: E402

MDOT = ("vehicle.stage[1].mass_flow_kg_s", "vehicle.stage[2].mass_flow_kg_s")


def main():
    sc = load_scenario(ROOT / "campaigns" / "thesis-mc-nominal-flight.toml")
    md = np.linspace(28.5, 32.0, 15)
    print(f"flight-style IGM, true mass flow {md[0]}..{md[-1]} kg/s ({len(md)} runs), 2 s cycle")
    print("| drop K1..K4 below Tgo (s) | freeze steering below Tgo (s) | statuses | max abs(eps_rl) (m) "
          "| max abs(eps_v) (m/s) |")
    print("|---|---|---|---|---|")
    for kdrop in (0.0, 4.0, 6.0, 10.0, 20.0, 30.0):
        for hold in (1.0, 3.0):
            R = sc.records(len(md), truth={MDOT[0]: md, MDOT[1]: md})
            R["kdrop"] = kdrop
            R["hold"] = hold
            o = simulate_batch(R)
            ev = np.sqrt(o["eps_vk"] ** 2 + o["eps_vl"] ** 2 + o["eps_vm"] ** 2)
            st = "all ok" if (o["status"] == 0).all() else str(sorted(set(o["status"].tolist())))
            print(f"| {kdrop:g} | {hold:g} | {st} | {np.abs(o['eps_rl']).max():.3f} | {ev.max():.4f} |")


if __name__ == "__main__":
    main()
