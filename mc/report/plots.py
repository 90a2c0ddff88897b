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

from ..analysis import insertion, stats  # noqa: E402
from . import tables as T  # noqa: E402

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


def _fmt(v, unit):
    """A value with its SI prefix and unit, as the tables write it (``177.3 m/s``, ``72.05 mm/s``)."""
    q = T.quantity(float(v), unit)
    return q if isinstance(q, str) else str(v)


def _wrap(text, width_in, fontsize):
    """``text`` broken into lines no wider than ``width_in`` inches (at about 0.6 em a character)."""
    import textwrap

    n = max(20, int(width_in / (0.6 * fontsize / 72.0)))
    return textwrap.wrap(text, n) or [""]


def header(fig, title, handles=(), labels=(), fontsize=8, top=0.12):
    """A title and, under it, one legend laid out in inches from the top.

    The title is wrapped to the figure's width and the legend has as many columns as fit it
    (estimated from the labels), so the title and the legend never overlap each other, nor leave
    the figure, nor reach the panels placed below the returned height.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    title : str
    handles, labels : sequences
        The legend's entries (none: no legend).
    fontsize : float
        The legend's, pt (the title is 11 pt).
    top : float
        Inches above the title.

    Returns
    -------
    float
        The height the title and legend take from the top, inches.
    """
    fw, fh = fig.get_size_inches()
    lines = _wrap(title, fw - 0.4, 11) if title else []
    if lines:
        fig.suptitle("\n".join(lines), fontsize=11, y=1 - top / fh, va="top")
    used = top + 0.22 * max(len(lines), 1) + 0.08
    labels = list(labels)
    if not labels:
        return used + 0.1
    widths = [_text_width_in([s], fontsize) + 0.55 for s in labels]
    avail = fw - 0.3
    ncol = len(labels)
    while ncol > 1 and sum(sorted(widths, reverse=True)[:ncol]) > avail:
        ncol -= 1
    rows = math.ceil(len(labels) / ncol)
    fig.legend(list(handles), labels, loc="upper center", bbox_to_anchor=(0.5, 1 - used / fh), ncol=ncol,
               fontsize=fontsize, frameon=False, handlelength=2.2, columnspacing=1.2, borderaxespad=0.0)
    return used + rows * fontsize / 72.0 * 1.75 + 0.12


def header_height(width_in, title, handles=(), labels=(), fontsize=8):
    """The height :func:`header` takes in a figure ``width_in`` inches wide (in)."""
    probe = plt.figure(figsize=(width_in, 4.0))
    h = header(probe, title, handles, labels, fontsize)
    plt.close(probe)
    return h


def fit_ticks(fig, fontsize=10.0, pad_in=0.18):
    """Fewer ticks on every linear x axis of ``fig`` whose tick labels would not fit side by side (labels
    written whole, without an offset, are long on a narrow range: ``200.9925``).  No layout pass: the
    labels' widths are estimated from their characters."""
    from matplotlib.ticker import MaxNLocator as Loc

    fw = fig.get_size_inches()[0]
    for ax in fig.axes:
        if not ax.get_visible() or ax.get_xscale() != "linear":
            continue
        width = ax.get_position().width * fw
        lo, hi = ax.get_xlim()
        fmt = ax.xaxis.get_major_formatter()
        for n in (6, 5, 4, 3, 2):
            loc = Loc(n)
            ticks = [t for t in loc.tick_values(lo, hi) if min(lo, hi) <= t <= max(lo, hi)]
            labels = fmt.format_ticks(ticks) if hasattr(fmt, "format_ticks") else [str(t) for t in ticks]
            need = sum(0.6 * fontsize / 72.0 * len(str(s)) + pad_in for s in labels)
            if need <= width:
                break
        ax.xaxis.set_major_locator(loc)


