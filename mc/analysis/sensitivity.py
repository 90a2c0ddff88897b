"""Sensitivity indices with SALib: Sobol' indices (S1, ST, S2) and Morris screening (mu*, sigma).

The designs are drawn by :mod:`mc.inputs.sampling` (``sampling = "sobol-indices"`` or
``"morris"`` in a campaign file; its docstring gives the ``[sensitivity]`` options, the run counts,
how the points map to the dispersions and how the noise seeds are held).  Here their runs are
analysed (:func:`analyze`, :func:`sobol_indices`).

Failed runs (:func:`analyze`)
-----------------------------
Saltelli's estimators (Saltelli et al. 2010, Comput. Phys. Commun. 181:259, as
in SALib's ``analyze.sobol``) combine, for every base sample ``i``, the output
at ``A_i``, ``B_i`` and the cross points ``AB_i^j``: every point of a block is
needed, and a failed run has no insertion value.  So:

* the **failure indicator** (1 for a run whose status is not ``ok``) is
  defined at every point: its indices, over the whole design, say what drives
  the failures;
* a **continuous output** with every run of the design successful (and
  finite) gets its indices over the whole design;
* a continuous output whose design has failed (or non-finite) runs gets its
  indices from the **complete blocks** only (the base samples ``i`` whose
  ``D + 2``, or ``2D + 2``, runs all succeeded), and the result says how many
  runs failed and how many blocks were kept.  When the success region is a
  product of input ranges (e.g. "the mass flow within some interval"), a block
  is complete exactly when ``A_i`` and ``B_i`` both succeed, and the kept
  ``(A_i, B_i)`` pairs are independent draws of the inputs *conditioned on a
  successful ascent*: the indices are then exactly the Sobol' indices of the
  output over the successful flights -- the population the correlations and
  tolerance bounds of :mod:`mc.analysis.stats` describe.  ``cross_failures`` counts the
  blocks whose ``A_i`` and ``B_i`` succeeded but a cross point failed: when it
  is not zero, success depends on a combination of inputs (the success region
  is not a product set), the conditioned inputs are no longer independent, and
  the conditional indices are an approximation (the result says so).
* Morris: the same with trajectories (an elementary effect needs both its
  points): complete trajectories only.

Bootstrap confidence intervals are SALib's (``conf_level``, default 95 %,
``num_resamples`` resamples of the base samples, seeded from the campaign
seed and the output's name: the same dataset gives the same intervals).  The
``*_conf`` columns are the half-widths, as SALib reports them.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..inputs.sampling import salib_problem, saltelli_step, stream_key

#: the sampling methods of this module
METHODS = ("sobol-indices", "morris")
#: name of the failure indicator in the results (1 for a failed run, 0 for a successful one)
FAILED = "failed"
#: fewest complete blocks / trajectories for which indices are computed
MIN_BLOCKS = 8
#: bootstrap resamples of the confidence intervals
NUM_RESAMPLES = 1000
CONF_LEVEL = 0.95


# ---------------------------------------------------------------------------------------- analysis
@dataclass
class SensitivityResult:
    """What :func:`analyze` returns.

    Attributes
    ----------
    method : "sobol-indices" or "morris"
    factors : list of str
        The dispersion names (one factor each), in file order.
    indices : pandas.DataFrame
        One row per (output, input): Sobol' -- ``S1``, ``S1_conf``, ``ST``,
        ``ST_conf``; Morris -- ``mu_star``, ``mu_star_conf``, ``mu``, ``sigma``
        (SALib's elementary effects: output change over the step, divided by
        the step in the unit level grid).  ``*_conf``: half-width of the
        ``conf_level`` bootstrap interval.
    second_order : pandas.DataFrame or None
        ``S2``, ``S2_conf`` per (output, input_1, input_2) when the design has them.
    outputs : pandas.DataFrame
        One row per output: ``unit``, ``n_runs``, ``n_failed`` (runs whose
        status is not ``ok``), ``n_missing`` (runs of the design without a
        value of this output: failed or non-finite), ``blocks`` (base
        samples or trajectories), ``blocks_used``, ``cross_failures``,
        ``treatment`` (what was done about the failed runs), ``mean``, ``std``
        (over the runs used), ``sum_S1`` (Sobol') and ``note``.
    """

    method: str
    factors: list
    indices: object
    outputs: object
    second_order: object = None
    options: dict = field(default_factory=dict)
    conf_level: float = CONF_LEVEL
    num_resamples: int = NUM_RESAMPLES

    def statement(self, output):
        """One sentence: how many runs of the design failed for ``output`` and what was done about it."""
        o = self.outputs.set_index("output").loc[output]
        unit = "base samples" if self.method == "sobol-indices" else "trajectories"
        if output == FAILED:
            s = (f"{output}: {o.n_failed} of {o.n_runs} runs failed; the indicator (1 = failed) is defined at "
                 "every run, so its indices use the whole design")
        elif o.n_missing == 0:
            s = f"{output}: every run of the design has a value; the indices use the whole design"
        else:
            s = (f"{output}: {o.n_missing} of {o.n_runs} runs have no value (failed or non-finite); the indices "
                 f"use the {o.blocks_used} of {o.blocks} {unit} whose runs all succeeded, i.e. they are "
                 "conditional on a successful ascent")
            if o.cross_failures:
                s += (f"; {o.cross_failures} {unit} were lost only to a failed cross point, so success depends "
                      "on a combination of inputs and the conditional indices are approximate")
        return s + (f" ({o.note})" if o.note else "") + "."

    def table(self, output):
        """The indices of one output, indexed by input."""
        t = self.indices[self.indices["output"] == output].drop(columns="output")
        return t.set_index("input")


def is_sensitivity(manifest):
    """The dataset was flown with a sensitivity design (its report gets a Sensitivity section)."""
    return (manifest or {}).get("sampling") in METHODS


def _factors(ds):
    """(names, first column of each) of the design's factors (dispersions)."""
    man = ds.manifest
    names, cols = [], []
    for i in man.get("inputs") or []:
        name = i.get("dispersion") or i["column"]
        if name not in names:
            names.append(name)
            cols.append(i["column"])
    if not names:
        names = cols = list(ds.inputs)
    return names, cols


def _where(ds):
    from pathlib import Path

    return str(Path(ds.path) / "manifest.json")


def _design(ds):
    """Validate the dataset against its design; return (method, opts, names, X, step)."""
    man = ds.manifest
    method = man.get("sampling")
    where = _where(ds)
    if method not in METHODS:
        raise InputError(where, "sampling", f"the dataset was sampled with {method!r}, not a sensitivity design "
                                            f"(sampling = {' or '.join(map(repr, METHODS))} in the campaign file)")
    opts = man.get("sampling_options") or {}
    names, cols = _factors(ds)
    d = len(names)
    runs = ds.runs
    missing = [c for c in cols if c not in runs.columns]
    if missing:
        raise InputError(where, "inputs", f"input columns missing from the runs: {', '.join(missing)}")
    if method == "sobol-indices":
        need = ("base_samples", "second_order")
        step = saltelli_step(d, bool(opts.get("second_order")))
    else:
        need = ("trajectories", "levels")
        step = d + 1
    lack = [k for k in need if k not in opts]
    if lack:
        raise InputError(where, "sampling_options", f"missing {', '.join(lack)} of the {method} design")
    n = (opts["base_samples"] if method == "sobol-indices" else opts["trajectories"]) * step
    ids = runs["run_id"].to_numpy() if "run_id" in runs.columns else np.arange(len(runs))
    if len(runs) != n or not np.array_equal(ids, np.arange(n)):
        raise InputError(where, "n_runs", f"the {method} design has {n} runs but the dataset holds {len(runs)}"
                                          + (" (incomplete: finish it with --resume)" if len(runs) < n else ""))
    X = np.column_stack([runs[c].to_numpy(dtype=np.float64) for c in cols]) if cols else np.zeros((n, 0))
    _check_structure(where, method, opts, X, step)
    return method, opts, names, X, step


def _check_structure(where, method, opts, X, step):
    """The stored inputs have the design's structure (pick-freeze blocks / one-at-a-time trajectories)."""
    d = X.shape[1]
    bad = None
    if method == "sobol-indices":
        A, B = X[0::step], X[step - 1::step]
        for j in range(d):
            AB = X[1 + j::step]
            others = np.arange(d) != j
            if not (np.array_equal(AB[:, others], A[:, others]) and np.array_equal(AB[:, j], B[:, j])):
                bad = f"the runs AB_{j + 1} are not A with column {j + 1} taken from B"
                break
            if opts.get("second_order"):
                BA = X[1 + d + j::step]
                if not (np.array_equal(BA[:, others], B[:, others]) and np.array_equal(BA[:, j], A[:, j])):
                    bad = f"the runs BA_{j + 1} are not B with column {j + 1} taken from A"
                    break
    else:
        T = X.reshape(-1, step, d)
        moved = np.count_nonzero(np.diff(T, axis=1) != 0, axis=2)
        if np.any(moved != 1):
            bad = "consecutive points of a trajectory do not differ in exactly one input"
    if bad:
        raise InputError(where, "inputs", f"the stored inputs are not a {method} design: {bad}")


def _seed_for(ds, output):
    k = stream_key(int(ds.manifest.get("seed") or 0), "sensitivity-bootstrap", output)[0]
    return int(k % np.uint64(2 ** 31 - 1)) + 1  # SALib ignores a seed of 0


def analyze(ds, outputs=None, conf_level=CONF_LEVEL, num_resamples=NUM_RESAMPLES, failure=True):
    """Sensitivity indices of a sensitivity campaign's outputs and of its failure indicator.

    Parameters
    ----------
    ds : :class:`mc.analysis.stats.Dataset`
        (:func:`mc.analysis.stats.sensitivity` takes a path too.)
    outputs : list of str, optional
        Default: every output of the dataset.
    conf_level : float
        Of the bootstrap intervals (SALib's ``conf_level``).
    num_resamples : int
        Bootstrap resamples.
    failure : bool
        Add the failure indicator (output ``"failed"``, first).

    Returns
    -------
    SensitivityResult

    Raises
    ------
    InputError
        Not a sensitivity dataset, incomplete, or its inputs are not the design's.
    """
    import pandas as pd

    if not 0 < conf_level < 1:
        raise InputError("command line", "conf_level", f"must be in (0, 1), got {conf_level!r}")
    if not isinstance(num_resamples, int) or num_resamples < 2:
        raise InputError("command line", "num_resamples", f"must be an integer >= 2, got {num_resamples!r}")
    method, opts, names, X, step = _design(ds)
    outs = list(ds.outputs if outputs is None else outputs)
    unknown = [c for c in outs if c not in ds.runs.columns]
    if unknown:
        raise InputError("command line", "outputs", f"not in the dataset: {', '.join(unknown)}")
    ok = (ds.runs["status"] == "ok").to_numpy()
    rows, s2rows, orows = [], [], []
    if failure:
        outs = [FAILED] + [c for c in outs if c != FAILED]
    for c in outs:
        if c == FAILED:
            y = (~ok).astype(np.float64)
            valid = np.ones(len(y), dtype=bool)
        else:
            y = ds.runs[c].to_numpy(dtype=np.float64)
            valid = ok & np.isfinite(y)
        info, idx, s2 = _one(method, opts, names, X, step, y, valid, conf_level, num_resamples,
                             _seed_for(ds, c), indicator=(c == FAILED))
        info = {"output": c, "unit": "-" if c == FAILED else ds.unit(c), "n_failed": int(np.count_nonzero(~ok)),
                **info}
        orows.append(info)
        rows += [{"output": c, "input": nm, **r} for nm, r in zip(names, idx)]
        s2rows += [{"output": c, **r} for r in s2]
    cols = (["S1", "S1_conf", "ST", "ST_conf"] if method == "sobol-indices"
            else ["mu_star", "mu_star_conf", "mu", "sigma"])
    indices = pd.DataFrame(rows, columns=["output", "input"] + cols)
    second = None
    if method == "sobol-indices" and opts.get("second_order"):
        second = pd.DataFrame(s2rows, columns=["output", "input_1", "input_2", "S2", "S2_conf"])
    ocols = ["output", "unit", "n_runs", "n_failed", "n_missing", "blocks", "blocks_used", "cross_failures",
             "mean", "std"]
    ocols += (["sum_S1"] if method == "sobol-indices" else []) + ["treatment", "note"]
    return SensitivityResult(method, names, indices, pd.DataFrame(orows, columns=ocols), second, dict(opts),
                             conf_level, num_resamples)


def _blocks(valid, step):
    """(complete blocks mask, cross failures) of a design of blocks of ``step`` runs."""
    V = valid.reshape(-1, step)
    complete = V.all(axis=1)
    ends = V[:, 0] & V[:, -1]  # A_i and B_i (Sobol'); a trajectory's first and last point (Morris)
    return complete, int(np.count_nonzero(ends & ~complete))


def _one(method, opts, names, X, step, y, valid, conf, resamples, seed, indicator=False):
    """Indices of one output: (info dict, per-factor dicts, second-order dicts)."""
    n = len(y)
    d = len(names)
    nb = n // step
    n_bad = int(np.count_nonzero(~valid))
    complete, cross = _blocks(valid, step)
    used = int(np.count_nonzero(complete))
    unit = "base samples" if method == "sobol-indices" else "trajectories"
    info = {"n_runs": n, "n_missing": n_bad, "blocks": nb, "blocks_used": used, "cross_failures": cross,
            "mean": math.nan, "std": math.nan, "treatment": "", "note": ""}
    if method == "sobol-indices":
        info["sum_S1"] = math.nan
    empty = [_nan_row(method) for _ in names]
    if indicator:
        info["treatment"] = "whole design (defined at every run)"
    elif n_bad == 0:
        info["treatment"] = "whole design"
    else:
        info["treatment"] = (f"complete {unit} only: conditional on success"
                             + ("; approximate (cross failures)" if cross else ""))
    if used < MIN_BLOCKS:
        info["note"] = (f"not computed: {used} complete {unit}, fewer than {MIN_BLOCKS}")
        return info, empty, []
    keep = np.repeat(complete, step)
    Xk, yk = X[keep], y[keep]
    info["mean"] = float(np.mean(yk))
    info["std"] = float(np.std(yk, ddof=1)) if len(yk) > 1 else math.nan
    if np.ptp(yk) == 0:
        info["note"] = ("no failed run: nothing to apportion" if indicator and yk[0] == 0 else
                        "every run failed: nothing to apportion" if indicator else
                        "constant over the runs used: no variance to apportion")
        return info, empty, []
    problem = salib_problem(names)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if method == "sobol-indices":
            so = bool(opts.get("second_order"))
            S = sobol_indices(yk, d, so, conf, resamples, seed)
            idx = [{"S1": float(S["S1"][j]), "S1_conf": float(S["S1_conf"][j]), "ST": float(S["ST"][j]),
                    "ST_conf": float(S["ST_conf"][j])} for j in range(d)]
            info["sum_S1"] = float(np.sum(S["S1"]))
            s2 = []
            if so:
                s2 = [{"input_1": names[j], "input_2": names[k], "S2": float(S["S2"][j, k]),
                       "S2_conf": float(S["S2_conf"][j, k])} for j in range(d) for k in range(j + 1, d)]
            return info, idx, s2
        from SALib.analyze import morris as salib_morris

        S = salib_morris.analyze(problem, Xk, yk, num_resamples=resamples, conf_level=conf,
                                 num_levels=opts["levels"], seed=seed)
        idx = [{"mu_star": float(S["mu_star"][j]), "mu_star_conf": float(S["mu_star_conf"][j]),
                "mu": float(S["mu"][j]), "sigma": float(S["sigma"][j])} for j in range(d)]
        return info, idx, []


#: bootstrap replicates are computed a chunk at a time: at most this many resample weights in memory
BOOTSTRAP_CHUNK = 1 << 22


def sobol_indices(y, d, second_order, conf_level, num_resamples, seed):
    """First-order, total (and second-order) indices of a Saltelli design's outputs, with bootstrap intervals.

    The point estimates are SALib's (``SALib.analyze.sobol.first_order``,
    ``total_order``, ``second_order``: Saltelli et al. 2010 for S1 and ST, Saltelli
    2002 for S2, on the standardised outputs, exactly as ``SALib.analyze.sobol.analyze``
    computes them).  The intervals follow SALib's bootstrap -- the base samples
    resampled with replacement, the same resample for every index, half-width ``z x
    std`` of the replicates (ddof = 1) -- but each replicate is computed from the
    resample's counts (how many times each base sample was drawn: resampling with
    replacement is a multinomial weighting) as weighted means of the estimators'
    per-sample terms, a matrix product, ``BOOTSTRAP_CHUNK`` weights at a time.
    SALib's analyze instead holds ``N x num_resamples`` arrays (gigabytes at
    N = 65536) and takes minutes there; this takes seconds, in bounded memory.  The
    test suite checks both against each other.

    Parameters
    ----------
    y : array (N * step,)
        The outputs in the design's run order (SALib's ``Y``).
    d : int
        Factors.
    second_order : bool
    conf_level : float
    num_resamples : int
    seed : int
        Of the resampling (:class:`numpy.random.Generator`).

    Returns
    -------
    dict with ``S1``, ``S1_conf``, ``ST``, ``ST_conf`` (arrays (d,)) and, with second order,
    ``S2``, ``S2_conf`` (arrays (d, d), NaN on and below the diagonal).
    """
    from scipy.stats import norm
    from SALib.analyze import sobol as salib_sobol

    step = saltelli_step(d, second_order)
    y = np.asarray(y, dtype=np.float64)
    n = y.size // step
    if n * step != y.size:
        raise ValueError(f"{y.size} outputs are not N x {step}")
    Y = (y - y.mean()) / y.std()
    A, B, AB, BA = salib_sobol.separate_output_values(Y, d, n, second_order)
    first, total, second = salib_sobol.first_order, salib_sobol.total_order, salib_sobol.second_order
    pairs = [(j, k) for j in range(d) for k in range(j + 1, d)] if second_order else []
    out = {"S1": np.array([first(A, AB[:, j], B) for j in range(d)]),
           "ST": np.array([total(A, AB[:, j], B) for j in range(d)])}
    # per-base-sample terms of the estimators: the replicate's value is a weighted mean of each
    terms = [A, B, A * A, B * B]
    terms += [B * (AB[:, j] - A) for j in range(d)]  # S1 numerator (Saltelli 2010)
    terms += [0.5 * (A - AB[:, j]) ** 2 for j in range(d)]  # ST numerator (Jansen's form, as SALib)
    terms += [BA[:, j] * AB[:, k] - A * B for j, k in pairs]  # S2's V_jk numerator (Saltelli 2002)
    M = np.column_stack(terms)
    reps = np.empty((num_resamples, M.shape[1]))
    rng = np.random.default_rng(seed)
    chunk = max(1, min(num_resamples, BOOTSTRAP_CHUNK // max(n, 1)))
    for a in range(0, num_resamples, chunk):
        b = min(num_resamples, a + chunk)
        W = np.empty((b - a, n))
        for i in range(b - a):
            W[i] = np.bincount(rng.integers(n, size=n), minlength=n)
        reps[a:b] = W @ M / n
    mA, mB, mA2, mB2 = reps[:, 0], reps[:, 1], reps[:, 2], reps[:, 3]
    mean = 0.5 * (mA + mB)
    var = 0.5 * (mA2 + mB2) - mean * mean  # np.var of the resampled [A, B] (ddof = 0)
    eps = np.finfo(float).eps
    ok = var > eps
    v = np.where(ok, var, 1.0)[:, None]
    s1 = np.where(ok[:, None], reps[:, 4:4 + d] / v, 0.0)
    st = np.where(ok[:, None], reps[:, 4 + d:4 + 2 * d] / v, 0.0)
    z = norm.ppf(0.5 + conf_level / 2)
    out["S1_conf"] = z * s1.std(axis=0, ddof=1)
    out["ST_conf"] = z * st.std(axis=0, ddof=1)
    if second_order:
        S2 = np.full((d, d), np.nan)
        C2 = np.full((d, d), np.nan)
        vjk = np.where(ok[:, None], reps[:, 4 + 2 * d:] / v, 0.0)
        for m, (j, k) in enumerate(pairs):
            S2[j, k] = second(A, AB[:, j], AB[:, k], BA[:, j], B)
            C2[j, k] = z * (vjk[:, m] - s1[:, j] - s1[:, k]).std(ddof=1)
        out["S2"], out["S2_conf"] = S2, C2
    return out


def _nan_row(method):
    keys = ("S1", "S1_conf", "ST", "ST_conf") if method == "sobol-indices" else ("mu_star", "mu_star_conf", "mu",
                                                                                 "sigma")
    return {k: math.nan for k in keys}
