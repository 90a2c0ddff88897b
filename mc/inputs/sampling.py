"""Sampling in the unit hypercube, the Gaussian copula, and the one seed helper.

Every input of a campaign is drawn up front as a point of the unit hypercube
(one coordinate per dispersion), optionally correlated through a Gaussian
copula, then mapped through each dispersion's ``ppf``.  The methods:

``random``
    Counter-based pseudo-random numbers: the uniform of dispersion ``name`` in
    run ``i`` is a hash of ``(campaign seed, name, i)`` (:func:`uniforms`).  A
    run's inputs therefore depend only on the seed, its run id and the
    dispersion's name -- not on the number of runs, workers, chunks, nor on
    which other dispersions exist.  Vectorised: 10^6 draws take milliseconds.
``lhs``
    Latin hypercube (:class:`scipy.stats.qmc.LatinHypercube`), drawn one
    dimension at a time from a generator seeded by ``(seed, name)``.  Each
    dimension is an independent random permutation of the ``n`` strata, which
    is exactly an ``n``-point LHS; so a dispersion's draws do not depend on the
    other dispersions, **but they depend on the number of runs** (changing
    ``--runs`` re-stratifies every column).
``sobol``
    Scrambled Sobol' points (:class:`scipy.stats.qmc.Sobol`), dimension ``j``
    for the ``j``-th dispersion in file order, scrambled from the campaign seed.
    Run ``i`` is the ``i``-th point of the sequence, so a longer campaign
    extends a shorter one; **but a dispersion's draws depend on the set and
    order of the dispersions** (its Sobol' dimension), and the balance
    properties hold only for a power-of-two number of runs.

The copula makes inputs correlated without changing their marginals: for the
dispersions in the correlation block, ``z = Phi^-1(u)``, ``z' = L z`` (``L`` the
Cholesky factor of the matrix), ``u' = Phi(z')``.  The matrix is the
correlation of the latent normals: exactly the Pearson correlation for normal
marginals, close to the rank correlation for others.  The copula mixes the
correlated coordinates, so LHS stratification / Sobol' balance are kept only for
uncorrelated dispersions.

Methods that fix their own design (the run count and the per-run noise seeds
follow from options in the campaign file) are rows of the same table,
:data:`METHODS`: ``sobol-indices`` (Saltelli's design for Sobol' indices) and
``morris`` (Morris screening), drawn by SALib (imported only by them; see
*Sensitivity designs* below) and analysed by :mod:`mc.analysis.sensitivity`.  Each row says
how its points are drawn, which campaign-file table holds its options, how
many runs its design has, the noise seeds of its runs, and whether a
``[correlation]`` block can apply.

``grid``
    Not random: each dispersion gives its *levels* (values in the parameter's
    units) and the runs are the full factorial of them (:func:`grid_points`),
    in row-major order: **the first dispersion varies slowest, the last
    fastest** (as nested loops in file order, :func:`itertools.product`, C
    order).  Run ``i`` holds level ``idx[j]`` of dispersion ``j`` with ``idx =
    numpy.unravel_index(i, shape)``, ``shape`` the level counts in file order;
    the run count is their product.  Its row of :data:`METHODS` says that the
    dispersions give levels (``gives = "levels"``): its points are the values
    themselves, not mapped through a ``ppf``.  Envelope studies (release speed
    x target altitude, ...) are grids.

No global random state is used anywhere.

Sensitivity designs
-------------------
Two values of a campaign file's ``sampling`` key (rows of
:data:`METHODS`) fly a design instead of a plain sample, with
their options in a ``[sensitivity]`` table::

    sampling = "sobol-indices"     # Saltelli's design for Sobol' indices
    [sensitivity]
    base_samples = 4096            # N: a power of two, at least the number of indices estimated
    second_order = false           # optional (default false); true: S2 as well

    sampling = "morris"            # Morris screening (elementary effects)
    [sensitivity]
    trajectories = 20              # r >= 2
    levels = 4                     # p: even, >= 2

The run count follows from the design (``runs`` may be omitted; if given it
must agree): ``N (D + 2)`` runs for first-order and total indices, ``N (2D + 2)``
with second order (Saltelli 2002, Comput. Phys. Commun. 145:280; SALib's
``sample.sobol``), ``r (D + 1)`` for Morris, ``D`` being the number of
dispersions.  A dispersion is one factor, whatever the number of paths it
sets (one draw applied to every path).

**Points and distributions.**  SALib draws the design in the unit hypercube (bounds [0, 1] for every
factor); each coordinate is mapped through the dispersion's own ``ppf``, as in
a plain campaign, so a dispersion means the same thing whatever the sampling.
SALib's Morris levels ``k / (p - 1)`` (``k = 0 .. p - 1``) include 0 and 1,
whose quantiles are infinite for unbounded laws; they are mapped to the
centres of ``p`` equal-probability strata, ``q = (k + 1/2) / p``.  That is an
affine map of the level grid, so an elementary effect's step (``Delta = p /
(2 (p - 1))`` of the grid) always moves the input by half of its probability
range (from the 1/8 to the 5/8 quantile with ``p = 4``).

**Noise seeds.**  A run's sensor-noise seed is part of its inputs.  Saltelli's estimators
compare runs that share all inputs but one (matrix A and its columns swapped
from B), so the seed is held fixed with the matrix it belongs to: the runs of
``A`` and of every ``AB_j`` share block i's A-seed, those of ``B`` and every
``BA_j`` its B-seed.  The noise is then a factor that is never swapped: its
share of the variance stays in ``1 - sum(S1)`` and does not inflate any
``ST_j``.  The points of a Morris trajectory share one seed, so an elementary
effect does not difference two noise realisations.
"""
from __future__ import annotations

