"""Figures of a campaign dataset (matplotlib); every function returns a Figure.

Histograms and scatter plots are of the successful runs (the outputs of a
failed run are the state at the failure, not an insertion); the number of
failed runs is written on every such figure, and :func:`failures` shows them:
how many of each reason and where in the dispersed inputs they come from.

Drawn for speed as well as for reading (the report draws a dozen of these for
every dataset, 500 or 100,000 runs): histograms are counted with
:func:`numpy.histogram` and drawn as one filled step artist per series (not
one patch per bar), heatmaps are one image plus the cell labels, scatter
plots of many runs are rasterized, and the layout is fixed in inches from the
longest labels instead of measured by ``tight_layout`` (which lays out every
text twice).  Text layout is what a matplotlib figure costs; these figures
carry no more text than what a reader reads.

The backend is left alone (inline in a notebook); the command line selects Agg.
"""
from __future__ import annotations

import math

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

from ..analysis import stats  # noqa: E402

LABELS = {
    "time_of_flight": "time of flight",
    "eps_rl": "eps_rl (radial position)",
    "eps_rm": "eps_rm (out-of-plane position)",
    "eps_vk": "eps_vk (downrange velocity)",
    "eps_vl": "eps_vl (radial velocity)",
    "eps_vm": "eps_vm (out-of-plane velocity)",
}
#: colours (seaborn's "deep" palette, which the figures used before)
BLUE, GREEN, RED, PURPLE, ORANGE = "#4c72b0", "#55a868", "crimson", "#8172b2", "#dd8452"
#: above this many points a scatter plot is rasterized (one image, not one path per point, in any vector output)
RASTER_POINTS = 2000


def _label(ds, c):
    u = ds.unit(c)
    return f"{LABELS.get(c, c)} [{u}]" if u and u != "-" else LABELS.get(c, c)


def _empty(ax, text):
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, fontsize=10, wrap=True)
    ax.set_xticks([])
    ax.set_yticks([])


def _message(text, w=5.5, h=3.0):
    fig = plt.figure(figsize=(w, h))
    ax = fig.add_axes([0.02, 0.02, 0.96, 0.96])
    _empty(ax, text)
    return fig


def _grid(n, ncols=3, w=4.6, h=3.4, left=0.7, right=0.2, top=0.55, bottom=0.6, wgap=0.75, hgap=0.85):
    """``n`` panels of ``w`` x ``h`` inches; margins and gaps in inches (fixed: no layout pass)."""
    ncols = max(1, min(ncols, n))
    nrows = max(1, math.ceil(n / ncols))
    fw, fh = w * ncols, h * nrows
    fig, axes = plt.subplots(nrows, ncols, figsize=(fw, fh), squeeze=False)
    aw = (fw - left - right - wgap * (ncols - 1)) / ncols
    ah = (fh - top - bottom - hgap * (nrows - 1)) / nrows
    fig.subplots_adjust(left=left / fw, right=1 - right / fw, bottom=bottom / fh, top=1 - top / fh,
                        wspace=wgap / aw, hspace=hgap / ah)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    for ax in axes.flat[:n]:
        ax.xaxis.set_major_locator(MaxNLocator(6))
        ax.yaxis.set_major_locator(MaxNLocator(5))
        # the x label at a fixed offset below the one line of tick labels (not measured when drawn)
        ax.xaxis.set_label_coords(0.5, -0.3 / ah)
    return fig, list(axes.flat[:n])


def _title(ax, text, fontsize=10):
    """A title at a fixed height (matplotlib otherwise measures the tick labels to place it)."""
    ax.set_title(text, fontsize=fontsize, y=1.0, pad=5)


def _finite(s):
    s = pd.to_numeric(s, errors="coerce").astype(float)
    return s[np.isfinite(s)]


def _steps(ax, counts, edges, color, alpha=1.0, label=None, separators=True):
    """A histogram as one filled step artist (and the white bar separators as one line collection)."""
    ax.stairs(counts, edges, fill=True, color=color, alpha=alpha, label=label, lw=0)
    if separators and len(edges) > 2:
        inner = edges[1:-1]
        top = np.maximum(counts[:-1], counts[1:])
        ax.add_collection(LineCollection(np.stack([np.c_[inner, np.zeros_like(inner)], np.c_[inner, top]], axis=1),
                                         colors="white", linewidths=0.6))
    ax.set_ylim(0, max(float(np.max(counts)) * 1.08, 1.0) if len(counts) else 1.0)


def _edges(x, bins):
    """Bin edges of ``x`` (one bin around a constant)."""
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return np.array([0.0, 1.0])
    lo, hi = float(x.min()), float(x.max())
    if lo == hi:
        d = 0.5 if lo == 0 else abs(lo) * 1e-3
        return np.array([lo - d, lo + d])
    return np.histogram_bin_edges(x, bins=bins)


