"""The statistical review of a campaign dataset as one self-contained HTML file.

``write_report(dataset_dir, out_dir)`` writes

* ``report.html`` -- figures embedded as base64 PNG, tables as HTML, no
  external resource: it opens offline and can be mailed as one file;
* ``figures/*.png`` -- the same figures as files;
* ``tables/*.csv`` and ``tables/*.parquet`` -- every table of the report.

The report leads with what a reviewer asks first (runs, failures,
requirements pass/fail), then the statistics, the tolerance bounds, the
correlation matrices and the figures, then the comparison with the thesis
and (``compare=``) with a second dataset.  A dataset with no successful run,
a single run, constant columns or missing outputs still gives a report, with
the problem stated where the numbers would be.

Sections: a small registry
--------------------------
The report is the ordered list :data:`SECTIONS` of :class:`Section` entries.
Each entry has a ``key`` (the HTML anchor ``<h2 id="key">``), a ``title``
and two callables, both given the :class:`Report` being written and the
:class:`mc.stats.Dataset`:

* ``applies(r, ds) -> bool`` (optional): whether the section belongs in this
  report (e.g. only for grid campaigns, only when a second dataset is given);
  a section that does not apply leaves no heading;
* ``build(r, ds)``: writes the section's body with ``r.p``, ``r.h(3, ...)``,
  ``r.warn``, ``r.table(df, name)`` and ``r.figure(fig, name, caption)``.

Both may be given as ``"module:function"`` strings, imported only when a
report is written (so a feature's report code and its imports cost nothing
to reports that do not use it, and :mod:`mc.report` imports no feature
module).  An exception inside a section is shown in its place and the rest of
the report is still written.  What a section may read from ``r``: ``r.other``
(the ``--compare`` dataset or ``None``), ``r.coverage``, ``r.confidence``,
``r.outputs`` (extra outputs asked for), ``r.table_outputs``,
``r.corr_cols``, ``r.klm``, ``r.requirements`` (evaluated requirements,
DataFrame), ``r.failure_rate`` (dict), ``r.out`` (the output directory).

To add a section, insert one line in :data:`SECTIONS` where it belongs::

    Section("budget", "Navigation error budget", "mc.budget:report_section",
            applies="mc.budget:report_applies"),

or, from code that cannot edit this file (a notebook, a plug-in), call
:func:`register` with ``after=``/``before=`` an existing key.  See
``docs/report.md``.
"""
from __future__ import annotations

import base64
import datetime as _dt
import html
import importlib
import io
import traceback
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Union

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from . import plots, stats  # noqa: E402
from .thesis_reference import THESIS_RUNS, match_inputs, table_4_11  # noqa: E402

#: outputs tabulated besides time of flight and the klm errors (when present)
EXTRA_OUTPUTS = ("perigee_alt", "apogee_alt", "inc_target", "propellant_used", "final_mass", "max_q", "max_accel")

FAILED_RUNS_POLICY = (
    "Failed runs (status other than <code>ok</code>) did not reach an insertion: their output columns hold the "
    "state at the failure. They are <b>excluded</b> from the output statistics, percentiles, tolerance bounds, "
    "correlations, histograms and scatter plots, which therefore describe the insertion <i>given a successful "
    "ascent</i>. They are <b>counted as violations</b> of every requirement, so a requirement verdict is a claim "
    "about all flights. The failure rate is given with an exact (Clopper-Pearson) binomial interval."
)

