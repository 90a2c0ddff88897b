"""Figures of a campaign dataset (matplotlib / seaborn); every function returns a Figure.

Histograms and scatter plots are of the successful runs (the outputs of a
failed run are the state at the failure, not an insertion); the number of
failed runs is written on every such figure, and :func:`failures` shows them:
how many of each reason and where in the dispersed inputs they come from.

The backend is left alone (inline in a notebook); the command line selects Agg.
"""
from __future__ import annotations

import math
import warnings

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import seaborn as sns  # noqa: E402

from . import stats  # noqa: E402

LABELS = {
    "time_of_flight": "time of flight",
    "eps_rl": "eps_rl (radial position)",
    "eps_rm": "eps_rm (out-of-plane position)",
    "eps_vk": "eps_vk (downrange velocity)",
    "eps_vl": "eps_vl (radial velocity)",
    "eps_vm": "eps_vm (out-of-plane velocity)",
}


def _label(ds, c):
    u = ds.unit(c)
    return f"{LABELS.get(c, c)} [{u}]" if u and u != "-" else LABELS.get(c, c)


def _empty(ax, text):
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, fontsize=10, wrap=True)
    ax.set_xticks([])
    ax.set_yticks([])


def _grid(n, ncols=3, w=4.6, h=3.4):
    ncols = max(1, min(ncols, n))
    nrows = max(1, math.ceil(n / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(w * ncols, h * nrows), squeeze=False)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    return fig, list(axes.flat[:n])


def _finite(s):
    s = pd.to_numeric(s, errors="coerce").astype(float)
    return s[np.isfinite(s)]


def histograms(data, outputs=None, percentiles=(0.135, 99.865), requirements=True, bins=30):
    """Histograms of the successful runs (Fig 4.15 style), nominal and percentile / requirement lines marked."""
    ds = stats._ds(data)
    outputs = list(outputs) if outputs is not None else [c for c in stats.KLM_OUTPUTS if c in ds.outputs or c in ds.missing_outputs]
    if not outputs:
        fig, ax = plt.subplots(figsize=(5, 3))
        _empty(ax, "no outputs to plot")
        return fig
    fig, axes = _grid(len(outputs))
    nfail = len(ds.failed)
    reqs = ds.requirements if requirements else []
    for ax, c in zip(axes, outputs):
        if c not in ds.runs.columns:
            _empty(ax, f"{c}: missing from the dataset")
            continue
        x = _finite(ds.ok[c])
        ax.set_title(LABELS.get(c, c), fontsize=10)
        if x.empty:
            _empty(ax, f"{c}: no successful run\n({nfail} failed runs, not insertions)")
            continue
        sns.histplot(x, bins=bins if x.nunique() > 1 else 1, ax=ax, color="#4c72b0", edgecolor="white")
        for p in percentiles:
            v = x.quantile(p / 100)
            ax.axvline(v, color="0.35", ls=":", lw=1.2, label=f"p{p:g} = {v:.4g}")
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
                for v in vals:
                    ax.axvline(v, color="crimson", lw=1.6, label=lab)
        ax.set_xlabel(_label(ds, c))
        ax.text(0.99, 0.97, f"{len(x)} ok\n{nfail} failed (not shown)" if nfail else f"{len(x)} ok",
                transform=ax.transAxes, ha="right", va="top", fontsize=8,
                color="crimson" if nfail else "0.2")
        handles, labels = ax.get_legend_handles_labels()
        uniq = dict(zip(labels, handles))
        ax.legend(uniq.values(), uniq.keys(), fontsize=7, loc="upper left")
    fig.suptitle(f"{ds.name}: outputs of the successful runs", fontsize=11)
    fig.tight_layout()
    return fig


def heatmap(matrix, title="", annot=True):
    """An annotated correlation heatmap (-1 .. 1, diverging), NaN cells left blank and labelled."""
    m = matrix.astype(float)
    if m.size == 0:
        fig, ax = plt.subplots(figsize=(5, 3))
        _empty(ax, f"{title}\nnothing to correlate")
        return fig
    h = 0.45 * m.shape[0] + 1.6
    w = 1.15 * m.shape[1] + 3.2
    fig, ax = plt.subplots(figsize=(w, h))
    with warnings.catch_warnings():  # seaborn 0.13 calls a colormap method matplotlib 3.11 deprecates
        warnings.simplefilter("ignore", PendingDeprecationWarning)
        sns.heatmap(m, vmin=-1, vmax=1, center=0, cmap="RdBu_r", annot=annot, fmt=".2f", linewidths=0.5,
                    cbar_kws={"label": "correlation"}, ax=ax, annot_kws={"fontsize": 8})
    if m.isna().any().any():
        for i, j in zip(*np.nonzero(m.isna().to_numpy())):
            ax.text(j + 0.5, i + 0.5, "n/a", ha="center", va="center", fontsize=7, color="0.5")
    ax.set_title(title, fontsize=10)
    ax.set_ylabel("")
    ax.set_xlabel("")
    fig.tight_layout()
    return fig


def scatter_strongest(data, k=6, method="spearman"):
    """Scatter plots of the ``k`` input-output pairs with the largest |correlation| (successful runs)."""
    ds = stats._ds(data)
    pairs = stats.strongest_pairs(ds, k, method)
    if pairs.empty:
        fig, ax = plt.subplots(figsize=(5, 3))
        _empty(ax, "no input-output correlation could be computed\n(too few successful runs or constant columns)")
        return fig
    fig, axes = _grid(len(pairs))
    ok = ds.ok
    for ax, (_, p) in zip(axes, pairs.iterrows()):
        ax.scatter(ok[p["input"]], ok[p["output"]], s=6, alpha=0.6, color="#4c72b0", lw=0)
        ax.set_xlabel(p["input"], fontsize=8)
        ax.set_ylabel(_label(ds, p["output"]), fontsize=8)
        ax.set_title(f"{method} r = {p['r']:+.2f}", fontsize=9)
    fig.suptitle(f"{ds.name}: strongest input-output pairs ({len(ok)} successful runs)", fontsize=11)
    fig.tight_layout()
    return fig


def failures(data, max_inputs=9):
    """Failed runs: count by reason, and each dispersed input's distribution for ok vs failed runs."""
    ds = stats._ds(data)
    fails = ds.failed
    n = len(ds.runs)
    if n == 0:
        fig, ax = plt.subplots(figsize=(5, 3))
        _empty(ax, "the dataset has no runs")
        return fig
    inputs = ds.distinct_inputs[:max_inputs]
    fig, axes = _grid(1 + len(inputs), ncols=4, w=4.0, h=3.0)
    ax = axes[0]
    counts = ds.runs["status"].value_counts()
    colors = ["#55a868" if s == stats.OK else "crimson" for s in counts.index]
    ax.barh(range(len(counts)), counts.values, color=colors)
    ax.set_yticks(range(len(counts)))
    ax.set_yticklabels(counts.index, fontsize=8)
    for i, v in enumerate(counts.values):
        ax.text(v, i, f" {v}", va="center", fontsize=8)
    ax.set_title(f"runs by status ({len(fails)} of {n} failed)", fontsize=9)
    ax.invert_yaxis()
    for ax, c in zip(axes[1:], inputs):
        x = ds.runs[c]
        if x.nunique() <= 1:
            _empty(ax, f"{c}\nconstant")
            continue
        edges = np.histogram_bin_edges(_finite(x), bins=20)
        ax.hist(_finite(ds.ok[c]), bins=edges, color="#55a868", alpha=0.6, label="ok")
        if len(fails):
            ax.hist(_finite(fails[c]), bins=edges, color="crimson", alpha=0.7, label="failed")
        ax.set_title(c, fontsize=8)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=7)
    fig.suptitle(f"{ds.name}: failed runs and the inputs they come from", fontsize=11)
    fig.tight_layout()
    return fig