def panel_figure(spans, header_in, ncols=3, w=4.6, h=3.4, left=0.75, right=0.25, bottom=0.6, wgap=0.8, hgap=0.85,
                 title_in=0.3):
    """A figure of panels in rows of ``ncols`` cells, placed in inches (no layout pass).

    ``spans``: the cells (1 or 2) each group of panels takes, consecutive, never split across a
    row.  The figure is ``header_in`` inches taller than its panels (for :func:`header`), and
    ``title_in`` inches are kept above each row for the panels' titles (``hgap`` holds the x
    label below a row and the title of the next).  Linear axes have no offset text (``+2.2e2``):
    the values are written whole.  Returns ``(fig, [[axes of group 0], [axes of group 1], ...])``.
    """
    header_in = header_in + title_in
    place, row, col = [], 0, 0
    for s in spans:
        s = max(1, min(int(s), ncols))
        if col + s > ncols:
            row, col = row + 1, 0
        place.append((row, col, s))
        col += s
    nrows = row + 1 if spans else 1
    used = max((c + s for _, c, s in place), default=1) if nrows == 1 else ncols
    fw = w * used
    aw = (fw - left - right - wgap * (used - 1)) / used
    ah = h - hgap if nrows > 1 else h - bottom - 0.25
    fh = header_in + nrows * ah + (nrows - 1) * hgap + bottom
    fig = plt.figure(figsize=(fw, fh))
    groups = []
    for r, c, s in place:
        axes = []
        for j in range(s):
            x0 = left + (c + j) * (aw + wgap)
            y0 = fh - header_in - (r + 1) * ah - r * hgap
            ax = fig.add_axes([x0 / fw, y0 / fh, aw / fw, ah / fh])
            for axis in (ax.xaxis, ax.yaxis):
                axis.get_major_formatter().set_useOffset(False)
            ax.xaxis.set_major_locator(MaxNLocator(6))
            ax.yaxis.set_major_locator(MaxNLocator(5))
            ax.xaxis.set_label_coords(0.5, -0.3 / ah)
            axes.append(ax)
        groups.append(axes)
    return fig, groups


def _limit_values(ds, c, absolute=False):
    """``[(value, text)]`` of the requirement limits on output ``c`` (SI; ``|x|`` limits only, as +max, when
    ``absolute``)."""
    out = []
    for lim in insertion.limits(ds.requirements, c):
        if absolute and not lim["abs"]:
            continue
        op = "\u2264" if lim["kind"] == "max" else "\u2265"
        text = f"{'|' + c + '|' if lim['abs'] else c} {op} {T.exact(lim['limit'], ds.unit(c))}"
        for v in sorted({abs(v) for v in lim["values"]} if absolute else set(lim["values"])):
            out.append((v, text))
    return out


def _view(lo, hi, log=False, margin=0.04):
    """An axis range around [lo, hi] with a margin (in decades on a log axis)."""
    if log:
        a, b = math.log10(lo), math.log10(hi)
        d = max(b - a, 0.5) * margin
        return 10 ** (a - d), 10 ** (b + d)
    d = (hi - lo) * margin or (abs(lo) * 1e-3 or 1.0)
    return lo - d, hi + d


