"""The second reference vehicle's one unknown, and its prediction (issue 28, item 5).

    PYTHONPATH=. python bench/smallsat_calibration.py [--tol 0.01]

campaigns/smallsat-airlaunch.toml states every number it assumes.  The upper stage's dry mass is
the one unknown: it is fixed here so that the free optimum (core.reference.ascent on the file's
nominal record) delivers the published 500 kg to low equatorial LEO with no propellant left.  The
release mass stays the published 25,900 kg: the first stage's load is what the rest leaves, split
92 / 8 % into propellant and structure (the file's stated fraction).  Then, with the vehicle so
fixed, the 500 km sun-synchronous payload of campaigns/smallsat-airlaunch-sso.toml is solved for
(the payload at which the optimum's residual is zero) and printed beside the published 300 kg:
a prediction, not a fit.  Prints the values the two files must hold, and whether they do.
"""
from __future__ import annotations

import argparse
import copy
import math
import sys
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from core.reference.ascent import CoastPerigee, ascent_problem, solve_ascent, with_restarts  # noqa: E402
from mc.inputs.launcher import LauncherScenario  # noqa: E402

GROSS = 25900.0  # kg at release, published
PAYLOAD_LEO = 500.0  # kg, published (low equatorial LEO)
PAYLOAD_SSO = 300.0  # kg, published (500 km SSO)
S1_DRY_FRACTION = 0.08  # the file's assumption


def _data(path):
    return tomllib.loads(Path(path).read_text())


def with_unknown(data, dry2):
    """The vehicle of ``data`` with the upper stage's dry mass ``dry2``, the first stage's load what
    the release mass leaves."""
    d = copy.deepcopy(data)
    v = d["vehicle"]
    s1, s2 = v["engine_set"]
    fairing = sum(ev.get("mass_kg", 0.0) for ev in d["sequence"] if ev["event"] == "drop")
    rest = GROSS - v["payload_mass_kg"] - fairing - s2["propellant_kg"] - dry2
    s1["propellant_kg"] = (1.0 - S1_DRY_FRACTION) * rest
    s1["dry_mass_kg"] = S1_DRY_FRACTION * rest
    s2["dry_mass_kg"] = dry2
    return d


def residual(data, file, restarts=0):
    """The optimum's propellant left in the last stage (kg), or None where no flight reaches the
    orbit within the load (Ipopt: infeasible).  With ``restarts``, the upper stage's burn split by
    free coasts (:func:`core.reference.ascent.with_restarts`), every coast's perigee at least the
    target's ``min_perigee_altitude_m`` (:class:`core.reference.ascent.CoastPerigee`)."""
    sc = LauncherScenario.from_data(data, file)
    rec = sc.records(1)
    prob = ascent_problem(rec)
    if restarts:
        prob["phases"] = with_restarts(prob["phases"], restarts)
        prob["constraints"] = [CoastPerigee(float(rec[0]["min_perigee"]))]
    res = solve_ascent(**prob)
    return (res.residual_propellant if res.converged else None), res


