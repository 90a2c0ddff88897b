"""The report's "Insertion dispersion" section: pairs of insertion outputs with their 3-sigma ellipse.

Perigee against apogee altitude and the element-error or klm pairs the requirements name
(:func:`mc.analysis.insertion.pairs`), the successful runs with the sample 3-sigma ellipse and
the requirement limits (:func:`mc.report.plots.insertion_dispersion`), and the ellipses' numbers
as a table (``tables/insertion_ellipses``).
"""
from __future__ import annotations

from functools import partial

import numpy as np
import pandas as pd

from ...analysis import insertion
from .. import plots
from .. import tables as T


def applies(r, ds):
    """When at least 3 successful runs have a pair of insertion outputs to draw."""
    return len(ds.ok) >= 3 and bool(insertion.pairs(insertion.drawable(ds.ok, ds.outputs), ds.requirements))


def _ellipses(ds, pairs, k):
    rows = []
    for cx, cy in pairs:
        e = insertion.ellipse(ds.ok[cx].to_numpy(float), ds.ok[cy].to_numpy(float), k)
        if e is None:
            rows.append({"x": cx, "y": cy, "runs": int(np.count_nonzero(np.isfinite(ds.ok[cx]) & np.isfinite(ds.ok[cy])))})
            continue
        sx, sy = np.sqrt(np.diag(e["cov"]))
        rows.append({"x": cx, "y": cy, "unit_x": ds.unit(cx), "unit_y": ds.unit(cy), "runs": e["n"],
                     "mean_x": e["mean"][0], "mean_y": e["mean"][1], "std_x": sx, "std_y": sy,
                     "correlation": e["cov"][0, 1] / (sx * sy), "semi_axis_major": e["semi_axes"][1],
                     "semi_axis_minor": e["semi_axes"][0], "outside": e["outside"],
                     "share_outside": e["outside"] / e["n"]})
    return pd.DataFrame(rows)


def _show(df, ds, k):
    g = "sample mean"
    s = "sample standard deviation"
    cols = [T.Col("pair (y against x)", align="l"), T.Col("runs", T.integer), T.Col("x", group=g), T.Col("y", group=g),
            T.Col("x", group=s), T.Col("y", group=s), T.Col("correlation", T.signed),
            T.Col(f"runs outside the {k:g}\u03c3 ellipse", T.integer), T.Col("share outside", T.percent)]
    t = T.Table(cols)
    for _, q in df.iterrows():
        name = f"{q['y']} against {q['x']}"
        if "mean_x" not in q or T.is_missing(q.get("mean_x")):
            miss = T.Missing(f"{name}: fewer than 3 runs or a singular covariance: no ellipse")
            t.add(name, q["runs"], miss, miss, miss, miss, miss, miss, miss)
            continue
        t.add(name, q["runs"], T.quantity(q["mean_x"], q["unit_x"]), T.quantity(q["mean_y"], q["unit_y"]),
              T.quantity(q["std_x"], q["unit_x"]), T.quantity(q["std_y"], q["unit_y"]), q["correlation"],
              q["outside"], q["share_outside"])
    return t


def build(r, ds):
    k = insertion.SIGMA
    pairs = insertion.pairs(insertion.drawable(ds.ok, ds.outputs), ds.requirements)
    r.figure(partial(plots.insertion_dispersion, ds, pairs, k), "insertion_dispersion", weight=5,
             caption=f"The {len(ds.ok):,} successful runs (failed runs are not insertions). Black: the sample "
                     f"{k:g}\u03c3 ellipse, (p - m)\u1d40 C\u207b\u00b9 (p - m) = {k:g}\u00b2 with the sample mean m (+) "
                     f"and covariance C: a description of the sample, not a tolerance bound; a bivariate Gaussian "
                     f"has {insertion.gaussian_share(k) * 100:.2f} % inside it, so the share outside says how far "
                     "from Gaussian the runs are. Green x: the nominal (undispersed) run. Red: the requirement "
                     "limits on either output (a limit far beyond the runs is named in the panel's note instead of "
                     "shrinking them to a point).")
    df = _ellipses(ds, pairs, k)
    r.table(df, "insertion_ellipses", show=_show(df, ds, k))