def draw_limits(ax, limits, lo, hi, scale=1.0, log=False, vertical=True, reach=2.0, gid="requirement"):
    """Draw the requirement limits near the data's range, widening the axis to show them; set the axis's range.

    A limit farther than ``reach`` times the data's width from it (``reach`` decades on a log axis) is
    not drawn (the data would shrink to a line): its text is returned for a note instead.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    limits : list of (float, str)
        Each limit in the output's SI unit and its text (:func:`_limit_values`).
    lo, hi : float
        The data's range on the axis, in the drawn unit.
    scale : float
        Drawn unit per SI unit (1e-3 for km from m).
    log : bool
        A logarithmic axis.
    vertical : bool
        Limits on the x axis (vertical lines), else on the y axis.
    reach : float
        How far from the data a limit is still drawn (data widths, or decades).
    gid : str
        The lines' gid.

    Returns
    -------
    list of str
        The texts of the limits not drawn.
    """
    far = []
    a, b = lo, hi
    for v, text in limits:
        x = v * scale
        if log:
            near = x > 0 and lo > 0 and math.log10(lo) - reach <= math.log10(x) <= math.log10(hi) + reach
        else:
            w = (hi - lo) or abs(hi) or 1.0
            near = lo - reach * w <= x <= hi + reach * w
        if near:
            a, b = min(a, x), max(b, x)
            (ax.axvline if vertical else ax.axhline)(x, color=RED, lw=1.4, gid=gid)
        elif text not in far:
            far.append(text)
    (ax.set_xlim if vertical else ax.set_ylim)(*_view(a, b, log))
    return far


def _far_note(ax, far, y=0.97):
    if far:
        ax.text(0.02, y, "beyond the axes: " + "; ".join(far), transform=ax.transAxes, ha="left", va="top",
                fontsize=7, color=RED)


