"""Envelope maths of a grid campaign: where it reaches orbit, where that stops, and with what margin.

A grid campaign (``sampling = "grid"``, :mod:`mc.inputs.campaign`) flies every
combination of a few parameters' levels.  Its dispersions with more than one
level are the *axes* (:class:`Grid`, :func:`grid_of`; a single-level dimension
is a constant); every run is a grid point (:func:`cell_index`, :func:`gridded`,
:func:`status_grid`).  Cells are centred on their levels, their edges half way to
the neighbouring levels (:func:`cell_edges`).

* :func:`reached`: where a grid point reached orbit, was flown and did not, or is missing;
* :func:`boundary_segments` (2-D) and :func:`boundary_points` (1-D): the **boundary**
  where orbit stops being reached -- the cell edges between a grid point that
  reached orbit and a neighbour (along an axis) that did not;
* :func:`margin_limit`: the level where the propellant margin (output
  ``propellant_margin``) reaches zero along one axis, between grid levels;
* :func:`reach_table`: along the y axis (or the single axis), for every other
  combination of levels, the lowest and highest level that reached orbit and the
  margin there -- "where the law stops", at the grid's resolution;
  :func:`reach_lines` the same along the x axis of a 2-axis grid;
* two datasets over the same axes (a law and the free optimum's reach, ``mc reach``):
  :func:`common_grid` (the levels both hold) and :func:`difference_table` (both
  statuses and margins, and B - A, per grid point).

The maps and figures of these are the report's (:mod:`mc.report.sections.envelope`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

#: the margin outputs (core.params.OUTPUTS) the section maps and tabulates
MARGIN = "propellant_margin"
DV_MARGIN = "dv_margin"
MISSING = "missing"
@dataclass
class Axis:
    name: str  # dispersion name
    column: str  # the dataset column holding its level (its first path)
    levels: np.ndarray
    unit: str
    scale: float = 1.0  # display: value / scale in display_unit
    display_unit: str = ""

    @property
    def label(self):
        u = f" ({self.display_unit})" if self.display_unit and self.display_unit != "-" else ""
        return f"{self.column}{u}"

    def show(self, v):
        return np.asarray(v, dtype=float) / self.scale


@dataclass
class Grid:
    """The axes (dimensions with more than one level) and constants of a grid dataset."""

    axes: list
    constants: dict  # column -> its single level

    @property
    def shape(self):
        return tuple(len(a.levels) for a in self.axes)


def _display(unit, levels):
    big = np.nanmax(np.abs(levels)) if len(levels) else 0.0
    if unit == "m" and big >= 1e4:
        return 1e3, "km"
    if unit == "kg" and big >= 1e5:
        return 1e3, "t"
    return 1.0, unit


def grid_of(ds):
    """The :class:`Grid` of a dataset, or ``None`` if it is not a grid campaign's (manifest ``grid``)."""
    m = ds.manifest or {}
    g = m.get("grid")
    if not isinstance(g, dict) or m.get("sampling", "grid") != "grid":
        return None
    names, levels = g.get("dispersions") or [], g.get("levels") or []
    if len(names) != len(levels):
        return None
    col = {}
    units = {}
    for i in m.get("inputs") or []:
        if i.get("dispersion") in names and i.get("dispersion") not in col and i.get("column") in ds.runs.columns:
            col[i["dispersion"]] = i["column"]
            units[i["dispersion"]] = i.get("unit") or ""
    axes, const = [], {}
    for n, lv in zip(names, levels):
        if n not in col:
            return None
        lv = np.asarray(lv, dtype=float)
        if len(lv) == 1:
            const[col[n]] = float(lv[0])
        else:
            s, du = _display(units[n], lv)
            axes.append(Axis(n, col[n], lv, units[n], s, du))
    return Grid(axes, const)


def cell_index(grid, runs):
    """For each run, its level index along every axis (``(n, n_axes)`` int, -1 where a value is no level)."""
    idx = np.full((len(runs), len(grid.axes)), -1, dtype=np.int64)
    for j, a in enumerate(grid.axes):
        v = runs[a.column].to_numpy(dtype=float)
        k = np.clip(np.searchsorted(a.levels, v), 0, len(a.levels) - 1)
        hit = a.levels[k] == v
        idx[hit, j] = k[hit]
    return idx


def gridded(grid, runs, column, fill=np.nan):
    """The values of ``column`` on the grid (shape ``grid.shape``; ``fill`` where no run is)."""
    src = runs[column].to_numpy()
    out = np.full(grid.shape, fill, dtype=object if src.dtype == object else float)
    idx = cell_index(grid, runs)
    good = (idx >= 0).all(axis=1)
    out[tuple(idx[good].T)] = src[good]
    return out