import hashlib
import warnings
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from ..errors import InputError

_M64 = np.uint64(0xFFFFFFFFFFFFFFFF)
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_C1 = np.uint64(0xBF58476D1CE4E5B9)
_C2 = np.uint64(0x94D049BB133111EB)
#: smallest and largest uniform: (k + 0.5) / 2^53 never hits 0 or 1
_U53 = 1.0 / 9007199254740992.0


def _name_words(name):
    """A name as four 32-bit words (sha256: stable across processes and platforms)."""
    h = hashlib.sha256(str(name).encode()).digest()
    return tuple(int.from_bytes(h[4 * i:4 * i + 4], "little") for i in range(4))


def stream_key(seed, *names):
    """Two 64-bit keys of the stream ``(seed, *names)`` from :class:`numpy.random.SeedSequence`.

    The names become the SeedSequence ``spawn_key``, so every named stream of a
    campaign is an independent child of the campaign seed.
    """
    spawn = sum((_name_words(n) for n in names), ())
    return np.random.SeedSequence(int(seed), spawn_key=spawn).generate_state(2, np.uint64)


def _mix(z):
    # SplitMix64 finaliser (a bijection on uint64 with full avalanche)
    z = (z ^ (z >> np.uint64(30))) * _C1
    z = (z ^ (z >> np.uint64(27))) * _C2
    return z ^ (z >> np.uint64(31))


def bits(seed, name, run_ids):
    """64 random bits per run id, a pure function of ``(seed, name, run id)``.

    The counter ``run_id * golden + k0`` is the SplitMix64 state sequence of key
    ``k0``; its output is mixed once more with the second key.
    """
    k0, k1 = stream_key(seed, name)
    i = np.asarray(run_ids, dtype=np.uint64)
    with np.errstate(over="ignore"):
        z = _mix(i * _GOLDEN + k0)
        return _mix(z ^ k1)


def uniforms(seed, name, run_ids):
    """Uniforms in the open interval (0, 1), one per run id (53-bit resolution)."""
    b = bits(seed, name, run_ids)
    return ((b >> np.uint64(11)).astype(np.float64) + 0.5) * _U53


def run_seeds(seed, run_ids, name="sensor-noise"):
    """Per-run non-negative int64 seeds (e.g. of the sensor noise), from the same helper."""
    return (bits(seed, name, run_ids) >> np.uint64(1)).astype(np.int64)


def generator(seed, *names):
    """A :class:`numpy.random.Generator` for the named stream (for scipy.stats.qmc engines)."""
    spawn = sum((_name_words(n) for n in names), ())
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=spawn))