def compare_distributions(a, b, outputs=None, bins=30, spreads=None):
    """Both datasets' successful runs, each output on a scale where both distributions can be read.

    Per output (:func:`mc.analysis.stats.compare_spreads`): overlaid histograms on common bins
    when the spreads are within 10x of each other; else the empirical distribution functions of
    ``|value|`` on one logarithmic axis (errors about zero), or one panel per dataset on its own
    scale (an offset quantity such as a time of flight).  Requirement limits in red.

    Parameters
    ----------
    a, b : datasets (paths, :class:`mc.analysis.stats.Dataset` or runs tables)
    outputs : list of str, optional
        Default: the klm outputs present in both.
    bins : int
        Histogram bins.
    spreads : pandas.DataFrame, optional
        :func:`mc.analysis.stats.compare_spreads` of the two, if already computed.
    """
    A, B = stats._ds(a), stats._ds(b)
    sp = spreads if spreads is not None else stats.compare_spreads(A, B, outputs)
    outputs = list(sp.index)
    if not outputs:
        return _message("no output in common")
    na, nb = (A.name, B.name) if A.name != B.name else ("A: " + A.path, "B: " + B.path)
    la = f"A: {na} ({len(A.ok)} ok, {len(A.failed)} failed)"
    lb = f"B: {nb} ({len(B.ok)} ok, {len(B.failed)} failed)"
    handles = [plt.Rectangle((0, 0), 1, 1, color=BLUE, alpha=0.55), plt.Rectangle((0, 0), 1, 1, color=ORANGE, alpha=0.55),
               plt.Line2D([], [], color=RED, lw=1.4)]
    labels = [la, lb, "requirement limit"]
    spans = [2 if sp.loc[o, "mode"] == "separate" else 1 for o in outputs]
    title = ("the successful runs of both datasets; spreads more than "
             f"{stats.SPREAD_RATIO:g}x apart: ECDFs of |value| on a log axis, or panels of their own"
             if (sp["mode"] != "overlay").any() else "the successful runs of both datasets")
    fig_w = 4.6 * (min(3, max(sum(spans), 1)) if len(spans) == 1 or sum(spans) < 3 else 3)
    fig, groups = panel_figure(spans, header_height(fig_w, title, handles, labels))
    header(fig, title, handles, labels)
    oka, okb = A.ok, B.ok
    for axes, c in zip(groups, outputs):
        mode = sp.loc[c, "mode"]
        xa, xb = _finite(oka[c]).to_numpy(), _finite(okb[c]).to_numpy()
        unit = A.unit(c) or B.unit(c)
        if mode == "empty":
            _title(axes[0], LABELS.get(c, c), 10)
            _empty(axes[0], "no successful run in " + ("A" if not xa.size else "B"))
            continue
        if mode == "overlay":
            ax = axes[0]
            edges = _edges(np.r_[xa, xb], bins if np.unique(np.r_[xa, xb]).size > 1 else 1)
            ha, _ = np.histogram(xa, edges)
            hb, _ = np.histogram(xb, edges)
            ax.stairs(ha, edges, fill=True, color=BLUE, alpha=0.55, lw=0, gid=f"hist:A:{c}")
            ax.stairs(hb, edges, fill=True, color=ORANGE, alpha=0.55, lw=0, gid=f"hist:B:{c}")
            ax.set_ylim(0, max(ha.max(), hb.max(), 1) * 1.08)
            ax.set_xlabel(_label(A, c))
            ax.set_ylabel("runs", fontsize=8)
            _title(ax, LABELS.get(c, c), 10)
            _far_note(ax, draw_limits(ax, _limit_values(A, c), edges[0], edges[-1]))
        elif mode == "ecdf":
            ax = axes[0]
            pos = np.abs(np.r_[xa, xb])
            pos = pos[pos > 0]
            floor = float(pos.min()) if pos.size else 1.0
            zeros = []
            for x, col, k in ((xa, BLUE, "A"), (xb, ORANGE, "B")):
                v = np.sort(np.abs(x))
                zeros.append(int(np.count_nonzero(v == 0)))
                v = np.maximum(v, floor)
                y = np.arange(1, v.size + 1) / v.size
                ax.step(np.r_[v[0], v], np.r_[0.0, y], where="post", color=col, lw=1.6, gid=f"ecdf:{k}:{c}")
            ax.set_xscale("log")
            ax.set_ylim(0, 1.02)
            ax.set_ylabel("share of runs with |value| ≤ x", fontsize=8)
            ax.set_xlabel(f"|{c}| [{unit}]" if unit and unit != "-" else f"|{c}|")
            _title(ax, f"{LABELS.get(c, c)}: ECDF of |value|\n99.865 % of |value|: A "
                       f"{_fmt(sp.loc[c, 'abs_p99865_a'], unit)}, B {_fmt(sp.loc[c, 'abs_p99865_b'], unit)}", 8.5)
            top = max(float(np.max(np.abs(xa))), float(np.max(np.abs(xb))), floor)
            _far_note(ax, draw_limits(ax, _limit_values(A, c, absolute=True), floor, top, log=True, reach=1.0),
                      y=0.9)
            if any(zeros):
                ax.text(0.98, 0.04, f"exactly 0: A {zeros[0]}, B {zeros[1]} runs (at the left edge)",
                        transform=ax.transAxes, ha="right", va="bottom", fontsize=7)
        else:  # separate: one panel each, own linear scale
            for ax, x, col, k in ((axes[0], xa, BLUE, "A"), (axes[1], xb, ORANGE, "B")):
                edges = _edges(x, bins if np.unique(x).size > 1 else 1)
                h, _ = np.histogram(x, edges)
                ax.stairs(h, edges, fill=True, color=col, alpha=0.7, lw=0, gid=f"hist:{k}:{c}")
                ax.set_ylim(0, max(h.max(), 1) * 1.08)
                ax.set_xlabel(_label(A, c))
                ax.set_ylabel("runs", fontsize=8)
                _title(ax, f"{LABELS.get(c, c)}: {k} (own scale)", 9)
                _far_note(ax, draw_limits(ax, _limit_values(A, c), edges[0], edges[-1]))
    fit_ticks(fig)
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
    title = (f"paired differences B - A over the {len(ids)} runs with the same inputs, successful in both "
             f"(A: {A.name}, B: {B.name})")
    ncols = min(3, len(outputs))
    fig, groups = panel_figure([1] * len(outputs), header_height(4.6 * ncols, title), ncols=ncols)
    header(fig, title)
    for (ax,), c in zip(groups, outputs):
        d = (rb.loc[ids, c].astype(float) - ra.loc[ids, c].astype(float)).to_numpy()
        edges = _edges(d, bins if np.unique(d).size > 1 else 1)
        h, _ = np.histogram(d, edges)
        _steps(ax, h, edges, PURPLE)
        ax.stairs(h, edges, lw=0, gid=f"paired:{c}")  # the counts, for reading back (invisible: no fill, no edge)
        ax.axvline(0, color="k", lw=1)
        _title(ax, f"{LABELS.get(c, c)}: B - A", 9)
        ax.set_xlabel(f"difference [{A.unit(c)}]")
        ax.set_ylabel("runs", fontsize=8)
    fit_ticks(fig)
    return fig


