"""This checkout's kernels against another checkout's, in one process, paired: what a change of the
INS's step costs or saves, measured on a machine whose speed drifts.

    PYTHONPATH=. python bench/bench_nav_ab.py OTHER_CHECKOUT [--runs 300] [--rounds 40]

The other checkout's ``core`` is copied into a package ``core_other`` under the system's temporary
folder (kept, with its numba cache, for the next call; copied again when its sources change) and
imported beside this one's; both fly the same records (``bench/bench_nav.py``'s: the
Monte Carlo nominal with release dispersions drawn once, perfect navigation and a tactical INS with
every error drawn), one thread, in fine alternation: each round times every record set on both
kernels, in an order that alternates between rounds.  A round's pair of timings is taken within
about a tenth of a second, so a slow drift of the machine (a loaded neighbour on a shared host)
cancels in the paired ratios where it spoils a comparison of two processes' best times.

Prints, per law, each checkout's best and median CPU time per run, its INS / perfect ratio (best
and median), and the paired medians of this / other for the INS and for perfect navigation (the
latter ~1 when the change leaves the perfect path alone).  First, whether the two checkouts'
outputs are bit-identical on each record set (perfect navigation must be, for a change of the INS).
"""
from __future__ import annotations

import argparse
import filecmp
import hashlib
import importlib
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
for p in (ROOT, ROOT / "bench"):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("other")
    ap.add_argument("--runs", type=int, default=300)
    ap.add_argument("--rounds", type=int, default=40)
    ap.add_argument("--laws", default="igm-thesis,igm-flight,e-guidance")
    a = ap.parse_args(argv)
    src = Path(a.other).resolve() / "core"
    if not (src / "sim.py").is_file():
        sys.exit(f"bench_nav_ab.py: {a.other}: no core/sim.py there (give a checkout of this project)")
    tmp = Path(tempfile.gettempdir()) / "bench_nav_ab" / hashlib.sha1(str(src).encode()).hexdigest()[:12]
    dst = tmp / "core_other"
    srcs = sorted(str(q.relative_to(src)) for q in src.rglob("*.py") if "__pycache__" not in q.parts)
    if not dst.is_dir() or filecmp.cmpfiles(src, dst, srcs, shallow=False)[0] != srcs:
        shutil.rmtree(dst, ignore_errors=True)
        shutil.copytree(src, dst, ignore=shutil.ignore_patterns("__pycache__"))
    sys.path.insert(0, str(tmp))
    import bench_nav
    import core.sim as this
    other = importlib.import_module("core_other.sim")
    laws = a.laws.split(",")
    recs = {(law, nav): bench_nav.records(law, nav, a.runs) for law in laws for nav in (None, "tactical")}
    params = importlib.import_module("core_other.params")
    orecs = {}
    for k, r in recs.items():  # the other checkout's record layout: the fields it has (a layout may grow)
        o = np.zeros(len(r), dtype=params.RUN_DTYPE)
        for f in o.dtype.names:
            o[f] = r[f]
        orecs[k] = o
    for (law, nav), r in recs.items():  # compile or load, and compare the bits
        oa, ob = this.simulate_batch(r), other.simulate_batch(orecs[(law, nav)])
        same = all(np.array_equal(oa[f], ob[f], equal_nan=True) for f in ob.dtype.names)
        print(f"{law:11s} {'perfect' if nav is None else 'INS':8s} outputs {'bit-identical' if same else 'differ'}")
    T = {(m, k): [] for m in ("this", "other") for k in recs}
    mods = (("this", this), ("other", other))
    for rnd in range(a.rounds):
        for k, r in recs.items():
            for m, mod in (mods if rnd % 2 == 0 else mods[::-1]):
                rr = r if m == "this" else orecs[k]
                t0 = time.process_time()
                mod.simulate_batch(rr)
                T[(m, k)].append((time.process_time() - t0) / a.runs * 1e3)
    print(f"\nCPU ms per run, best (median) of {a.rounds} rounds; this = {ROOT}, other = {Path(a.other).resolve()}")
    for law in laws:
        for m in ("this", "other"):
            p = np.array(T[(m, (law, None))])
            i = np.array(T[(m, (law, "tactical"))])
            print(f"{law:11s} {m:5s}  perfect {p.min():.4f} ({np.median(p):.4f})  INS {i.min():.4f} ({np.median(i):.4f})"
                  f"  INS / perfect {i.min() / p.min():.3f} (median {np.median(i) / np.median(p):.3f})")
        ti, oi = np.array(T[("this", (law, "tactical"))]), np.array(T[("other", (law, "tactical"))])
        tp, op = np.array(T[("this", (law, None))]), np.array(T[("other", (law, None))])
        print(f"{law:11s} paired medians this / other: INS {np.median(ti / oi):.3f}, perfect {np.median(tp / op):.3f}")


if __name__ == "__main__":
    main()
