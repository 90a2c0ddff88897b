"""The Envelope section of the report: where a grid campaign reaches orbit, and with what margin.

A grid campaign (``sampling = "grid"``, :mod:`mc.inputs.campaign`) flies every
combination of a few parameters' levels.  When one to three of its dispersions
have more than one level (the *axes*; a single-level dimension is a constant),
:func:`build` maps over them

* the **run status** of every grid point: ``ok`` and each failure reason, in
  fixed categorical colours (:data:`STATUS_COLOURS`) with a legend;
* the **propellant margin** of the runs that reached orbit (output
  ``propellant_margin``: the propellant left in the burning stage at cut-off,
  kg; its delta-v ``dv_margin`` is tabulated);

each with the **boundary** where orbit stops being reached: the cell edges
between a grid point that reached orbit and a neighbour (along an axis) that
did not (:func:`mc.analysis.envelope.boundary_segments`).  Axes: the first axis is the x axis, the
second the y axis, panels over the third; a single axis is a line plot (the
margin against the level, each point coloured by its status, the boundary as
vertical lines).  Cells are drawn centred on their levels, their edges half way
to the neighbouring levels.

With ``mc report A --compare B`` (``r.other``) and B a grid over the same axes,
the two datasets' maps are drawn side by side with the difference of their
margins (B - A where both reach orbit) and the grid points only one of them
reaches.  B may be the free optimum's reach over the same grid
(``python -m mc reach``, :mod:`mc.studies.reach`), the vehicle's performance limit.

The maths (grids, boundary, reach table) is :mod:`mc.analysis.envelope`'s.  The reach table
gives, along the y axis (or the single axis) for every other combination of levels, the lowest and
highest level that reached orbit and the margin there: "where the law stops", at the grid's
resolution.  :func:`reach_figure` draws several laws' reach beside the free optimum's limit.
"""
from __future__ import annotations

import html

import numpy as np
import pandas as pd

from ...analysis.envelope import (MARGIN, MISSING, boundary_points, boundary_segments, cell_edges, common_grid,
                                difference_table, grid_of, gridded, reach_lines, reach_table, reached, status_grid)

#: fixed colours of the statuses (the same in every figure and report); others get the spare colours
STATUS_COLOURS = {
    "ok": "#2ca02c",
    "propellant_depleted": "#ff7f0e",
    "missed_orbit": "#d62728",
    "ground_impact": "#8c564b",
    "guidance_not_converged": "#9467bd",
    "guidance_singular": "#bcbd22",
    "non_finite_state": "#e377c2",
    "time_limit": "#7f7f7f",
    "exception": "#17becf",
    "invalid_input": "#aec7e8",
    "out_of_reach": "#ffbb78",
    "not_converged": "#c5b0d5",
    MISSING: "#ffffff",
}
_SPARE = ("#98df8a", "#ff9896", "#c49c94", "#f7b6d2", "#c7c7c7", "#dbdb8d", "#9edae5", "#393b79")
def colours_for(statuses):
    """``{status: colour}``: the fixed colours, then spare ones in order of first appearance."""
    out, spare = {}, iter(_SPARE)
    for s in statuses:
        if s not in out:
            out[s] = STATUS_COLOURS.get(s) or next(spare, "#000000")
    return out


def _order(statuses):
    known = list(STATUS_COLOURS)
    return sorted(set(statuses), key=lambda s: (known.index(s) if s in known else len(known), s))


def _panel_width(grid):
    """Inches per map panel: wider for many x levels (cells stay readable)."""
    return float(np.clip(0.3 * len(grid.axes[0].levels) + 1.6, 4.6, 9.0))


def _panels(grid):
    """(facet index or None, title) of each panel: one per level of the third axis."""
    if len(grid.axes) < 3:
        return [(None, "")]
    a = grid.axes[2]
    return [(k, f"{a.column} = {a.show(v):g} {a.display_unit}".rstrip()) for k, v in enumerate(a.levels)]


def _plane(arr, k):
    return arr if k is None else arr[:, :, k]


def _draw_boundary(ax, grid, ok2):
    xs, ys = grid.axes[0], grid.axes[1]
    for (x0, y0), (x1, y1) in boundary_segments(ok2, xs.levels, ys.levels):
        ax.plot(xs.show([x0, x1]), ys.show([y0, y1]), color="black", lw=2.2, solid_capstyle="round")


