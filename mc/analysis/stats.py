"""Statistics of a campaign dataset: summaries, distribution-free bounds, failures, requirements, correlations.

Everything here reads a dataset directory (``manifest.json`` and
``runs/part-*.parquet``) and returns pandas objects, so the same functions
serve the HTML report (:mod:`mc.report`) and notebooks.

How failed runs are treated
---------------------------
A run whose ``status`` is not ``"ok"`` did not reach an insertion: its output
columns hold the state at the failure, which is not an insertion error.

* **Output statistics** (summary, percentiles, tolerance bounds,
  correlations, histograms) use the successful runs only.  They describe the
  insertion *given that the ascent succeeded*.
* **Requirements** count every failed run as a violation.  A claim "the
  requirement holds for 99.73 % of flights with 95 % confidence" is about all
  flights, and a flight that never reached orbit does not meet an insertion
  requirement.  Dropping the failures would silently turn it into a claim
  about the successful flights only.
* The **failure rate** is given with an exact (Clopper-Pearson) binomial
  confidence interval.

Distribution-free (Wilks) bounds
--------------------------------
For ``n`` independent runs of a continuous output with ordered values
``X(1) <= ... <= X(n)``, the number of runs below the ``p``-quantile is
Binomial(n, p), so

* ``X(k)`` is an upper bound of the ``p``-quantile with confidence
  ``P[Binom(n, p) <= k - 1]`` (one-sided upper bound);
* ``X(n + 1 - k)`` is, by symmetry, a lower bound of the ``(1 - p)``-quantile
  with the same confidence;
* ``[X(r), X(n + 1 - r)]`` covers at least a fraction ``p`` of the
  distribution with confidence ``P[Binom(n, p) <= n - 2r]`` (two-sided
  tolerance interval).

No distribution is assumed.  With the sample maximum (``k = n``) the
confidence is ``1 - p^n``: 99.73 % coverage at 95 % confidence needs 1,109
runs one-sided and 1,756 two-sided (``1 - p^n - n (1 - p) p^(n-1)``).
Percentiles and ``mean +/- 3 sigma`` in the summary are point estimates, not
bounds.
"""
from __future__ import annotations

import functools
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import special as _sp

from ..dataset import MANIFEST, check_manifest, load_dataset, manifest_outputs, read_manifest

# scipy.special, not scipy.stats: the same functions (binomial CDF, inverse regularized incomplete beta,
# Student t quantile) without scipy.stats' import, which every report would pay (docs/performance.md).
# scipy.stats is imported only for the two-sample KS test of two datasets.


def _binom_cdf(k, n, p):
    """``P[Binom(n, p) <= k]`` for integer ``k`` (array or scalar), 0 below 0 and 1 from ``n`` on."""
    k = np.asarray(k)
    out = _sp.bdtr(np.clip(k, 0, n), n, p)
    return np.where(k < 0, 0.0, np.where(k >= n, 1.0, out))


def _beta_ppf(q, a, b):
    """Quantile ``q`` of the Beta(a, b) distribution (``scipy.stats.beta.ppf``)."""
    return _sp.betaincinv(a, b, q)

#: status of a successful run
OK = "ok"
#: columns of a dataset that are neither inputs nor outputs
META_COLUMNS = ("run_id", "status", "reason", "status_code", "seed")
#: time of flight and the five klm insertion errors (the thesis's Fig 4.15 / Table 4.11 outputs)
KLM_OUTPUTS = ("time_of_flight", "eps_rl", "eps_rm", "eps_vk", "eps_vl", "eps_vm")
#: percentiles of the summary, in percent
PERCENTILES = (0.135, 2.5, 50.0, 97.5, 99.865)
#: default coverage / confidence of the tolerance bounds
COVERAGE = 0.9973
CONFIDENCE = 0.95


def _output_units():
    """``({output: unit}, {output: description})`` of every per-run output (the manifest's ``outputs``)."""
    outs = manifest_outputs()["outputs"]
    return {o["name"]: o["unit"] for o in outs}, {o["name"]: o["description"] for o in outs}


# ----------------------------------------------------------------------------- reading


@dataclass
class Dataset:
    """A dataset read into memory: the runs table, the manifest and what is derived from them."""

    path: str
    runs: pd.DataFrame
    manifest: dict
    inputs: list = field(default_factory=list)
    outputs: list = field(default_factory=list)
    missing_outputs: list = field(default_factory=list)
    units: dict = field(default_factory=dict)

    @property
    def name(self):
        return self.manifest.get("campaign_name") or Path(self.path).name

    @property
    def ok(self):
        """The successful runs (computed once per runs table: the report asks for them many times)."""
        return self._split()[0]

    @property
    def failed(self):
        return self._split()[1]

    def _split(self):
        key = (id(self.runs), len(self.runs))
        c = self.__dict__.get("_split_cache")
        if c is None or c[0] != key:
            m = (self.runs["status"] == OK).to_numpy()
            c = (key, (self.runs[m], self.runs[~m]))
            self.__dict__["_split_cache"] = c
        return c[1]

    @property
    def nominal(self):
        return self.manifest.get("nominal") or {}

    @property
    def design(self):
        """The sampling method's name when the runs are a design (``grid``, ``sobol-indices``, ``morris``:
        points placed, not independent draws from the dispersions), else ``None``.

        A design's failure fraction, tolerance bounds and requirement verdicts are not probabilities of
        flight: :func:`failure_rate` gives no interval for it, :func:`evaluate_requirement` does not judge
        it (``NOT EVALUATED``) and the report leaves the Wilks bounds out.
        """
        from ..inputs.sampling import METHODS

        m = METHODS.get(self.manifest.get("sampling"))
        return m.name if m is not None and m.design else None

    @property
    def requirements(self):
        return list(self.manifest.get("requirements") or [])

    def unit(self, col):
        return self.units.get(col, "")

    @property
    def distinct_inputs(self):
        """The inputs without the columns that repeat an earlier one exactly (one draw applied to several paths)."""
        return [c for c in self.inputs if c not in self.repeated_inputs]

    @property
    def repeated_inputs(self):
        """``{column: earlier column it repeats}`` for inputs identical in every run to an earlier input.

        Computed once per runs table and input list (the report asks for it many times).
        """
        key = (id(self.runs), len(self.runs), tuple(self.inputs))
        cached = self.__dict__.get("_repeated_cache")
        if cached is not None and cached[0] == key:
            return dict(cached[1])
        out = self._repeated_inputs()
        self.__dict__["_repeated_cache"] = (key, out)
        return dict(out)

    def _repeated_inputs(self):
        out = {}
        if len(self.runs) == 0:
            return out
        for j, c in enumerate(self.inputs):
            for e in self.inputs[:j]:
                if e not in out and self.runs[c].equals(self.runs[e]):
                    out[c] = e
                    break
        return out


