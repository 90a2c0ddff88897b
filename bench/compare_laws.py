"""Thesis-style IGM vs flight-style IGM on the same sampled inputs: the side-by-side table.

Reads two datasets written by ``python -m mc run`` (by default runs/thesis-mc and
runs/flight-mc, from campaigns/thesis-monte-carlo.toml and
campaigns/flight-igm-monte-carlo.toml) and prints, as Markdown: failure rate with
its 95 % Clopper-Pearson interval, failures by status, percentiles of the time of
flight and of every klm error over the successful runs, the 99.865th percentile
of |eps_v|, the Pearson input x output matrices side by side, and the paired
comparison of the runs that share their inputs.

Usage: python bench/compare_laws.py [THESIS_DATASET FLIGHT_DATASET]
"""
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mc import stats  # noqa: E402

OUTS = ("time_of_flight", "eps_rl", "eps_rm", "eps_vk", "eps_vl", "eps_vm")
UNITS = {"time_of_flight": "s", "eps_rl": "m", "eps_rm": "m", "eps_vk": "m/s", "eps_vl": "m/s", "eps_vm": "m/s"}
PCTS = (0.135, 50.0, 99.865)


def ev(df):
    return np.sqrt(df["eps_vk"] ** 2 + df["eps_vl"] ** 2 + df["eps_vm"] ** 2)


def main(argv):
    a_dir = Path(argv[0]) if argv else ROOT / "runs" / "thesis-mc"
    b_dir = Path(argv[1]) if len(argv) > 1 else ROOT / "runs" / "flight-mc"
    A, B = stats.load(a_dir), stats.load(b_dir)
    la, lb = "thesis IGM", "flight IGM"
    print(f"| | {la} ({A.name}) | {lb} ({B.name}) |")
    print("|---|---|---|")
    for label, D in (("runs", None),):
        print(f"| {label} | {len(A.runs)} | {len(B.runs)} |")
    fa, fb = stats.failure_rate(A), stats.failure_rate(B)

    def fr(f):
        return (f"{int(f['n_failed'])} ({100 * f['rate']:.1f} %, 95 % CI "
                f"{100 * f['ci_low']:.1f}-{100 * f['ci_high']:.1f} %)")
    print(f"| failed | {fr(fa)} | {fr(fb)} |")
    ca = A.runs["status"].value_counts().to_dict()
    cb = B.runs["status"].value_counts().to_dict()
    print(f"| by status | {', '.join(f'{k} {v}' for k, v in ca.items())} | {', '.join(f'{k} {v}' for k, v in cb.items())} |")
    oa, ob = A.ok, B.ok
    for o in OUTS:
        qa = np.percentile(oa[o], PCTS)
        qb = np.percentile(ob[o], PCTS)
        fmt = "{:.2f}" if o == "time_of_flight" else "{:.3g}"
        sa = " / ".join(fmt.format(x) for x in qa)
        sb = " / ".join(fmt.format(x) for x in qb)
        print(f"| {o} ({UNITS[o]}), p0.135 / p50 / p99.865 | {sa} | {sb} |")
    pa, pb = np.percentile(ev(oa), 99.865), np.percentile(ev(ob), 99.865)
    print(f"| abs(eps_v) p99.865 (m/s), successful runs | {pa:.4g} | {pb:.4g} (x{pa / pb:.0f} smaller) |")
    # failed runs counted at their state at the failure (what a requirement sees)
    qa_all = np.nanpercentile(ev(A.runs), 99.865)
    qb_all = np.nanpercentile(ev(B.runs), 99.865)
    print(f"| abs(eps_v) p99.865 (m/s), all runs, failed ones at their final state | {qa_all:.4g} | {qb_all:.4g} |")
    print()
    print("Pearson correlation, successful runs (thesis IGM / flight IGM):")
    print()
    ma = stats.correlation_matrix(A, cols=list(OUTS))
    mb = stats.correlation_matrix(B, cols=list(OUTS))
    print("| input | " + " | ".join(OUTS) + " |")
    print("|---" * (len(OUTS) + 1) + "|")
    for r in ma.index:
        cells = []
        for c in OUTS:
            x = ma.loc[r, c]
            y = mb.loc[r, c] if r in mb.index else float("nan")
            cells.append(f"{x:+.2f} / {y:+.2f}")
        print(f"| {r} | " + " | ".join(cells) + " |")
    print()
    cmp = stats.compare(A, B, outputs=list(OUTS))
    print("pairing:", cmp["pairing"])
    print()
    print("Kolmogorov-Smirnov two-sample test, successful runs:")
    print(cmp["ks"].to_string())


if __name__ == "__main__":
    main(sys.argv[1:])