def _random(seed, names, n, options=None):
    # uniforms(seed, name, ids) of every name, in one pass over the (n, d) matrix (the same bits)
    keys = np.array([stream_key(seed, nm) for nm in names], dtype=np.uint64)  # (d, 2)
    i = np.arange(n, dtype=np.uint64)[:, None]
    with np.errstate(over="ignore"):
        b = _mix(_mix(i * _GOLDEN + keys[:, 0]) ^ keys[:, 1])
    return ((b >> np.uint64(11)).astype(np.float64) + 0.5) * _U53


def _lhs(seed, names, n, options=None):
    from scipy.stats import qmc

    cols = [qmc.LatinHypercube(d=1, rng=generator(seed, "lhs", nm)).random(n)[:, 0] for nm in names]
    return clip_open(np.stack(cols, axis=1))


def _sobol(seed, names, n, options=None):
    from scipy.stats import qmc

    eng = qmc.Sobol(d=len(names), scramble=True, rng=generator(seed, "sobol"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "balance properties ... power of 2": documented above
        U = eng.random(n)
    return clip_open(U)


def clip_open(U):
    """Keep unit-cube points inside the open interval (0, 1) (Sobol' point 0 may be exactly 0 unscrambled)."""
    return np.clip(U, _U53 * 0.5, 1.0 - _U53 * 0.5)


#: the grid's run order, in words (stored in grid datasets' manifests)
GRID_ORDER = ("row-major: the first dispersion varies slowest, the last fastest; "
              "run id = numpy.ravel_multi_index(level indices, shape)")


def grid_points(levels):
    """The full factorial of some level lists, one row per run, in :data:`GRID_ORDER`.

    Parameters
    ----------
    levels : sequence of sequences of float
        The levels of each dimension (dispersion), in file order.

    Returns
    -------
    ndarray (prod(len(l)), len(levels)), float64
        Row ``i`` is ``[levels[j][idx[j]] for j]`` with ``idx = numpy.unravel_index(i, shape)``:
        the first dimension varies slowest.
    """
    lv = [np.asarray(x, dtype=np.float64) for x in levels]
    if not lv:
        return np.zeros((1, 0))
    shape = tuple(len(x) for x in lv)
    idx = np.indices(shape).reshape(len(lv), -1)  # C order: the last index runs fastest
    return np.stack([x[i] for x, i in zip(lv, idx)], axis=1)


def _grid(seed, names, n, options):
    return grid_points(options["levels"])


def _grid_runs(options, names):
    import math

    return math.prod(len(x) for x in options["levels"])  # exact: a product beyond int64 is refused, not wrapped


# ---- sensitivity designs (SALib): options in the campaign file's [sensitivity] table ---------
def _key_int(file, key, v, low):
    if not isinstance(v, int) or isinstance(v, bool):
        raise InputError(file, key, f"must be an integer, got {type(v).__name__} {v!r}")
    if v < low:
        raise InputError(file, key, f"must be >= {low} (got {v})")
    return v


def _table(file, table, allowed, method):
    if not isinstance(table, dict):
        raise InputError(file, "sensitivity", "must be a table ([sensitivity])")
    for k in table:
        if k not in allowed:
            raise InputError(file, f"sensitivity.{k}", f"unknown key for sampling = {method!r} "
                                                        f"(allowed: {', '.join(allowed)})")


def n_indices(d, second_order):
    """Indices a Saltelli design estimates: ``2 D`` (first order and total), ``+ D (D - 1) / 2`` with S2."""
    return 2 * d + (d * (d - 1) // 2 if second_order else 0)


def saltelli_options(file, table, names):
    """Validate ``[sensitivity]`` for ``sampling = "sobol-indices"``."""
    _table(file, table, ("base_samples", "second_order"), "sobol-indices")
    d = len(names)
    so = table.get("second_order", False)
    if not isinstance(so, bool):
        raise InputError(file, "sensitivity.second_order", f"must be true or false, got {so!r}")
    if so and d < 2:
        raise InputError(file, "sensitivity.second_order", "second-order indices need at least two dispersions "
                                                            f"(this campaign has {d})")
    if "base_samples" not in table:
        raise InputError(file, "sensitivity.base_samples", "missing required key (N, the base sample size: "
                                                            "a power of two)")
    n = _key_int(file, "sensitivity.base_samples", table["base_samples"], 1)
    k = n_indices(d, so)
    low = max(k, 2)
    if n < low:
        what = f"{2 * d} first-order and total" + (f" and {k - 2 * d} second-order" if so else "")
        raise InputError(file, "sensitivity.base_samples",
                         f"{n} is too small: the design estimates {k} indices ({what}) from N base samples, "
                         f"so N must be at least {low} (use {1 << (low - 1).bit_length()})")
    if n & (n - 1):
        lo, hi = 1 << (n.bit_length() - 1), 1 << n.bit_length()
        raise InputError(file, "sensitivity.base_samples",
                         f"must be a power of two (Saltelli's design takes the first N points of a Sobol' "
                         f"sequence, balanced only for powers of two): {n} -> {lo} or {hi}")
    return {"base_samples": n, "second_order": so}


def saltelli_step(d, second_order):
    """Runs per base sample: ``D + 2``, or ``2 D + 2`` with second order."""
    return 2 * d + 2 if second_order else d + 2


def saltelli_runs(opts, names):
    return opts["base_samples"] * saltelli_step(len(names), opts["second_order"])


def salib_problem(names):
    """SALib's problem dict over the unit hypercube (the design is mapped through the dispersions' ``ppf``)."""
    return _problem(names)


def _problem(names):
    return {"num_vars": len(names), "names": list(names), "bounds": [[0.0, 1.0]] * len(names)}


def saltelli_points(seed, names, n, opts):
    """The Saltelli design in the unit hypercube (SALib ``sample.sobol``, scrambled Sobol' seeded from ``seed``)."""
    from SALib.sample import sobol as salib_sobol

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        X = salib_sobol.sample(_problem(names), opts["base_samples"], calc_second_order=opts["second_order"],
                               scramble=True, seed=generator(seed, "sobol-indices"))
    if X.shape != (n, len(names)):  # pragma: no cover - the run count is saltelli_runs
        raise RuntimeError(f"Saltelli design of shape {X.shape}, expected {(n, len(names))}")
    return clip_open(X)


def saltelli_seeds(seed, names, n, opts):
    """Noise seeds of the design's runs: block i's A-seed for A and AB_j, its B-seed for B and BA_j."""
    d = len(names)
    step = saltelli_step(d, opts["second_order"])
    runs = np.arange(n, dtype=np.int64)
    block, pos = runs // step, runs % step
    side_b = pos > d  # positions 0 (A) and 1..D (AB_j) are A's; D+1..2D (BA_j) and the last (B) are B's
    return run_seeds(seed, (2 * block + side_b).astype(np.uint64))


def morris_options(file, table, names):
    """Validate ``[sensitivity]`` for ``sampling = "morris"``."""
    _table(file, table, ("trajectories", "levels"), "morris")
    if "trajectories" not in table:
        raise InputError(file, "sensitivity.trajectories", "missing required key (r, the number of trajectories)")
    r = _key_int(file, "sensitivity.trajectories", table["trajectories"], 2)
    p = _key_int(file, "sensitivity.levels", table.get("levels", 4), 2)
    from .limits import MAX_MORRIS_LEVELS

    if p > MAX_MORRIS_LEVELS:
        raise InputError(file, "sensitivity.levels", f"{p:,} levels: at most {MAX_MORRIS_LEVELS:,} (screening takes 4 to "
                                                     "10, and SALib lays out p / 2 levels for every trajectory)")
    if p % 2:
        raise InputError(file, "sensitivity.levels", f"must be even (Morris' step is p / (2 (p - 1)) of the "
                                                     f"grid, symmetric only for even p), got {p}")
    return {"trajectories": r, "levels": p}


def morris_runs(opts, names):
    return opts["trajectories"] * (len(names) + 1)


def morris_points(seed, names, n, opts):
    """Morris trajectories (SALib ``sample.morris``); level k of p at the quantile ``(k + 1/2) / p``."""
    from SALib.sample import morris as salib_morris

    p = opts["levels"]
    X = salib_morris.sample(_problem(names), opts["trajectories"], num_levels=p,
                            seed=generator(seed, "morris"))
    if X.shape != (n, len(names)):  # pragma: no cover
        raise RuntimeError(f"Morris design of shape {X.shape}, expected {(n, len(names))}")
    k = np.rint(X * (p - 1))
    return (k + 0.5) / p


def morris_seeds(seed, names, n, opts):
    """One noise seed per trajectory."""
    return run_seeds(seed, (np.arange(n, dtype=np.int64) // (len(names) + 1)).astype(np.uint64))


@dataclass(frozen=True)
class Method:
    """One value of a campaign file's ``sampling`` key (a row of :data:`METHODS`).

    Every function takes ``(seed, names, n, options)``: the campaign seed, the
    dispersion names in file order, the run count and the method's validated
    options (``{}`` for a method without a table).
    """

    name: str
    #: ``points(seed, names, n, options)`` -> ``(n, len(names))`` points of the open unit hypercube
    points: Callable
    #: the campaign-file table holding the method's options (``"sensitivity"``), or None
    table: Optional[str] = None
    #: ``options(file, table, names)`` -> dict: validates the table (raises InputError); None: no options
    options: Optional[Callable] = None
    #: ``runs(options, names)`` -> the run count the design fixes; None: the file's ``runs``
    runs: Optional[Callable] = None
    #: ``seeds(seed, names, n, options)`` -> int64 per-run noise seeds; None: :func:`run_seeds` of the run ids
    seeds: Optional[Callable] = None
    #: why a ``[correlation]`` block is refused with this method; None: the Gaussian copula applies
    refuses_correlation: Optional[str] = None
    #: what each ``[[dispersion]]`` gives: ``"distribution"`` (``points`` are unit-cube points mapped
    #: through its ``ppf``) or ``"levels"`` (``points`` are the values; the options hold the levels)
    gives: str = "distribution"

    @property
    def design(self):
        """The method fixes the run count (the file gives its options instead of ``runs``)."""
        return self.runs is not None


_INDEPENDENT = ("Sobol' indices and Morris elementary effects assume independent inputs "
                "(with correlated inputs the variance cannot be split among them)")

#: the sampling methods, by their name in campaign files
METHODS = {m.name: m for m in (
    Method("random", _random),
    Method("lhs", _lhs),
    Method("sobol", _sobol),
    Method("grid", _grid, runs=_grid_runs, gives="levels",
           refuses_correlation="a grid has no distributions to correlate: it flies every combination of the levels"),
    Method("sobol-indices", saltelli_points, table="sensitivity", options=saltelli_options, runs=saltelli_runs,
           seeds=saltelli_seeds, refuses_correlation=_INDEPENDENT),
    Method("morris", morris_points, table="sensitivity", options=morris_options, runs=morris_runs,
           seeds=morris_seeds, refuses_correlation=_INDEPENDENT),
)}


def unit_cube(method, seed, names, n, options=None):
    """Points of the unit hypercube, shape ``(n, len(names))``, one column per dispersion name."""
    if method not in METHODS:
        raise ValueError(f"unknown sampling method {method!r}")
    if len(names) == 0:
        return np.zeros((n, 0))
    return METHODS[method].points(seed, list(names), n, options or {})


def design_seeds(method, seed, names, n, options=None):
    """Per-run noise seeds of a method's runs (one stream per run id unless the design says otherwise)."""
    m = METHODS[method]
    if m.seeds is None:
        return run_seeds(seed, np.arange(n, dtype=np.uint64))
    return m.seeds(seed, list(names), n, options or {})


def gaussian_copula(U, columns, corr):
    """Correlate the given columns of ``U`` (in place copy) through a Gaussian copula."""
    from scipy.special import ndtr, ndtri

    U = np.array(U, dtype=float, copy=True)
    if not columns:
        return U
    L = np.linalg.cholesky(np.asarray(corr, dtype=float))
    Z = ndtri(U[:, columns])
    Zc = Z @ L.T
    U[:, columns] = np.clip(ndtr(Zc), _U53 * 0.5, 1.0 - _U53 * 0.5)
    return U