CSS = """
body{font-family:-apple-system,Segoe UI,Helvetica,Arial,sans-serif;margin:2em auto;max-width:1250px;color:#222;padding:0 1em}
h1{font-size:1.6em;margin-bottom:.2em} h2{border-bottom:2px solid #ddd;padding-bottom:.2em;margin-top:1.8em}
h3{margin-top:1.3em}
table{border-collapse:collapse;font-size:12.5px;margin:.6em 0} th,td{border:1px solid #ccc;padding:3px 7px;text-align:right}
th{background:#f3f3f3} td:first-child,th:first-child{text-align:left}
.glance{display:flex;gap:1em;flex-wrap:wrap} .card{border:1px solid #ccc;border-radius:6px;padding:.6em 1em;min-width:11em}
.card .v{font-size:1.5em;font-weight:bold}
.PASS{background:#d9f2d9} .FAIL{background:#f8d0d0} .INSUFFICIENT{background:#fde9c4} .NOT{background:#fde9c4}
.warn{background:#fff4d6;border-left:4px solid #e0a800;padding:.5em .8em;margin:.5em 0}
.err{background:#fde0e0;border-left:4px solid #c00;padding:.5em .8em;margin:.5em 0;white-space:pre-wrap;font-family:monospace;font-size:12px}
.note{color:#555;font-size:.92em} img{max-width:100%;border:1px solid #eee;margin:.4em 0}
code{background:#f4f4f4;padding:0 3px}
"""


def _fmt(v):
    if isinstance(v, (float, np.floating)):
        if not np.isfinite(v):
            return "n/a" if np.isnan(v) else ("inf" if v > 0 else "-inf")
        a = abs(v)
        return f"{v:.4g}" if (a >= 1e5 or (a < 1e-3 and a != 0)) else f"{v:.4f}".rstrip("0").rstrip(".") if a < 10 else f"{v:.6g}"
    return str(v)


def _table(df, index=True, verdict_col=None):
    if df is None or len(df) == 0:
        return '<p class="note">(empty)</p>'
    d = df.copy()
    h = d.to_html(index=index, na_rep="n/a", float_format=_fmt, border=0, escape=True)
    if verdict_col is not None and verdict_col in d.columns:
        for v in ("PASS", "FAIL", "INSUFFICIENT RUNS", "NOT DEMONSTRATED", "NOT EVALUATED"):
            h = h.replace(f"<td>{v}</td>", f'<td class="{v.split()[0]}"><b>{v}</b></td>')
    return h


def _flat(df):
    """A table with a plain index and string column names (for CSV/Parquet)."""
    d = df.copy()
    if isinstance(d.columns, pd.MultiIndex):
        d.columns = [" ".join(str(x) for x in c if str(x)) for c in d.columns]
    if d.index.name is not None or isinstance(d.index, pd.MultiIndex) or not isinstance(d.index, pd.RangeIndex):
        d = d.reset_index()
    d.columns = [str(c) if str(c) else "index" for c in d.columns]
    for c in d.columns:
        if d[c].dtype == object:
            vals = d[c].dropna()
            if len(vals) and not all(isinstance(v, str) for v in vals):
                d[c] = d[c].map(lambda v: None if v is None or (isinstance(v, float) and np.isnan(v)) else str(v))
    return d


