"""The ziggurat normal generator (core.models.rng.zig_next) against a Python re-implementation, the published
constants of Marsaglia & Tsang (2000) and the normal distribution."""
import math

import numpy as np
import pytest
from scipy import stats

from core.nav import ins as nav
from core.models import rng
from core._jit import jit

#: flies nothing and starts no process that does (its own small kernels only): runs while the session
#: compiles the flight's kernels
pytestmark = pytest.mark.flight_free

MASK = (1 << 64) - 1
GOLDEN = 0x9E3779B97F4A7C15


def _splitmix(x):
    z = (x + GOLDEN) & MASK
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
    return z ^ (z >> 31)


def _base(seed, counter):
    return (seed & MASK) ^ _splitmix(counter & MASK)


def _draw(base, k):
    return _splitmix((base + k * GOLDEN) & MASK)


def _unit(h):
    return (h >> 11) / 9007199254740992.0


def _zig_ref(base, k):
    """Marsaglia & Tsang's algorithm, written from the paper with Python integers (the tables of core.rng,
    checked on their own below); returns the deviate, the next draw's index and the path taken."""
    X, F, r = rng.ZIG_X, rng.ZIG_F, rng.ZIG_R
    while True:
        h = _draw(base, k)
        k += 1
        i = h & 255
        sign = -1.0 if (h >> 8) & 1 else 1.0
        z = _unit(h) * X[i]
        if z < X[i + 1]:
            return sign * z, k, "rectangle"
        if i == 0:
            while True:
                x = -math.log(1.0 - _unit(_draw(base, k))) / r
                y = -math.log(1.0 - _unit(_draw(base, k + 1)))
                k += 2
                if 2.0 * y > x * x:
                    return sign * (r + x), k, "tail"
        y = F[i] + _unit(_draw(base, k)) * (F[i + 1] - F[i])
        k += 1
        if y < math.exp(-0.5 * z * z):
            return sign * z, k, "wedge"


@jit
def _six_k(seed, counter0, n, out, ks):
    """The six normals of ``n`` noise-node streams, as core.nav.ins.fill_to draws them (``ks``: the index of
    each stream's next draw after each normal)."""
    for j in range(n):
        base = rng.stream_base(seed, counter0 + j)
        q = 0
        for c in range(6):
            out[j, c], q = rng.zig_next(base, q)
            ks[j, c] = q


@pytest.mark.flight_free
def test_tables_are_the_published_ziggurat():
    # Marsaglia & Tsang (2000), the 256-layer normal ziggurat: r = 3.6541528853610088, v = 0.00492867323399
    assert rng.ZIG_R == pytest.approx(3.6541528853610088, rel=1e-15)
    assert rng.ZIG_V == pytest.approx(0.00492867323399, rel=1e-11)
    X, F = rng.ZIG_X, rng.ZIG_F
    assert X.shape == (257,) and X[1] == rng.ZIG_R and X[256] == 0.0 and np.all(np.diff(X) < 0)
    # every layer has the area v: the base strip (its rectangle plus the tail) and the rectangles above
    tail = math.sqrt(math.pi / 2) * math.erfc(rng.ZIG_R / math.sqrt(2))
    assert rng.ZIG_R * F[0] + tail == pytest.approx(rng.ZIG_V, rel=1e-15)
    assert X[0] * F[0] == pytest.approx(rng.ZIG_V, rel=1e-15)
    areas = X[1:256] * (np.exp(-0.5 * X[2:] ** 2) - np.exp(-0.5 * X[1:256] ** 2))
    assert np.allclose(areas[:-1], rng.ZIG_V, rtol=1e-13, atol=0)
    # the top layer closes at f(0) = 1 to the precision of r (a 1e-16 change of r moves it by ~1e-12)
    assert areas[-1] == pytest.approx(rng.ZIG_V, rel=1e-11)
    assert np.array_equal(rng.ZIG_RATIO, X[1:] / X[:-1])


def _six(seed, counter0, n, out):
    _six_k(seed, counter0, n, out, np.empty(out.shape, dtype=np.int64))


