"""Sampling and distributions: seeds, independence of draws, methods, copula, sample moments."""
import math

import numpy as np
import pytest
from scipy import stats

from mc.inputs.distributions import make_distribution
from mc.errors import InputError
from mc.inputs.sampling import gaussian_copula, run_seeds, uniforms, unit_cube

#: flies nothing and starts no process that does: runs while the session compiles the flight's kernels
pytestmark = pytest.mark.flight_free


def test_uniforms_depend_only_on_seed_name_and_run_id():
    ids = np.arange(1000, dtype=np.uint64)
    a = uniforms(7, "isp", ids)
    # the same run ids in any order / subset give the same values
    sub = np.array([999, 3, 500], dtype=np.uint64)
    assert np.array_equal(uniforms(7, "isp", sub), a[[999, 3, 500]])
    # a longer campaign extends a shorter one; other names do not matter
    assert np.array_equal(unit_cube("random", 7, ["m0", "isp"], 1000)[:, 1], a)
    assert np.array_equal(unit_cube("random", 7, ["isp"], 10)[:, 0], a[:10])
    # other seed or other name: other numbers
    assert not np.any(uniforms(8, "isp", ids) == a)
    assert not np.any(uniforms(7, "isp2", ids) == a)
    assert np.all((a > 0) & (a < 1))


def test_uniforms_are_uniform_and_independent():
    n = 200_000
    ids = np.arange(n, dtype=np.uint64)
    u = uniforms(20240501, "a", ids)
    v = uniforms(20240501, "b", ids)
    assert stats.kstest(u, "uniform").pvalue > 1e-3
    # 1 / sqrt(n) = 0.0022: correlations between streams and between neighbouring runs
    assert abs(np.corrcoef(u, v)[0, 1]) < 0.01
    assert abs(np.corrcoef(u[:-1], u[1:])[0, 1]) < 0.01
    # chi-square on 2-D cells of consecutive pairs
    h, _, _ = np.histogram2d(u[::2], u[1::2], bins=10)
    assert stats.chisquare(h.ravel()).pvalue > 1e-3


def test_seed_helper_draws_100000_runs_at_once():
    # its speed is measured by bench/bench_sampling.py (no timed tests)
    ids = np.arange(100_000, dtype=np.uint64)
    U = unit_cube("random", 1, [f"p{j}" for j in range(20)], 100_000)
    s = run_seeds(1, ids)
    assert U.shape == (100_000, 20) and s.dtype == np.int64 and s.min() >= 0
    assert len(np.unique(s)) == len(s)


def test_lhs_is_stratified_and_independent_of_other_dispersions():
    n = 64
    U = unit_cube("lhs", 3, ["a", "b", "c"], n)
    for j in range(3):
        assert np.array_equal(np.sort(np.floor(U[:, j] * n)), np.arange(n))
    # column "b" does not depend on which other dispersions exist
    assert np.array_equal(unit_cube("lhs", 3, ["b"], n)[:, 0], U[:, 1])
    # ... but it does depend on the number of runs (documented)
    assert not np.array_equal(unit_cube("lhs", 3, ["b"], n + 1)[:n, 0], U[:, 1])


def test_sobol_balance_and_prefix():
    U = unit_cube("sobol", 5, ["a", "b"], 256)
    for j in range(2):
        assert np.array_equal(np.sort(np.floor(U[:, j] * 16)), np.repeat(np.arange(16), 16))
    assert np.array_equal(unit_cube("sobol", 5, ["a", "b"], 128), U[:128])
    assert not np.array_equal(unit_cube("sobol", 6, ["a", "b"], 128), U[:128])


def test_gaussian_copula_correlation_keeps_marginals():
    n = 40_000
    U = unit_cube("random", 11, ["a", "b", "c"], n)
    C = [[1.0, 0.7], [0.7, 1.0]]
    V = gaussian_copula(U, [0, 2], C)
    z = stats.norm.ppf(V)
    assert abs(np.corrcoef(z[:, 0], z[:, 2])[0, 1] - 0.7) < 0.02
    assert abs(np.corrcoef(z[:, 0], z[:, 1])[0, 1]) < 0.02
    assert np.array_equal(V[:, 1], U[:, 1])
    assert stats.kstest(V[:, 2], "uniform").pvalue > 1e-3


def _moments(dist, n=200_000, seed=5):
    u = uniforms(seed, "m", np.arange(n, dtype=np.uint64))
    x = dist.ppf(u)
    return x.mean(), x.var(), n


def _check(dist, mean, var, n=200_000):
    m, v, n = _moments(dist, n)
    sd = math.sqrt(var)
    assert abs(m - mean) < 5 * sd / math.sqrt(n), (m, mean)
    assert abs(v / var - 1) < 0.03, (v, var)