def _status_ax(ax, grid, st2, cmap_of, title):
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    xs, ys = grid.axes[0], grid.axes[1]
    names = _order(st2.ravel())
    code = np.vectorize(names.index)(st2).astype(float)
    cm = ListedColormap([cmap_of[n] for n in names])
    ax.pcolormesh(xs.show(cell_edges(xs.levels)), ys.show(cell_edges(ys.levels)), code.T, cmap=cm,
                  vmin=-0.5, vmax=len(names) - 0.5, edgecolors="#dddddd", linewidth=0.4)
    _draw_boundary(ax, grid, reached(st2))
    ax.set_xlabel(xs.label)
    ax.set_ylabel(ys.label)
    ax.set_title(title, fontsize=10)
    return [Patch(facecolor=cmap_of[n], edgecolor="#999999", label=n) for n in names]


def _margin_ax(ax, grid, st2, m2, title, vmin, vmax, annotate, cmap="viridis", diff=False):
    xs, ys = grid.axes[0], grid.axes[1]
    show = np.where(reached(st2) == 1, m2.astype(float), np.nan) if not diff else m2.astype(float)
    xe, ye = xs.show(cell_edges(xs.levels)), ys.show(cell_edges(ys.levels))
    ax.set_facecolor("#eeeeee")
    mesh = ax.pcolormesh(xe, ye, np.ma.masked_invalid(show).T, cmap=cmap, vmin=vmin, vmax=vmax,
                         edgecolors="#ffffff", linewidth=0.4)
    if annotate:
        for i, x in enumerate(xs.show(xs.levels)):
            for j, y in enumerate(ys.show(ys.levels)):
                if np.isfinite(show[i, j]):
                    dark = (abs(show[i, j]) > 0.6 * vmax) if diff else show[i, j] < (vmin + vmax) / 2
                    ax.text(x, y, f"{show[i, j]:.0f}", ha="center", va="center", fontsize=7,
                            color="white" if dark else "black")
    if not diff:
        _draw_boundary(ax, grid, reached(st2))
    ax.set_xlabel(xs.label)
    ax.set_ylabel(ys.label)
    ax.set_title(title, fontsize=10)
    return mesh


def _limits(arrs):
    v = np.concatenate([np.asarray(a, dtype=float).ravel() for a in arrs])
    v = v[np.isfinite(v)]
    if not len(v):
        return 0.0, 1.0
    lo, hi = float(v.min()), float(v.max())
    return (lo, hi) if hi > lo else (lo - 1.0, hi + 1.0)


def status_map(grid, st, title=""):
    """The status of every grid point (2-D: a map per panel; the boundary in black)."""
    import matplotlib.pyplot as plt

    panels = _panels(grid)
    cmap_of = colours_for(_order(st.ravel()))
    fig, axes = plt.subplots(1, len(panels), figsize=(_panel_width(grid) * len(panels) + 2.2, 4.6), squeeze=False,
                             layout="constrained")
    handles = []
    for ax, (k, t) in zip(axes[0], panels):
        handles = _status_ax(ax, grid, _plane(st, k), cmap_of, t)
    names = _order(st.ravel())
    handles = [h for n in names for h in handles if h.get_label() == n]
    fig.legend(handles=handles, loc="outside right center", fontsize=8, title="status", title_fontsize=8,
               frameon=False)
    fig.suptitle(title, fontsize=11)
    return fig


def margin_map(grid, st, marg, title=""):
    """Propellant margin (kg) of the grid points that reached orbit; the boundary in black."""
    import matplotlib.pyplot as plt

    panels = _panels(grid)
    vmin, vmax = _limits([np.where(reached(st) == 1, marg.astype(float), np.nan)])
    annotate = np.prod(grid.shape[:2]) <= 150
    fig, axes = plt.subplots(1, len(panels), figsize=(_panel_width(grid) * len(panels) + 1.2, 4.6), squeeze=False,
                             layout="constrained")
    mesh = None
    for ax, (k, t) in zip(axes[0], panels):
        mesh = _margin_ax(ax, grid, _plane(st, k), _plane(marg, k), t, vmin, vmax, annotate)
    fig.colorbar(mesh, ax=list(axes[0]), label=f"{MARGIN} (kg)", fraction=0.04, pad=0.01)
    fig.suptitle(title + " (grey: orbit not reached)", fontsize=11)
    return fig