#: SI prefixes of the drawn units: (factor, prefix) from the largest
_PREFIXES = ((1e-3, "k"), (1.0, ""), (1e3, "m"), (1e6, "\u00b5"))


def display_scale(unit, values):
    """``(factor, unit)`` values in ``unit`` are drawn in: m, m/s, Pa and rad with the SI prefix that writes the
    largest |value| with one to four digits before the point (``220.0 km``, ``60 mm/s``, ``19 kPa``,
    ``3 \u00b5rad``; no prefix above the unit for rad); a dimensionless value (``-``) below 0.01 as a
    multiple of a power of a thousand (``[\u00d710\u207b\u2076]``); other units as they are."""
    v = np.asarray(values, dtype=float)
    v = np.abs(v[np.isfinite(v)])
    if not v.size or not v.max() > 0:
        return 1.0, unit
    top = float(v.max())
    if unit in ("-", "") and top < 1e-2:
        k = int(math.floor(math.log10(top) / 3.0))
        exp = str(3 * k).replace("-", "\u207b").translate(str.maketrans("0123456789", _SUPERSCRIPT))
        return 10.0 ** (-3 * k), f"\u00d710{exp}"
    if unit not in ("m", "m/s", "Pa", "rad"):
        return 1.0, unit
    if top >= 1e4 and unit != "rad":
        return 1e-3, "k" + unit
    if top >= 1.0 or unit == "Pa":
        return 1.0, unit
    if top >= 1e-3:
        return 1e3, "m" + unit
    if top >= 1e-6 or unit != "rad":
        return 1e6, "\u00b5" + unit
    return 1e9, "n" + unit


_SUPERSCRIPT = "\u2070\u00b9\u00b2\u00b3\u2074\u2075\u2076\u2077\u2078\u2079"


def emptiest_corner(ax, x, y, w=0.5, h=0.16, lines=()):
    """``(x, y, ha, va)`` in axes fractions of the corner of ``ax`` holding the fewest of the points ``(x, y)``
    (data units, after the axis ranges are set), for a note of about ``w`` x ``h`` of the axes; among corners
    as empty, the one the fewest vertices of ``lines`` (``[(x, y), ...]``: an ellipse's outline) cross."""
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()

    def inside(px, py):
        u = (np.asarray(px, dtype=float) - x0) / (x1 - x0)
        v = (np.asarray(py, dtype=float) - y0) / (y1 - y0)
        return [(u < w) & (v < h), (u > 1 - w) & (v < h), (u < w) & (v > 1 - h), (u > 1 - w) & (v > 1 - h)]

    runs = [int(np.count_nonzero(m)) for m in inside(x, y)]
    crossed = [0, 0, 0, 0]
    for lx, ly in lines:
        crossed = [c + int(np.count_nonzero(m)) for c, m in zip(crossed, inside(lx, ly))]
    corners = [(0.02, 0.02, "left", "bottom"), (0.98, 0.02, "right", "bottom"), (0.02, 0.98, "left", "top"),
               (0.98, 0.98, "right", "top")]
    return corners[min(range(4), key=lambda k: (runs[k], crossed[k]))]


