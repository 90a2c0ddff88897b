"""Kernel time per run of this checkout against another, side by side (perfect navigation, one thread).

    python bench/bench_against.py OTHER_CHECKOUT [--runs 2000] [--repeats 5] [--rounds 2] [--cpu] [--scenarios A,B]

Each checkout is timed in its own interpreter (its own compiled kernels), in turn, ``--rounds``
times: ``core.flight.simulate_batch`` of the thesis's nominal records (three scenarios), best of
``--repeats`` per round (``--scenarios``: other files of ``campaigns/``, e.g.
``thesis-comparison-peg,delta-iii``).  Prints the best per checkout and the ratio.  Used to check that a change
of the run loop (the law seam, the INS) leaves the perfect-navigation kernel's speed unchanged.
"""
import argparse
import subprocess
import sys
from pathlib import Path

CODE = r'''
import sys, time; sys.path.insert(0, ".")
from mc import load_scenario
from core.sim import simulate_batch
n, reps = int(sys.argv[1]), int(sys.argv[2])
clock = time.thread_time if sys.argv[3] == "cpu" else time.perf_counter
for name in sys.argv[4].split(","):
    recs = load_scenario(f"campaigns/{name}.toml").records(n)
    simulate_batch(recs[:2])
    best = 1e9
    for _ in range(reps):
        t0 = clock(); simulate_batch(recs); best = min(best, clock() - t0)
    print(name, f"{best / n * 1e3:.4f}")
'''


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("other")
    ap.add_argument("--runs", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--scenarios", default="thesis-mc-nominal,thesis-comparison,thesis-mc-nominal-flight",
                    help="comma-separated scenario files of campaigns/ (without .toml)")
    ap.add_argument("--cpu", action="store_true",
                    help="time the thread's CPU time instead of the wall clock (a loaded machine)")
    a = ap.parse_args(argv)
    here = Path(__file__).resolve().parents[1]
    dirs = {"this": here, "other": Path(a.other).resolve()}
    res = {}
    for _ in range(a.rounds):
        for label, d in dirs.items():
            out = subprocess.run([sys.executable, "-c", CODE, str(a.runs), str(a.repeats), "cpu" if a.cpu else "wall",
                                  a.scenarios], cwd=d,
                                 capture_output=True, text=True, check=True).stdout
            for line in out.splitlines():
                name, v = line.split()
                res.setdefault(name, {}).setdefault(label, []).append(float(v))
    print(f"ms per run, best of {a.rounds} rounds x {a.repeats} repeats x {a.runs} runs; this = {here}, other = {dirs['other']}")
    for name, r in res.items():
        t, o = min(r["this"]), min(r["other"])
        print(f"  {name:26s} this {t:.4f}  other {o:.4f}  this/other {t / o:.3f}")


if __name__ == "__main__":
    main()