def line_plot(grid, series, title=""):
    """One axis: the margin against the level, each point coloured by its status; boundaries dashed.

    ``series``: list of (label, status (n,), margin (n,)).
    """
    import matplotlib.pyplot as plt

    a = grid.axes[0]
    x = a.show(a.levels)
    all_st = np.concatenate([np.asarray(s, dtype=object) for _, s, _ in series])
    cmap_of = colours_for(_order(all_st))
    fig, ax = plt.subplots(figsize=(8.5, 4.4), layout="constrained")
    styles = ("-", "--", ":")
    for n, (lab, st, m) in enumerate(series):
        st = np.asarray(st, dtype=object)
        m = np.asarray(m, dtype=float)
        okm = np.where(st == "ok", m, np.nan)
        ax.plot(x, okm, styles[n % 3], color="#333333", lw=1.2, label=f"{lab}: {MARGIN}")
        y0 = np.nanmin(okm) if np.isfinite(okm).any() else 0.0
        for s in _order(st):
            sel = st == s
            ax.scatter(x[sel], np.where(np.isfinite(okm[sel]), okm[sel], y0), s=42, color=cmap_of[s],
                       edgecolor="black", linewidth=0.5, zorder=3, marker="os^"[n % 3])
        for b in boundary_points(reached(st), a.levels):
            ax.axvline(a.show(b), color="black", ls=styles[n % 3], lw=1.5)
    from matplotlib.patches import Patch

    handles = ax.get_legend_handles_labels()[0] + [Patch(facecolor=cmap_of[s], edgecolor="black", label=s)
                                                   for s in _order(all_st)]
    ax.legend(handles=handles, fontsize=8, loc="best")
    ax.set_xlabel(a.label)
    ax.set_ylabel(f"{MARGIN} (kg)")
    ax.set_title(title + " (failed points drawn at the lowest margin; vertical lines: the boundary)", fontsize=10)
    ax.grid(alpha=0.3)
    return fig


def reach_figure(panels):
    """Each law's reach beside the free optimum's limit, one panel per study.

    ``panels``: list of ``(title, [(label, Dataset)], optimum Dataset or None)``; every dataset a grid over
    the same two axes.  Laws: the highest level of the y axis reached at each x level (a step of the
    grid's resolution); the optimum: where its propellant margin reaches zero (:func:`margin_limit`),
    the vehicle's performance limit.
    """
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(panels), figsize=(5.6 * len(panels), 4.6), squeeze=False, sharey=True,
                             layout="constrained")
    colours = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b")
    markers = "os^vDP"
    for ax, (title, laws, opt) in zip(axes[0], panels):
        xa = ya = None
        if opt is not None:
            g = grid_of(opt)
            xa, ya = g.axes[0], g.axes[1]
            x, high, lim = reach_lines(opt)
            ax.fill_between(xa.show(x), ya.show(cell_edges(ya.levels)[0]), ya.show(lim), color="#dddddd",
                            label="free optimum: within reach")
            ax.plot(xa.show(x), ya.show(lim), "k-", lw=2.2, label="free optimum: limit (margin = 0)")
        for n, (label, d) in enumerate(laws):
            g = grid_of(d)
            xa, ya = (xa or g.axes[0]), (ya or g.axes[1])
            x, high, _ = reach_lines(d)
            ax.plot(g.axes[0].show(x), g.axes[1].show(high), "-", marker=markers[n % 6], ms=4,
                    color=colours[n % 6], lw=1.4, drawstyle="default", label=label)
        if xa is not None:
            ax.set_xlabel(xa.label)
            ax.set_ylabel("highest target altitude reached" if ya.column == "target.altitude_m" else ya.label)
            if ya.display_unit:
                ax.set_ylabel(ax.get_ylabel() + f" ({ya.display_unit})")
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3)
    # one legend for every panel, below them (inside a panel it hid the lines it names)
    entries = {}
    for ax in axes[0]:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            entries.setdefault(lab, h)
    if entries:
        fig.legend(list(entries.values()), list(entries.keys()), loc="outside lower center",
                   ncol=min(len(entries), 7), fontsize=8, frameon=False)
    return fig


