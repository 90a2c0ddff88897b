"""The report's "Comparison with a second dataset" section (``mc report A --compare B``: ``r.other``).

Failures, statistics side by side, the two-sample Kolmogorov-Smirnov test, the statuses of the
shared run ids and the paired differences B - A (:func:`mc.analysis.stats.compare_datasets`), with
their figures.  The section's anchor and file names (``compare``, ``tables/compare_*``,
``figures/compare_*``) are the report's outputs and keep their names.
"""
from __future__ import annotations

import html
from functools import partial

import numpy as np
import pandas as pd

from ...analysis import stats
from .. import plots
from .. import tables as T


def applies(r, ds):
    """Only when a second dataset is given."""
    return r.other is not None


def _show_compare_failures(fa, fb, na, nb):
    t = T.Table([T.Col("", align="l"), T.Col(na, align="r"), T.Col(nb, align="r")])
    t.add("runs", T.integer(fa["n_runs"]), T.integer(fb["n_runs"]))
    t.add("failed runs", T.integer(fa["n_failed"]), T.integer(fb["n_failed"]))
    t.add("failure rate", *(T.percent(f["rate"]) if f["n_runs"] else T.Missing("no runs") for f in (fa, fb)))
    def ci(f):
        if not f["n_runs"]:
            return T.Missing("no runs")
        if not np.isfinite(f["ci_low"]):  # a design's points (stats.failure_rate): not independent draws
            return T.Missing("a design's points are not independent draws: no interval")
        return f"{T.percent(f['ci_low'])[:-2]} \u2013 {T.percent(f['ci_high'])}"

    t.add(f"{T.percent(fa['confidence'])} interval (Clopper-Pearson)", ci(fa), ci(fb))
    return t


def _show_compare_side(side, a, b):
    names = list(dict.fromkeys(side.columns.get_level_values(0)))
    stat = ["n", "mean", "std", "min", "p0.135", "p50", "p99.865", "max"]
    cols = [T.Col("output", align="l"), T.Col("dataset", align="l"), T.Col("unit", align="l"),
            T.Col("runs", T.integer), T.Col("mean"), T.Col("std"), T.Col("min"),
            T.Col("0.135 %", group="sample percentiles"), T.Col("50 %", group="sample percentiles"),
            T.Col("99.865 %", group="sample percentiles"), T.Col("max")]
    t = T.Table(cols)
    for o in side.index:
        vals = [side.loc[o, (nm, s)] for nm in names for s in stat[1:]]
        unit = a.unit(o) or b.unit(o)
        shared = T.row_scale(vals, unit)
        stds = [side.loc[o, (nm, "std")] for nm in names]
        apart = all(np.isfinite(v) and v > 0 for v in stds) and max(stds) > stats.SPREAD_RATIO * min(stds)
        for k, nm in enumerate(names):
            # one scale for both rows, unless their spreads are more than SPREAD_RATIO apart: then each its own
            # (one scale would write the narrower dataset's numbers as 0.0)
            sc = T.row_scale([side.loc[o, (nm, s)] for s in stat[1:]], unit) if apart else shared
            n = side.loc[o, (nm, "n")]
            cells = []
            for s in stat[1:]:
                v = side.loc[o, (nm, s)]
                if T.is_missing(v):
                    v = T.Missing(f"{nm}: {o}: " + ("no successful run" if not n else "one value: no spread"))
                cells.append(sc(v) if not T.is_missing(v) else v)
            t.add(o if k == 0 else "", nm, T.unit_cell(sc.unit or T.pretty_unit(unit)), n, *cells)
    return t


def _show_ks(ks, na, nb):
    cols = [T.Col("output", align="l"), T.Col(f"runs in {na}", T.integer), T.Col(f"runs in {nb}", T.integer),
            T.Col("KS statistic D", lambda v: T.fixed(float(v), 3)), T.Col("p-value", T.p_value)]
    t = T.Table(cols)
    for o, r in ks.iterrows():
        why = T.Missing(f"{o}: no successful run in one of the datasets")
        t.add(o, r["n_a"], r["n_b"], why if T.is_missing(r["ks_statistic"]) else r["ks_statistic"],
              why if T.is_missing(r["p_value"]) else r["p_value"])
    return t


def _show_status(st):
    t = T.Table([T.Col("A \\ B", align="l")] + [T.Col(str(c), T.integer) for c in st.columns])
    for i, row in st.iterrows():
        t.add(T.Html(f"<code>{html.escape(str(i))}</code>"), *row.tolist())
    return t


def _show_pairing(pr):
    cols = [T.Col("shared run ids", T.integer), T.Col("inputs in common", T.integer),
            T.Col("runs with the same inputs", T.integer), T.Col("of them successful in both", T.integer),
            T.Col("paired", T.integer), T.Col("note", align="l")]
    t = T.Table(cols)
    for _, r in pr.iterrows():
        t.add(r["shared_run_ids"], r["common_inputs"], r["same_inputs"], r["ok_in_both"], r["paired"], r["note"])
    return t