def load(path):
    """Read a dataset directory into a :class:`Dataset` (inputs, outputs and units resolved).

    The runs table is :func:`mc.dataset.load_dataset`'s (every finished part, sorted by ``run_id``;
    its errors for a directory that holds no run); ``manifest.json`` may be missing (``{}``: the
    report says so).  A runs table without ``status`` is all ``ok``, and a missing ``reason`` is "".
    """
    path = Path(path)
    df = load_dataset(path)
    manifest = check_manifest(path, read_manifest(path)) if (path / MANIFEST).exists() else {}
    if "status" not in df.columns:
        df["status"] = OK
    df["status"] = df["status"].astype(str)
    if "reason" not in df.columns:
        df["reason"] = ""
    df["reason"] = df["reason"].fillna("").astype(str)
    return from_frame(df, manifest, path=str(path))


def from_frame(df, manifest=None, path="<memory>"):
    """Build a :class:`Dataset` from a runs table and a manifest (e.g. a constructed one)."""
    man = dict(manifest or {})
    df = df.copy()
    if "status" not in df.columns:
        df["status"] = OK
    df["status"] = df["status"].astype(str)
    if "reason" not in df.columns:
        df["reason"] = ""
    units, _ = _output_units()
    units = dict(units)
    declared_out = [o["name"] for o in man.get("outputs") or [] if o.get("name") != "status"]
    for o in man.get("outputs") or []:
        if o.get("unit"):
            units[o["name"]] = o["unit"]
    if not declared_out:
        declared_out = [n for n in units if n != "status"]
    outputs = [c for c in declared_out if c in df.columns]
    missing = [c for c in declared_out if c not in df.columns]
    if man.get("inputs"):
        inputs = [i["column"] for i in man["inputs"] if i.get("column") in df.columns]
        for i in man["inputs"]:
            if i.get("unit"):
                units[i["column"]] = i["unit"]
    else:
        inputs = [c for c in df.columns if c not in META_COLUMNS and c not in declared_out
                  and pd.api.types.is_numeric_dtype(df[c])]
    for c in outputs + inputs:
        df[c] = pd.to_numeric(df[c], errors="coerce").astype("float64")
    return Dataset(str(path), df, man, inputs, outputs, missing, units)


def _ds(data):
    if isinstance(data, Dataset):
        return data
    if isinstance(data, pd.DataFrame):
        return from_frame(data)
    return load(data)


# ----------------------------------------------------------------------------- summary


def _pct_label(p):
    return f"p{p:g}"


def summary(data, outputs=None, percentiles=PERCENTILES):
    """Per-output statistics over the successful runs.

    Columns: ``unit``, ``n`` (successful runs with a finite value), ``mean``,
    ``std`` (sample, ddof = 1), ``min``, the percentiles (``p0.135`` ...,
    linear interpolation, :meth:`pandas.Series.quantile`), ``max``,
    ``mean-3sigma``, ``mean+3sigma`` and ``nominal`` (the undispersed run).
    Non-finite values (e.g. an infinite apogee) are left out and counted in
    ``n_nonfinite``.
    """
    ds = _ds(data)
    outputs = list(outputs) if outputs is not None else ds.outputs
    ok = ds.ok
    rows = []
    for c in outputs:
        r = {"output": c, "unit": ds.unit(c)}
        if c not in ok.columns:
            s = pd.Series([], dtype="float64")
            r["note"] = "output missing from the dataset"
        else:
            s = ok[c].astype("float64")
            r["note"] = ""
        fin = s[np.isfinite(s)]
        r["n"] = int(fin.size)
        r["n_nonfinite"] = int(s.size - fin.size)
        r["mean"] = fin.mean() if fin.size else np.nan
        r["std"] = fin.std(ddof=1) if fin.size > 1 else np.nan
        r["min"] = fin.min() if fin.size else np.nan
        # every percentile in one numpy call (what Series.quantile does one at a time: linear interpolation)
        pv = np.percentile(fin.to_numpy(), list(percentiles)) if fin.size else [np.nan] * len(percentiles)
        for p, v in zip(percentiles, pv):
            r[_pct_label(p)] = float(v)
        r["max"] = fin.max() if fin.size else np.nan
        r["mean-3sigma"] = r["mean"] - 3 * r["std"]
        r["mean+3sigma"] = r["mean"] + 3 * r["std"]
        nom = ds.nominal.get(c)
        r["nominal"] = float(nom) if isinstance(nom, (int, float)) and nom is not None else np.nan
        if not r["note"]:
            if fin.size == 0:
                r["note"] = "no successful run has a finite value"
            elif fin.size == 1:
                r["note"] = "one value: no spread"
            elif fin.min() == fin.max():
                r["note"] = "constant"
        rows.append(r)
    cols = (["unit", "n", "n_nonfinite", "mean", "std", "min"] + [_pct_label(p) for p in percentiles]
            + ["max", "mean-3sigma", "mean+3sigma", "nominal", "note"])
    if not rows:
        return pd.DataFrame(columns=cols, index=pd.Index([], name="output"))
    return pd.DataFrame(rows).set_index("output")[cols]


# ----------------------------------------------------------------------------- order statistics


def upper_bound_confidence(n, k, coverage):
    """Confidence that ``X(k)`` (k-th smallest of ``n``) is above the ``coverage``-quantile: ``P[Binom(n, p) <= k-1]``."""
    return float(_binom_cdf(k - 1, n, coverage))


def two_sided_confidence(n, r, coverage):
    """Confidence that ``[X(r), X(n+1-r)]`` covers at least ``coverage`` of the distribution: ``P[Binom(n, p) <= n-2r]``."""
    if n - 2 * r < 0:
        return 0.0
    return float(_binom_cdf(n - 2 * r, n, coverage))