def difference_figures(grid, a, b, name_a, name_b):
    """Maps of A and B side by side and their difference (B - A margin; points only one reaches)."""
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    sa, sb = status_grid(grid, a), status_grid(grid, b)
    ma = gridded(grid, a, MARGIN) if MARGIN in a.columns else np.full(grid.shape, np.nan)
    mb = gridded(grid, b, MARGIN) if MARGIN in b.columns else np.full(grid.shape, np.nan)
    oa, ob = reached(sa), reached(sb)
    figs = []
    if len(grid.axes) == 1:
        fig = line_plot(grid, [(f"A {name_a}", sa, ma), (f"B {name_b}", sb, mb)], "A and B")
        figs.append(("envelope_compare", fig, "A (solid line, circles) and B (dashed, squares): margin and status "
                                              "along the axis, each one's boundary as vertical lines."))
        return figs
    panels = _panels(grid)
    cmap_of = colours_for(_order(np.concatenate([sa.ravel(), sb.ravel()])))
    fig, axes = plt.subplots(len(panels), 2, figsize=(11.5, 4.2 * len(panels) + 0.5), squeeze=False,
                             layout="constrained")
    for row, (k, t) in zip(axes, panels):
        h = _status_ax(row[0], grid, _plane(sa, k), cmap_of, f"A {name_a} {t}")
        h += _status_ax(row[1], grid, _plane(sb, k), cmap_of, f"B {name_b} {t}")
    names = _order(np.concatenate([sa.ravel(), sb.ravel()]))
    fig.legend(handles=[Patch(facecolor=cmap_of[n], edgecolor="#999", label=n) for n in names],
               loc="outside lower center", ncol=min(len(names), 6), fontsize=8, frameon=False)
    figs.append(("envelope_compare_status", fig, "Run status of A and B over the same grid points; black: where "
                                                 "orbit stops being reached."))
    both = (oa == 1) & (ob == 1)
    d = np.where(both, mb.astype(float) - ma.astype(float), np.nan)
    vmin, vmax = _limits([np.where(oa == 1, ma.astype(float), np.nan), np.where(ob == 1, mb.astype(float), np.nan)])
    lim = np.nanmax(np.abs(d)) if np.isfinite(d).any() else 1.0
    lim = lim if lim > 0 else 1.0
    annotate = np.prod(grid.shape[:2]) <= 150
    fig, axes = plt.subplots(len(panels), 3, figsize=(17, 4.2 * len(panels) + 0.5), squeeze=False,
                             layout="constrained")
    for row, (k, t) in zip(axes, panels):
        m1 = _margin_ax(row[0], grid, _plane(sa, k), _plane(ma, k), f"A {name_a} {t}", vmin, vmax, annotate)
        _margin_ax(row[1], grid, _plane(sb, k), _plane(mb, k), f"B {name_b} {t}", vmin, vmax, annotate)
        m3 = _margin_ax(row[2], grid, _plane(sa, k), _plane(d, k), f"B - A {t}", -lim, lim, annotate,
                        cmap="RdBu", diff=True)
        # the points only one of them reaches, over the difference panel
        only = np.where(_plane(oa, k) == 1, np.where(_plane(ob, k) == 0, 1.0, np.nan),
                        np.where((_plane(ob, k) == 1) & (_plane(oa, k) == 0), 2.0, np.nan))
        xs, ys = grid.axes[0], grid.axes[1]
        row[2].pcolormesh(xs.show(cell_edges(xs.levels)), ys.show(cell_edges(ys.levels)),
                          np.ma.masked_invalid(only).T, cmap=ListedColormap(["#ff7f0e", "#9467bd"]), vmin=0.5,
                          vmax=2.5, edgecolors="#ffffff", linewidth=0.4)
    fig.colorbar(m1, ax=list(axes[:, 1]), label=f"{MARGIN} (kg)", fraction=0.05, pad=0.01)
    fig.colorbar(m3, ax=list(axes[:, 2]), label="B - A (kg)", fraction=0.05, pad=0.01)
    fig.legend(handles=[Patch(facecolor="#ff7f0e", label="only A reaches orbit"),
                        Patch(facecolor="#9467bd", label="only B reaches orbit"),
                        Patch(facecolor="#eeeeee", label="neither")], loc="outside lower center", ncol=3, fontsize=8,
               frameon=False)
    figs.append(("envelope_compare_margin", fig, "Propellant margin of A and B (grey: orbit not reached) and the "
                                                 "difference B - A where both reach orbit; orange / purple: "
                                                 "the points only A / only B reaches."))
    return figs


def _shown(grid, table):
    """A table with the axes' columns in their display units (km for altitudes), for the page."""
    t = table.copy()
    for a in grid.axes:
        for c in list(t.columns):
            if c == a.column or c.endswith(" " + a.column):
                t[c] = a.show(t[c])
                if a.display_unit and a.display_unit != "-":
                    t = t.rename(columns={c: f"{c} ({a.display_unit})"})
    return t


def _describe(grid):
    return " &times; ".join(f"<code>{html.escape(a.column)}</code> ({len(a.levels)} levels, "
                            f"{a.show(a.levels[0]):g} to {a.show(a.levels[-1]):g} {html.escape(a.display_unit)})"
                            for a in grid.axes)


def applies(r, ds):
    """The section belongs in reports of grid campaigns over one to three axes."""
    g = grid_of(ds)
    return g is not None and 1 <= len(g.axes) <= 3