def _ytick_margin(y, unit, k=insertion.SIGMA, fontsize=10.0):
    """Inches left of an axes that its y tick labels and y label need, for the values ``y`` (SI, drawn as
    :func:`display_scale` says) and their sample ``k``-sigma range: the widest tick label of a
    5-tick axis written whole (no offset), estimated from its characters, the label's height and pads."""
    from matplotlib.ticker import MaxNLocator as Loc

    y = np.asarray(y, dtype=float)
    y = y[np.isfinite(y)]
    if not y.size:
        return 0.0
    f, _ = display_scale(unit, y)
    m, sd = float(y.mean()), float(y.std())
    lo, hi = min(float(y.min()), m - k * sd) * f, max(float(y.max()), m + k * sd) * f
    ticks = Loc(5).tick_values(lo, hi)
    step = float(np.diff(ticks).min()) if len(ticks) > 1 else 1.0
    digits = max(0, -int(math.floor(math.log10(step)))) if step > 0 else 0
    chars = max(len(f"{t:.{digits}f}") for t in ticks if lo <= t <= hi) if any(lo <= t <= hi for t in ticks) else 4
    return 0.6 * fontsize / 72.0 * chars + 0.42


INSERTION_LABELS = {"perigee_alt": "perigee altitude", "apogee_alt": "apogee altitude",
                    "sma_error": "semi-major axis error", "ecc_error": "eccentricity error",
                    "inc_error": "inclination error", "node_error": "node (RAAN) error",
                    "argp_error": "argument of perigee error"}


