"""The error budget's table: each group of dispersions alone beside the campaign all together.

A budget family (``mc budget``, :mod:`mc.studies.budget`) is the campaign all together in
``DIR`` and each group of its dispersions alone in ``DIR/budget/GROUP``, described by
``DIR/budget/family.json``.

**The table** (:func:`budget_table`), per output and member, over the
successful runs: the 99.865th percentile of ``|x - x_nominal|`` (``x_nominal``:
the undispersed flight, the manifest's ``nominal``) and 3 sigma (three sample
standard deviations), the mean deviation, the runs and failures; then the
root-sum-square of the groups' values and the all-together values beside
them.  The RSS is the all-together figure only if the groups' effects add
linearly and independently: a ratio far from 1 says they interact (or that
the members lost different runs to failures).  With fewer than ~1000 runs the
99.865th percentile is interpolated among the few largest deviations: read it
with the 3 sigma beside it.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from .. import dataset as ds

SUBDIR = "budget"
FAMILY = "family.json"
TABLE = "table"
PERCENTILE = 99.865


def _stats(x, x0):
    x = x[np.isfinite(x)]
    n = len(x)
    if n == 0 or x0 is None or not math.isfinite(x0):
        return math.nan, (3.0 * float(np.std(x, ddof=1)) if n > 1 else math.nan), math.nan
    d = x - x0
    p = float(np.percentile(np.abs(d), PERCENTILE))
    s3 = 3.0 * float(np.std(x, ddof=1)) if n > 1 else math.nan
    return p, s3, float(np.mean(d))


def budget_table(out):
    """The budget table of a complete family in ``out`` (a long pandas DataFrame, SI units).

    Columns: ``output``, ``unit``, ``row`` (``group``, ``rss`` or ``all``), ``name``
    (the group; ``RSS of groups``; ``all together``), ``dispersions``, ``runs``,
    ``ok``, ``p99865_abs_dev`` (99.865th percentile of ``|x - nominal|``),
    ``three_sigma``, ``mean_dev``; the RSS rows hold the root-sum-square of the
    group rows, and ``ratio_to_rss`` (all together / RSS) on the ``all`` rows.
    """
    import pandas as pd

    from .stats import load

    out = Path(out)
    fam = json.loads((out / SUBDIR / FAMILY).read_text())
    outputs = fam["outputs"]
    data = {m["name"]: load(out / m["dir"]) for m in fam["members"]}
    nominal = data["all"].nominal
    rows = []
    for o in outputs:
        unit = data["all"].unit(o)
        x0 = nominal.get(o)
        grp = []
        for m in fam["members"]:
            dset = data[m["name"]]
            ok = dset.ok
            p, s3, mu = _stats(ok[o].to_numpy(dtype=float) if o in ok else np.array([]), x0)
            row = {"output": o, "unit": unit, "row": "all" if m["group"] is None else "group",
                   "name": "all together" if m["group"] is None else m["name"],
                   "dispersions": ", ".join(m["dispersions"] + [f"INS {k}" for k in m.get("ins_draws", [])]),
                   "runs": len(dset.runs), "ok": len(ok), "p99865_abs_dev": p, "three_sigma": s3, "mean_dev": mu}
            (grp.append(row) if m["group"] is not None else None)
            rows.append(row)
        rss = {"output": o, "unit": unit, "row": "rss", "name": "RSS of groups", "dispersions": "",
               "runs": math.nan, "ok": math.nan,
               "p99865_abs_dev": float(np.sqrt(sum(r["p99865_abs_dev"] ** 2 for r in grp))),
               "three_sigma": float(np.sqrt(sum(r["three_sigma"] ** 2 for r in grp))), "mean_dev": math.nan}
        rows.append(rss)
    df = pd.DataFrame(rows)
    df["ratio_to_rss"] = math.nan
    for o in outputs:
        a = (df["output"] == o) & (df["row"] == "all")
        r = df[(df["output"] == o) & (df["row"] == "rss")].iloc[0]
        df.loc[a, "ratio_to_rss"] = df.loc[a, "three_sigma"] / r["three_sigma"] if r["three_sigma"] > 0 else math.nan
    order = {"group": 0, "rss": 1, "all": 2}
    df["_k"] = df["row"].map(order)
    df["_o"] = df["output"].map({o: i for i, o in enumerate(outputs)})
    df = df.sort_values(["_o", "_k"], kind="stable").drop(columns=["_k", "_o"]).reset_index(drop=True)
    return df


def write_table(df, out):
    """Write the table as ``DIR/budget/table.csv`` and ``.parquet``, the two as one (both written beside
    their place, then renamed with Ctrl-C held: the old pair or the new pair, never one of each)."""
    base = Path(out) / SUBDIR / TABLE
    ds.atomic_write_all([(base.with_suffix(".csv"), lambda p: df.to_csv(p, index=False)),
                         (base.with_suffix(".parquet"), lambda p: df.to_parquet(p, index=False))])


def read_table(dataset):
    """The budget table next to a dataset (the all-together member of a family), or None."""
    p = Path(dataset) / SUBDIR / f"{TABLE}.parquet"
    if not p.is_file():
        return None
    import pandas as pd

    return pd.read_parquet(p)


def format_table(df, outputs=None):
    """A plain-text view of the budget table (3 sigma and p99.865 per group, RSS, all together)."""
    lines = []
    for o in outputs or list(dict.fromkeys(df["output"])):
        t = df[df["output"] == o]
        unit = t["unit"].iloc[0]
        lines.append(f"{o} [{unit}]")
        for _, r in t.iterrows():
            ratio = f"   all/RSS {r['ratio_to_rss']:.2f}" if r["row"] == "all" and np.isfinite(r["ratio_to_rss"]) else ""
            ok = "" if r["row"] == "rss" else f"   ({int(r['ok'])}/{int(r['runs'])} ok)"
            lines.append(f"  {r['name']:<22} 3 sigma {r['three_sigma']:>12.5g}   p99.865 {r['p99865_abs_dev']:>12.5g}"
                         f"{ok}{ratio}")
    return "\n".join(lines)
