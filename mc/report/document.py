"""The statistical review of a campaign dataset as one self-contained HTML file.

``write_report(dataset_dir, out_dir)`` writes

* ``report.html`` -- figures embedded as base64 PNG, tables as HTML, no
  external resource: it opens offline and can be mailed as one file;
* ``figures/*.png`` -- the same figures as files;
* ``tables/*.csv`` and ``tables/*.parquet`` -- every table of the report.

The report leads with what a reviewer asks first (runs, failures,
requirements pass/fail), then the statistics, the tolerance bounds, the
correlation matrices and the figures, then the comparison with the thesis
and (``other=``, ``mc report --compare``) with a second dataset.  A dataset with no successful run,
a single run, constant columns or missing outputs still gives a report, with
the problem stated where the numbers would be.

The sections are the ordered list :data:`SECTIONS` (:class:`Section`, :func:`register`); how a
section plugs in is the package's docstring (:mod:`mc.report`).  The sections every report has are
written here; each optional one is a module of :mod:`mc.report.sections`.
"""
from __future__ import annotations

import base64
import datetime as _dt
import html
import importlib
import re
import traceback
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Callable, Union

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from . import plots, render  # noqa: E402
from ..analysis import stats  # noqa: E402
from ..dataset import atomic_directory  # noqa: E402
from ..errors import InputError  # noqa: E402
from . import tables as T  # noqa: E402
from ..analysis.thesis_reference import THESIS_RUNS, match_inputs, table_4_11  # noqa: E402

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
.tbl{margin:.6em 0 1em;max-width:100%;overflow-x:auto}
table{border-collapse:collapse;font-size:12.5px;font-variant-numeric:tabular-nums}
th,td{border:1px solid #ccc;padding:3px 6px;text-align:right}
td{white-space:nowrap} td.l{text-align:left;white-space:normal;max-width:28em} td.wrap{white-space:normal}
th{background:#f3f3f3;font-weight:600;vertical-align:bottom;white-space:normal;min-width:3.5em}
th.l{text-align:left} th.grp{text-align:center;background:#e9edf2}
th .u{font-weight:normal;color:#555}
td:first-child,th:first-child{text-align:left}
table.corr td{min-width:3.6em}
.na{color:#777} td sup,.tnotes sup{color:#a05000;font-weight:bold}
.tnotes{font-size:11.5px;color:#444;margin:.3em 0 0;max-width:1100px;line-height:1.45}
.badge{display:inline-block;padding:1px 6px;border-radius:3px;font-weight:bold}
.glance{display:flex;gap:1em;flex-wrap:wrap} .card{border:1px solid #ccc;border-radius:6px;padding:.6em 1em;min-width:11em}
.card .v{font-size:1.5em;font-weight:bold}
.PASS{background:#d9f2d9} .FAIL{background:#f8d0d0} .INSUFFICIENT{background:#fde9c4} .NOT{background:#fde9c4}
.warn{background:#fff4d6;border-left:4px solid #e0a800;padding:.5em .8em;margin:.5em 0}
.err{background:#fde0e0;border-left:4px solid #c00;padding:.5em .8em;margin:.5em 0;white-space:pre-wrap;font-family:monospace;font-size:12px}
.note{color:#555;font-size:.92em} img{max-width:100%;border:1px solid #eee;margin:.4em 0}
code{background:#f4f4f4;padding:0 3px} td code{white-space:nowrap}
"""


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


# ----------------------------------------------------------------------------- displayed tables
# What the page shows; the CSV/Parquet files keep the statistics' own full-precision columns.

_PCT_HEAD = {0.135: "0.135 %", 2.5: "2.5 %", 50.0: "50 %", 97.5: "97.5 %", 99.865: "99.865 %"}


def _show_summary(sm):
    """The per-output summary: one unit (with its SI prefix) and one resolution per row."""
    pct = [c for c in sm.columns if c.startswith("p") and c[1:].replace(".", "").isdigit()]
    cols = [T.Col("output", align="l"), T.Col("unit", align="l"), T.Col("runs", T.integer),
            T.Col("mean"), T.Col("std"), T.Col("min")]
    cols += [T.Col(_PCT_HEAD.get(float(c[1:]), c[1:] + " %"), group="sample percentiles") for c in pct]
    cols += [T.Col("max"), T.Col("mean - 3\u03c3", group="Gaussian (not a bound)"),
             T.Col("mean + 3\u03c3", group="Gaussian (not a bound)"), T.Col("nominal run"), T.Col("note", align="l")]
    t = T.Table(cols)
    num = ["mean", "std", "min"] + pct + ["max", "mean-3sigma", "mean+3sigma", "nominal"]
    for o, r in sm.iterrows():
        n = int(r["n"])
        sc = T.row_scale([r[c] for c in num], r["unit"], spread=r["std"])
        why = r["note"] or ("no successful run has a finite value" if n == 0 else "")
        cells = []
        for c in num:
            v = r[c]
            if T.is_missing(v):
                if c == "nominal":
                    v = T.Missing("the manifest records no nominal (undispersed) value for this output")
                elif n == 0:
                    v = T.Missing(f"{o}: {why}")
                elif c in ("std", "mean-3sigma", "mean+3sigma"):
                    v = T.Missing("one value: no standard deviation")
                else:
                    v = T.Missing("not computed")
            cells.append(sc(v) if not T.is_missing(v) else v)
        note = r["note"]
        if int(r.get("n_nonfinite", 0) or 0):
            note = (note + "; " if note else "") + f"{int(r['n_nonfinite'])} non-finite values left out"
        t.add(o, T.unit_cell(sc.unit or T.pretty_unit(r["unit"])), n, *cells, note)
    return t


def _show_tolerance(tt, coverage, confidence):
    cov = T.percent(coverage)
    g2, g1 = f"two-sided {cov} interval", f"one-sided {cov} bounds"
    cols = [T.Col("output", align="l"), T.Col("unit", align="l"), T.Col("runs", T.integer),
            T.Col("order statistics", group=g2), T.Col("lower", group=g2), T.Col("upper", group=g2),
            T.Col("confidence", T.percent, group=g2), T.Col("runs needed", T.integer, group=g2),
            T.Col("lower", group=g1), T.Col("from", group=g1), T.Col("upper", group=g1), T.Col("from", group=g1),
            T.Col("confidence", T.percent, group=g1), T.Col("runs needed", T.integer, group=g1)]
    t = T.Table(cols)
    for o, r in tt.iterrows():
        n = int(r["n"])
        sc = T.row_scale([r["two_sided_lower"], r["two_sided_upper"], r["lower_bound"], r["upper_bound"]], r["unit"])
        if n == 0:
            why2 = why1 = f"{o}: no successful run with a finite value"
        else:
            why2 = (f"{n:,} runs are too few for a distribution-free two-sided {cov} interval at "
                    f"{T.percent(confidence)} confidence: {int(r['two_sided_runs_needed']):,} runs are needed")
            why1 = (f"{n:,} runs are too few for a distribution-free one-sided {cov} bound at "
                    f"{T.percent(confidence)} confidence: {int(r['one_sided_runs_needed']):,} runs are needed")

        def val(v, why):
            return T.Missing(why) if T.is_missing(v) else sc(v)

        def rank(k, why):
            return T.Missing(why) if T.is_missing(k) else f"X({int(k)})"

        two_r = r["two_sided_ranks"] or T.Missing(why2)
        t.add(o, T.unit_cell(sc.unit or T.pretty_unit(r["unit"])), n, two_r,
              val(r["two_sided_lower"], why2), val(r["two_sided_upper"], why2),
              T.Missing(why2) if T.is_missing(r["two_sided_confidence"]) else r["two_sided_confidence"],
              int(r["two_sided_runs_needed"]),
              val(r["lower_bound"], why1), rank(r["lower_rank"], why1), val(r["upper_bound"], why1),
              rank(r["upper_rank"], why1),
              T.Missing(why1) if T.is_missing(r["one_sided_confidence"]) else r["one_sided_confidence"],
              int(r["one_sided_runs_needed"]))
    return t


_VERDICT_CLASS = {"PASS": "PASS", "FAIL": "FAIL", "INSUFFICIENT RUNS": "INSUFFICIENT", "NOT DEMONSTRATED": "NOT",
                  "NOT EVALUATED": "NOT"}


def _verdict(v):
    return T.Html(f'<span class="badge {_VERDICT_CLASS.get(v, "NOT")}">{html.escape(str(v))}</span>')


def _requirement_text(q, unit):
    """``|eps_vk| ≤ 5 m/s``, ``perigee_alt ≥ 200 km``: the requirement with its limits in engineering units."""
    o = q.get("output", "?")
    x = f"|{o}|" if q.get("abs") else o
    lo, hi = q.get("min"), q.get("max")

    def lim(v):
        return html.escape(T.exact(v, unit or ""))
    if lo is not None and hi is not None:
        return f"{lim(lo)} ≤ {html.escape(x)} ≤ {lim(hi)}"
    if hi is not None:
        return f"{html.escape(x)} ≤ {lim(hi)}"
    if lo is not None:
        return f"{html.escape(x)} ≥ {lim(lo)}"
    return f"{html.escape(x)}: no limit given"


def _show_requirements(reqs, ds):
    gv, gs, gp = "violations", "order statistic checked", "P(meet), one-sided Clopper-Pearson"
    cols = [T.Col("requirement", align="l"), T.Col("coverage", T.percent), T.Col("confidence", T.percent),
            T.Col("runs", T.integer), T.Col("failed runs", T.integer),
            T.Col("all (failed counted)", T.integer, group=gv), T.Col("successful runs outside", T.integer, group=gv),
            T.Col("allowed", T.integer, group=gv),
            T.Col("rank", group=gs), T.Col("value", group=gs, align="r", cls="wrap"),
            T.Col("lower", T.percent, group=gp), T.Col("upper", T.percent, group=gp),
            T.Col("runs needed", T.integer), T.Col("verdict", align="l")]
    t = T.Table(cols)
    decl = ds.requirements if len(ds.requirements) == len(reqs) else [None] * len(reqs)
    for (_, q), d in zip(reqs.iterrows(), decl):
        text = (_requirement_text(d, ds.unit(q["output"])) if isinstance(d, dict)
                else html.escape(str(q["requirement"])))
        name = T.Html(f"<b>{html.escape(str(q['name']))}</b><br><code>{text}</code>")
        if q["verdict"] == "NOT EVALUATED":
            why = f"{q['name']}: not evaluated ({q['explanation']})"
            miss = T.Missing(why)
            t.add(name, q["coverage"], q["confidence"], q["n_runs"], q["n_failed"], miss, miss, miss, miss, miss,
                  miss, miss, q["runs_needed"], _verdict(q["verdict"]))
            continue
        none_allowed = (f"{int(q['n_runs']):,} runs cannot show {T.percent(q['coverage'])} coverage at "
                        f"{T.percent(q['confidence'])} confidence even with no violation "
                        f"({int(q['runs_needed']):,} needed): no violation count is allowed and no order "
                        "statistic bounds the output")
        has_rank = isinstance(q["rank"], str) and q["rank"]
        allowed = q["allowed_violations"] if has_rank else T.Missing(none_allowed)
        rank = q["rank"] if has_rank else T.Missing(none_allowed)
        if has_rank and not T.is_missing(q["bound"]):
            kind = str(q["bound_kind"])
            val = T.quantity(q["bound"], ds.unit(q["output"]))
            val = T.Html(f"{html.escape(val) if isinstance(val, str) else val.markup}"
                         f'<br><span class="note">{html.escape(kind)}</span>')
        else:
            val = T.Missing(none_allowed)
        t.add(name, q["coverage"], q["confidence"], q["n_runs"], q["n_failed"], q["n_violations"],
              q["n_violations_ok"], allowed, rank, val, q["p_lower"], q["p_upper"], q["runs_needed"],
              _verdict(q["verdict"]))
    return t


def _show_failures(fb, confidence=0.95, design=False):
    cols = [T.Col("status", align="l"), T.Col("runs", T.integer), T.Col("share of all runs", T.percent)]
    if not design:  # a design's points are not independent draws: no interval
        cols.append(T.Col(f"{T.percent(confidence)} interval (Clopper-Pearson)"))
    cols += [T.Col("example runs", align="l"), T.Col("example reason", align="l")]
    t = T.Table(cols)
    for st, r in fb.iterrows():
        ci = [] if design else [f"{T.percent(r['ci_low'])[:-2]} \u2013 {T.percent(r['ci_high'])}"]
        t.add(T.Html(f"<code>{html.escape(str(st))}</code>"), r["count"], r["fraction"], *ci, r["example_runs"],
              r["example_reason"] or ("" if st == stats.OK else T.Missing("no reason recorded")))
    return t


def _corr_reason(ds, row, col, nok):
    if nok < 3:
        return f"fewer than 3 successful runs ({nok}): no correlation"
    ok = ds.ok
    for c in (row, col):
        if c not in ok.columns:
            return f"{c} is not in the dataset"
    for c in (row, col):
        if ok[c].nunique(dropna=True) <= 1:
            return f"{c} is constant over the successful runs: no correlation defined"
    return "no correlation defined (too few finite pairs)"


def _show_corr(m, ds):
    nok = len(ds.ok)
    cols = [T.Col(f"{m.index.name or ''} \\ {m.columns.name or ''}".strip(" \\"), align="l")]
    cols += [T.Col(str(c), T.signed) for c in m.columns]
    t = T.Table(cols, cls="corr")
    for i, row in m.iterrows():
        t.add(i, *[T.Missing(_corr_reason(ds, i, c, nok)) if T.is_missing(v) else v for c, v in row.items()])
    return t


def _show_thesis_side(long):
    ins = list(dict.fromkeys(long["input"]))
    outs = list(dict.fromkeys(long["output"]))
    t = T.Table([T.Col("thesis input", align="l")] + [T.Col(o) for o in outs], cls="corr")
    cell = {(q["input"], q["output"]): q for q in long.to_dict("records")}
    for i in ins:
        cells = []
        for o in outs:
            q = cell[(i, o)]
            th = T.signed(q["thesis"])
            v = q["this"]
            if T.is_missing(v):
                why = ("not dispersed in this campaign" if not q["column"]
                       else "no correlation defined in this campaign (constant column or too few runs)")
                cells.append(T.Noted(f"{T.DASH} / {th}", f"{i}: {why}"))
            else:
                cells.append(f"{T.signed(v)} / {th}")
        t.add(i, *cells)
    return t


def _show_thesis_difference(diff, long):
    t = T.Table([T.Col("thesis input", align="l")] + [T.Col(str(o), T.signed) for o in diff.columns], cls="corr")
    mapped = dict(zip(long["input"], long["column"]))
    for i, row in diff.iterrows():
        why = f"{i}: " + ("not dispersed in this campaign" if not mapped.get(i)
                          else "no correlation defined in this campaign")
        t.add(i, *[T.Missing(why) if T.is_missing(v) else v for v in row])
    return t


def _show_ranges(rt):
    cols = [T.Col("output", align="l"), T.Col("unit", align="l"), T.Col("low", group="thesis Fig 4.15 range"),
            T.Col("high", group="thesis Fig 4.15 range"), T.Col("runs", T.integer),
            T.Col("min", group="this campaign"), T.Col("0.135 %", group="this campaign"),
            T.Col("50 %", group="this campaign"), T.Col("99.865 %", group="this campaign"),
            T.Col("max", group="this campaign"), T.Col("all inside the thesis range", T.yes_no),
            T.Col("share of runs inside", T.percent)]
    t = T.Table(cols)
    keys = ["thesis_low", "thesis_high", "min", "p0.135", "p50", "p99.865", "max"]
    for o, r in rt.iterrows():
        sc = T.row_scale([r[k] for k in keys], r["unit"])
        nodata = T.Missing(f"{o}: no successful run")
        vals = [nodata if T.is_missing(r[k]) else sc(r[k]) for k in keys]
        inside = nodata if int(r["n"]) == 0 else bool(r["within_thesis_range"])
        frac = nodata if T.is_missing(r["fraction_in_thesis_range"]) else r["fraction_in_thesis_range"]
        t.add(o, T.unit_cell(sc.unit or T.pretty_unit(r["unit"])), vals[0], vals[1], r["n"], *vals[2:], inside, frac)
    return t


def _show_planning(pl):
    confs = list(dict.fromkeys(pl["confidence"]))
    cols = [T.Col("coverage", T.percent)]
    cols += [T.Col(f"{T.percent(g)} confidence", T.integer, group="one-sided bound: runs needed") for g in confs]
    cols += [T.Col(f"{T.percent(g)} confidence", T.integer, group="two-sided interval: runs needed") for g in confs]
    t = T.Table(cols)
    for p, g in pl.groupby("coverage", sort=False):
        g = g.set_index("confidence")
        t.add(p, *[g.loc[c, "one_sided"] for c in confs], *[g.loc[c, "two_sided"] for c in confs])
    return t


def _show_inputs(inputs):
    cols = [T.Col("input column", align="l"), T.Col("applies to", align="l"), T.Col("unit", align="l"),
            T.Col("distribution", align="l")]
    t = T.Table(cols)
    for i in inputs:
        t.add(T.Html(f"<code>{html.escape(str(i.get('column')))}</code>"), i.get("applies_to") or "",
              T.unit_cell(T.pretty_unit(i.get("unit") or "")), _distribution_text(i.get("distribution"), i.get("unit")))
    return t


def _distribution_text(d, unit=None):
    """``{'dist': 'uniform', 'nominal': 30.0, 'half_width': 2.0}`` -> ``uniform: nominal 30, half width 2``."""
    if not isinstance(d, dict):
        return str(d)
    d = dict(d)
    kind = d.pop("dist", None) or d.pop("kind", None) or d.pop("scipy", None) or "?"

    u = T.pretty_unit(unit) if unit and unit != "-" else ""

    def v(k, x):
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            return str(x)
        shape = k in ("a", "b", "c", "s", "df", "shape", "p")  # scipy shape parameters have no unit
        return T.plain(x) + (f" {u}" if u and not shape else "")
    parts = [f"{k.replace('_', ' ')} {v(k, x)}" for k, x in d.items()]
    return f"{kind}: " + ", ".join(parts) if parts else str(kind)


class _PendingFigure:
    """The place of a figure drawn when the report is finished."""

    def __init__(self, index):
        self.index = index


class Report:
    """The report being written: its output directory, its HTML parts and what every section may read.

    Sections write through :meth:`p`, :meth:`h`, :meth:`warn`, :meth:`table`
    and :meth:`figure`; the attributes set in ``__init__`` are the report's
    options and the statistics several sections share (computed once).
    """

    def __init__(self, out_dir, ds=None, other=None, outputs=None, coverage=stats.COVERAGE,
                 confidence=stats.CONFIDENCE, workers=None):
        self.out = Path(out_dir)
        self.workers = workers
        (self.out / "figures").mkdir(parents=True, exist_ok=True)
        (self.out / "tables").mkdir(parents=True, exist_ok=True)
        self.parts = []
        self.files = []
        self._pending = []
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

    def table(self, df, name=None, index=True, save=None, show=None, missing="not available"):
        """Show a table; write ``save`` (default ``df``) as ``tables/NAME.csv`` and ``.parquet``.

        ``show`` is the :class:`mc.report.tables.Table` to display (units in the
        headers, engineering numbers, missing values as a dash with a footnote
        saying why); without it ``df`` is shown through
        :func:`mc.report.tables.generic`, NaN cells footnoted with ``missing``.
        """
        keep = save if save is not None else df
        if name is not None and keep is not None:
            d = _flat(keep) if len(keep.columns) else pd.DataFrame({"empty": []})
            d.to_csv(self.out / "tables" / f"{name}.csv", index=False)
            d.to_parquet(self.out / "tables" / f"{name}.parquet", index=False)
            self.files += [f"tables/{name}.csv", f"tables/{name}.parquet"]
        if show is None:
            if df is None or len(df) == 0:
                self.add('<p class="note">(empty)</p>')
                return
            show = T.generic(df, index=index, missing=missing)
        self.add(T.render(show))

    def figure(self, fig, name, caption="", weight=1.0, early=False):
        """Save a figure as ``figures/NAME.png`` and embed it.

        ``fig`` is a :class:`matplotlib.figure.Figure` (drawn now and closed)
        or a callable returning one: that is drawn when the report is
        finished, with the report's other figures, in two processes where two
        cores are free (:mod:`mc.report.render`); ``weight`` (its number of panels,
        say) helps balance them.  ``early=True`` starts a callable at once in a child
        process of its own (:class:`mc.report.render.Early`), while the other sections are
        computed: for a costly figure that depends on nothing else of the report (the
        trajectory bundle).  The figure keeps its place on the page.
        """
        self.files.append(f"figures/{name}.png")
        if callable(fig) and not hasattr(fig, "savefig"):
            if early:
                fig = render.Early(fig, self.workers)
            self._pending.append((fig, name, caption, float(weight)))
            self.parts.append(_PendingFigure(len(self._pending) - 1))
            return
        data, err = render.draw(lambda: fig)
        self.add(self._figure_html(name, caption, data, err))

    def _figure_html(self, name, caption, data, err):
        if err is not None:
            return (f'<div class="err">Figure {html.escape(name)} could not be drawn:\n{html.escape(err)}</div>')
        (self.out / "figures" / f"{name}.png").write_bytes(data)
        b64 = base64.b64encode(data).decode("ascii")
        return (f'<figure><img alt="{html.escape(name)}" src="data:image/png;base64,{b64}">'
                f'<figcaption class="note">{caption}</figcaption></figure>')

    def finish(self, workers=None):
        """Draw the pending figures (see :meth:`figure`) into their places."""
        if not self._pending:
            return
        workers = self.workers if workers is None else workers
        late = [k for k, (j, _, _, _) in enumerate(self._pending) if not isinstance(j, render.Early)]
        drawn = render.render([self._pending[k][0] for k in late], [self._pending[k][3] for k in late], workers)
        out = [None] * len(self._pending)
        for k, res in zip(late, drawn):
            out[k] = res
        for k, (j, _, _, _) in enumerate(self._pending):
            if isinstance(j, render.Early):
                out[k] = j.result()
        for k, part in enumerate(self.parts):
            if isinstance(part, _PendingFigure):
                _, name, caption, _ = self._pending[part.index]
                self.parts[k] = self._figure_html(name, caption, *out[part.index])
        self._pending = []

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

    @classmethod
    def from_module(cls, key, title, module):
        """The section written by ``module``'s ``build(r, ds)``, where its ``applies(r, ds)`` says so.

        ``module`` (a dotted name: ``"mc.report.sections.envelope"``) is imported when a report is
        written, not before: a feature's report code costs nothing to the reports without it.
        """
        return cls(key, title, f"{module}:build", applies=f"{module}:applies")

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
    if n and ds.design:
        cards.append(("failed design points", f"{int(fr['n_failed'])} ({fr['rate'] * 100:.1f} %)"))
    elif n:
        cards.append(("failed", f"{int(fr['n_failed'])} ({fr['rate'] * 100:.1f} %)"))
        cards.append(("failure rate, 95 % CI", f"{fr['ci_low'] * 100:.1f} \u2013 {fr['ci_high'] * 100:.1f} %"))
    else:
        cards.append(("failed", "-"))
    if len(reqs) and ds.design:
        cards.append(("requirements", f"{len(reqs)} not judged (design)"))
    elif len(reqs):
        v = reqs["verdict"].value_counts()
        cards.append(("requirements", " / ".join(f"{k} {v[k]}" for k in v.index)))
    else:
        cards.append(("requirements", "none declared"))
    r.add('<div class="glance">' + "".join(
        f'<div class="card"><div class="note">{html.escape(a)}</div><div class="v">{html.escape(b)}</div></div>'
        for a, b in cards) + "</div>")
    if ds.design:
        r.warn(f"Not a Monte Carlo sample: {stats.design_note(ds.design)}. This report gives no failure "
               "probability interval, no tolerance bound and no requirement verdict; its maps, tables and "
               "indices describe the design.")
    for w in _problems(ds):
        r.warn(w)
    r.p(FAILED_RUNS_POLICY, "note")


def _sec_requirements(r, ds):
    reqs = r.requirements
    if len(reqs) == 0:
        r.p("The campaign declares no requirement. (A campaign file may declare requirements on outputs, e.g. "
            "<code>|eps_vk| &lt;= 5 m/s</code>, with a coverage and a confidence.)")
        return
    if ds.design:
        r.p(f"{len(reqs)} requirement(s) declared, none judged: {html.escape(stats.design_note(ds.design))}. "
            "Each one's violations among the design points (failed points counted as violations):")
        small = reqs[["name", "requirement", "n_runs", "n_failed", "n_violations"]].rename(columns={
            "n_runs": "design points", "n_failed": "failed points", "n_violations": "violations (failed counted)"})
        r.table(small, "requirements", index=False, save=reqs)
        return
    r.table(reqs, "requirements", show=_show_requirements(reqs, ds))
    r.add("<ul>" + "".join(f"<li><b>{html.escape(str(a))}</b>: {html.escape(_prose(b))}</li>"
                           for a, b in zip(reqs["name"], reqs["explanation"])) + "</ul>")
    r.p("A requirement passes when, counting every failed run as a violation, the exact binomial "
        "calculation shows that at least the stated coverage of all flights meets it with the stated confidence: "
        "<code>P[Binom(n, coverage) &le; n - v - 1] &ge; confidence</code> with <i>v</i> violations "
        "(<i>violations, all</i>; <i>successful runs outside</i> are those of them that reached an insertion "
        "outside the limit). Equivalently the order statistic <code>X(n - allowed)</code> of the checked quantity "
        "(failed runs placed beyond the limit; <i>order statistic checked</i>) is inside the limit, and the "
        "one-sided Clopper-Pearson lower bound on the probability of meeting the requirement (<i>P(meet), "
        "lower</i>) is at least the coverage. FAIL means the requirement is shown violated (the upper bound "
        "<i>P(meet), upper</i> is below the coverage). NOT DEMONSTRATED: too many violations to show it met, too "
        "few to show it violated. INSUFFICIENT RUNS: the campaign is too small to demonstrate the claim whatever "
        "its results (<i>runs needed</i> runs would be needed with no violation at all). Only PASS is a pass.",
        "note")


def _prose(text):
    """A statistics explanation for reading: ``>=`` as ``≥``, counts of 1,000 and more grouped."""
    text = str(text).replace(">=", "\u2265").replace("<=", "\u2264")
    return re.sub(r"(?<![\d.,(])(\d{4,})(?![\d.])", lambda m: f"{int(m.group(1)):,}", text)


def _sec_failures(r, ds):
    fr = r.failure_rate
    if len(ds.runs) == 0:
        r.p("No runs.")
        return
    if ds.design:
        r.p(f"{int(fr['n_failed'])} of {int(fr['n_runs'])} design points failed ({fr['rate'] * 100:.2f} % of the "
            f"points; no interval: the points are a {html.escape(ds.design)} design, not independent draws).")
    else:
        r.p(f"{int(fr['n_failed'])} of {int(fr['n_runs'])} runs failed: rate {fr['rate'] * 100:.2f} %, "
            f"95 % Clopper-Pearson interval [{fr['ci_low'] * 100:.2f} %, {fr['ci_high'] * 100:.2f} %].")
    fb = stats.failures_by_reason(ds)
    r.table(fb, "failures_by_reason", show=_show_failures(fb, design=bool(ds.design)))
    r.figure(partial(plots.failures, ds), "failures", weight=10,
             caption="Runs by status, and each dispersed input's histogram for successful (green) and failed (red) runs: "
             "the inputs the failures come from.")


def _sec_summary(r, ds):
    outputs, coverage, confidence = r.table_outputs, r.coverage, r.confidence
    sm = stats.summary(ds, outputs)
    r.table(sm, "summary", show=_show_summary(sm))
    r.p("Over the successful runs. Percentiles are sample estimates (linear interpolation between order "
        "statistics): the 0.135 % and 99.865 % percentiles of a few hundred runs are extrapolations from the "
        "two or three most extreme runs and carry no confidence. <code>mean &plusmn; 3 sigma</code> is what a "
        "Gaussian would give; it is not a coverage claim. The distribution-free bounds below are.", "note")
    if ds.design:
        r.p(f"Distribution-free (Wilks) tolerance bounds: not given. {html.escape(stats.design_note(ds.design))}; "
            "the table above describes the design's successful points only.", "note")
        return
    r.h(3, f"Distribution-free (Wilks) tolerance bounds: {coverage * 100:g} % coverage, "
           f"{confidence * 100:g} % confidence")
    tt = stats.tolerance_table(ds, outputs, coverage, confidence)
    r.table(tt.drop(columns=["statement"]), "tolerance_bounds", show=_show_tolerance(tt, coverage, confidence))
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
        t95 = stats.tolerance_table(ds, outputs, 0.95, 0.95)
        r.table(t95.drop(columns=["statement"]), "tolerance_bounds_95_95", show=_show_tolerance(t95, 0.95, 0.95))
    r.p("These bounds are conditional on a successful ascent (failed runs excluded). The planning table gives "
        "the runs a bound needs when it is the sample extreme (no run beyond it):", "note")
    pl = stats.planning_table()
    r.table(pl, "planning", show=_show_planning(pl))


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
        r.table(m, f"corr_inputs_outputs_{method}", show=_show_corr(m, ds))
        r.figure(partial(plots.heatmap, m, f"{ds.name}: inputs x outputs ({method})"),
                 f"heatmap_inputs_outputs_{method}", weight=2)
    for method in ("pearson", "spearman"):
        m = stats.output_correlation(ds, cols, method)
        r.h(3, f"Outputs x outputs, {method.capitalize()}")
        r.table(m, f"corr_outputs_outputs_{method}", show=_show_corr(m, ds))
        r.figure(partial(plots.heatmap, m, f"{ds.name}: outputs x outputs ({method})"),
                 f"heatmap_outputs_outputs_{method}", weight=2)


def _sec_figures(r, ds):
    outputs = r.klm or list(stats.KLM_OUTPUTS)
    r.figure(partial(plots.histograms, ds, outputs), "histograms", weight=7,
             caption="Successful runs. Dashed black: the nominal (undispersed) run. Dotted grey: the 0.135 % and "
                     "99.865 % sample percentiles. Red: requirement limits. The failed runs are counted on each "
                     "panel; their outputs are not insertions and are shown in the failure figure instead.")
    r.figure(partial(plots.scatter_strongest, ds), "scatter_strongest", weight=6,
             caption="The input-output pairs with the largest |Spearman| correlation (successful runs).")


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
        long = stats.thesis_correlation_comparison(ds)
        r.table(stats.thesis_matrix_side_by_side(ds, long=long), "thesis_table_4_11_side_by_side",
                show=_show_thesis_side(long))
        diff = (long.set_index(["input", "output"]).drop(columns=["column"]).unstack("output")["difference"]
                .reindex(index=table_4_11().index, columns=list(dict.fromkeys(long["output"]))))
        r.h(3, "Differences, this campaign minus the thesis")
        r.table(diff, "thesis_table_4_11_difference", show=_show_thesis_difference(diff, long))
        mine = long.pivot(index="input", columns="output", values="this").reindex(index=table_4_11().index,
                                                                               columns=table_4_11(True).columns)
        r.figure(partial(plots.heatmap_pair, mine, table_4_11(True), (f"this campaign ({len(ds.ok)} successful runs)",
                                                                       f"thesis Table 4.11 ({THESIS_RUNS} runs)")),
                 "thesis_table_4_11", "Pearson correlations, this campaign beside the thesis's Table 4.11.", weight=4)
        rc = stats.r_critical(len(ds.ok))
        rt = stats.r_critical(THESIS_RUNS)
        r.p(f"Sampling noise: with {len(ds.ok)} runs |r| &lt; {rc:.2f} is indistinguishable from zero, and with "
            f"the thesis's {THESIS_RUNS} runs |r| &lt; {rt:.2f}; differences of that size are noise.", "note")
    r.h(3, "Ranges beside the thesis's Fig 4.15 text")
    rt = stats.thesis_ranges_comparison(ds)
    r.table(rt, "thesis_fig_4_15_ranges", show=_show_ranges(rt))


def _sec_files(r, ds):
    r.p("Written beside this report (tables as CSV and Parquet, figures as PNG):")
    r.add("<ul>" + "".join(f"<li><code>{html.escape(f)}</code></li>" for f in r.files) + "</ul>")


def _sec_inputs(r, ds):
    m = ds.manifest
    r.table(pd.DataFrame([{"column": i.get("column"), "applies_to": i.get("applies_to"), "unit": i.get("unit"),
                           "distribution": str(i.get("distribution"))} for i in m["inputs"]]), "inputs",
            show=_show_inputs(m["inputs"]))


def _sec_campaign_text(r, ds):
    r.add("<details><summary>campaign file</summary><pre>" + html.escape(ds.manifest["campaign_text"])
          + "</pre></details>")


# ----------------------------------------------------------------------------- the registry

#: the report's sections, in order (see :mod:`mc.report`); a feature adds one line where it belongs.
#: "files" lists every file written before it: keep it after every section that writes tables or figures.
SECTIONS = [
    Section("glance", "At a glance", _sec_glance),
    Section.from_module("trajectories", "Trajectory bundle", "mc.report.sections.trajectories"),
    Section.from_module("insertion", "Insertion dispersion", "mc.report.sections.insertion"),
    Section("requirements", "Requirements", _sec_requirements),
    Section("failures", "Failures", _sec_failures),
    Section("summary", "Output statistics", _sec_summary),
    Section.from_module("envelope", "Envelope", "mc.report.sections.envelope"),
    Section("correlations", "Correlations", _sec_correlations),
    Section.from_module("sensitivity", "Sensitivity", "mc.report.sections.sensitivity"),
    Section("figures", "Figures", _sec_figures),
    Section("thesis", "Comparison with the thesis (Section 4.2.2)", _sec_thesis),
    Section.from_module("budget", "Error budget", "mc.report.sections.budget"),
    Section.from_module("compare", "Comparison with a second dataset", "mc.report.sections.compare_datasets"),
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


def write_report(dataset, out_dir=None, other=None, outputs=None, coverage=stats.COVERAGE,
                 confidence=stats.CONFIDENCE, sections=None, workers=None):
    """Write ``report.html``, ``figures/`` and ``tables/`` for a dataset; return the report's path.

    Parameters
    ----------
    dataset : path or :class:`mc.analysis.stats.Dataset`
    out_dir : path, default ``DATASET/report``
    other : path or Dataset, optional
        A second dataset to set beside this one (e.g. the other guidance law on the same inputs;
        ``mc report --compare``): the section ``compare`` and the envelope's maps read it as ``r.other``.
    outputs : list of str, optional
        Outputs besides time of flight and the klm errors to put in the
        correlation matrices and the summary.
    coverage, confidence : float
        Of the tolerance bounds.
    sections : list of :class:`Section`, optional
        The sections to write, in order (default :data:`SECTIONS`).
    workers : int, optional
        Processes drawing the figures: 1, or 2 (the default where two cores
        are available; see :mod:`mc.report.render`).  The report is the same either way.
    """
    ds = dataset if isinstance(dataset, stats.Dataset) else stats.load(dataset)
    out_dir = Path(out_dir) if out_dir is not None else Path(ds.path) / "report"
    if other is not None and not isinstance(other, stats.Dataset):
        other = stats.load(other)
    check_report_dir(out_dir)
    # written whole: built in a temporary directory beside out_dir and renamed into place at the end, so an
    # error or Ctrl-C at any moment leaves the previous report (or none), never a mix (mc.dataset.atomic_directory)
    with atomic_directory(out_dir) as tmp:
        _write(tmp, ds, other, outputs, coverage, confidence, sections, workers)
    return out_dir / "report.html"


#: what a report directory holds (write_report replaces such a directory whole)
REPORT_ENTRIES = ("report.html", "figures", "tables")


def check_report_dir(out_dir, key="--out"):
    """Refuse (:class:`mc.errors.InputError`) to write a report over a directory that holds anything but a
    previous report (:data:`REPORT_ENTRIES`): the report replaces its directory whole."""
    p = Path(out_dir)
    if not p.exists() and not p.is_symlink():
        return
    if not p.is_dir():
        raise InputError("command line", key, f"{str(p)!r} exists and is not a directory")
    other = sorted(f.name for f in p.iterdir() if f.name not in REPORT_ENTRIES)
    if other:
        shown = ", ".join(other[:5]) + (f" and {len(other) - 5} more" if len(other) > 5 else "")
        raise InputError("command line", key, f"{str(p)!r} holds files that are not a report's ({shown}); the "
                                              "report replaces its directory whole: choose a new or empty directory, "
                                              "or a previous report's")


def _write(out_dir, ds, other, outputs, coverage, confidence, sections, workers):
    r = Report(out_dir, ds, other=other, outputs=outputs, coverage=coverage, confidence=confidence, workers=workers)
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
    r.finish(workers)

    doc = ("<!DOCTYPE html><html><head><meta charset=\"utf-8\">"
           f"<title>{html.escape(str(ds.name))}: statistical review</title><style>{CSS}</style></head><body>"
           + "\n".join(r.parts) + "</body></html>")
    (out_dir / "report.html").write_text(doc, encoding="utf-8")