class Report:
    """The report being written: its output directory, its HTML parts and what every section may read.

    Sections write through :meth:`p`, :meth:`h`, :meth:`warn`, :meth:`table`
    and :meth:`figure`; the attributes set in ``__init__`` are the report's
    options and the statistics several sections share (computed once).
    """

    def __init__(self, out_dir, ds=None, other=None, outputs=None, coverage=stats.COVERAGE,
                 confidence=stats.CONFIDENCE):
        self.out = Path(out_dir)
        (self.out / "figures").mkdir(parents=True, exist_ok=True)
        (self.out / "tables").mkdir(parents=True, exist_ok=True)
        self.parts = []
        self.files = []
        self.ds = ds
        self.other = other
        self.coverage = coverage
        self.confidence = confidence
        self.outputs = [c for c in (outputs or []) if c not in stats.KLM_OUTPUTS]
        if ds is not None:
            cols = ds.runs.columns
            self.klm = [c for c in stats.KLM_OUTPUTS if c in cols]
            self.corr_cols = self.klm + [c for c in self.outputs if c in cols]
            self.table_outputs = list(dict.fromkeys(list(stats.KLM_OUTPUTS) + self.outputs
                                                    + [c for c in EXTRA_OUTPUTS if c in cols]))
            self.requirements = stats.evaluate_requirements(ds)
            self.failure_rate = stats.failure_rate(ds)

    def add(self, s):
        self.parts.append(s)

    def h(self, level, text, anchor=None):
        a = f' id="{anchor}"' if anchor else ""
        self.add(f"<h{level}{a}>{html.escape(text)}</h{level}>")

    def p(self, text, cls=None):
        c = f' class="{cls}"' if cls else ""
        self.add(f"<p{c}>{text}</p>")

    def warn(self, text):
        self.add(f'<div class="warn">{html.escape(text)}</div>')

    def table(self, df, name=None, index=True, verdict_col=None, save=None):
        """Show ``df``; write ``save`` (default ``df``) as ``tables/NAME.csv`` and ``.parquet``."""
        keep = save if save is not None else df
        if name is not None and keep is not None:
            d = _flat(keep) if len(keep.columns) else pd.DataFrame({"empty": []})
            d.to_csv(self.out / "tables" / f"{name}.csv", index=False)
            d.to_parquet(self.out / "tables" / f"{name}.parquet", index=False)
            self.files += [f"tables/{name}.csv", f"tables/{name}.parquet"]
        self.add(_table(df, index=index, verdict_col=verdict_col))

    def figure(self, fig, name, caption=""):
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=100)
        plt.close(fig)
        data = buf.getvalue()
        (self.out / "figures" / f"{name}.png").write_bytes(data)
        self.files.append(f"figures/{name}.png")
        b64 = base64.b64encode(data).decode("ascii")
        self.add(f'<figure><img alt="{html.escape(name)}" src="data:image/png;base64,{b64}">'
                 f'<figcaption class="note">{caption}</figcaption></figure>')

    def section(self, title, fn, *args, anchor=None):
        """Run one section; an unexpected error is shown in the report, not raised."""
        if title:
            self.h(2, title, anchor)
        try:
            fn(self, *args)
        except Exception:  # the rest of the report must still be written
            plt.close("all")
            self.add('<div class="err">This section could not be computed:\n'
                     f"{html.escape(traceback.format_exc())}</div>")


#: a builder or predicate: a callable, or ``"package.module:function"`` imported when first used
Hook = Union[Callable, str]


def _resolve(hook):
    if callable(hook):
        return hook
    mod, _, attr = str(hook).partition(":")
    if not mod or not attr:
        raise ValueError(f"report section hook {hook!r}: expected a callable or 'module:function'")
    return getattr(importlib.import_module(mod), attr)


@dataclass(frozen=True)
class Section:
    """One section of the report (see the module docstring).

    Parameters
    ----------
    key : str
        HTML anchor of the section's ``<h2>`` (lowercase letters), unique in the report.
    title : str or None
        The heading; ``None`` for a section without one (its body follows the previous section).
    build : callable or "module:function"
        ``build(r, ds)`` writes the body through ``r``.
    applies : callable or "module:function", optional
        ``applies(r, ds) -> bool``; default: always.  Evaluated before the
        heading is written; an error in it is shown as the section's error.
    """

    key: str
    title: Union[str, None]
    build: Hook
    applies: Union[Hook, None] = None

    def write(self, r, ds):
        if self.applies is not None:
            try:
                if not _resolve(self.applies)(r, ds):
                    return False
            except Exception:
                r.h(2, self.title or self.key, self.key)
                r.add('<div class="err">Could not decide whether this section applies:\n'
                      f"{html.escape(traceback.format_exc())}</div>")
                return True
        r.section(self.title, lambda rr: _resolve(self.build)(rr, ds), anchor=self.key)
        return True


# ----------------------------------------------------------------------------- sections


