"""The report's **Sensitivity** section (sensitivity campaigns only: ``sampling = "sobol-indices"`` or ``"morris"``).

Plugged into :data:`mc.report.SECTIONS` as ``Section.from_module("sensitivity", "Sensitivity",
"mc.report.sections.sensitivity")``; this module (and SALib) is imported only when a report is written.

The section gives what :func:`mc.analysis.stats.sensitivity` computes: how each output's
failed runs were treated (:mod:`mc.analysis.sensitivity`), the indices of every output
and of the failure indicator as tables (inputs as columns, ``value +/- half-width``
of the bootstrap interval), and one bar figure per output with the intervals.
"""
from __future__ import annotations

import html

import numpy as np
import pandas as pd

from ...analysis import sensitivity as sens
from ...analysis import stats

#: the indicator's label in tables and figures
FAILED_LABEL = "failed (0/1)"


def applies(r, ds):
    """Only datasets flown with a sensitivity design."""
    return sens.is_sensitivity(ds.manifest)


def _z(text):
    """``-0.000`` (a tiny negative estimate) reads as 0.000."""
    return "0.000" if text == "-0.000" else text


def _pm(v, c):
    if not np.isfinite(v):
        return "n/a"
    return f"{_z(f'{v:.3f}')} ± {c:.3f}" if np.isfinite(c) else _z(f"{v:.3f}")


def _pm_g(v, c):
    if not np.isfinite(v):
        return "n/a"
    return f"{v:.4g} ± {c:.2g}" if np.isfinite(c) else f"{v:.4g}"


def _label(o):
    return FAILED_LABEL if o == sens.FAILED else o


def _matrix(res, value, conf, fmt):
    """Outputs as rows, inputs as columns, ``value +/- conf`` strings."""
    t = res.indices
    rows = {}
    for o in dict.fromkeys(t["output"]):
        sub = t[t["output"] == o].set_index("input")
        rows[_label(o)] = [fmt(sub.loc[f, value], sub.loc[f, conf] if conf else np.nan) for f in res.factors]
    return pd.DataFrame.from_dict(rows, orient="index", columns=res.factors)


def _sobol_figure(res, o, unit):
    import matplotlib.pyplot as plt

    t = res.table(o).reindex(res.factors)
    y = np.arange(len(t))
    fig, ax = plt.subplots(figsize=(5.4, 0.36 * len(t) + 1.3))
    h = 0.38
    ax.barh(y - h / 2, t["S1"], h, xerr=t["S1_conf"], color="#4c72b0", capsize=2, label="S1 (alone)")
    ax.barh(y + h / 2, t["ST"], h, xerr=t["ST_conf"], color="#dd8452", capsize=2, label="ST (with interactions)")
    ax.set_yticks(y, t.index)
    ax.invert_yaxis()
    lo = min(0.0, float(np.nanmin((t["S1"] - t["S1_conf"]).to_numpy(), initial=0)))
    hi = max(1.0, float(np.nanmax((t[["S1", "ST"]].to_numpy() + t[["S1_conf", "ST_conf"]].to_numpy()),
                                  initial=0)))
    ax.set_xlim(lo - 0.02, hi + 0.02)
    ax.axvline(0, color="#333", lw=0.6)
    ax.axvline(0.05, color="#999", lw=0.6, ls=":")
    ax.set_xlabel("share of the variance")
    ax.set_title(f"{_label(o)}" + (f" [{unit}]" if unit and unit != "-" else ""), fontsize=10)
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, 1.06), ncol=2, fontsize=8, frameon=False)
    fig.tight_layout()
    return fig


def _morris_figure(res, o, unit):
    import matplotlib.pyplot as plt

    t = res.table(o).reindex(res.factors)
    y = np.arange(len(t))
    fig, ax = plt.subplots(figsize=(5.4, 0.36 * len(t) + 1.3))
    h = 0.38
    ax.barh(y - h / 2, t["mu_star"], h, xerr=t["mu_star_conf"], color="#4c72b0", capsize=2, label="mu*")
    ax.barh(y + h / 2, t["sigma"], h, color="#8172b3", label="sigma")
    ax.set_yticks(y, t.index)
    ax.invert_yaxis()
    ax.set_xlabel("elementary effect" + (f" [{unit}]" if unit and unit != "-" else ""))
    ax.set_title(_label(o), fontsize=10)
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, 1.06), ncol=2, fontsize=8, frameon=False)
    fig.tight_layout()
    return fig