def histograms(data, outputs=None, percentiles=(0.135, 99.865), requirements=True, bins=30):
    """Histograms of the successful runs (Fig 4.15 style), nominal and percentile / requirement lines marked."""
    ds = stats._ds(data)
    outputs = list(outputs) if outputs is not None else [c for c in stats.KLM_OUTPUTS if c in ds.outputs or c in ds.missing_outputs]
    if not outputs:
        return _message("no outputs to plot")
    fig, axes = _grid(len(outputs))
    nfail = len(ds.failed)
    ok = ds.ok
    reqs = ds.requirements if requirements else []
    for ax, c in zip(axes, outputs):
        if c not in ds.runs.columns:
            _empty(ax, f"{c}: missing from the dataset")
            continue
        x = _finite(ok[c])
        _title(ax, LABELS.get(c, c), 10)
        if x.empty:
            _empty(ax, f"{c}: no successful run\n({nfail} failed runs, not insertions)")
            continue
        v = x.to_numpy()
        edges = _edges(v, bins if x.nunique() > 1 else 1)
        counts, _ = np.histogram(v, edges)
        _steps(ax, counts, edges, BLUE)
        for p in percentiles:
            q = float(np.percentile(v, p))
            ax.axvline(q, color="0.35", ls=":", lw=1.2, label=f"p{p:g} = {q:.4g}")
        nom = ds.nominal.get(c)
        if isinstance(nom, (int, float)) and nom is not None and math.isfinite(nom):
            ax.axvline(nom, color="k", ls="--", lw=1.4, label=f"nominal = {nom:.4g}")
        for q in reqs:
            if q.get("output") != c:
                continue
            for key in ("min", "max"):
                lim = q.get(key)
                if lim is None:
                    continue
                if q.get("abs"):
                    vals, lab = [lim, -lim], (f"requirement |x| <= {lim:g}" if key == "max" else f"requirement |x| >= {lim:g}")
                else:
                    vals, lab = [lim], f"requirement {key} {lim:g}"
                for lv in vals:
                    ax.axvline(lv, color=RED, lw=1.6, label=lab)
        ax.set_xlabel(_label(ds, c))
        ax.set_ylabel("runs", fontsize=8)
        ax.text(0.99, 0.97, f"{len(x)} ok\n{nfail} failed (not shown)" if nfail else f"{len(x)} ok",
                transform=ax.transAxes, ha="right", va="top", fontsize=8, color=RED if nfail else "0.2")
        handles, labels = ax.get_legend_handles_labels()
        uniq = dict(zip(labels, handles))
        ax.legend(uniq.values(), uniq.keys(), fontsize=7, loc="upper left")
    fig.suptitle(f"{ds.name}: outputs of the successful runs", fontsize=11)
    return fig


def _text_width_in(labels, fontsize):
    """Width in inches of the longest label (DejaVu Sans averages about 0.6 em per character)."""
    n = max((len(str(s)) for s in labels), default=0)
    return 0.6 * fontsize / 72.0 * n


def _heatmap_axes(ax, m, annot=True, fontsize=8):
    """One correlation matrix on ``ax``: an image, white cell borders, the values written in."""
    a = m.to_numpy(dtype=float)
    cmap = plt.get_cmap("RdBu_r").with_extremes(bad="0.93")
    im = ax.imshow(np.ma.masked_invalid(a), cmap=cmap, vmin=-1, vmax=1, aspect="auto", interpolation="nearest")
    nr, nc = a.shape
    ax.set_xticks(range(nc))
    ax.set_xticklabels([str(c) for c in m.columns])
    ax.set_yticks(range(nr))
    ax.set_yticklabels([str(i) for i in m.index])
    # white cell borders: one line collection (minor-tick grid lines would be a tick object per line)
    xs, ys = np.arange(0.5, nc - 0.5), np.arange(0.5, nr - 0.5)
    segs = [[(x, -0.5), (x, nr - 0.5)] for x in xs] + [[(-0.5, y), (nc - 0.5, y)] for y in ys]
    if segs:
        ax.add_collection(LineCollection(segs, colors="white", linewidths=0.8))
    ax.set_xlim(-0.5, nc - 0.5)
    ax.set_ylim(nr - 0.5, -0.5)
    ax.tick_params(which="major", length=3)
    for s in ax.spines.values():
        s.set_visible(False)
    if annot:
        for i in range(nr):
            for j in range(nc):
                v = a[i, j]
                if np.isfinite(v):
                    ax.text(j, i, f"{v:.2f}", ha="center", va="center", fontsize=fontsize,
                            color="white" if abs(v) > 0.6 else "0.1")
                else:
                    ax.text(j, i, "\u2013", ha="center", va="center", fontsize=fontsize, color="0.45")
    return im