def _problems(ds):
    """Plain-language statements of what limits this dataset's statistics."""
    out = []
    n, nok = len(ds.runs), len(ds.ok)
    m = ds.manifest
    if not m:
        out.append("No manifest.json: campaign, inputs, nominal and requirements are unknown.")
    if n == 0:
        out.append("The dataset has no runs.")
    elif nok == 0:
        out.append(f"No successful run: all {n} runs failed, so there are no insertion statistics, "
                   "bounds or correlations; only the failures are reported.")
    elif nok == 1:
        out.append("Only one successful run: no spread, no standard deviation, no correlation, no bound.")
    elif nok < 3:
        out.append(f"Only {nok} successful runs: correlations need at least 3.")
    if m.get("n_runs") is not None and int(m["n_runs"]) != n:
        out.append(f"The manifest plans {m['n_runs']} runs but the dataset holds {n}.")
    if m and m.get("complete") is False:
        out.append("The manifest says the campaign is not complete (interrupted or still running).")
    if ds.missing_outputs:
        out.append("Outputs declared but missing from the runs table: " + ", ".join(ds.missing_outputs) + ".")
    klm_missing = [c for c in stats.KLM_OUTPUTS if c not in ds.runs.columns]
    if klm_missing and not ds.missing_outputs:
        out.append("Outputs missing from the runs table: " + ", ".join(klm_missing) + ".")
    if nok >= 2:
        const_in = [c for c in ds.inputs if ds.ok[c].nunique(dropna=True) <= 1]
        const_out = [c for c in stats.KLM_OUTPUTS if c in ds.ok.columns and ds.ok[c].nunique(dropna=True) <= 1]
        if const_in:
            out.append("Constant inputs over the successful runs (no correlation defined): " + ", ".join(const_in) + ".")
        if const_out:
            out.append("Constant outputs over the successful runs (no correlation defined): " + ", ".join(const_out) + ".")
    if not ds.inputs:
        out.append("No dispersed input columns: no input-output correlation.")
    return out


def _sec_glance(r, ds):
    reqs, fr = r.requirements, r.failure_rate
    n = len(ds.runs)
    cards = [("runs", f"{n}"), ("successful", f"{len(ds.ok)}")]
    if n:
        cards.append(("failed", f"{int(fr['n_failed'])} ({fr['rate'] * 100:.1f} %)"))
        cards.append(("failure rate, 95 % CI", f"{fr['ci_low'] * 100:.1f} - {fr['ci_high'] * 100:.1f} %"))
    else:
        cards.append(("failed", "-"))
    if len(reqs):
        v = reqs["verdict"].value_counts()
        cards.append(("requirements", " / ".join(f"{k} {v[k]}" for k in v.index)))
    else:
        cards.append(("requirements", "none declared"))
    r.add('<div class="glance">' + "".join(
        f'<div class="card"><div class="note">{html.escape(a)}</div><div class="v">{html.escape(b)}</div></div>'
        for a, b in cards) + "</div>")
    for w in _problems(ds):
        r.warn(w)
    r.p(FAILED_RUNS_POLICY, "note")


def _sec_requirements(r, ds):
    reqs = r.requirements
    if len(reqs) == 0:
        r.p("The campaign declares no requirement. (A campaign file may declare requirements on outputs, e.g. "
            "<code>|eps_vk| &lt;= 5 m/s</code>, with a coverage and a confidence.)")
        return
    show = reqs[["name", "requirement", "coverage", "confidence", "n_runs", "n_failed", "n_violations_ok",
                 "n_violations", "allowed_violations", "rank", "bound", "bound_kind", "p_lower", "p_upper",
                 "runs_needed", "verdict"]]
    show = show.assign(rank=[x if isinstance(x, str) and x else "-" for x in show["rank"]])
    r.table(show, "requirements", index=False, verdict_col="verdict", save=reqs)
    r.add("<ul>" + "".join(f"<li><b>{html.escape(str(a))}</b>: {html.escape(str(b))}</li>"
                           for a, b in zip(reqs["name"], reqs["explanation"])) + "</ul>")
    r.p("A requirement passes when, counting every failed run as a violation, the exact binomial "
        "calculation shows that at least the stated coverage of all flights meets it with the stated confidence: "
        "<code>P[Binom(n, coverage) &le; n - v - 1] &ge; confidence</code> with <i>v</i> violations "
        "(<code>n_violations</code>; <code>n_violations_ok</code> of them are successful runs outside the limit). "
        "Equivalently the order statistic <code>X(n - allowed)</code> of the checked quantity (failed runs "
        "placed beyond the limit) is inside the limit, and the one-sided Clopper-Pearson lower bound "
        "<code>p_lower</code> on the probability of meeting the requirement is at least the coverage. "
        "FAIL means the requirement is shown violated (the upper bound <code>p_upper</code> is below the "
        "coverage). NOT DEMONSTRATED: too many violations to show it met, too few to show it violated. "
        "INSUFFICIENT RUNS: the campaign is too small to demonstrate the claim whatever its results "
        "(<code>runs_needed</code> runs would be needed with no violation at all). Only PASS is a pass.", "note")