def test_kernel_matches_the_reference_on_every_path():
    n = 3000
    out = np.empty((n, 6))
    ks = np.empty((n, 6), dtype=np.int64)
    _six_k(2024, nav.NOISE_COUNTER, n, out, ks)
    paths = {"rectangle": 0, "wedge": 0, "tail": 0}
    for j in range(n):
        base = _base(2024, nav.NOISE_COUNTER + j)
        q = 0
        for c in range(6):
            z, q, path = _zig_ref(base, q)
            paths[path] += 1
            assert out[j, c] == z and ks[j, c] == q
    assert paths["wedge"] > 100 and paths["tail"] >= 1
    # streams that start in the tail (layer 0 beyond r): found with the reference, then drawn by the kernel
    tails = []
    c = 0
    while len(tails) < 25:
        base = _base(99, c)
        h = _draw(base, 0)
        if h & 255 == 0 and _unit(h) >= rng.ZIG_RATIO[0]:
            tails.append(c)
        c += 1
    for c in tails:
        z, _, path = _zig_ref(_base(99, c), 0)
        assert rng.normal_zig(99, c) == z and abs(z) > rng.ZIG_R
    # the first draw of a stream is the hash that core.models.rng.uniform turns into a uniform
    for seed, c in ((0, 0), (123456789, 17), (2 ** 62 + 5, nav.NOISE_COUNTER + 999)):
        h = _draw(_base(seed, c), 0)
        assert rng.uniform(seed, c) == ((h >> 11) + 1) / 9007199254740993.0


def test_draws_are_standard_normal():
    n = 400_000  # streams of six: 2.4 million deviates
    out = np.empty((n, 6))
    _six(7, nav.NOISE_COUNTER, n, out)
    z = out.ravel()
    N = z.size
    assert stats.kstest(z, "norm").pvalue > 1e-3
    # the histogram, fine enough to see a wrong wedge or layer (200 bins on [-4, 4]), chi-square
    edges = np.linspace(-4.0, 4.0, 201)
    counts, _ = np.histogram(z, edges)
    expect = N * np.diff(stats.norm.cdf(edges))
    chi2 = ((counts - expect) ** 2 / expect).sum()
    assert stats.chi2.sf(chi2, 199) > 1e-4
    # the tail beyond r (layer 0's tail sampler) and beyond 4.5, binomial 5 sigma
    for a in (rng.ZIG_R, 4.5):
        p = 2 * stats.norm.sf(a)
        assert abs((np.abs(z) > a).sum() - N * p) < 5 * math.sqrt(N * p) + 1
    # moments: mean 0, variance 1, kurtosis 3 (standard errors 1/sqrt(N), sqrt(2/N), sqrt(24/N))
    assert abs(z.mean()) < 5 / math.sqrt(N)
    assert abs(z.var() - 1.0) < 5 * math.sqrt(2.0 / N)
    assert abs(stats.kurtosis(z)) < 5 * math.sqrt(24.0 / N)
    # the sign is a fair coin independent of the magnitude
    assert abs((z > 0).mean() - 0.5) < 5 * 0.5 / math.sqrt(N)
    assert abs(np.corrcoef(np.sign(z), np.abs(z))[0, 1]) < 5 / math.sqrt(N)
    # a node's six normals are uncorrelated with each other and with the next node's
    for c in range(5):
        assert abs(np.corrcoef(out[:, c], out[:, c + 1])[0, 1]) < 5 / math.sqrt(n)
        assert abs(np.corrcoef(out[:, c] ** 2, out[:, c + 1] ** 2)[0, 1]) < 5 / math.sqrt(n)
    assert abs(np.corrcoef(out[:-1, 0], out[1:, 0])[0, 1]) < 5 / math.sqrt(n)


def test_streams_differ_between_seeds_and_counters():
    a = np.empty((2000, 6))
    b = np.empty((2000, 6))
    _six(7, nav.NOISE_COUNTER, 2000, a)
    _six(8, nav.NOISE_COUNTER, 2000, b)
    assert abs(np.corrcoef(a.ravel(), b.ravel())[0, 1]) < 5 / math.sqrt(a.size)
    _six(7, nav.NOISE_COUNTER + 1, 1999, b[:1999])
    assert np.array_equal(a[1:], b[:1999])  # node j's stream depends on (seed, counter) only
