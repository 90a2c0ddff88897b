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

No global random state is used anywhere.
"""
from __future__ import annotations

import hashlib

import numpy as np

METHODS = ("random", "lhs", "sobol")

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


def unit_cube(method, seed, names, n):
    """Points of the unit hypercube, shape ``(n, len(names))``, one column per dispersion name."""
    d = len(names)
    if d == 0:
        return np.zeros((n, 0))
    if method == "random":
        # uniforms(seed, name, ids) of every name, in one pass over the (n, d) matrix (the same bits)
        keys = np.array([stream_key(seed, nm) for nm in names], dtype=np.uint64)  # (d, 2)
        i = np.arange(n, dtype=np.uint64)[:, None]
        with np.errstate(over="ignore"):
            b = _mix(_mix(i * _GOLDEN + keys[:, 0]) ^ keys[:, 1])
        return ((b >> np.uint64(11)).astype(np.float64) + 0.5) * _U53
    from scipy.stats import qmc

    if method == "lhs":
        cols = [qmc.LatinHypercube(d=1, rng=generator(seed, "lhs", nm)).random(n)[:, 0] for nm in names]
        U = np.stack(cols, axis=1)
    elif method == "sobol":
        import warnings

        eng = qmc.Sobol(d=d, scramble=True, rng=generator(seed, "sobol"))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "balance properties ... power of 2": documented above
            U = eng.random(n)
    else:
        raise ValueError(f"unknown sampling method {method!r}")
    # keep away from the closed ends (Sobol' point 0 may be exactly 0 unscrambled)
    return np.clip(U, _U53 * 0.5, 1.0 - _U53 * 0.5)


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