def _sec_failures(r, ds):
    fr = r.failure_rate
    if len(ds.runs) == 0:
        r.p("No runs.")
        return
    r.p(f"{int(fr['n_failed'])} of {int(fr['n_runs'])} runs failed: rate {fr['rate'] * 100:.2f} %, "
        f"95 % Clopper-Pearson interval [{fr['ci_low'] * 100:.2f} %, {fr['ci_high'] * 100:.2f} %].")
    r.table(stats.failures_by_reason(ds), "failures_by_reason")
    r.figure(plots.failures(ds), "failures",
             "Runs by status, and each dispersed input's histogram for successful (green) and failed (red) runs: "
             "the inputs the failures come from.")


def _sec_summary(r, ds):
    outputs, coverage, confidence = r.table_outputs, r.coverage, r.confidence
    sm = stats.summary(ds, outputs)
    r.table(sm, "summary")
    r.p("Over the successful runs. Percentiles are sample estimates (linear interpolation between order "
        "statistics): the 0.135 % and 99.865 % percentiles of a few hundred runs are extrapolations from the "
        "two or three most extreme runs and carry no confidence. <code>mean &plusmn; 3 sigma</code> is what a "
        "Gaussian would give; it is not a coverage claim. The distribution-free bounds below are.", "note")
    r.h(3, f"Distribution-free (Wilks) tolerance bounds: {coverage * 100:g} % coverage, "
           f"{confidence * 100:g} % confidence")
    tt = stats.tolerance_table(ds, outputs, coverage, confidence)
    r.table(tt.drop(columns=["statement"]), "tolerance_bounds")
    n = len(ds.ok)
    need1 = stats.runs_needed(coverage, confidence, "one")
    need2 = stats.runs_needed(coverage, confidence, "two")
    if n < need1:
        r.warn(f"With {n} successful runs no distribution-free bound at {coverage * 100:g} % / "
               f"{confidence * 100:g} % exists: a one-sided bound needs {need1} runs and a two-sided interval "
               f"{need2}. Quoting the sample extremes or mean +/- 3 sigma as '{coverage * 100:g} %' would overclaim.")
    elif n < need2:
        r.warn(f"With {n} successful runs a one-sided bound exists but a two-sided {coverage * 100:g} % interval "
               f"needs {need2} runs.")
    if n >= 2:
        c1, c2 = stats.max_coverage(n, confidence, "one"), stats.max_coverage(n, confidence, "two")
        r.p(f"What {n} successful runs can support: the sample extremes bound at most {c1 * 100:.2f} % coverage "
            f"one-sided and {c2 * 100:.2f} % two-sided, at {confidence * 100:g} % confidence.")
    if n < need2 and (coverage, confidence) != (0.95, 0.95) and n >= stats.runs_needed(0.95, 0.95, "one"):
        r.h(3, "The same bounds at 95 % coverage, 95 % confidence (what this campaign can support)")
        r.table(stats.tolerance_table(ds, outputs, 0.95, 0.95).drop(columns=["statement"]), "tolerance_bounds_95_95")
    r.p("These bounds are conditional on a successful ascent (failed runs excluded). The planning table gives "
        "the runs a bound needs when it is the sample extreme (no run beyond it):", "note")
    r.table(stats.planning_table(), "planning", index=False)