def test_normal_and_uniform_moments():
    _check(make_distribution({"dist": "normal", "mean": 405.0, "sigma": 5.0}, 400.0), 405.0, 25.0)
    _check(make_distribution({"dist": "normal", "sigma": 10.0}, 6500.0), 6500.0, 100.0)  # mean = nominal
    _check(make_distribution({"dist": "uniform", "nominal": 30.0, "half_width": 2.0}, 0.0), 30.0, 16 / 12)
    _check(make_distribution({"dist": "uniform", "half_width": 30.0}, -50.0), -50.0, 3600 / 12)
    _check(make_distribution({"dist": "uniform", "low": 1.0, "high": 4.0}, 0.0), 2.5, 9 / 12)


def test_triangular_lognormal_truncated_moments():
    a, c, b = 1.0, 2.0, 5.0
    _check(make_distribution({"dist": "triangular", "low": a, "mode": c, "high": b}, 0.0),
           (a + b + c) / 3, (a * a + b * b + c * c - a * b - a * c - b * c) / 18)
    mu, s = math.log(2.0), 0.25
    _check(make_distribution({"dist": "lognormal", "median": 2.0, "sigma_log": s}, 0.0),
           math.exp(mu + s * s / 2), (math.exp(s * s) - 1) * math.exp(2 * mu + s * s))
    _check(make_distribution({"dist": "lognormal", "mean": 3.0, "sigma": 0.6}, 0.0), 3.0, 0.36)
    # truncated normal on [m - 1 sigma, m + 2 sigma]: moments from the definition
    m, sg, lo, hi = 10.0, 2.0, 8.0, 14.0
    al, be = (lo - m) / sg, (hi - m) / sg
    phi = lambda x: math.exp(-x * x / 2) / math.sqrt(2 * math.pi)  # noqa: E731
    Z = 0.5 * (math.erf(be / math.sqrt(2)) - math.erf(al / math.sqrt(2)))
    mean = m + sg * (phi(al) - phi(be)) / Z
    var = sg * sg * (1 + (al * phi(al) - be * phi(be)) / Z - ((phi(al) - phi(be)) / Z) ** 2)
    d = make_distribution({"dist": "truncated_normal", "mean": m, "sigma": sg, "low": lo, "high": hi}, 0.0)
    _check(d, mean, var)
    x = d.ppf(uniforms(1, "t", np.arange(10_000, dtype=np.uint64)))
    assert x.min() >= lo and x.max() <= hi


def test_any_scipy_distribution_by_name():
    d = make_distribution({"scipy": "gamma", "a": 4.0, "loc": 390.0, "scale": 2.5}, 0.0)
    _check(d, 390.0 + 4.0 * 2.5, 4.0 * 2.5 ** 2)


@pytest.mark.parametrize("spec, key, text", [
    ({"dist": "normal", "mean": 1.0, "sigma": 0.0}, "d.sigma", "> 0"),
    ({"dist": "normal", "mean": 1.0, "sigma": -1.0}, "d.sigma", "> 0"),
    ({"dist": "uniform", "low": 2.0, "high": 1.0}, "d.low", "< high"),
    ({"dist": "uniform", "low": 1.0, "high": 1.0}, "d.low", "< high"),
    ({"dist": "gauss", "mean": 1.0}, "d.dist", "unknown distribution"),
    ({"scipy": "no_such_law"}, "d.scipy", "unknown distribution"),
    ({"scipy": "gamma", "loc": 1.0}, "d.a", "missing shape"),
    ({"scipy": "gamma", "a": -1.0}, "d", "invalid parameters"),
    ({"dist": "normal", "sigma": "5"}, "d.sigma", "finite number"),
    ({"dist": "normal", "sigma": 1.0, "spread": 2.0}, "d.spread", "unknown key"),
    ({"dist": "triangular", "low": 0.0, "mode": 3.0, "high": 2.0}, "d.mode", "within"),
    ({"dist": "truncated_normal", "mean": 0.0, "sigma": 1.0}, "d.low", "low and/or high"),
    ({"mean": 1.0}, "d", "exactly one of"),
])
def test_bad_distributions(spec, key, text):
    with pytest.raises(InputError) as e:
        make_distribution(spec, 1.0, "f.toml", "d")
    assert e.value.key == key and text in e.value.message


def test_lean_normal_uniform_ppf_is_bit_identical_to_scipy():
    from scipy import stats
    q = np.concatenate([uniforms(9, "q", np.arange(50_000, dtype=np.uint64)), [0.0, 1.0, 0.5, -0.1, 1.1, np.nan]])
    for spec, ref in [({"dist": "normal", "mean": 405.0, "sigma": 5.0}, stats.norm(loc=405.0, scale=5.0)),
                      ({"dist": "uniform", "nominal": 30.0, "half_width": 2.0}, stats.uniform(loc=28.0, scale=4.0)),
                      ({"dist": "uniform", "low": -1e-3, "high": 7.0}, stats.uniform(loc=-1e-3, scale=7.0 + 1e-3))]:
        d = make_distribution(spec, 0.0)
        assert d.ppf(q).tobytes() == ref.ppf(q).tobytes()
        assert d.mean() == ref.mean() and d.var() == ref.var()
