"""mc.analysis.stats computes its binomial and Beta quantities with scipy.special (no scipy.stats import in a report):
they agree with scipy.stats' own functions, the independent reference here."""
import numpy as np
import pytest
from scipy import optimize, stats as sst

from mc.analysis import stats

#: flies nothing and starts no process that does: runs while the session compiles the flight's kernels
pytestmark = pytest.mark.flight_free


@pytest.mark.parametrize("n", [1, 2, 7, 59, 500, 1109, 100_000])
def test_clopper_pearson_matches_scipy_binomtest(n):
    for k in sorted({0, 1, n // 3, n // 2, max(n - 1, 0), n}):
        for conf in (0.9, 0.95, 0.99):
            lo, hi = stats.clopper_pearson(k, n, conf)
            # the Beta quantiles (scipy.stats, Boost's inverse incomplete beta) ...
            a = (1 - conf) / 2
            assert lo == (0.0 if k == 0 else pytest.approx(sst.beta.ppf(a, k, n - k + 1), rel=1e-12))
            assert hi == (1.0 if k == n else pytest.approx(sst.beta.ppf(1 - a, k + 1, n - k), rel=1e-12))
            # ... which binomtest's exact interval finds by root finding (to about 1e-11 absolute)
            ref = sst.binomtest(k, n).proportion_ci(confidence_level=conf, method="exact")
            assert lo == pytest.approx(ref.low, rel=1e-8, abs=1e-11) and hi == pytest.approx(ref.high, rel=1e-8, abs=1e-11)
    # k = 1: I_p(1, n) = 1 - (1 - p)^n has a closed-form inverse
    for n in (59, 1109, 100_000):
        assert stats.clopper_pearson(1, n, 0.95)[0] == pytest.approx(-np.expm1(np.log1p(-0.025) / n), rel=1e-14)


def test_binomial_cdf_and_ranks_match_scipy_stats():
    for n in (1, 10, 192, 1756, 20_000):
        k = np.arange(-2, n + 3)
        for p in (0.5, 0.9, 0.9973):
            np.testing.assert_allclose(stats._binom_cdf(k, n, p), sst.binom.cdf(k, n, p), rtol=1e-10, atol=1e-13)
    # the ranks and run counts everybody quotes
    assert stats.runs_needed(0.9973, 0.95, "one") == 1109 and stats.runs_needed(0.9973, 0.95, "two") == 1756
    assert stats.runs_needed(0.95, 0.95, "one") == 59 and stats.runs_needed(0.95, 0.95, "two") == 93
    for n in (59, 93, 192, 500, 3000):
        for sided in ("upper", "two"):
            k = stats.wilks_rank(n, 0.95, 0.95, sided)
            if sided == "upper":  # the smallest k with P[Binom(n, p) <= k - 1] >= confidence, by scipy.stats
                ks = np.arange(1, n + 1)
                assert k == ks[np.nonzero(sst.binom.cdf(ks - 1, n, 0.95) >= 0.95)[0][0]]
            else:
                rs = np.arange(1, n // 2 + 1)
                ok = np.nonzero(sst.binom.cdf(n - 2 * rs, n, 0.95) >= 0.95)[0]
                assert k == (rs[ok[-1]] if ok.size else None)


@pytest.mark.parametrize("n", [2, 5, 93, 192, 1756])
def test_max_coverage_solves_its_equation(n):
    for conf in (0.9, 0.95):
        p2 = stats.max_coverage(n, conf, "two")
        ref = optimize.brentq(lambda p: sst.binom.cdf(n - 2, n, p) - conf, 1e-12, 1 - 1e-15, xtol=1e-15)
        assert p2 == pytest.approx(ref, abs=1e-12)
        assert 1 - p2 ** n - n * (1 - p2) * p2 ** (n - 1) == pytest.approx(conf, abs=1e-9)
        assert stats.max_coverage(n, conf, "one") == pytest.approx((1 - conf) ** (1 / n), rel=1e-14)


def test_r_critical_matches_the_t_quantile():
    for n in (4, 30, 192, 100_000):
        t = sst.t.ppf(0.975, n - 2)
        assert stats.r_critical(n) == pytest.approx(t / np.sqrt(n - 2 + t * t), rel=1e-12)


def test_summary_percentiles_equal_pandas_quantile():
    import pandas as pd

    import synth_dataset as S
    df = S.make_runs(333, fail_every=9)
    ds = stats.from_frame(df)
    sm = stats.summary(ds, ["eps_vk", "time_of_flight", "eps_rm"])
    ok = df[df["status"] == "ok"]
    for o in sm.index:
        for p in stats.PERCENTILES:
            assert sm.loc[o, f"p{p:g}"] == ok[o].astype(float).quantile(p / 100)  # bit for bit
    assert pd.isna(stats.summary(stats.from_frame(df.head(0)), ["eps_vk"]).loc["eps_vk", "p50"])