def build(r, ds):
    """Write the section (the indices are computed here: SALib's bootstrap, seeded by the campaign seed)."""
    res = stats.sensitivity(ds)
    m = ds.manifest
    opts = res.options
    d = len(res.factors)
    n = len(ds.runs)
    if res.method == "sobol-indices":
        so = opts.get("second_order")
        r.p(f"Sobol' indices from Saltelli's design (SALib): base sample N = {opts['base_samples']}, "
            f"{d} dispersions (one factor each), N ({'2' if so else ''}D + 2) = {n} runs"
            + (", second-order indices included" if so else "") + ". "
            "<b>S1</b> is the share of an output's variance that its input explains alone; <b>ST</b> adds every "
            "interaction the input takes part in (ST - S1: its interactions; 1 - sum S1: all interactions and "
            "the sensor noise). Values are shares of the variance, with the half-width of the "
            f"{res.conf_level * 100:g} % bootstrap interval ({res.num_resamples} resamples); estimates within "
            "their interval of 0 may be negative.")
    else:
        r.p(f"Morris screening (SALib): {opts['trajectories']} trajectories on a {opts['levels']}-level grid, "
            f"{d} dispersions, r (D + 1) = {n} runs. Levels are the centres of {opts['levels']} equal-probability "
            "strata of each dispersion; a step moves an input by half of its probability range. <b>mu*</b> is the "
            "mean absolute elementary effect (output change over a step, divided by the step in the unit "
            "grid, SALib's convention), with the half-width of its "
            f"{res.conf_level * 100:g} % bootstrap interval; <b>sigma</b> their spread (interactions or "
            "non-linearity). Screening ranks inputs; it does not apportion variance.")
    r.warn("The runs of a sensitivity design are not independent draws of the inputs"
           + (" (the runs of one block share all inputs but one)" if res.method == "sobol-indices"
              else " (they sit on a grid of levels, one input moved at a time)")
           + ": the output statistics, tolerance bounds, requirement verdicts and correlations elsewhere in this "
             "report treat them as independent and overstate their confidence. Take those from a plain "
             "(random, lhs or sobol) campaign of the same dispersions.")
    r.h(3, "Failed runs and what was done about them")
    o = res.outputs.copy()
    o["output"] = o["output"].map(_label)
    show = ["output", "unit", "n_failed", "n_missing", "blocks_used", "blocks", "cross_failures"]
    show += (["sum_S1"] if res.method == "sobol-indices" else []) + ["treatment", "note"]
    r.table(o[show], "sensitivity_outputs", index=False, save=o)
    seen = {}
    for out in res.outputs["output"]:  # one full statement per distinct treatment
        t = res.outputs.set_index("output").loc[out, "treatment"]
        seen.setdefault(t, out)
    r.add("<ul>" + "".join(f"<li>{html.escape(res.statement(out))}</li>" for out in seen.values()) + "</ul>")
    r.p("The failure indicator is defined at every point of the design, so its indices (over the whole design) "
        "say what drives the failures. A continuous output has no value at a failed run, and Saltelli's "
        "estimators need every run of a block (A, B and the cross points), so its indices come from the complete "
        "blocks only. When success depends on each input separately (the success region is a product of input "
        "ranges) a block is complete exactly when its A and B runs succeed, and these are then indices over the "
        "successful flights, the population the correlations describe. <code>cross_failures</code> counts "
        "blocks lost only to a failed cross point: when it is not zero, success depends on a combination of "
        "inputs and the conditional indices are approximate. See docs/sensitivity.md.", "note")
    if res.method == "sobol-indices":
        r.h(3, "First-order indices S1")
        r.table(_matrix(res, "S1", "S1_conf", _pm), "sensitivity_indices", save=res.indices)
        r.h(3, "Total indices ST")
        r.table(_matrix(res, "ST", "ST_conf", _pm), None)
        if res.second_order is not None and len(res.second_order):
            r.h(3, "Second-order indices S2 (pairs with |S2| above its interval)")
            s2 = res.second_order.copy()
            s2["output"] = s2["output"].map(_label)
            big = s2[s2["S2"].abs() > s2["S2_conf"]]
            r.table(big if len(big) else s2.head(0), "sensitivity_second_order", index=False, save=s2)
    else:
        r.h(3, "mu* (mean absolute elementary effect, output units)")
        r.table(_matrix(res, "mu_star", "mu_star_conf", _pm_g), "sensitivity_indices", save=res.indices)
        r.h(3, "sigma (spread of the elementary effects)")
        r.table(_matrix(res, "sigma", None, _pm_g), None)
    r.h(3, "Per output")
    units = dict(zip(res.outputs["output"], res.outputs["unit"]))
    notes = dict(zip(res.outputs["output"], res.outputs["note"]))
    r.add("<style>.sensfigs{display:flex;flex-wrap:wrap;gap:0 1em}.sensfigs figure{margin:0}</style>"
          '<div class="sensfigs">')
    skipped = []
    for out in dict.fromkeys(res.indices["output"]):
        if notes.get(out):
            skipped.append(f"{_label(out)}: {notes[out]}")
            continue
        draw = _sobol_figure if res.method == "sobol-indices" else _morris_figure
        cap = ("S1 (blue) and ST (orange) with their intervals; dotted line: 0.05."
               if res.method == "sobol-indices" else "mu* with its interval (blue), sigma (purple).")
        # a callable: drawn with the report's other figures (mc.report.render), in its place on the page
        r.figure(lambda o=out: draw(res, o, units.get(o)), f"sensitivity_{out}",
                 html.escape(f"{_label(out)}: ") + cap)
    r.add("</div>")
    if skipped:
        r.p("No figure: " + html.escape("; ".join(skipped)) + ".", "note")
    if m.get("correlation"):  # pragma: no cover - refused when the campaign is read
        r.warn("This dataset declares correlated inputs: its indices are not variance shares.")
