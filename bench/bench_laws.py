"""Kernel time per run of every guidance law, side by side in one process.

For each scenario, the same nominal records flown with each law (``guidance.law`` set as a
campaign's ``[overrides]`` would), by ``core.flight.simulate_batch`` after compilation; the laws
are timed in turn within each repeat (so that a change of machine load hits them alike), and
the best repeat of each is printed with its ratio to ``igm-thesis``, the status, the time of
flight, the propellant, the terminal errors and the guidance's solution counts.

Usage::

    PYTHONPATH=. python bench/bench_laws.py [--runs 500] [--repeats 7]
        [--laws igm-thesis,igm-flight,e-guidance,...] [--scenarios thesis-mc-nominal,thesis-comparison]
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def scenario_with_law(name, law):
    """The shipped scenario ``campaigns/NAME.toml`` with ``guidance.law`` overridden.

    E guidance throttles to a design (its polynomial coefficients) made for one scenario: it is
    flown from ``campaigns/NAME-e-guidance.toml`` where that file exists, and otherwise not at all
    (with the thesis's Table 4.3 coefficients on another case it runs out of propellant, a time that
    says nothing of the law's cost).
    """
    from mc.inputs.scenario import load_scenario

    path = ROOT / "campaigns" / f"{name}.toml"
    if law == "e-guidance":
        path = ROOT / "campaigns" / f"{name}-e-guidance.toml"
        if not path.is_file():
            return None
    return load_scenario(path, {"guidance.law": law})


def main(argv=None):
    from core.params import LAWS, STATUS
    from core.flight import simulate_batch

    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=500)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--laws", default=",".join(LAWS))
    ap.add_argument("--scenarios", default="thesis-mc-nominal,thesis-comparison")
    a = ap.parse_args(argv)
    laws = [x for x in a.laws.split(",") if x]
    for law in laws:
        if law not in LAWS:
            ap.error(f"--laws: unknown law {law!r} (known: {', '.join(LAWS)})")
    print(f"kernel time per run (core.flight.simulate_batch, one thread), best of {a.repeats} repeats x {a.runs}"
          f" runs, laws timed in turn within each repeat")
    for name in a.scenarios.split(","):
        scen = {law: scenario_with_law(name, law) for law in laws}
        skipped = [law for law, sc in scen.items() if sc is None]
        here = [law for law in laws if law not in skipped]
        recs = {law: scen[law].records(a.runs) for law in here}
        outs = {law: simulate_batch(r[:1]) for law, r in recs.items()}  # compile / load
        best = {law: math.inf for law in here}
        for _ in range(a.repeats):
            for law in here:
                t0 = time.perf_counter()
                outs[law] = simulate_batch(recs[law])
                best[law] = min(best[law], time.perf_counter() - t0)
        print(f"\n{name}")
        print("| law | ms per run | x igm-thesis | status | time of flight (s) | propellant (kg) |"
              " eps_rl (m) | abs(eps_v) (m/s) | solutions | max iterations |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        ref = best.get("igm-thesis", math.nan)
        for law in here:
            o = outs[law][0]
            assert np.all(outs[law]["status"] == o["status"]), "identical records, different outcomes"
            ms = best[law] / a.runs * 1e3
            ev = math.sqrt(o["eps_vk"] ** 2 + o["eps_vl"] ** 2 + o["eps_vm"] ** 2)
            print(f"| {law} | {ms:.4f} | {best[law] / ref:.2f} | {STATUS[int(o['status'])]} |"
                  f" {o['time_of_flight']:.3f} | {o['propellant_used']:.1f} | {o['eps_rl']:+.3f} | {ev:.2e} |"
                  f" {int(o['n_updates'])} | {int(o['iter_max'])} |")
        for law in skipped:
            print(f"| {law} | - | - | not flown: no campaigns/{name}-e-guidance.toml (its throttle design) | | | | | | |")


if __name__ == "__main__":
    main()
