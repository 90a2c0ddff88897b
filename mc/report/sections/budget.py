"""The report's "Error budget" section: the table of :mod:`mc.analysis.budget` and a stacked figure.

It applies to the all-together dataset of a budget family (``mc budget CAMPAIGN
--out DIR``, then ``mc report DIR``), whose ``DIR/budget/table.parquet`` it reads.
"""
from __future__ import annotations

import html
import math

import numpy as np
import pandas as pd

#: display units: SI outputs shown in more readable ones (factor from SI)
DISPLAY = {"rad": ("mrad", 1e3), "m": ("m", 1.0), "m/s": ("m/s", 1.0)}


def applies(r, ds):
    from ...analysis.budget import read_table

    return read_table(ds.path) is not None


def _disp(unit):
    return DISPLAY.get(unit, (unit, 1.0))


def _wide(t, col):
    """Rows: the groups, RSS, all together; columns: output [unit]; values of ``col`` in display units."""
    outs = list(dict.fromkeys(t["output"]))
    names = list(dict.fromkeys(t["name"]))
    data = {}
    for o in outs:
        s = t[t["output"] == o]
        u, f = _disp(s["unit"].iloc[0])
        data[f"{o} [{u}]"] = [float(s.loc[s["name"] == n, col].iloc[0]) * f if (s["name"] == n).any() else math.nan
                              for n in names]
    df = pd.DataFrame(data, index=names)
    df.index.name = "group"
    return df


def build(r, ds):
    from ...analysis.budget import read_table

    t = read_table(ds.path)
    groups = [n for n in dict.fromkeys(t.loc[t["row"] == "group", "name"])]
    first = t[t["output"] == t["output"].iloc[0]]
    members = first[first["row"] != "rss"]
    lst = "; ".join(f"<b>{html.escape(m['name'])}</b>: {html.escape(m['dispersions'])} "
                    f"({int(m['ok'])}/{int(m['runs'])} ok)" for _, m in members.iterrows())
    r.p("The campaign all together and each group of dispersions alone (the others at their nominal, the same run "
        "ids, seeds and sampled values), as written by <code>mc budget</code>. Per output: three standard deviations "
        "(3&sigma;) and the 99.865th percentile of the deviation from the undispersed flight (|x - nominal|), over "
        "the successful runs; the root-sum-square (RSS) of the groups beside the all-together value. An RSS far from "
        "the all-together value says the groups interact (or lost different runs to failures). Members: " + lst + ".")
    if t["ok"].min() < t["runs"].max():
        r.warn("Some members lost runs to failures: their statistics describe the successful runs only.")
    r.h(3, "3 sigma")
    r.table(_wide(t, "three_sigma"), "budget_three_sigma")
    r.h(3, "99.865th percentile of |deviation from nominal|")
    r.table(_wide(t, "p99865_abs_dev"), "budget_p99865")
    # the largest line of each output
    lines = []
    for o in dict.fromkeys(t["output"]):
        g = t[(t["output"] == o) & (t["row"] == "group")]
        tot = float((g["three_sigma"] ** 2).sum())
        if not len(g) or not tot > 0:
            continue
        top = g.loc[g["three_sigma"].idxmax()]
        u, f = _disp(top["unit"])
        a = t[(t["output"] == o) & (t["row"] == "all")].iloc[0]
        lines.append(f"<code>{o}</code>: <b>{html.escape(top['name'])}</b> ({top['three_sigma'] * f:.4g} {u} 3&sigma;, "
                     f"{100 * top['three_sigma'] ** 2 / tot:.0f} % of the RSS&sup2;; all together "
                     f"{a['three_sigma'] * f:.4g} {u}, {a['ratio_to_rss']:.2f} x the RSS)")
    if lines:
        r.p("Largest line per output: " + "; ".join(lines) + ".")
    _save(r, t)
    fig = stacked_figure(t, groups)
    r.figure(fig, "budget", "Each output's RSS of the groups' 3&sigma;, split by group in proportion to their "
                            "squares (the segments' lengths add up to the RSS); the black mark is the all-together "
                            "3&sigma;. Bars in each output's display unit.")


def _save(r, t):
    """Write the long table as tables/budget.csv and .parquet (shown as the two wide tables above)."""
    t.to_csv(r.out / "tables" / "budget.csv", index=False)
    t.to_parquet(r.out / "tables" / "budget.parquet", index=False)
    r.files += ["tables/budget.csv", "tables/budget.parquet"]


def stacked_figure(t, groups=None):
    """One horizontal bar per output: the RSS of the groups' 3 sigma split in proportion to each group's square."""
    import matplotlib.pyplot as plt

    outs = list(dict.fromkeys(t["output"]))
    groups = groups or list(dict.fromkeys(t.loc[t["row"] == "group", "name"]))
    colors = plt.get_cmap("tab10").colors
    fig, axes = plt.subplots(len(outs), 1, figsize=(9.5, 0.62 * len(outs) + 1.4), squeeze=False)
    for ax, o in zip(axes[:, 0], outs):
        s = t[t["output"] == o]
        u, f = _disp(s["unit"].iloc[0])
        g = s[s["row"] == "group"].set_index("name")
        sq = np.array([float(g.loc[n, "three_sigma"]) ** 2 * f * f if n in g.index else 0.0 for n in groups])
        sq = np.where(np.isfinite(sq), sq, 0.0)
        rss = math.sqrt(sq.sum())
        left = 0.0
        for k, (n, v) in enumerate(zip(groups, sq)):
            w = v / rss if rss > 0 else 0.0
            ax.barh([0], [w], left=left, color=colors[k % len(colors)], label=n if o == outs[0] else None,
                    edgecolor="white", linewidth=0.5)
            left += w
        a = float(s.loc[s["row"] == "all", "three_sigma"].iloc[0]) * f
        if np.isfinite(a):
            ax.plot([a], [0], marker="|", color="black", markersize=18, markeredgewidth=2.5)
        top = max(rss, a if np.isfinite(a) else 0.0)
        ax.set_xlim(0, top * 1.08 if top > 0 else 1.0)
        ax.set_yticks([0])
        ax.set_yticklabels([f"{o} [{u}]"])
        ax.set_ylim(-0.6, 0.6)
        ax.text(1.01, 0.5, f"RSS {rss:.3g}, all {a:.3g}", transform=ax.transAxes, va="center", fontsize=8)
        ax.tick_params(axis="x", labelsize=8)
        ax.spines[["top", "right"]].set_visible(False)
    fig.legend(loc="upper center", ncol=min(len(groups), 8), fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0, 0.88, 1.0 - 0.5 / (0.62 * len(outs) + 1.4)))
    return fig