def insertion_dispersion(data, pairs=None, k=insertion.SIGMA):
    """Insertion scatter of the successful runs, pair by pair, with the sample k-sigma ellipse and the limits.

    Parameters
    ----------
    data : dataset (path, :class:`mc.analysis.stats.Dataset` or runs table)
    pairs : list of (str, str), optional
        ``(x output, y output)``; default :func:`mc.analysis.insertion.pairs`.
    k : float
        The ellipse's Mahalanobis radius (3).

    Each panel: the successful runs (dots), the sample mean (+), the nominal run (x, when the
    manifest has it), the ellipse ``(p - m)^T C^-1 (p - m) = k^2`` of the sample mean ``m`` and
    covariance ``C`` (:func:`mc.analysis.insertion.ellipse`) and the requirement limits on
    either output (red; a limit far beyond the data is named in a note instead).  Metres are
    drawn as km from 10 km up.
    """
    ds = stats._ds(data)
    pairs = list(pairs) if pairs is not None else insertion.pairs(ds.outputs, ds.requirements)
    if not pairs:
        return _message("no insertion outputs to pair (perigee/apogee altitude, klm errors)")
    ok = ds.ok
    n_fail = len(ds.failed)
    handles = [plt.Line2D([], [], ls="", marker="o", ms=3.5, color=BLUE, alpha=0.6),
               plt.Line2D([], [], color="k", lw=1.4), plt.Line2D([], [], ls="", marker="+", ms=9, color="k", mew=1.6),
               plt.Line2D([], [], ls="", marker="x", ms=7, color=GREEN, mew=1.6)]
    labels = [f"successful run ({len(ok)}; {n_fail} failed runs not shown: not insertions)",
              f"sample {k:g}\u03c3 ellipse ({insertion.gaussian_share(k) * 100:.2f} % of a Gaussian inside)",
              "sample mean", "nominal run"]
    if any(_limit_values(ds, c) for pair in pairs for c in pair):
        handles.append(plt.Line2D([], [], color=RED, lw=1.4))
        labels.append("requirement limit")
    ncols = 2 if len(pairs) > 1 else 1
    title = f"{ds.name}: insertion dispersion of the successful runs"
    margin = max([0.85] + [_ytick_margin(ok[cy].to_numpy(float), ds.unit(cy), k) for _, cy in pairs])
    fig, groups = panel_figure([1] * len(pairs), header_height(5.2 * ncols, title, handles, labels), ncols=ncols,
                               w=5.2 + max(0.0, margin - 0.85), h=4.4, left=margin, wgap=max(0.8, margin))
    n = len(ok)
    size = 9 if n <= 2000 else (3 if n <= 30000 else 1)
    drawn = 0
    for (axes, (cx, cy)) in zip(groups, pairs):
        ax = axes[0]
        x, y = ok[cx].to_numpy(float), ok[cy].to_numpy(float)
        m = np.isfinite(x) & np.isfinite(y)
        x, y = x[m], y[m]
        _title(ax, f"{INSERTION_LABELS.get(cy, LABELS.get(cy, cy))} against "
                   f"{INSERTION_LABELS.get(cx, LABELS.get(cx, cx))}", 9.5)
        if len(x) == 0:
            _empty(ax, "no successful run with both values")
            continue
        fx, ux = display_scale(ds.unit(cx), x)
        fy, uy = display_scale(ds.unit(cy), y)
        ax.scatter(x * fx, y * fy, s=size, color=BLUE, alpha=0.55, lw=0, rasterized=n > RASTER_POINTS,
                   gid=f"runs:{cx}:{cy}")
        e = insertion.ellipse(x, y, k)
        xs, ys = [x * fx], [y * fy]
        if e is not None:
            ax.plot(e["x"] * fx, e["y"] * fy, color="k", lw=1.4, gid=f"ellipse:{cx}:{cy}")
            ax.plot([e["mean"][0] * fx], [e["mean"][1] * fy], ls="", marker="+", ms=9, color="k", mew=1.6,
                    gid=f"mean:{cx}:{cy}")
            xs.append(e["x"] * fx)
            ys.append(e["y"] * fy)
            note = (f"{e['n']} runs, {e['outside']} ({e['outside'] / e['n'] * 100:.1f} %) outside the "
                    f"{k:g}\u03c3 ellipse")
        else:
            note = f"{len(x)} runs: no ellipse (fewer than 3, or a singular covariance)"
        nom = [ds.nominal.get(cx), ds.nominal.get(cy)]
        if all(isinstance(v, (int, float)) and v is not None and math.isfinite(v) for v in nom):
            ax.plot([nom[0] * fx], [nom[1] * fy], ls="", marker="x", ms=7, color=GREEN, mew=1.6,
                    gid=f"nominal:{cx}:{cy}")
            xs.append(np.array([nom[0] * fx]))
            ys.append(np.array([nom[1] * fy]))
        xa, ya = np.concatenate(xs), np.concatenate(ys)
        lines = len(ax.lines)
        far = draw_limits(ax, _limit_values(ds, cx), float(xa.min()), float(xa.max()), scale=fx,
                          gid=f"requirement:{cx}")
        far += draw_limits(ax, _limit_values(ds, cy), float(ya.min()), float(ya.max()), scale=fy, vertical=False,
                           gid=f"requirement:{cy}")
        drawn += len(ax.lines) - lines
        ax.set_xlabel(f"{INSERTION_LABELS.get(cx, LABELS.get(cx, cx))} [{ux}]")
        ax.set_ylabel(f"{INSERTION_LABELS.get(cy, LABELS.get(cy, cy))} [{uy}]")
        text = note + ("\nbeyond the axes: " + "; ".join(far) if far else "")
        cx_, cy_, ha, va = emptiest_corner(ax, x * fx, y * fy,
                                           lines=[(e["x"] * fx, e["y"] * fy)] if e is not None else [])
        ax.text(cx_, cy_, text, transform=ax.transAxes, ha=ha, va=va, fontsize=7.5, color="0.2",
                bbox=dict(boxstyle="round,pad=0.25", fc="white", ec="0.8", alpha=0.9))
    if not drawn and "requirement limit" in labels:  # every limit far beyond the runs: named in the notes only
        k_ = labels.index("requirement limit")
        del handles[k_], labels[k_]
    header(fig, title, handles, labels)
    fit_ticks(fig)
    return fig
