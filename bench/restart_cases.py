"""The figures of docs/vehicles.md, "Coasts and restarts": the thesis's vehicle with one restart of
stage 2 (campaigns/thesis-restart.toml) to 270, 350 and 500 km from floors of 100-200 km beside
direct ascent, and the 200 -> 500 km transfer at thrusts from 1 to 200 m/s^2 beside the impulsive
Hohmann figures (86.29 + 85.34 m/s, a 2746.1 s coast), with the coast's energy and angular momentum.

    python bench/restart_cases.py
"""
import math
import sys
import tomllib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from core.flight import simulate_one  # noqa: E402
from core.params import STATUS  # noqa: E402
from mc.inputs.launcher import LauncherScenario  # noqa: E402


def thesis_cases():
    text = (ROOT / "campaigns" / "thesis-restart.toml").read_text()
    for alt in (270e3, 350e3, 500e3):
        for floor in (None, 100e3, 150e3, 200e3):
            d = tomllib.loads(text)
            d["target"]["altitude_m"] = alt
            if floor is None:
                d["sequence"] = [e for e in d["sequence"] if e["event"] != "restart"]
            else:
                next(e for e in d["sequence"] if e["event"] == "restart")["min_perigee_altitude_m"] = floor
            o = simulate_one(LauncherScenario.from_data(d, "thesis-restart.toml").records(1))[0][0]
            print(f"{alt / 1e3:5.0f} km, floor {'direct' if floor is None else f'{floor / 1e3:.0f} km':>7}: "
                  f"{STATUS[int(o['status'])]:>13}  propellant {o['propellant_used']:8.2f} kg  burn 1 "
                  f"{o['propellant_burn1']:8.2f} kg, cut-off {o['cutoff1_time']:7.2f} s  coast {o['coast_time']:8.2f} s  "
                  f"orbit {o['perigee_alt'] / 1e3:8.3f} x {o['apogee_alt'] / 1e3:8.3f} km", flush=True)


def hohmann_cases():
    from test_restart import MU, _burns, _hohmann_record

    for a in (1.0, 2.0, 10.0, 50.0, 200.0):
        out, traj = simulate_one(_hohmann_record(a), trajectory=True)
        o = out[0]
        d1, d2 = _burns(o)
        b2 = o["time_of_flight"] - o["cutoff1_time"] - o["coast_time"]
        t = traj[:, 0]
        c = traj[(t > o["cutoff1_time"] + 1e-6) & (t < o["cutoff1_time"] + o["coast_time"] - 1e-6)]
        r, v = c[:, 1:4], c[:, 4:7]
        en = 0.5 * np.einsum("ij,ij->i", v, v) - MU / np.linalg.norm(r, axis=1)
        h = np.cross(r, v)
        print(f"{a:6.1f} m/s^2: {STATUS[int(o['status'])]}  dv1 {d1:.3f} m/s ({o['cutoff1_time']:.3f} s)  dv2 {d2:.3f} m/s "
              f"({b2:.3f} s)  total {d1 + d2:.3f} m/s  coast {o['coast_time']:.2f} s, + burn 2 / 2 "
              f"{o['coast_time'] + b2 / 2:.2f} s  coast |dE/E| {np.max(np.abs(en / en[0] - 1)):.1e} "
              f"|dh|/h {np.max(np.linalg.norm(h - h[0], axis=1)) / np.linalg.norm(h[0]):.1e}", flush=True)
    print(f"impulsive: 86.29 + 85.34 = 171.63 m/s, coast 2746.1 s")


if __name__ == "__main__":
    thesis_cases()
    hohmann_cases()