def status_grid(grid, runs):
    """The status of every grid point (``"missing"`` where the dataset has no run there)."""
    return gridded(grid, runs.assign(status=runs["status"].astype(str)), "status", fill=MISSING)


def reached(status):
    """``1`` where a grid point reached orbit, ``0`` where it was flown and did not, ``-1`` where it is missing."""
    s = np.asarray(status, dtype=object)
    return np.where(s == MISSING, -1, np.where(s == "ok", 1, 0)).astype(np.int8)


def cell_edges(levels):
    """Edges of the cells centred on ``levels``: half way between neighbours, half a spacing beyond the ends."""
    lv = np.asarray(levels, dtype=float)
    if len(lv) == 1:
        h = 0.5 * max(abs(lv[0]), 1.0) * 0.1
        return np.array([lv[0] - h, lv[0] + h])
    mid = 0.5 * (lv[1:] + lv[:-1])
    return np.concatenate([[lv[0] - (mid[0] - lv[0])], mid, [lv[-1] + (lv[-1] - mid[-1])]])


def boundary_segments(ok, x_levels, y_levels):
    """The boundary where orbit stops being reached on a 2-D grid, as line segments.

    Parameters
    ----------
    ok : array (nx, ny) of int
        :func:`reached` of the status grid: 1 reached orbit, 0 flown and did
        not, -1 missing (no boundary is drawn next to a missing point).
    x_levels, y_levels : arrays (nx,), (ny,)
        The levels of the two axes (cell centres).

    Returns
    -------
    list of ((x0, y0), (x1, y1))
        One segment per pair of neighbouring grid points (along x or along y)
        of which exactly one reached orbit: the shared edge of their cells, at
        :func:`cell_edges`.  Their union is the boundary of the reached region.
    """
    ok = np.asarray(ok)
    xe, ye = cell_edges(x_levels), cell_edges(y_levels)
    seg = []
    nx, ny = ok.shape
    for i in range(nx - 1):  # neighbours along x share the vertical edge x = xe[i + 1]
        for j in range(ny):
            if {int(ok[i, j]), int(ok[i + 1, j])} == {0, 1}:
                seg.append(((xe[i + 1], ye[j]), (xe[i + 1], ye[j + 1])))
    for i in range(nx):  # neighbours along y share the horizontal edge y = ye[j + 1]
        for j in range(ny - 1):
            if {int(ok[i, j]), int(ok[i, j + 1])} == {0, 1}:
                seg.append(((xe[i], ye[j + 1]), (xe[i + 1], ye[j + 1])))
    return seg


def boundary_points(ok, levels):
    """The 1-D boundary: the points half way between neighbouring levels of which exactly one reached orbit."""
    ok = np.asarray(ok)
    e = cell_edges(levels)
    return [float(e[i + 1]) for i in range(len(ok) - 1) if {int(ok[i]), int(ok[i + 1])} == {0, 1}]


def margin_limit(levels, status, margin):
    """Where the propellant margin reaches zero along one axis: the reach limit between grid levels.

    ``k`` is the highest level that reached orbit.  If the next level has a
    finite negative margin (a solution that needs more propellant than loaded
    reports one), the zero is interpolated linearly between the two; otherwise
    it is extrapolated linearly from the margins at levels ``k - 1`` and ``k``
    (both reached) and capped at the next level, since the limit lies below the
    first level not reached.  The last level if it reached orbit (the limit is
    beyond the grid); ``nan`` if no level did or the margins do not fall.

    Parameters
    ----------
    levels : array (n,), increasing
    status : array (n,) of str
    margin : array (n,), kg
    """
    lv = np.asarray(levels, dtype=float)
    ok = np.asarray(status, dtype=object) == "ok"
    m = np.asarray(margin, dtype=float)
    hit = np.flatnonzero(ok)
    if not len(hit):
        return np.nan
    k = int(hit[-1])
    if k == len(lv) - 1:
        return float(lv[k])
    if np.isfinite(m[k + 1]) and m[k + 1] < 0 <= m[k]:
        return float(lv[k] + m[k] * (lv[k + 1] - lv[k]) / (m[k] - m[k + 1]))
    if k >= 1 and ok[k - 1] and np.isfinite(m[k - 1]) and np.isfinite(m[k]) and m[k - 1] > m[k] >= 0:
        return float(min(lv[k + 1], lv[k] + m[k] * (lv[k] - lv[k - 1]) / (m[k - 1] - m[k])))
    return np.nan


