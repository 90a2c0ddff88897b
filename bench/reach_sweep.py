"""Reach of the IGM laws over the release / target envelope, both steering forms side by side.

From the thesis's vehicle (campaigns/thesis-comparison.toml: Table 4.1, 50 kg payload, 4800 + 1550 kg
of propellant), fly a full grid of releases and targets with ``igm-thesis`` and ``igm-flight`` (2 s
cycles, predicted cut-off, as thesis-mc-nominal-flight.toml), each with ``steering = linear-angle``
and ``linear-tangent``:

* release altitude 8, 11, 14 km; speed 150, 300, 500, 800 m/s; flight-path angle -10, 0, 10, 20,
  30 deg (heading 0: in the target plane);
* circular target 200 .. 550 km every 50 km;
* the 5 s release drop and none; the Earth not rotating and rotating (+ omega x r at release,
  eastward launch at 42.3 deg N).

Printed per configuration: the runs reaching orbit (status ok) per target altitude, for each law and
form; the failures by status; and, for every run of the tangent form that fails, the same run with
the last stage's load unlimited -- if it then reaches the orbit, the failure is the vehicle's
propellant (with how much more that law needs), if not, the law itself failed there (listed).

Usage::

    python bench/reach_sweep.py [--quick]     (--quick: drop 5 s, no rotation only)
"""
from __future__ import annotations

import argparse
import itertools
import sys
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from core.params import CUTOFFS, LAWS, STATUS, STEERINGS  # noqa: E402
from core.flight import simulate_batch  # noqa: E402
from mc.inputs.scenario import EARTH_OMEGA, load_scenario  # noqa: E402

ALT = (8e3, 11e3, 14e3)
SPEED = (150.0, 300.0, 500.0, 800.0)
FPA = (-10.0, 0.0, 10.0, 20.0, 30.0)
TARGET = tuple(np.arange(200e3, 551e3, 50e3))
LAW_FORMS = [(law, form) for law in ("igm-thesis", "igm-flight") for form in ("linear-angle", "linear-tangent")]


def grid_records(sc, law, steering, drop, rot):
    """Run records of the whole grid for one law, form, drop and rotation setting; and the grid rows."""
    rows = list(itertools.product(ALT, SPEED, FPA, TARGET))
    a = np.array(rows)
    R = sc.records(len(rows))
    re_ = R["re"][0]
    fpa = np.radians(a[:, 2])
    R["r0"][:, 0] = 0.0
    R["r0"][:, 1] = re_ + a[:, 0]
    R["r0"][:, 2] = 0.0
    v = np.stack([a[:, 1] * np.cos(fpa), a[:, 1] * np.sin(fpa), np.zeros(len(rows))], axis=1)
    if rot:
        from core.models.frames import axes_eci

        env = sc.data["environment"]
        ax = axes_eci(np.radians(env["latitude_deg"]), np.radians(env["longitude_deg"]),
                      np.radians(env["azimuth_deg"]))
        w = EARTH_OMEGA * ax[:, 2]
        R["rot_on"] = 1
        R["omega"] = w
        v = v + np.cross(np.broadcast_to(w, R["r0"].shape), R["r0"])
    R["v0"] = v
    R["tgt_r"] = re_ + a[:, 3]
    R["tgt_v"] = np.sqrt(R["mu"] / R["tgt_r"])
    R["drop"] = drop
    R["law"] = LAWS[law]
    R["steering"] = STEERINGS[steering]
    if law == "igm-flight":
        R["cut_mode"] = CUTOFFS["predicted"]
        R["upd"] = 2.0
        R["hold"] = 1.0
    return rows, R


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="only the 5 s drop without Earth rotation")
    a = ap.parse_args()
    sc = load_scenario(ROOT / "campaigns" / "thesis-comparison.toml")
    configs = [(5.0, False)] if a.quick else [(5.0, False), (0.0, False), (5.0, True), (0.0, True)]
    n = len(ALT) * len(SPEED) * len(FPA)
    print(f"grid: altitude {[x / 1e3 for x in ALT]} km x speed {list(SPEED)} m/s x FPA {list(FPA)} deg "
          f"= {n} releases, targets {[int(x / 1e3) for x in TARGET]} km")
    for drop, rot in configs:
        print(f"\n## drop {drop:g} s, Earth rotation {'on' if rot else 'off'}: releases reaching orbit "
              f"(of {n}) per target")
        print("| law | form | " + " | ".join(f"{int(t / 1e3)} km" for t in TARGET) + " | failures |")
        print("|---|---|" + "---|" * (len(TARGET) + 1))
        law_failures = []
        for law, form in LAW_FORMS:
            rows, R = grid_records(sc, law, form, drop, rot)
            out = simulate_batch(R)
            st = [STATUS[int(s)] for s in out["status"]]
            per = [sum(st[i] == "ok" for i, r in enumerate(rows) if r[3] == t) for t in TARGET]
            fails = Counter(s for s in st if s != "ok")
            print(f"| {law} | {form} | " + " | ".join(str(p) for p in per) + " | "
                  + ", ".join(f"{k} {v}" for k, v in sorted(fails.items())) + " |")
            if form == "linear-tangent":
                bad = np.flatnonzero(out["status"] != 0)
                if bad.size:
                    R2 = R[bad].copy()
                    R2["st_prop"][:, 1] = np.inf
                    o2 = simulate_batch(R2)
                    for j, i in enumerate(bad):
                        if int(o2["status"][j]) == 0:
                            continue
                        law_failures.append((law, rows[i], st[i], STATUS[int(o2["status"][j])]))
                    more = o2["propellant_used"][o2["status"] == 0] - 6350.0
                    print(f"|  | (failed runs flown with the last stage unlimited) | "
                          f"{int(np.sum(o2['status'] == 0))} of {bad.size} reach the orbit, needing "
                          + (f"{more.min():.1f}-{more.max():.1f} kg more" if more.size else "-")
                          + " |" + " |" * len(TARGET))
        if law_failures:
            print("linear-tangent runs that fail even with unlimited propellant (the law, not the vehicle):")
            for law, (alt, v, fpa, tgt), s1, s2 in law_failures:
                print(f"  {law}: release {alt / 1e3:g} km {v:g} m/s FPA {fpa:+g} deg -> {tgt / 1e3:g} km: "
                      f"{s1}; unlimited: {s2}")
        else:
            print("every linear-tangent failure is the vehicle's propellant: with the last stage unlimited "
                  "each of them reaches the orbit")


if __name__ == "__main__":
    main()
