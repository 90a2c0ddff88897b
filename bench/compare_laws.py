"""Guidance laws on the same sampled inputs: the side-by-side table (thesis IGM, flight IGM, PEG, ...).

Reads datasets written by ``python -m mc run`` from campaigns that share their dispersions, names
and seed (so run i has the same sampled inputs in every one) -- by default runs/thesis-mc,
runs/flight-mc and runs/peg-mc, from campaigns/thesis-monte-carlo.toml,
campaigns/flight-igm-monte-carlo.toml and campaigns/peg-monte-carlo.toml -- and prints, as
Markdown, one column per dataset: failure rate with its 95 % Clopper-Pearson interval, failures
by status, percentiles of the time of flight, the propellant and every klm error over the
successful runs, the 99.865th percentile of |eps_v|, the propellant margin; then the Pearson
input x output matrices side by side, and each dataset paired run by run with the first.

Usage::

    python -m mc run campaigns/thesis-monte-carlo.toml --out runs/thesis-mc
    python -m mc run campaigns/flight-igm-monte-carlo.toml --out runs/flight-mc
    python -m mc run campaigns/peg-monte-carlo.toml --out runs/peg-mc
    python bench/compare_laws.py [DATASET ...]
"""
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mc.analysis import stats  # noqa: E402

OUTS = ("time_of_flight", "propellant_used", "eps_rl", "eps_rm", "eps_vk", "eps_vl", "eps_vm")
UNITS = {"time_of_flight": "s", "propellant_used": "kg", "eps_rl": "m", "eps_rm": "m", "eps_vk": "m/s",
         "eps_vl": "m/s", "eps_vm": "m/s"}
PCTS = (0.135, 50.0, 99.865)
DEFAULT = ("thesis-mc", "flight-mc", "peg-mc")


def ev(df):
    return np.sqrt(df["eps_vk"] ** 2 + df["eps_vl"] ** 2 + df["eps_vm"] ** 2)


def label(ds):
    law = ds.manifest.get("guidance_law") or "?"
    return f"{law} ({ds.name})"


def main(argv):
    dirs = [Path(a) for a in argv] or [ROOT / "runs" / d for d in DEFAULT]
    if len(dirs) < 2:
        raise SystemExit("compare_laws.py: give two or more datasets")
    D = [stats.load(d) for d in dirs]
    print("| | " + " | ".join(label(d) for d in D) + " |")
    print("|---" * (len(D) + 1) + "|")

    def row(name, cells):
        print(f"| {name} | " + " | ".join(cells) + " |")

    row("runs", [str(len(d.runs)) for d in D])

    def fr(f):
        return (f"{int(f['n_failed'])} ({100 * f['rate']:.1f} %, 95 % CI "
                f"{100 * f['ci_low']:.1f}-{100 * f['ci_high']:.1f} %)")
    row("failed", [fr(stats.failure_rate(d)) for d in D])
    row("by status", [", ".join(f"{k} {v}" for k, v in d.runs["status"].value_counts().to_dict().items())
                      for d in D])
    for o in OUTS:
        cells = []
        for d in D:
            if len(d.ok) == 0:
                cells.append("-")
                continue
            q = np.percentile(d.ok[o], PCTS)
            fmt = "{:.2f}" if o in ("time_of_flight", "propellant_used") else "{:.3g}"
            cells.append(" / ".join(fmt.format(x) for x in q))
        row(f"{o} ({UNITS[o]}), p0.135 / p50 / p99.865", cells)
    pev = [np.percentile(ev(d.ok), 99.865) if len(d.ok) else np.nan for d in D]
    row("abs(eps_v) p99.865 (m/s), successful runs", [f"{p:.4g}" for p in pev])
    row("abs(eps_v) p99.865 (m/s), all runs, failed ones at their final state",
        [f"{np.nanpercentile(ev(d.runs), 99.865):.4g}" for d in D])
    if all("propellant_margin" in d.runs for d in D):
        row("propellant margin (kg), p0.135 / p50, successful runs",
            [" / ".join(f"{x:.1f}" for x in np.percentile(d.ok["propellant_margin"], PCTS[:2]))
             if len(d.ok) else "-" for d in D])
    print()
    print("Pearson correlation, successful runs (" + " / ".join(label(d) for d in D) + "):")
    print()
    M = [stats.correlation_matrix(d, cols=list(OUTS)) for d in D]
    print("| input | " + " | ".join(OUTS) + " |")
    print("|---" * (len(OUTS) + 1) + "|")
    for r in M[0].index:
        cells = []
        for c in OUTS:
            cells.append(" / ".join(f"{m.loc[r, c]:+.2f}" if r in m.index else "nan" for m in M))
        print(f"| {r} | " + " | ".join(cells) + " |")
    for d in D[1:]:
        print()
        cmp = stats.compare_datasets(D[0], d, outputs=list(OUTS))
        print(f"{label(d)} against {label(D[0])}, pairing:", cmp["pairing"].to_dict("records")
              if hasattr(cmp["pairing"], "to_dict") else cmp["pairing"])
        print("status cross-table (rows: first dataset):")
        print(cmp["status"].to_string())


if __name__ == "__main__":
    main(sys.argv[1:])