def reach_table(grid, runs):
    """Along the y axis (the second axis; the only one in 1-D), the reached levels for every other combination.

    Returns a DataFrame with one row per combination of the other axes' levels:
    the grid points flown, how many reached orbit, the lowest and highest
    level reached (NaN if none), whether the reached levels are contiguous, and
    the level where the margin reaches zero (:func:`margin_limit`: interpolated
    between grid levels), and the propellant margin (kg) and its delta-v (m/s)
    at the highest.
    """
    st = status_grid(grid, runs)
    ok = reached(st)
    marg = gridded(grid, runs, MARGIN) if MARGIN in runs.columns else np.full(grid.shape, np.nan)
    dv = gridded(grid, runs, DV_MARGIN) if DV_MARGIN in runs.columns else np.full(grid.shape, np.nan)
    ya = 1 if len(grid.axes) > 1 else 0
    y = grid.axes[ya]
    others = [j for j in range(len(grid.axes)) if j != ya]
    rows = []
    for combo in np.ndindex(*[len(grid.axes[j].levels) for j in others]):
        sl = [slice(None)] * len(grid.axes)
        for j, k in zip(others, combo):
            sl[j] = k
        o, m_, d_ = ok[tuple(sl)], marg[tuple(sl)], dv[tuple(sl)]
        row = {grid.axes[j].column: grid.axes[j].levels[k] for j, k in zip(others, combo)}
        hit = np.flatnonzero(o == 1)
        row.update({"flown": int((o >= 0).sum()), "reached": int(len(hit)),
                    f"lowest reached {y.column}": y.levels[hit[0]] if len(hit) else np.nan,
                    f"highest reached {y.column}": y.levels[hit[-1]] if len(hit) else np.nan,
                    "contiguous": bool(len(hit) == 0 or hit[-1] - hit[0] + 1 == len(hit)),
                    f"limit by margin {y.column}": margin_limit(y.levels, st[tuple(sl)], m_),
                    f"{MARGIN} at highest (kg)": m_[hit[-1]] if len(hit) else np.nan,
                    f"{DV_MARGIN} at highest (m/s)": d_[hit[-1]] if len(hit) else np.nan})
        rows.append(row)
    return pd.DataFrame(rows)


def reach_lines(ds):
    """Along the x axis of a 2-axis grid dataset: the highest y level reached and the margin-zero limit.

    Returns ``(x levels, highest reached y (nan: none), y where the margin reaches zero)``, x and y in
    the axes' own units (:func:`margin_limit`).
    """
    grid = grid_of(ds)
    xs, ys = grid.axes[0], grid.axes[1]
    st = status_grid(grid, ds.runs)
    m = gridded(grid, ds.runs, MARGIN) if MARGIN in ds.runs.columns else np.full(grid.shape, np.nan)
    high = np.array([ys.levels[np.flatnonzero(st[i] == "ok")[-1]] if (st[i] == "ok").any() else np.nan
                     for i in range(len(xs.levels))])
    lim = np.array([margin_limit(ys.levels, st[i], m[i]) for i in range(len(xs.levels))])
    return xs.levels, high, lim


def common_grid(ga, gb):
    """The grid of the levels both datasets share (same axis columns), or ``None`` if the axes differ."""
    if [a.column for a in ga.axes] != [b.column for b in gb.axes]:
        return None
    axes = []
    for a, b in zip(ga.axes, gb.axes):
        lv = np.intersect1d(a.levels, b.levels)
        if len(lv) < 1:
            return None
        axes.append(Axis(a.name, a.column, lv, a.unit, a.scale, a.display_unit))
    return Grid(axes, {})


def difference_table(grid, a, b):
    """Per grid point: both statuses and margins and B - A."""
    sa, sb = status_grid(grid, a), status_grid(grid, b)
    ma = gridded(grid, a, MARGIN) if MARGIN in a.columns else np.full(grid.shape, np.nan)
    mb = gridded(grid, b, MARGIN) if MARGIN in b.columns else np.full(grid.shape, np.nan)
    rows = []
    for idx in np.ndindex(*grid.shape):
        row = {ax.column: ax.levels[k] for ax, k in zip(grid.axes, idx)}
        row.update({"status A": sa[idx], "status B": sb[idx], "margin A (kg)": ma[idx], "margin B (kg)": mb[idx],
                    "B - A (kg)": (mb[idx] - ma[idx]) if sa[idx] == "ok" and sb[idx] == "ok" else np.nan})
        rows.append(row)
    return pd.DataFrame(rows)