def build(r, ds):
    """The Envelope section (see the module docstring); ``r.other`` is the ``--compare`` dataset or ``None``."""
    grid = grid_of(ds)
    runs = ds.runs
    st = status_grid(grid, runs)
    n_ok = int((st == "ok").sum())
    n_missing = int((st == MISSING).sum())
    r.p(f"A grid over {_describe(grid)}: {int(np.prod(grid.shape))} grid points, {n_ok} reached orbit."
        + (" Fixed: " + ", ".join(f"<code>{html.escape(c)}</code> = {v:g}" for c, v in grid.constants.items()) + "."
           if grid.constants else ""))
    if n_missing:
        r.warn(f"{n_missing} grid points have no run in this dataset (incomplete campaign): drawn white, "
               "no boundary next to them.")
    has_margin = MARGIN in runs.columns
    if not has_margin:
        r.warn(f"This dataset has no {MARGIN} output (written by a version of the code before it existed): "
               "only the status is mapped. Run the campaign again for the margin.")
    marg = gridded(grid, runs, MARGIN) if has_margin else np.full(grid.shape, np.nan)
    axes_txt = ("x: " + grid.axes[0].column + (", y: " + grid.axes[1].column if len(grid.axes) > 1 else "")
                + (", one panel per level of " + grid.axes[2].column if len(grid.axes) > 2 else ""))
    if len(grid.axes) == 1:
        r.figure(line_plot(grid, [(ds.name, st, marg)], ds.name), "envelope",
                 f"Propellant margin at cut-off (kg) of the points that reached orbit, each point coloured by its "
                 f"status; dashed vertical lines: where orbit stops being reached ({html.escape(axes_txt)}).")
    else:
        r.figure(status_map(grid, st, f"{ds.name}: run status"), "envelope_status",
                 f"Status of every grid point ({html.escape(axes_txt)}). Black line: the boundary where orbit "
                 "stops being reached (the edges between a point that reached orbit and a neighbour that did not).")
        if has_margin:
            r.figure(margin_map(grid, st, marg, f"{ds.name}: {MARGIN} (kg)"), "envelope_margin",
                     "Propellant left in the burning stage at cut-off (kg), where orbit was reached; grey: not "
                     "reached. Black line: the same boundary.")
    r.h(3, "Reach along " + (grid.axes[1] if len(grid.axes) > 1 else grid.axes[0]).column)
    rt = reach_table(grid, runs)
    r.table(_shown(grid, rt), "envelope_reach", index=False, save=rt)
    r.p("The lowest and highest level that reached orbit for every combination of the other axes, at the grid's "
        "resolution: the true limit lies between the highest level reached and the next one. <code>limit by "
        "margin</code> places it where the propellant margin reaches zero, interpolated between the levels (or "
        "extrapolated from the last two reached, capped at the next level): the limit when propellant is what "
        "stops the ascent, as for the free optimum; a law that fails for another reason stops before it. "
        "<code>contiguous</code> is false where the reached levels have gaps.", "note")
    counts = pd.Series(st.ravel()).value_counts().rename_axis("status").rename("grid points").to_frame()
    r.table(counts, "envelope_status_counts")
    other = r.other
    if other is None:
        return
    r.h(3, "Against the second dataset")
    gb = grid_of(other)
    common = common_grid(grid, gb) if gb is not None else None
    if common is None:
        r.p("The second dataset is not a grid over the same axes ("
            + (", ".join(a.column for a in gb.axes) if gb is not None else "not a grid") + "): no side-by-side maps.")
        return
    r.p(f"A = this dataset ({html.escape(ds.name)}), B = {html.escape(other.name)}, on the "
        f"{int(np.prod(common.shape))} grid points both hold.")
    for name, fig, cap in difference_figures(common, runs, other.runs, ds.name, other.name):
        r.figure(fig, name, cap)
    ct = difference_table(common, runs, other.runs)
    cross = pd.crosstab(ct["status A"], ct["status B"]).rename_axis(index="A \\ B", columns=None)
    r.table(cross, "envelope_compare_status_counts")
    both = ct["B - A (kg)"].dropna()
    if len(both):
        r.p(f"Where both reach orbit ({len(both)} points), B - A margin: min {both.min():.1f} kg, median "
            f"{both.median():.1f} kg, max {both.max():.1f} kg. Every point: <code>tables/envelope_compare.csv</code>.")
    ct.to_csv(r.out / "tables" / "envelope_compare.csv", index=False)  # every point: a file, not a page
    ct.to_parquet(r.out / "tables" / "envelope_compare.parquet", index=False)
    r.files += ["tables/envelope_compare.csv", "tables/envelope_compare.parquet"]