def heatmap(matrix, title="", annot=True):
    """An annotated correlation heatmap (-1 .. 1, diverging); an undefined (NaN) cell is grey with a dash."""
    m = matrix.astype(float)
    if m.size == 0:
        return _message(f"{title}\nnothing to correlate")
    nr, nc = m.shape
    # cells wide enough for the column labels written horizontally, tall enough for one line of text
    cell_w, cell_h = max(0.85, _text_width_in(m.columns, 10) * 0.92 + 0.15), 0.42
    left = _text_width_in(m.index, 10) * 0.92 + 0.3
    bottom, top, cbar = 0.45, 0.4, 1.25
    w, h = left + nc * cell_w + cbar, bottom + nr * cell_h + top
    fig = plt.figure(figsize=(w, h))
    ax = fig.add_axes([left / w, bottom / h, nc * cell_w / w, nr * cell_h / h])
    im = _heatmap_axes(ax, m, annot)
    cax = fig.add_axes([(left + nc * cell_w + 0.25) / w, bottom / h, 0.16 / w, nr * cell_h / h])
    cb = fig.colorbar(im, cax=cax)
    cb.set_label("correlation")
    _title(ax, title, 10)
    return fig


def heatmap_pair(left_matrix, right_matrix, titles=("", ""), fontsize=8):
    """Two annotated correlation matrices side by side on one colour scale (e.g. this campaign and the thesis)."""
    ms = [left_matrix.astype(float), right_matrix.astype(float)]
    nr = max(m.shape[0] for m in ms)
    nc = max(m.shape[1] for m in ms)
    cell_w = max(0.85, max(_text_width_in(m.columns, 10) for m in ms) * 0.92 + 0.15)
    cell_h = 0.42
    lab = max(_text_width_in(m.index, 10) for m in ms) * 0.92 + 0.3
    bottom, top, gap = 0.5, 0.4, 0.3
    w = 2 * (lab + nc * cell_w) + gap
    h = bottom + nr * cell_h + top
    fig = plt.figure(figsize=(w, h))
    for k, (m, t) in enumerate(zip(ms, titles)):
        x0 = k * (lab + nc * cell_w + gap) + lab
        ax = fig.add_axes([x0 / w, bottom / h, m.shape[1] * cell_w / w, m.shape[0] * cell_h / h])
        _heatmap_axes(ax, m, True, fontsize)
        _title(ax, t, 10)
    return fig


def scatter_strongest(data, k=6, method="spearman"):
    """Scatter plots of the ``k`` input-output pairs with the largest |correlation| (successful runs)."""
    ds = stats._ds(data)
    pairs = stats.strongest_pairs(ds, k, method)
    if pairs.empty:
        return _message("no input-output correlation could be computed\n(too few successful runs or constant columns)")
    fig, axes = _grid(len(pairs), left=0.8)
    ok = ds.ok
    n = len(ok)
    size = 6 if n <= 5000 else (2 if n <= 30000 else 0.6)
    alpha = 0.6 if n <= 5000 else 0.35
    for ax, (_, p) in zip(axes, pairs.iterrows()):
        ax.scatter(ok[p["input"]].to_numpy(float), ok[p["output"]].to_numpy(float), s=size, alpha=alpha,
                   color=BLUE, lw=0, rasterized=n > RASTER_POINTS)
        ax.set_xlabel(p["input"], fontsize=8)
        ax.set_ylabel(_label(ds, p["output"]), fontsize=8)
        _title(ax, f"{method} r = {p['r']:+.2f}", 9)
    fig.suptitle(f"{ds.name}: strongest input-output pairs ({len(ok)} successful runs)", fontsize=11)
    return fig