def wilks_rank(n, coverage=COVERAGE, confidence=CONFIDENCE, sided="upper"):
    """The order statistic that bounds an output, distribution-free.

    Parameters
    ----------
    n : int
        Number of values.
    sided : {"upper", "lower", "two"}
        ``"upper"``: the smallest rank ``k`` (1-based, ascending) with
        ``X(k)`` >= the ``coverage``-quantile at ``confidence``;
        ``"lower"``: the largest ``k`` with ``X(k)`` <= the
        ``(1 - coverage)``-quantile; ``"two"``: the largest ``r`` such that
        ``[X(r), X(n+1-r)]`` covers ``coverage``.

    Returns
    -------
    int or None
        The rank (for ``"two"`` the lower rank ``r``), or ``None`` if ``n``
        runs are too few even with the sample extreme(s).
    """
    return _wilks_rank(int(n), float(coverage), float(confidence), str(sided))


@functools.lru_cache(maxsize=4096)
def _wilks_rank(n, coverage, confidence, sided):
    if n <= 0:
        return None
    if sided in ("upper", "lower"):
        k = np.arange(1, n + 1)
        ok = np.nonzero(_binom_cdf(k - 1, n, coverage) >= confidence)[0]
        if ok.size == 0:
            return None
        ku = int(k[ok[0]])
        return ku if sided == "upper" else n + 1 - ku
    if sided == "two":
        r = np.arange(1, n // 2 + 1)
        if r.size == 0:
            return None
        ok = np.nonzero(_binom_cdf(n - 2 * r, n, coverage) >= confidence)[0]
        return int(r[ok[-1]]) if ok.size else None
    raise ValueError(f"sided must be 'upper', 'lower' or 'two', not {sided!r}")


def runs_needed(coverage=COVERAGE, confidence=CONFIDENCE, sided="one", beyond=0):
    """Number of runs a distribution-free bound needs.

    Parameters
    ----------
    sided : {"one", "two"}
        ``"one"``: a one-sided bound (upper or lower); ``"two"``: a two-sided
        tolerance interval.
    beyond : int
        How many runs may lie beyond the bound (on each side for ``"two"``):
        0 uses the sample extreme(s).  For a requirement, ``beyond`` is the
        number of violations (failed runs included) the campaign must still
        tolerate.

    Returns
    -------
    int
        The smallest ``n`` with ``P[Binom(n, p) <= n - 1 - beyond] >= confidence``
        (one-sided) or ``P[Binom(n, p) <= n - 2 (beyond + 1)] >= confidence``
        (two-sided).  99.73 % / 95 %: 1,109 one-sided, 1,756 two-sided.
    """
    return _runs_needed(float(coverage), float(confidence), str(sided), int(beyond))


@functools.lru_cache(maxsize=4096)
def _runs_needed(coverage, confidence, sided, beyond):
    if not (0 < coverage < 1 and 0 < confidence < 1):
        raise ValueError("coverage and confidence must be in (0, 1)")
    b = int(beyond)
    if sided in ("one", "upper", "lower"):
        def conf(n):
            return _binom_cdf(n - 1 - b, n, coverage)
        lo = b + 1
    elif sided == "two":
        def conf(n):
            return _binom_cdf(n - 2 * (b + 1), n, coverage)
        lo = 2 * (b + 1)
    else:
        raise ValueError(f"sided must be 'one' or 'two', not {sided!r}")
    hi = lo
    while conf(hi) < confidence:
        hi *= 2
    while lo < hi:  # conf(n) increases with n for fixed ``beyond``
        mid = (lo + hi) // 2
        if conf(mid) >= confidence:
            hi = mid
        else:
            lo = mid + 1
    return int(lo)


def max_coverage(n, confidence=CONFIDENCE, sided="one"):
    """The largest coverage the sample extreme(s) of ``n`` runs bound at ``confidence``.

    One-sided: ``(1 - confidence) ** (1 / n)``; two-sided: the ``p`` solving
    ``1 - p^n - n (1 - p) p^(n-1) = confidence``.  NaN if there are too few runs.
    """
    n = int(n)
    if sided in ("one", "upper", "lower"):
        return float((1 - confidence) ** (1.0 / n)) if n >= 1 else np.nan
    if n < 2:
        return np.nan
    # P[Binom(n, p) <= n - 2] = 1 - P[X >= n - 1] = 1 - I_p(n - 1, 2) (regularized incomplete beta),
    # so the p with confidence c solves I_p(n - 1, 2) = 1 - c
    return float(_sp.betaincinv(n - 1, 2, 1 - confidence))


def tolerance_bound(values, coverage=COVERAGE, confidence=CONFIDENCE, sided="upper"):
    """A distribution-free tolerance bound of ``values`` (NaN dropped).

    Returns
    -------
    dict
        ``n``, ``sided``, ``coverage``, ``confidence``, ``rank`` (ascending,
        1-based; for two-sided the lower rank, the upper being ``n + 1 - rank``),
        ``lower``/``upper`` (the order-statistic values, NaN where not
        applicable or not enough runs), ``achieved_confidence`` (exact
        binomial), ``sufficient`` and ``runs_needed`` (with the extreme(s)),
        and ``statement`` in words.
    """
    x = np.sort(np.asarray(values, dtype=float))
    x = x[~np.isnan(x)]
    n = int(x.size)
    need = runs_needed(coverage, confidence, "two" if sided == "two" else "one")
    out = {"n": n, "sided": sided, "coverage": coverage, "confidence": confidence, "rank": None,
           "lower": np.nan, "upper": np.nan, "achieved_confidence": np.nan,
           "sufficient": False, "runs_needed": need}
    rank = wilks_rank(n, coverage, confidence, sided)
    cov, conf = f"{coverage * 100:g} %", f"{confidence * 100:g} %"
    if rank is None:
        out["statement"] = (f"{n} runs are too few for a distribution-free {sided} bound at {cov} coverage / "
                            f"{conf} confidence: {need} runs are needed")
        return out
    out["rank"] = rank
    out["sufficient"] = True
    if sided == "upper":
        out["upper"] = x[rank - 1]
        out["achieved_confidence"] = upper_bound_confidence(n, rank, coverage)
        out["statement"] = (f"X({rank}) of {n} = {x[rank - 1]:.6g} bounds the {cov} quantile from above "
                            f"with {out['achieved_confidence'] * 100:.2f} % confidence")
    elif sided == "lower":
        out["lower"] = x[rank - 1]
        out["achieved_confidence"] = upper_bound_confidence(n, n + 1 - rank, coverage)
        out["statement"] = (f"X({rank}) of {n} = {x[rank - 1]:.6g} bounds the {(1 - coverage) * 100:g} % quantile "
                            f"from below with {out['achieved_confidence'] * 100:.2f} % confidence")
    else:
        out["lower"], out["upper"] = x[rank - 1], x[n - rank]
        out["achieved_confidence"] = two_sided_confidence(n, rank, coverage)
        out["statement"] = (f"[X({rank}), X({n + 1 - rank})] of {n} = [{x[rank - 1]:.6g}, {x[n - rank]:.6g}] "
                            f"covers {cov} with {out['achieved_confidence'] * 100:.2f} % confidence")
    return out


def tolerance_table(data, outputs=None, coverage=COVERAGE, confidence=CONFIDENCE):
    """Two-sided and one-sided Wilks bounds of each output over the successful runs (one row per output)."""
    ds = _ds(data)
    outputs = list(outputs) if outputs is not None else ds.outputs
    ok = ds.ok
    rows = []
    for c in outputs:
        v = ok[c].to_numpy(dtype=float) if c in ok.columns else np.array([])
        v = v[np.isfinite(v)]
        two = tolerance_bound(v, coverage, confidence, "two")
        lo = tolerance_bound(v, coverage, confidence, "lower")
        up = tolerance_bound(v, coverage, confidence, "upper")
        rows.append({
            "output": c, "unit": ds.unit(c), "n": two["n"],
            "two_sided_ranks": f"X({two['rank']}), X({two['n'] + 1 - two['rank']})" if two["sufficient"] else "",
            "two_sided_lower": two["lower"], "two_sided_upper": two["upper"],
            "two_sided_confidence": two["achieved_confidence"], "two_sided_runs_needed": two["runs_needed"],
            "lower_rank": lo["rank"] if lo["sufficient"] else np.nan, "lower_bound": lo["lower"],
            "upper_rank": up["rank"] if up["sufficient"] else np.nan, "upper_bound": up["upper"],
            "one_sided_confidence": up["achieved_confidence"], "one_sided_runs_needed": up["runs_needed"],
            "statement": f"two-sided: {two['statement']}; upper: {up['statement']}",
        })
    cols = ["unit", "n", "two_sided_ranks", "two_sided_lower", "two_sided_upper", "two_sided_confidence",
            "two_sided_runs_needed", "lower_rank", "lower_bound", "upper_rank", "upper_bound",
            "one_sided_confidence", "one_sided_runs_needed", "statement"]
    if not rows:
        return pd.DataFrame(columns=cols, index=pd.Index([], name="output"))
    t = pd.DataFrame(rows).set_index("output")[cols]
    t["lower_rank"] = t["lower_rank"].astype("Int64")
    t["upper_rank"] = t["upper_rank"].astype("Int64")
    return t


def planning_table(coverages=(0.90, 0.95, 0.99, 0.9973, 0.999), confidences=(0.90, 0.95, 0.99)):
    """Runs needed (sample extremes, no run beyond the bound) for each coverage/confidence, one- and two-sided."""
    rows = []
    for p in coverages:
        for g in confidences:
            rows.append({"coverage": p, "confidence": g, "one_sided": runs_needed(p, g, "one"),
                         "two_sided": runs_needed(p, g, "two")})
    return pd.DataFrame(rows)


# ----------------------------------------------------------------------------- failures


def clopper_pearson(k, n, confidence=0.95):
    """Exact two-sided (Clopper-Pearson) interval of a proportion ``k / n``.

    The Beta quantiles at ``(1 - confidence) / 2`` on each side, as
    ``scipy.stats.binomtest(k, n).proportion_ci(method="exact")`` computes them.
    """
    if n <= 0:
        return (np.nan, np.nan)
    # scipy.stats.binomtest(k, n).proportion_ci(method="exact"): Beta quantiles at (1 - confidence) / 2 each side
    k, n = int(k), int(n)
    a = (1 - confidence) / 2
    low = 0.0 if k == 0 else float(_beta_ppf(a, k, n - k + 1))
    high = 1.0 if k == n else float(_beta_ppf(1 - a, k + 1, n - k))
    return (low, high)


def design_note(design):
    """Why a design's runs carry no probability statement (one sentence), for ``Dataset.design``."""
    return (f"the runs are a {design!r} design (points placed over the dispersions' ranges, not independent "
            "draws from their distributions): their failure fraction, bounds and verdicts describe the design's "
            "points, not the probability of a flight; a coverage claim needs sampling = \"random\", \"lhs\" or "
            "\"sobol\"")


def failure_rate(data, confidence=0.95):
    """Failed runs over all runs, with a Clopper-Pearson interval (a Series).

    For a design (``Dataset.design``: grid, Saltelli, Morris points) the fraction of failed design points,
    with no interval (``ci_low``, ``ci_high`` NaN): the points are not independent draws.
    """
    ds = _ds(data)
    n = int(len(ds.runs))
    k = int((ds.runs["status"] != OK).sum())
    if ds.design:
        return pd.Series({"n_runs": n, "n_ok": n - k, "n_failed": k, "rate": k / n if n else np.nan,
                          "ci_low": np.nan, "ci_high": np.nan, "confidence": confidence,
                          "method": f"fraction of the {ds.design} design's points (no interval: {design_note(ds.design)})"})
    lo, hi = clopper_pearson(k, n, confidence)
    return pd.Series({"n_runs": n, "n_ok": n - k, "n_failed": k, "rate": k / n if n else np.nan,
                      "ci_low": lo, "ci_high": hi, "confidence": confidence,
                      "method": "Clopper-Pearson (exact binomial)"})


def failures_by_reason(data, confidence=0.95, examples=5):
    """Runs by status: count, fraction of all runs with its Clopper-Pearson interval, example run ids and reason.

    For a design (``Dataset.design``) the intervals are NaN: the runs are not independent draws.
    """
    ds = _ds(data)
    df = ds.runs
    n = len(df)
    rows = []
    for st, g in df.groupby("status", sort=False):
        lo, hi = (np.nan, np.nan) if ds.design else clopper_pearson(len(g), n, confidence)
        ids = g["run_id"].head(examples).tolist() if "run_id" in g.columns else []
        rows.append({"status": st, "count": len(g), "fraction": len(g) / n, "ci_low": lo, "ci_high": hi,
                     "example_runs": ", ".join(str(int(i)) for i in ids),
                     "example_reason": next((r for r in g["reason"] if r), "")})
    cols = ["count", "fraction", "ci_low", "ci_high", "example_runs", "example_reason"]
    if not rows:
        return pd.DataFrame(columns=cols, index=pd.Index([], name="status"))
    t = pd.DataFrame(rows).set_index("status")[cols]
    okfirst = [OK] if OK in t.index else []
    return t.loc[okfirst + sorted(t.index.difference(okfirst), key=lambda s: -t.loc[s, "count"])]


# ----------------------------------------------------------------------------- requirements


def requirement_text(req, unit=""):
    """A requirement in words, e.g. ``|eps_vk| <= 5 m/s``."""
    o = req.get("output", "?")
    x = f"|{o}|" if req.get("abs") else o
    u = f" {unit}" if unit else ""
    lo, hi = req.get("min"), req.get("max")
    if lo is not None and hi is not None:
        return f"{lo:g} <= {x} <= {hi:g}{u}"
    if hi is not None:
        return f"{x} <= {hi:g}{u}"
    if lo is not None:
        return f"{x} >= {lo:g}{u}"
    return f"{x}: no limit given"


def requirement_margin(req, runs):
    """Per-run violation margin of a requirement (<= 0: satisfied), in the output's units.

    Failed runs (status not ok) and runs with no finite value get ``+inf``:
    they count as violations.
    """
    o = req["output"]
    if o not in runs.columns:
        return pd.Series(np.inf, index=runs.index)
    x = runs[o].astype(float)
    if req.get("abs"):
        x = x.abs()
    m = pd.Series(-np.inf, index=runs.index)
    if req.get("max") is not None:
        m = np.maximum(m, x - float(req["max"]))
    if req.get("min") is not None:
        m = np.maximum(m, float(req["min"]) - x)
    m = m.where(np.isfinite(x), np.inf)
    return m.where(runs["status"] == OK, np.inf)


def evaluate_requirement(req, data, coverage=None, confidence=None):
    """Pass/fail of one requirement (see :func:`_evaluate`); ``passed`` is True only for PASS."""
    r = _evaluate(req, data, coverage, confidence)
    r["passed"] = r["verdict"] == "PASS"
    return r


def _evaluate(req, data, coverage=None, confidence=None):
    """Pass/fail of one requirement, failed runs counted as violations.

    The claim tested is "the requirement holds for at least ``coverage`` of
    all flights, with ``confidence``".  With ``n`` runs of which ``v``
    violate it (failures included), it is shown when
    ``P[Binom(n, coverage) <= n - v - 1] >= confidence`` -- equivalently the
    Wilks bound ``X(n - v)`` of the checked quantity is inside the limit, or
    the one-sided Clopper-Pearson lower bound on the probability of meeting
    the requirement is at least ``coverage``.

    Returns
    -------
    dict
        ``verdict``: ``"PASS"`` (shown met), ``"FAIL"`` (shown violated:
        ``P[Binom(n, coverage) <= n - v] < 1 - confidence``, i.e. the
        one-sided Clopper-Pearson upper bound ``p_upper`` on the probability
        of meeting it is below ``coverage``), ``"NOT DEMONSTRATED"`` (more
        violations than allowed, but not enough to show it violated),
        ``"INSUFFICIENT RUNS"`` (too few runs to show it even with no
        violation, and not shown violated) or ``"NOT EVALUATED"`` (output
        missing, or the runs are a design: ``Dataset.design``); only PASS is a pass (``passed``).  Plus the counts, the
        order statistic used and its value, and the explanation.
    """
    ds = _ds(data)
    runs = ds.runs
    p = float(coverage if coverage is not None else req.get("coverage", COVERAGE))
    g = float(confidence if confidence is not None else req.get("confidence", CONFIDENCE))
    o = req.get("output")
    unit = ds.unit(o) if o else ""
    n = int(len(runs))
    r = {"name": req.get("name") or requirement_text(req), "output": o,
         "requirement": requirement_text(req, unit), "coverage": p, "confidence": g, "n_runs": n}
    okmask = runs["status"] == OK
    r["n_failed"] = int((~okmask).sum())
    if o not in runs.columns or (req.get("min") is None and req.get("max") is None):
        r.update(n_violations=np.nan, n_violations_ok=np.nan, allowed_violations=np.nan, rank=None,
                 bound=np.nan, bound_kind="", achieved_confidence=np.nan, p_lower=np.nan, p_upper=np.nan,
                 runs_needed=runs_needed(p, g, "one"), verdict="NOT EVALUATED",
                 explanation=(f"output {o!r} is not in the dataset" if o not in runs.columns
                              else "the requirement gives neither min nor max"))
        return r
    margin = requirement_margin(req, runs)
    viol = margin > 0
    v = int(viol.sum())
    r["n_violations"] = v
    r["n_violations_ok"] = int((viol & okmask).sum())
    r["runs_needed"] = runs_needed(p, g, "one")
    if ds.design:
        r.update(allowed_violations=np.nan, rank=None, bound=np.nan, bound_kind="", achieved_confidence=np.nan,
                 p_lower=np.nan, p_upper=np.nan, verdict="NOT EVALUATED",
                 explanation=f"{v} of {n} design points violate it (failed runs counted); not judged: "
                             + design_note(ds.design))
        return r
    ku = wilks_rank(n, p, g, "upper")
    allowed = (n - ku) if ku is not None else None
    r["allowed_violations"] = allowed if allowed is not None else pd.NA  # no rank: no count is allowed
    s = n - v
    r["p_lower"] = float(_beta_ppf(1 - g, s, v + 1)) if s > 0 else 0.0
    # the order statistic of the checked quantity that is compared with the limit
    if o in runs.columns:
        x = runs[o].astype(float)
        if req.get("abs"):
            x = x.abs()
        two_limits = req.get("min") is not None and req.get("max") is not None
        if two_limits:
            q, kind = margin.to_numpy(), "violation margin (<= 0 meets)"
        elif req.get("max") is not None:
            q, kind = x.where(okmask & np.isfinite(x), np.inf).to_numpy(), "upper bound"
        else:
            q, kind = (-x).where(okmask & np.isfinite(x), np.inf).to_numpy(), "lower bound"
        qs = np.sort(q)
    # shown violated: the one-sided Clopper-Pearson upper bound on P(meet) is below the coverage
    r["p_upper"] = float(_beta_ppf(g, s + 1, v)) if v > 0 else 1.0
    shown_violated = v > 0 and float(_binom_cdf(s, n, p)) < 1 - g
    counted = f"{v} of {n} runs violate it ({r['n_failed']} failed runs counted, {r['n_violations_ok']} successful runs outside the limit)"
    cp = (f"P(meet) in [{r['p_lower'] * 100:.3f} %, {r['p_upper'] * 100:.3f} %] "
          f"(one-sided Clopper-Pearson bounds at {g * 100:g} % each)")
    if ku is None:
        r.update(rank=None, bound=np.nan, bound_kind=kind, achieved_confidence=np.nan)
        if shown_violated:
            r["verdict"] = "FAIL"
            r["explanation"] = f"{counted}: shown violated, {cp}; (showing it would need >= {r['runs_needed']} runs)"
        else:
            r["verdict"] = "INSUFFICIENT RUNS"
            r["explanation"] = (f"{n} runs cannot show {p * 100:g} % with {g * 100:g} % confidence even with no "
                                f"violation: {r['runs_needed']} runs are needed; {counted}")
        return r
    b = qs[ku - 1]
    if kind == "lower bound":
        b = -b
        rank_txt = f"X({n + 1 - ku})"
    else:
        rank_txt = f"X({ku})"
    r.update(rank=rank_txt, bound=float(b), bound_kind=kind,
             achieved_confidence=upper_bound_confidence(n, ku, p))
    osx = f"{rank_txt} = {b:.6g} ({kind}, failed runs placed beyond the limit)"
    if v <= allowed:
        r["verdict"] = "PASS"
        r["explanation"] = f"{counted}, at most {allowed} allowed; {osx}; {cp}"
    elif shown_violated:
        r["verdict"] = "FAIL"
        r["explanation"] = f"{counted}, at most {allowed} allowed; {osx}; shown violated: {cp}"
    else:
        r["verdict"] = "NOT DEMONSTRATED"
        r["explanation"] = (f"{counted}, at most {allowed} allowed; {osx}; neither shown met nor shown "
                            f"violated: {cp}")
    return r


def evaluate_requirements(data, requirements=None, coverage=None, confidence=None):
    """Every requirement of the manifest (or the ones given), one row each (a DataFrame)."""
    ds = _ds(data)
    reqs = ds.requirements if requirements is None else list(requirements)
    rows = [evaluate_requirement(q, ds, coverage, confidence) for q in reqs]
    cols = ["name", "output", "requirement", "coverage", "confidence", "n_runs", "n_failed", "n_violations",
            "n_violations_ok", "allowed_violations", "rank", "bound", "bound_kind", "achieved_confidence",
            "p_lower", "p_upper", "runs_needed", "verdict", "passed", "explanation"]
    if not rows:
        return pd.DataFrame(columns=cols)
    t = pd.DataFrame(rows)[cols]
    for c in ("n_violations", "n_violations_ok", "allowed_violations"):  # counts; <NA> where none exists
        t[c] = pd.array([None if (v is None or v is pd.NA or (isinstance(v, float) and np.isnan(v))) else int(v)
                         for v in t[c]], dtype="Int64")
    return t


# ----------------------------------------------------------------------------- correlations


def correlation_matrix(data, rows=None, cols=None, method="pearson", min_periods=3):
    """Correlation of ``rows`` x ``cols`` over the successful runs (pandas ``DataFrame.corr``).

    Defaults: rows = the dispersed inputs, cols = time of flight and the klm
    errors present.  A constant column or fewer than ``min_periods``
    successful runs gives NaN.
    """
    ds = _ds(data)
    rows = list(rows) if rows is not None else list(ds.distinct_inputs)
    cols = list(cols) if cols is not None else [c for c in KLM_OUTPUTS if c in ds.outputs]
    ok = ds.ok
    names = list(dict.fromkeys(rows + cols))
    present = [c for c in names if c in ok.columns]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        frame = ok[present].astype(float).replace([np.inf, -np.inf], np.nan)
        c = frame.corr(method=method, min_periods=min_periods)
    c = c.reindex(index=rows, columns=cols)
    c.index.name, c.columns.name = "input" if set(rows) <= set(ds.inputs) else "", "output"
    return c


def output_correlation(data, outputs=None, method="pearson"):
    """Output x output correlation over the successful runs."""
    ds = _ds(data)
    outs = list(outputs) if outputs is not None else [c for c in KLM_OUTPUTS if c in ds.outputs]
    m = correlation_matrix(ds, outs, outs, method)
    m.index.name = "output"
    return m


def r_critical(n, alpha=0.05):
    """|Pearson r| below which a correlation of ``n`` pairs is not distinguishable from zero (two-sided t test)."""
    if n is None or n < 4:
        return np.nan
    t = _sp.stdtrit(n - 2, 1 - alpha / 2)  # Student t quantile (scipy.stats.t.ppf)
    return float(t / math.sqrt(n - 2 + t * t))


def strongest_pairs(data, k=6, method="spearman", rows=None, cols=None):
    """The ``k`` input-output pairs with the largest |correlation| (a DataFrame: input, output, r)."""
    m = correlation_matrix(data, rows, cols, method)
    s = m.stack().dropna() if m.size else pd.Series(dtype=float)
    if s.empty:
        return pd.DataFrame(columns=["input", "output", "r"])
    s = s.reindex(s.abs().sort_values(ascending=False).index)[:k]
    return pd.DataFrame({"input": [a for a, _ in s.index], "output": [b for _, b in s.index], "r": s.values})


def thesis_correlation_comparison(data, method="pearson"):
    """This campaign's Table 4.11-style matrix beside the thesis's (long format, one row per cell).

    Columns: ``input`` (thesis label), ``column`` (this dataset's input),
    ``output``, ``thesis``, ``this``, ``difference``.  Thesis rows with no
    matching dispersed input are kept with NaN.
    """
    from .thesis_reference import match_inputs, table_4_11

    ds = _ds(data)
    ref = table_4_11(project_names=True)
    matched, _ = match_inputs(ds.distinct_inputs)
    outs = [c for c in ref.columns]
    cols_here = [c for c in outs if c in ds.outputs]
    mine = correlation_matrix(ds, list(matched.values()), cols_here, method) if matched else pd.DataFrame()
    rows = []
    for label in ref.index:
        col = matched.get(label)
        for o in outs:
            val = (mine.loc[col, o] if col is not None and o in mine.columns and col in mine.index else np.nan)
            rows.append({"input": label, "column": col or "", "output": o, "thesis": ref.loc[label, o],
                         "this": val, "difference": val - ref.loc[label, o]})
    return pd.DataFrame(rows)


def thesis_matrix_side_by_side(data, method="pearson", long=None):
    """Wide table: for each thesis input row, 'this / thesis' per output (strings, two decimals).

    ``long``: the :func:`thesis_correlation_comparison` already computed (it is not recomputed).
    """
    long = thesis_correlation_comparison(data, method) if long is None else long.copy()
    def fmt(r):
        a = "n/a" if pd.isna(r["this"]) else f"{r['this']:+.2f}"
        return f"{a} / {r['thesis']:+.2f}"
    long["cell"] = long.apply(fmt, axis=1)
    w = long.pivot(index="input", columns="output", values="cell")
    from .thesis_reference import table_4_11
    ref = table_4_11(True)
    return w.reindex(index=ref.index, columns=ref.columns)


def thesis_ranges_comparison(data):
    """This campaign's observed ranges (successful runs) beside the thesis's Fig 4.15 ranges."""
    from .thesis_reference import ranges_table

    ds = _ds(data)
    ref = ranges_table()
    sm = summary(ds, list(ref.index))
    t = ref.join(sm[["n", "min", "p0.135", "p50", "p99.865", "max"]])
    t["within_thesis_range"] = (t["min"] >= t["thesis_low"]) & (t["max"] <= t["thesis_high"])
    t["fraction_in_thesis_range"] = [
        float(((ds.ok[o] >= lo) & (ds.ok[o] <= hi)).mean()) if o in ds.ok.columns and len(ds.ok) else np.nan
        for o, lo, hi in zip(t.index, t["thesis_low"], t["thesis_high"])
    ]
    return t


# ----------------------------------------------------------------------------- outliers


def worst_runs(data, outputs=None, k=3):
    """The ``k`` successful runs with the largest |value| of each output, with their inputs (long DataFrame)."""
    ds = _ds(data)
    outputs = list(outputs) if outputs is not None else [c for c in KLM_OUTPUTS if c in ds.outputs and c != "time_of_flight"]
    ok = ds.ok
    parts = []
    for o in outputs:
        if o not in ok.columns or ok.empty:
            continue
        idx = ok[o].abs().sort_values(ascending=False).index[:k]
        ins = ds.distinct_inputs
        t = ok.loc[idx, ["run_id", o] + ins].copy() if "run_id" in ok.columns else ok.loc[idx, [o] + ins].copy()
        t.insert(0, "by", o)
        t = t.rename(columns={o: "value"})
        parts.append(t)
    if not parts:
        return pd.DataFrame(columns=["by", "run_id", "value"] + ds.distinct_inputs)
    return pd.concat(parts, ignore_index=True)


# ----------------------------------------------------------------------------- two datasets


def compare_datasets(a, b, outputs=None, rtol=1e-9):
    """Compare two datasets (e.g. two guidance laws flown on the same sampled inputs).

    Returns
    -------
    dict of DataFrames
        ``side_by_side``: mean/std/percentiles of each output for A and B
        (successful runs); ``ks``: two-sample Kolmogorov-Smirnov test
        (:func:`scipy.stats.ks_2samp`) per output; ``status``: cross-table
        of run status (A rows, B columns) over the shared run ids;
        ``paired``: statistics of B - A over runs that share a run id,
        have the same sampled inputs, and succeeded in both (empty if the
        inputs differ); ``pairing``: one row saying how many runs were
        paired and why others were not.
    """
    A, B = _ds(a), _ds(b)
    if outputs is None:
        outputs = [c for c in KLM_OUTPUTS if c in A.outputs and c in B.outputs]
    outputs = list(outputs)
    sa, sb = summary(A, outputs), summary(B, outputs)
    keep = ["n", "mean", "std", "min", "p0.135", "p50", "p99.865", "max"]
    side = pd.concat({A.name if A.name != B.name else "A": sa[keep], (B.name if A.name != B.name else "B"): sb[keep]},
                     axis=1)
    ks = []
    for o in outputs:
        xa = A.ok[o].dropna().to_numpy(float) if o in A.ok else np.array([])
        xb = B.ok[o].dropna().to_numpy(float) if o in B.ok else np.array([])
        if xa.size and xb.size:
            from scipy.stats import ks_2samp  # only a comparison pays scipy.stats' import

            res = ks_2samp(xa, xb)
            ks.append({"output": o, "n_a": xa.size, "n_b": xb.size, "ks_statistic": float(res.statistic),
                       "p_value": float(res.pvalue)})
        else:
            ks.append({"output": o, "n_a": xa.size, "n_b": xb.size, "ks_statistic": np.nan, "p_value": np.nan})
    ks = pd.DataFrame(ks).set_index("output") if ks else pd.DataFrame()
    # pairing on run id with identical truth inputs
    ra, rb = A.runs.set_index("run_id"), B.runs.set_index("run_id")
    shared = ra.index.intersection(rb.index)
    common_inputs = [c for c in A.inputs if c in B.inputs]
    same = pd.Series(True, index=shared)
    for c in common_inputs:
        xa, xb = ra.loc[shared, c].to_numpy(float), rb.loc[shared, c].to_numpy(float)
        same &= np.isclose(xa, xb, rtol=rtol, atol=0.0, equal_nan=True)
    both_ok = (ra.loc[shared, "status"] == OK) & (rb.loc[shared, "status"] == OK)
    paired_ids = shared[(same & both_ok).to_numpy()]
    pairing = pd.DataFrame([{"shared_run_ids": len(shared), "common_inputs": len(common_inputs),
                             "same_inputs": int(same.sum()), "ok_in_both": int((same & both_ok).sum()),
                             "paired": len(paired_ids),
                             "note": ("" if len(common_inputs) else "no input column in common: pairs by run id only")}])
    status = pd.crosstab(ra.loc[shared, "status"].rename("A"), rb.loc[shared, "status"].rename("B"))
    prow = []
    for o in outputs:
        if len(paired_ids) == 0 or o not in ra.columns or o not in rb.columns:
            continue
        d = rb.loc[paired_ids, o].astype(float) - ra.loc[paired_ids, o].astype(float)
        absa, absb = ra.loc[paired_ids, o].abs(), rb.loc[paired_ids, o].abs()
        prow.append({"output": o, "n_pairs": int(d.size), "mean_diff": d.mean(), "std_diff": d.std(ddof=1),
                     "min_diff": d.min(), "p50_diff": d.median(), "max_diff": d.max(),
                     "fraction_B_smaller_abs": float((absb < absa).mean())})
    paired = pd.DataFrame(prow).set_index("output") if prow else pd.DataFrame()
    return {"side_by_side": side, "ks": ks, "status": status, "paired": paired, "pairing": pairing,
            "paired_ids": paired_ids, "names": (A.name, B.name)}


#: spreads of two datasets' output differing by more than this factor are not drawn on one linear scale
SPREAD_RATIO = 10.0


def _spread(x):
    """Width of the central 95 % of ``x`` (its 2.5 % to 97.5 % sample percentiles); NaN if empty."""
    return float(np.subtract(*np.percentile(x, [97.5, 2.5]))) if x.size else np.nan


def compare_spreads(a, b, outputs=None, ratio=SPREAD_RATIO):
    """How to set each output of two datasets side by side so that both distributions can be read.

    The spread of an output is the width of the central 95 % of its successful runs (2.5 % to
    97.5 % sample percentiles: robust to the few extreme runs that would set a standard
    deviation).  Within ``ratio`` of each other, one linear scale shows both (``overlay``).
    Beyond it, the narrower distribution would be a single bar on the wider one's scale, so:

    * ``ecdf``: the empirical distribution functions of ``|value|`` on one logarithmic axis, when
      the |values| of the two datasets together span at least a decade (errors about zero);
    * ``separate``: one panel each, on its own linear scale, when they do not (an offset
      quantity such as a time of flight, whose |values| a logarithmic axis would not spread).

    Parameters
    ----------
    a, b : datasets (paths, :class:`Dataset` or runs tables)
    outputs : list of str, optional
        Default: the klm outputs present in both.
    ratio : float
        The factor between the spreads beyond which one linear scale is not used.

    Returns
    -------
    pandas.DataFrame
        Indexed by output: ``n_a``, ``n_b`` (successful runs with a finite value), ``spread_a``,
        ``spread_b`` (the output's unit), ``ratio`` (larger over smaller spread; inf if one is 0),
        ``abs_p50_a``, ``abs_p99865_a``, ``abs_p50_b``, ``abs_p99865_b`` (sample percentiles of
        ``|value|``), ``decades`` (log10 of the largest 97.5 % over the smallest positive 2.5 %
        percentile of ``|value|``, pooled) and ``mode`` (``overlay``, ``ecdf``, ``separate``, or
        ``empty`` when a dataset has no value).
    """
    A, B = _ds(a), _ds(b)
    if outputs is None:
        outputs = [c for c in KLM_OUTPUTS if c in A.outputs and c in B.outputs]
    rows = []
    for o in outputs:
        xa = A.ok[o].to_numpy(float) if o in A.ok else np.zeros(0)
        xb = B.ok[o].to_numpy(float) if o in B.ok else np.zeros(0)
        xa, xb = xa[np.isfinite(xa)], xb[np.isfinite(xb)]
        sa, sb = _spread(xa), _spread(xb)
        row = {"output": o, "n_a": int(xa.size), "n_b": int(xb.size), "spread_a": sa, "spread_b": sb}
        for k, x in (("a", xa), ("b", xb)):
            ax_ = np.abs(x)
            row[f"abs_p50_{k}"] = float(np.percentile(ax_, 50)) if x.size else np.nan
            row[f"abs_p99865_{k}"] = float(np.percentile(ax_, 99.865)) if x.size else np.nan
        if not xa.size or not xb.size:
            row.update(ratio=np.nan, decades=np.nan, mode="empty")
            rows.append(row)
            continue
        lo, hi = min(sa, sb), max(sa, sb)
        r = hi / lo if lo > 0 else (np.inf if hi > 0 else 1.0)
        lows = [float(np.percentile(np.abs(x), 2.5)) for x in (xa, xb)]
        highs = [float(np.percentile(np.abs(x), 97.5)) for x in (xa, xb)]
        pos = [v for v in lows if v > 0] or [float(np.min(np.abs(np.r_[xa, xb])[np.abs(np.r_[xa, xb]) > 0]))
                                             if np.any(np.r_[xa, xb] != 0) else np.nan]
        dec = math.log10(max(highs) / min(pos)) if np.isfinite(min(pos)) and max(highs) > 0 else np.nan
        mode = "overlay" if r <= ratio else ("ecdf" if np.isfinite(dec) and dec >= 1.0 else "separate")
        row.update(ratio=r, decades=dec, mode=mode)
        rows.append(row)
    cols = ["n_a", "n_b", "spread_a", "spread_b", "ratio", "abs_p50_a", "abs_p99865_a", "abs_p50_b", "abs_p99865_b",
            "decades", "mode"]
    return pd.DataFrame(rows, columns=["output"] + cols).set_index("output")


# ----------------------------------------------------------------------------- sensitivity


#: outputs of :func:`sensitivity` by default: time of flight, the klm errors, orbit and vehicle figures
SENSITIVITY_OUTPUTS = KLM_OUTPUTS + ("perigee_alt", "apogee_alt", "inc_target", "propellant_used", "final_mass",
                                     "max_q", "max_accel")


def sensitivity(data, outputs=None, conf_level=0.95, num_resamples=1000, failure=True):
    """Sobol' indices (S1, ST with bootstrap intervals; S2 when designed) or Morris mu*, sigma of a
    sensitivity campaign's outputs and of its failure indicator.

    The dataset must come from a campaign with ``sampling = "sobol-indices"`` or
    ``"morris"``; failed runs are handled as :mod:`mc.analysis.sensitivity` documents
    (the failure indicator over the whole design, continuous outputs over the
    complete blocks, with the counts stated).  Returns a
    :class:`mc.analysis.sensitivity.SensitivityResult`.
    """
    from .sensitivity import analyze

    ds = _ds(data)
    if outputs is None:
        outputs = [c for c in SENSITIVITY_OUTPUTS if c in ds.runs.columns]
    return analyze(ds, outputs=outputs, conf_level=conf_level, num_resamples=num_resamples, failure=failure)