def _show_paired(pd_, a):
    g = "B - A over the paired runs"
    cols = [T.Col("output", align="l"), T.Col("unit", align="l"), T.Col("pairs", T.integer),
            T.Col("mean", group=g), T.Col("std", group=g), T.Col("min", group=g), T.Col("median", group=g),
            T.Col("max", group=g), T.Col("share of runs with |B| < |A|", T.percent)]
    t = T.Table(cols)
    keys = ["mean_diff", "std_diff", "min_diff", "p50_diff", "max_diff"]
    for o, r in pd_.iterrows():
        sc = T.row_scale([r[k] for k in keys], a.unit(o), spread=r["std_diff"])
        cells = [T.Missing("one pair: no spread") if T.is_missing(r[k]) else sc(r[k]) for k in keys]
        t.add(o, T.unit_cell(sc.unit or T.pretty_unit(a.unit(o))), r["n_pairs"], *cells, r["fraction_B_smaller_abs"])
    return t


def _show_spreads(sp, a):
    """How each output is drawn, and why: each value with its own prefix and unit (the two datasets' spreads
    are what differs here, by up to thousands of times: one scale per row would write the narrower as 0)."""
    shown = {"overlay": "histograms, common bins", "ecdf": "ECDFs of |value|, log axis",
             "separate": "own panels", "empty": "no value in one dataset"}
    g = "width of the central 95 %"
    cols = [T.Col("output", align="l"), T.Col("A", group=g), T.Col("B", group=g),
            T.Col("ratio", lambda v: T.fixed(float(v), 1) if np.isfinite(v) else "\u221e"),
            T.Col("99.865 % of |A|"), T.Col("99.865 % of |B|"), T.Col("drawn as", align="l")]
    t = T.Table(cols)
    for o, q in sp.iterrows():
        miss = T.Missing(f"{o}: no successful run in one of the datasets")
        val = [miss if T.is_missing(q[k]) else T.quantity(q[k], a.unit(o))
               for k in ("spread_a", "spread_b", "abs_p99865_a", "abs_p99865_b")]
        t.add(o, val[0], val[1], miss if T.is_missing(q["ratio"]) else q["ratio"], val[2], val[3],
              shown.get(q["mode"], q["mode"]))
    return t


def build(r, ds):
    other = r.other
    res = stats.compare_datasets(ds, other)
    na, nb = res["names"]
    r.p(f"A = <code>{html.escape(ds.path)}</code> ({html.escape(na)}, guidance "
        f"{html.escape(str(ds.manifest.get('guidance_law', '?')))}), B = <code>{html.escape(other.path)}</code> "
        f"({html.escape(nb)}, guidance {html.escape(str(other.manifest.get('guidance_law', '?')))}).")
    fa, fb = stats.failure_rate(ds), stats.failure_rate(other)
    t = pd.DataFrame({"A": fa, "B": fb}).loc[["n_runs", "n_failed", "rate", "ci_low", "ci_high"]]
    r.h(3, "Failures")
    r.table(t.astype(float), "compare_failures", show=_show_compare_failures(fa, fb, "A", "B"))
    r.h(3, "Statistics side by side (successful runs)")
    r.table(res["side_by_side"], "compare_side_by_side", show=_show_compare_side(res["side_by_side"], ds, other))
    r.h(3, "Two-sample Kolmogorov-Smirnov test")
    r.table(res["ks"], "compare_ks", show=_show_ks(res["ks"], "A", "B"))
    r.p("A small p-value says the two output distributions differ; the test treats the samples as independent.",
        "note")
    r.h(3, "Status of the shared run ids (A rows, B columns)")
    r.table(res["status"], "compare_status", show=_show_status(res["status"]))
    r.h(3, "Paired differences B - A")
    r.table(res["pairing"], "compare_pairing", show=_show_pairing(res["pairing"]))
    if len(res["paired"]):
        r.table(res["paired"], "compare_paired", show=_show_paired(res["paired"], ds))
        r.figure(partial(plots.paired_differences, ds, other, result=res), "compare_paired", weight=6)
    else:
        r.p("No pairs: the datasets share no run id with the same sampled inputs, successful in both.")
    sp = stats.compare_spreads(ds, other)
    r.figure(partial(plots.compare_distributions, ds, other, spreads=sp), "compare_histograms", weight=6,
             caption="The successful runs of A and B, output by output, on a scale where both can be read: where the "
                     "two spreads (widths of the central 95 %) are within "
                     f"{stats.SPREAD_RATIO:g}x of each other, histograms on common bins; where they differ by more, "
                     "the empirical distribution functions of |value| on one logarithmic axis (each curve: the share "
                     "of runs below a value), or, for a quantity whose |values| span less than a decade (an offset "
                     "such as a time of flight), one panel each on its own scale. Red: requirement limits.")
    r.table(sp, "compare_spreads", show=_show_spreads(sp, ds))