def _sec_correlations(r, ds):
    cols = r.corr_cols
    nok = len(ds.ok)
    rc = stats.r_critical(nok)
    if nok < 3 or not ds.inputs:
        r.p("Not computed: " + ("fewer than 3 successful runs." if nok < 3 else "no dispersed inputs."))
        return
    r.p(f"Over the {nok} successful runs (pandas <code>DataFrame.corr</code>). "
        + (f"With {nok} runs, |r| below {rc:.2f} is not distinguishable from zero (5 % two-sided test)."
           if np.isfinite(rc) else ""), "note")
    rep = ds.repeated_inputs
    if rep:
        r.p("Inputs that repeat another input in every run (one draw applied to several paths) are shown once: "
            + ", ".join(f"<code>{html.escape(c)}</code> = <code>{html.escape(e)}</code>" for c, e in rep.items())
            + ".", "note")
    for method in ("pearson", "spearman"):
        m = stats.correlation_matrix(ds, ds.distinct_inputs, cols, method)
        r.h(3, f"Inputs x outputs, {method.capitalize()}")
        r.table(m, f"corr_inputs_outputs_{method}")
        r.figure(plots.heatmap(m, f"{ds.name}: inputs x outputs ({method})"), f"heatmap_inputs_outputs_{method}")
    for method in ("pearson", "spearman"):
        m = stats.output_correlation(ds, cols, method)
        r.h(3, f"Outputs x outputs, {method.capitalize()}")
        r.table(m, f"corr_outputs_outputs_{method}")
        r.figure(plots.heatmap(m, f"{ds.name}: outputs x outputs ({method})"), f"heatmap_outputs_outputs_{method}")


def _sec_figures(r, ds):
    outputs = r.klm or list(stats.KLM_OUTPUTS)
    r.figure(plots.histograms(ds, outputs), "histograms",
             "Successful runs. Dashed black: the nominal (undispersed) run. Dotted grey: the 0.135 % and 99.865 % "
             "sample percentiles. Red: requirement limits. The failed runs are counted on each panel; their "
             "outputs are not insertions and are shown in the failure figure instead.")
    r.figure(plots.scatter_strongest(ds), "scatter_strongest",
             "The input-output pairs with the largest |Spearman| correlation (successful runs).")


def _sec_thesis(r, ds):
    matched, amb = match_inputs(ds.distinct_inputs)
    if not matched:
        r.p("None of the thesis's dispersed inputs (m0, Isp, mdot, release position and velocity) is dispersed "
            "in this campaign: no Table 4.11 comparison.")
    elif len(ds.ok) < 3:
        r.p("Fewer than 3 successful runs: no correlation to compare with Table 4.11.")
    else:
        r.p("Thesis rows mapped to this dataset's inputs: " + ", ".join(
            f"{html.escape(k)} = <code>{html.escape(v)}</code>" for k, v in matched.items()) + ". "
            + ("" if not amb else "Several columns match " + ", ".join(amb) + "; the first is used. "), "note")
        r.h(3, "Table 4.11 side by side (this campaign, Pearson / thesis)")
        r.table(stats.thesis_matrix_side_by_side(ds), "thesis_table_4_11_side_by_side")
        long = stats.thesis_correlation_comparison(ds)
        r.table(long.set_index(["input", "output"]).drop(columns=["column"]).unstack("output")["difference"]
                .reindex(table_4_11().index), "thesis_table_4_11_difference")
        mine = long.pivot(index="input", columns="output", values="this").reindex(index=table_4_11().index,
                                                                               columns=table_4_11(True).columns)
        fig, axes = plt.subplots(1, 2, figsize=(14, 4.8))
        import seaborn as sns
        for ax, (m, t) in zip(axes, [(mine, f"this campaign ({len(ds.ok)} successful runs)"),
                                     (table_4_11(True), f"thesis Table 4.11 ({THESIS_RUNS} runs)")]):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", PendingDeprecationWarning)
                sns.heatmap(m.astype(float), vmin=-1, vmax=1, center=0, cmap="RdBu_r", annot=True, fmt=".2f",
                            ax=ax, cbar=False, annot_kws={"fontsize": 8}, linewidths=0.5)
            ax.set_title(t, fontsize=10)
            ax.set_xlabel("")
            ax.set_ylabel("")
        fig.tight_layout()
        r.figure(fig, "thesis_table_4_11", "Pearson correlations, this campaign beside the thesis's Table 4.11.")
        rc = stats.r_critical(len(ds.ok))
        rt = stats.r_critical(THESIS_RUNS)
        r.p(f"Sampling noise: with {len(ds.ok)} runs |r| &lt; {rc:.2f} is indistinguishable from zero, and with "
            f"the thesis's {THESIS_RUNS} runs |r| &lt; {rt:.2f}; differences of that size are noise.", "note")
    r.h(3, "Ranges beside the thesis's Fig 4.15 text")
    r.table(stats.thesis_ranges_comparison(ds), "thesis_fig_4_15_ranges")