def root(f, x0, x1, tol, what):
    """The ``x`` where the residual ``f`` falls to 0 (within ``tol`` kg above it), ``f`` decreasing
    in ``x`` and None beyond the root: secant steps kept inside the bracket, halving where a step
    lands beyond the root (no flight then reaches the orbit)."""
    pts = []
    lo, hi = None, None
    for x in (x0, x1):
        fx = f(x)
        print(f"  {what} {x:10.4f} kg: residual {fx if fx is None else round(fx, 4)}", flush=True)
        if fx is None:
            hi = x if hi is None else min(hi, x)
        else:
            pts.append((x, fx))
            lo = x if lo is None else max(lo, x)
    for it in range(40):
        pts.sort()
        if pts and abs(pts[-1][1]) < tol:
            return pts[-1][0], it
        if hi is not None and lo is not None and hi - lo < 1e-6:
            return lo, it
        if len(pts) >= 2:
            (xa, fa), (xb, fb) = pts[-2], pts[-1]
            x = xb - fb * (xb - xa) / (fb - fa)
        else:
            x = math.nan
        if hi is not None and not (lo < x < hi):
            x = 0.5 * (lo + hi)
        fx = f(x)
        print(f"  {what} {x:10.4f} kg: residual {fx if fx is None else round(fx, 4)}", flush=True)
        if fx is None or fx < -tol:
            hi = x if hi is None else min(hi, x)
        else:
            pts.append((x, fx))
            lo = max(lo, x)
    raise RuntimeError(f"{what}: no convergence")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tol", type=float, default=0.01, help="residual propellant tolerance, kg")
    a = ap.parse_args(argv)
    leo_file = ROOT / "campaigns" / "smallsat-airlaunch.toml"
    sso_file = ROOT / "campaigns" / "smallsat-airlaunch-sso.toml"
    leo = _data(leo_file)
    t0 = time.perf_counter()
    print("calibration: the upper stage's dry mass that leaves no propellant with 500 kg to 200 km, 0 deg")
    dry2, _ = root(lambda x: residual(with_unknown(leo, x), leo_file)[0], 400.0, 500.0, a.tol, "dry mass")
    cal = with_unknown(leo, dry2)
    s1, s2 = cal["vehicle"]["engine_set"]
    _, res = residual(cal, leo_file)
    print(f"  -> upper-stage dry mass {dry2:.2f} kg ({dry2 / (dry2 + s2['propellant_kg']):.1%} of the stage); "
          f"first stage {s1['propellant_kg']:.2f} kg propellant, {s1['dry_mass_kg']:.2f} kg dry "
          f"({s1['propellant_kg'] / (s1['thrust_vac_n'] / (s1['isp_s'] * 9.80665)):.1f} s burn); "
          f"optimum {res.final_mass:.2f} kg at {res.time_of_flight:.1f} s")
    sso = _data(sso_file)
    for k in (0, 1):
        for f in ("propellant_kg", "dry_mass_kg"):
            sso["vehicle"]["engine_set"][k][f] = cal["vehicle"]["engine_set"][k][f]

    def sso_residual(p, restarts):
        d = copy.deepcopy(sso)
        d["vehicle"]["payload_mass_kg"] = p
        return residual(d, sso_file, restarts)[0]

    preds = {}
    for restarts, lo, hi in ((0, 50.0, 100.0), (1, 250.0, 300.0)):
        how = "direct ascent" if restarts == 0 else "one restart of the upper stage after a free coast"
        print(f"prediction: the payload that leaves no propellant to 500 km sun-synchronous ({how})")
        pay, _ = root(lambda p: sso_residual(p, restarts), lo, hi, a.tol, "payload")
        _, res = residual({**copy.deepcopy(sso), "vehicle": {**sso["vehicle"], "payload_mass_kg": pay}}, sso_file,
                          restarts)
        preds[restarts] = pay
        extra = "" if restarts == 0 else f"; burns and coast {', '.join(f'{x:.1f}' for x in res.durations[-3:])} s"
        print(f"  -> {pay:.1f} kg predicted against the published {PAYLOAD_SSO:.0f} kg "
              f"({(pay - PAYLOAD_SSO) / PAYLOAD_SSO:+.1%}){extra}")
    ok = True
    for name, d, want in (("smallsat-airlaunch.toml", leo, cal), ("smallsat-airlaunch-sso.toml", _data(sso_file), cal)):
        for k, st in enumerate(want["vehicle"]["engine_set"]):
            for f in ("propellant_kg", "dry_mass_kg"):
                have = d["vehicle"]["engine_set"][k][f]
                if abs(have - st[f]) > 0.01:
                    ok = False
                    print(f"  {name}: engine_set[{k + 1}].{f} = {have!r}, the calibration gives {st[f]:.2f}")
    print(f"the files hold the calibration: {'yes' if ok else 'NO'}  ({time.perf_counter() - t0:.0f} s)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