def failures(data, max_inputs=9):
    """Failed runs: count by reason, and each dispersed input's distribution for ok vs failed runs."""
    ds = stats._ds(data)
    fails = ds.failed
    n = len(ds.runs)
    if n == 0:
        return _message("the dataset has no runs")
    inputs = ds.distinct_inputs[:max_inputs]
    counts = ds.runs["status"].value_counts()
    left = max(0.7, _text_width_in(counts.index, 8) + 0.25)
    fig, axes = _grid(1 + len(inputs), ncols=4, w=4.0, h=3.0, left=left, wgap=max(0.6, left - 0.1))
    ax = axes[0]
    colors = [GREEN if s == stats.OK else RED for s in counts.index]
    ax.barh(range(len(counts)), counts.values, color=colors)
    ax.set_yticks(range(len(counts)))
    ax.set_yticklabels(counts.index, fontsize=8)
    for i, v in enumerate(counts.values):
        ax.text(v, i, f" {v}", va="center", fontsize=8)
    _title(ax, f"runs by status ({len(fails)} of {n} failed)", 9)
    ax.set_xlim(0, counts.max() * 1.18)
    ax.invert_yaxis()
    ok = ds.ok
    for ax, c in zip(axes[1:], inputs):
        x = ds.runs[c]
        if x.nunique() <= 1:
            _empty(ax, f"{c}\nconstant")
            continue
        edges = np.histogram_bin_edges(_finite(x), bins=20)
        h_ok, _ = np.histogram(_finite(ok[c]), edges)
        _steps(ax, h_ok, edges, GREEN, alpha=0.6, separators=False)
        top = h_ok.max()
        if len(fails):
            h_f, _ = np.histogram(_finite(fails[c]), edges)
            _steps(ax, h_f, edges, RED, alpha=0.7, separators=False)
            top = max(top, h_f.max())
        ax.set_ylim(0, max(top * 1.08, 1))
        _title(ax, c, 8)
        ax.tick_params(labelsize=7)
    handles = [plt.Rectangle((0, 0), 1, 1, color=GREEN, alpha=0.6), plt.Rectangle((0, 0), 1, 1, color=RED, alpha=0.7)]
    fig.legend(handles, [f"ok ({len(ok)} runs)", f"failed ({len(fails)} runs)"], loc="upper right", fontsize=8,
               ncol=2, frameon=False)
    fig.suptitle(f"{ds.name}: failed runs and the inputs they come from", fontsize=11)
    return fig


def overlaid_histograms(a, b, outputs=None, bins=30):
    """Overlaid histograms of two datasets' successful runs."""
    A, B = stats._ds(a), stats._ds(b)
    outputs = list(outputs) if outputs is not None else [c for c in stats.KLM_OUTPUTS if c in A.outputs and c in B.outputs]
    if not outputs:
        return _message("no output in common")
    na, nb = (A.name, B.name) if A.name != B.name else ("A: " + A.path, "B: " + B.path)
    fig, axes = _grid(len(outputs))
    oka, okb = A.ok, B.ok
    for ax, c in zip(axes, outputs):
        xa, xb = _finite(oka[c]), _finite(okb[c])
        both = pd.concat([xa, xb])
        _title(ax, LABELS.get(c, c), 10)
        if both.empty:
            _empty(ax, "no successful run in either")
            continue
        edges = _edges(both.to_numpy(), bins if both.nunique() > 1 else 1)
        ha, _ = np.histogram(xa, edges)
        hb, _ = np.histogram(xb, edges)
        _steps(ax, ha, edges, BLUE, alpha=0.55, separators=False)
        _steps(ax, hb, edges, ORANGE, alpha=0.55, separators=False)
        ax.set_ylim(0, max(ha.max(), hb.max(), 1) * 1.08)
        ax.set_xlabel(_label(A, c))
    handles = [plt.Rectangle((0, 0), 1, 1, color=BLUE, alpha=0.55), plt.Rectangle((0, 0), 1, 1, color=ORANGE, alpha=0.55)]
    fig.legend(handles, [f"{na} ({len(oka)} ok, {len(A.failed)} failed)", f"{nb} ({len(okb)} ok, {len(B.failed)} failed)"],
               loc="upper right", fontsize=8, ncol=2, frameon=False)
    fig.suptitle("comparison: successful runs of both datasets", fontsize=11)
    return fig


def paired_differences(a, b, outputs=None, bins=30, result=None):
    """Histograms of B - A over runs with the same run id and inputs, successful in both.

    ``result``: :func:`mc.analysis.stats.compare_datasets` of the two datasets, if already computed.
    """
    A, B = stats._ds(a), stats._ds(b)
    res = result if result is not None else stats.compare_datasets(A, B, outputs)
    ids = res["paired_ids"]
    outputs = list(res["paired"].index) if len(res["paired"]) else []
    if not outputs:
        return _message("no paired runs (run ids with the same inputs, successful in both)", w=6)
    ra, rb = A.runs.set_index("run_id"), B.runs.set_index("run_id")
    fig, axes = _grid(len(outputs))
    for ax, c in zip(axes, outputs):
        d = (rb.loc[ids, c].astype(float) - ra.loc[ids, c].astype(float)).to_numpy()
        edges = _edges(d, bins if np.unique(d).size > 1 else 1)
        h, _ = np.histogram(d, edges)
        _steps(ax, h, edges, PURPLE)
        ax.axvline(0, color="k", lw=1)
        _title(ax, f"{LABELS.get(c, c)}: B - A", 9)
        ax.set_xlabel(f"difference [{A.unit(c)}]")
    fig.suptitle(f"paired differences over {len(ids)} runs with the same inputs", fontsize=11)
    return fig