def compare_histograms(a, b, outputs=None, bins=30):
    """Overlaid histograms of two datasets' successful runs."""
    A, B = stats._ds(a), stats._ds(b)
    outputs = list(outputs) if outputs is not None else [c for c in stats.KLM_OUTPUTS if c in A.outputs and c in B.outputs]
    if not outputs:
        fig, ax = plt.subplots(figsize=(5, 3))
        _empty(ax, "no output in common")
        return fig
    na, nb = (A.name, B.name) if A.name != B.name else ("A: " + A.path, "B: " + B.path)
    fig, axes = _grid(len(outputs))
    for ax, c in zip(axes, outputs):
        xa, xb = _finite(A.ok[c]), _finite(B.ok[c])
        both = pd.concat([xa, xb])
        ax.set_title(LABELS.get(c, c), fontsize=10)
        if both.empty:
            _empty(ax, "no successful run in either")
            continue
        edges = np.histogram_bin_edges(both, bins=bins if both.nunique() > 1 else 1)
        ax.hist(xa, bins=edges, alpha=0.55, label=f"{na} ({len(xa)} ok, {len(A.failed)} failed)")
        ax.hist(xb, bins=edges, alpha=0.55, label=f"{nb} ({len(xb)} ok, {len(B.failed)} failed)")
        ax.set_xlabel(_label(A, c))
        ax.legend(fontsize=7)
    fig.suptitle("comparison: successful runs of both datasets", fontsize=11)
    fig.tight_layout()
    return fig


def paired_differences(a, b, outputs=None, bins=30):
    """Histograms of B - A over runs with the same run id and inputs, successful in both."""
    A, B = stats._ds(a), stats._ds(b)
    res = stats.compare(A, B, outputs)
    ids = res["paired_ids"]
    outputs = list(res["paired"].index) if len(res["paired"]) else []
    if not outputs:
        fig, ax = plt.subplots(figsize=(6, 3))
        _empty(ax, "no paired runs (run ids with the same inputs, successful in both)")
        return fig
    ra, rb = A.runs.set_index("run_id"), B.runs.set_index("run_id")
    fig, axes = _grid(len(outputs))
    for ax, c in zip(axes, outputs):
        d = rb.loc[ids, c].astype(float) - ra.loc[ids, c].astype(float)
        ax.hist(d, bins=bins if d.nunique() > 1 else 1, color="#8172b2")
        ax.axvline(0, color="k", lw=1)
        ax.set_title(f"{LABELS.get(c, c)}: B - A", fontsize=9)
        ax.set_xlabel(f"difference [{A.unit(c)}]")
    fig.suptitle(f"paired differences over {len(ids)} runs with the same inputs", fontsize=11)
    fig.tight_layout()
    return fig
