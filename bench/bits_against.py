"""Every output of this checkout's kernels against another checkout's, field by field (a refactor's bit check).

    python bench/bits_against.py OTHER_CHECKOUT [--runs 300]

Each checkout flies, in its own interpreter (its own compiled kernels), the records of
``bench/bench_nav.py`` (the Monte Carlo nominal with release dispersions and per-run seeds) for
igm-thesis, igm-flight and E guidance, each with perfect navigation, the tactical INS and the INS
with every error zero, and PEG on the thesis's two scenarios (``bench/bench_laws.py``'s, with the same release dispersions).
Prints, per case, the output fields that differ (NaN equal to NaN; fields only this checkout has are
named, not compared) and, where they do, the largest
difference of a few insertion outputs over the runs that ended ``ok`` in both.  Exit status 1 if
any field differs.  Used to show that a change meant to keep the bits (compilation flags, inlining,
a kernel split) does.
"""
import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

CODE = r'''
import sys; sys.path.insert(0, ".")
import numpy as np
from bench.bench_nav import scenario
from bench.bench_laws import scenario_with_law
from core.sim import simulate_batch  # the path every checkout has (core.flight in this one)
n, path = int(sys.argv[1]), sys.argv[2]


def disperse(sc, n):
    # bench_nav.records' release dispersions and per-run seeds, written here rather than imported:
    # the other checkout's copy of that helper may differ, and both sides must fly the same inputs
    rng, p, truth = np.random.default_rng(1), sc.parameters(), {}
    if "release.velocity_m_s.x" in p:
        truth["release.velocity_m_s.x"] = p["release.velocity_m_s.x"] + rng.uniform(-30, 30, n)
        truth["release.altitude_m"] = p["release.altitude_m"] + rng.uniform(-200, 200, n)
    else:
        truth["release.speed_m_s"] = p["release.speed_m_s"] + rng.uniform(-3, 3, n)
    return sc.records(n, truth=truth, seeds=np.arange(1, n + 1, dtype=np.int64) * 7919)


out = {}
for law in ("igm-thesis", "igm-flight", "e-guidance"):
    for nav in (None, "ins", "zero"):
        out[f"{law} / {nav or 'perfect'}"] = simulate_batch(disperse(scenario(law, nav), n if law != "e-guidance" else max(n // 3, 1)))
for name in ("thesis-mc-nominal", "thesis-comparison"):
    out[f"peg / {name}"] = simulate_batch(disperse(scenario_with_law(name, "peg"), max(n // 6, 1)))
np.savez(path, **{k.replace(" / ", "__"): v for k, v in out.items()})
'''

SHOW = ("eps_vk", "eps_vl", "eps_vm", "eps_rl", "perigee_alt", "nav_dv_k")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("other")
    ap.add_argument("--runs", type=int, default=300)
    a = ap.parse_args(argv)
    if a.runs < 1:
        ap.error("--runs must be >= 1")
    here = Path(__file__).resolve().parents[1]
    other = Path(a.other).resolve()
    if not (other / "core" / "sim.py").is_file():
        ap.error(f"{other}: not a checkout of this project (no core/sim.py)")
    with tempfile.TemporaryDirectory() as tmp:
        res = {}
        for label, d in (("this", here), ("other", other)):
            path = str(Path(tmp) / f"{label}.npz")
            subprocess.run([sys.executable, "-c", CODE, str(a.runs), path], cwd=d, check=True)
            with np.load(path) as z:
                res[label] = {k.replace("__", " / "): z[k] for k in z.files}
    print(f"this = {here}, other = {other}")
    differ = False
    for case, x in res["this"].items():
        y = res["other"].get(case)
        if y is None or x.shape != y.shape:
            print(f"  {case:32s} not comparable (missing, or another number of runs)")
            differ = True
            continue
        common = [f for f in x.dtype.names if f in y.dtype.names]
        new = [f for f in x.dtype.names if f not in y.dtype.names]
        fields = [f for f in common
                  if not np.array_equal(x[f], y[f], equal_nan=np.issubdtype(x[f].dtype, np.floating))]
        line = f"  {case:32s} {len(x)} runs, fields differing: {len(fields)}"
        if new:
            line += f" (fields only in this: {', '.join(new)})"
        if fields:
            differ = True
            ok = (x["status"] == y["status"]) & (x["status"] == 0)
            line += f"  (statuses equal: {bool(np.array_equal(x['status'], y['status']))})"
            if ok.any():
                line += "  max |d| " + " ".join(f"{f} {np.nanmax(np.abs(x[f][ok] - y[f][ok])):.1e}"
                                                for f in SHOW if f in x.dtype.names)
        print(line)
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