def _sec_compare(r, ds):
    other = r.other
    res = stats.compare(ds, other)
    na, nb = res["names"]
    r.p(f"A = <code>{html.escape(ds.path)}</code> ({html.escape(na)}, guidance "
        f"{html.escape(str(ds.manifest.get('guidance_law', '?')))}), B = <code>{html.escape(other.path)}</code> "
        f"({html.escape(nb)}, guidance {html.escape(str(other.manifest.get('guidance_law', '?')))}).")
    fa, fb = stats.failure_rate(ds), stats.failure_rate(other)
    t = pd.DataFrame({"A": fa, "B": fb}).loc[["n_runs", "n_failed", "rate", "ci_low", "ci_high"]]
    r.h(3, "Failures")
    r.table(t.astype(float), "compare_failures")
    r.h(3, "Statistics side by side (successful runs)")
    r.table(res["side_by_side"], "compare_side_by_side")
    r.h(3, "Two-sample Kolmogorov-Smirnov test")
    r.table(res["ks"], "compare_ks")
    r.p("A small p-value says the two output distributions differ; the test treats the samples as independent.",
        "note")
    r.h(3, "Status of the shared run ids (A rows, B columns)")
    r.table(res["status"], "compare_status")
    r.h(3, "Paired differences B - A")
    r.table(res["pairing"], "compare_pairing", index=False)
    if len(res["paired"]):
        r.table(res["paired"], "compare_paired")
        r.figure(plots.paired_differences(ds, other), "compare_paired")
    else:
        r.p("No pairs: the datasets share no run id with the same sampled inputs, successful in both.")
    r.figure(plots.compare_histograms(ds, other), "compare_histograms")


def _sec_files(r, ds):
    r.p("Written beside this report (tables as CSV and Parquet, figures as PNG):")
    r.add("<ul>" + "".join(f"<li><code>{html.escape(f)}</code></li>" for f in r.files) + "</ul>")


def _sec_inputs(r, ds):
    m = ds.manifest
    r.table(pd.DataFrame([{"column": i.get("column"), "applies_to": i.get("applies_to"), "unit": i.get("unit"),
                           "distribution": str(i.get("distribution"))} for i in m["inputs"]]), "inputs", index=False)


def _sec_campaign_text(r, ds):
    r.add("<details><summary>campaign file</summary><pre>" + html.escape(ds.manifest["campaign_text"])
          + "</pre></details>")


# ----------------------------------------------------------------------------- the registry

#: the report's sections, in order (see the module docstring); a feature adds one line where it belongs.
#: "files" lists every file written before it: keep it after every section that writes tables or figures.
SECTIONS = [
    Section("glance", "At a glance", _sec_glance),
    Section("requirements", "Requirements", _sec_requirements),
    Section("failures", "Failures", _sec_failures),
    Section("summary", "Output statistics", _sec_summary),
    Section("correlations", "Correlations", _sec_correlations),
    Section("figures", "Figures", _sec_figures),
    Section("thesis", "Comparison with the thesis (Section 4.2.2)", _sec_thesis),
    Section("compare", "Comparison with a second dataset", _sec_compare, applies=lambda r, ds: r.other is not None),
    Section("inputs", "Dispersed inputs", _sec_inputs, applies=lambda r, ds: bool(ds.manifest.get("inputs"))),
    Section("files", "Files", _sec_files),
    Section("campaign", None, _sec_campaign_text, applies=lambda r, ds: bool(ds.manifest.get("campaign_text"))),
]


def register(section, after=None, before=None, sections=None):
    """Insert ``section`` into ``sections`` (default :data:`SECTIONS`) after or before the section with that key.

    With neither ``after`` nor ``before`` it goes just before ``"files"``.  A
    section with the same key is replaced in place.  Returns the list.
    """
    lst = SECTIONS if sections is None else sections
    if not isinstance(section, Section):
        raise TypeError(f"register: expected a Section, got {type(section).__name__}")
    if after is not None and before is not None:
        raise ValueError("register: give after= or before=, not both")
    keys = [s.key for s in lst]
    if section.key in keys:
        lst[keys.index(section.key)] = section
        return lst
    ref = after if after is not None else (before if before is not None else "files")
    if ref not in keys:
        raise KeyError(f"register: no report section {ref!r} (sections: {', '.join(keys)})")
    lst.insert(keys.index(ref) + (1 if after is not None else 0), section)
    return lst


# ----------------------------------------------------------------------------- entry point


def write_report(dataset, out_dir=None, compare=None, outputs=None, coverage=stats.COVERAGE,
                 confidence=stats.CONFIDENCE, sections=None):
    """Write ``report.html``, ``figures/`` and ``tables/`` for a dataset; return the report's path.

    Parameters
    ----------
    dataset : path or :class:`mc.stats.Dataset`
    out_dir : path, default ``DATASET/report``
    compare : path or Dataset, optional
        A second dataset (e.g. the other guidance law on the same inputs).
    outputs : list of str, optional
        Outputs besides time of flight and the klm errors to put in the
        correlation matrices and the summary.
    coverage, confidence : float
        Of the tolerance bounds.
    sections : list of :class:`Section`, optional
        The sections to write, in order (default :data:`SECTIONS`).
    """
    ds = dataset if isinstance(dataset, stats.Dataset) else stats.load(dataset)
    out_dir = Path(out_dir) if out_dir is not None else Path(ds.path) / "report"
    other = None
    if compare is not None:
        other = compare if isinstance(compare, stats.Dataset) else stats.load(compare)
    r = Report(out_dir, ds, other=other, outputs=outputs, coverage=coverage, confidence=confidence)
    m = ds.manifest
    r.add(f"<h1>Statistical review: {html.escape(str(ds.name))}</h1>")
    meta = [("dataset", ds.path), ("campaign file", m.get("campaign_file")), ("scenario", m.get("scenario_file")),
            ("guidance law", m.get("guidance_law")), ("seed", m.get("seed")), ("sampling", m.get("sampling")),
            ("runs planned", m.get("n_runs")), ("complete", m.get("complete")),
            ("campaign sha256", (m.get("campaign_sha256") or "")[:16]), ("started", m.get("started")),
            ("finished", m.get("finished")), ("report written", _dt.datetime.now().isoformat(timespec="seconds"))]
    r.p(" &middot; ".join(f"<b>{html.escape(a)}</b> {html.escape(str(b))}" for a, b in meta if b is not None), "note")
    for sec in sections if sections is not None else SECTIONS:
        sec.write(r, ds)

    doc = ("<!DOCTYPE html><html><head><meta charset=\"utf-8\">"
           f"<title>{html.escape(str(ds.name))}: statistical review</title><style>{CSS}</style></head><body>"
           + "\n".join(r.parts) + "</body></html>")
    path = out_dir / "report.html"
    path.write_text(doc, encoding="utf-8")
    return path
