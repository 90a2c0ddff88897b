"""Statistics of a dataset against independent references: exact binomial sums, Beta identities, pandas, scipy."""
import math
from fractions import Fraction

import numpy as np
import pandas as pd
import pytest
from scipy import stats as sst

import synth_dataset as S
from mc.analysis import stats

#: flies nothing and starts no process that does: runs while the session compiles the flight's kernels
pytestmark = pytest.mark.flight_free


def exact_pmf(i, n, p):
    return Fraction(math.comb(n, i)) * p ** i * (1 - p) ** (n - i)


def exact_cdf(j, n, p):
    """P[Binom(n, p) <= j], exactly, with p a Fraction (summing the shorter tail)."""
    if j < 0:
        return Fraction(0)
    if j >= n:
        return Fraction(1)
    if j < n // 2:
        return sum(exact_pmf(i, n, p) for i in range(0, j + 1))
    return 1 - sum(exact_pmf(i, n, p) for i in range(j + 1, n + 1))


def exact_cdfs(n, p):
    """[P[Binom(n, p) <= j] for j = 0..n], exactly."""
    pmf = [exact_pmf(i, n, p) for i in range(n + 1)]
    out, acc = [], Fraction(0)
    for v in pmf:
        acc += v
        out.append(acc)
    return out


# ----------------------------------------------------------------------------- order statistics


def test_runs_needed_reproduces_the_99_73_95_numbers_exactly():
    p = Fraction(9973, 10000)
    g = Fraction(95, 100)
    assert stats.runs_needed(0.9973, 0.95, "one") == 1109
    assert stats.runs_needed(0.9973, 0.95, "two") == 1756
    # one-sided with the maximum: confidence 1 - p^n, exact rational arithmetic
    assert 1 - p ** 1109 >= g > 1 - p ** 1108
    # two-sided with min and max: 1 - p^n - n (1 - p) p^(n-1)
    def two(n):
        return 1 - p ** n - n * (1 - p) * p ** (n - 1)
    assert two(1756) >= g > two(1755)
    # closed form of the one-sided case
    assert stats.runs_needed(0.9973, 0.95, "one") == math.ceil(math.log(0.05) / math.log(0.9973))


@pytest.mark.parametrize("p,g,beyond", [(0.9, 0.9, 0), (0.95, 0.95, 2), (0.99, 0.9, 1), (0.9, 0.99, 5)])
def test_runs_needed_is_the_smallest_n_by_brute_force(p, g, beyond):
    P, G = Fraction(p).limit_denominator(10000), Fraction(g).limit_denominator(10000)
    for sided in ("one", "two"):
        need = stats.runs_needed(p, g, sided, beyond)
        def conf(n):
            j = n - 1 - beyond if sided == "one" else n - 2 * (beyond + 1)
            return exact_cdf(j, n, P)
        assert conf(need) >= G, (sided, need)
        assert all(conf(n) < G for n in range(1, need)), sided


@pytest.mark.parametrize("n,p,g", [(59, 0.95, 0.95), (100, 0.9, 0.95), (300, 0.99, 0.9), (45, 0.9, 0.99), (500, 0.9973, 0.95)])
def test_wilks_ranks_against_exact_binomial_sums(n, p, g):
    P, G = Fraction(p).limit_denominator(100000), Fraction(g).limit_denominator(100000)
    ku = stats.wilks_rank(n, p, g, "upper")
    cdf = exact_cdfs(n, P)
    exact_upper = [k for k in range(1, n + 1) if cdf[k - 1] >= G]
    assert ku == (exact_upper[0] if exact_upper else None)
    kl = stats.wilks_rank(n, p, g, "lower")
    assert kl == (n + 1 - exact_upper[0] if exact_upper else None)
    r = stats.wilks_rank(n, p, g, "two")
    exact_two = [r_ for r_ in range(1, n // 2 + 1) if cdf[n - 2 * r_] >= G]
    assert r == (exact_two[-1] if exact_two else None)


def test_upper_bound_confidence_is_the_beta_law_of_an_order_statistic():
    # X(k) of n uniforms ~ Beta(k, n - k + 1): P[X(k) >= p] must equal P[Binom(n, p) <= k - 1]
    n, p = 120, 0.93
    for k in (100, 110, 115, 120):
        assert stats.upper_bound_confidence(n, k, p) == pytest.approx(sst.beta.sf(p, k, n - k + 1), rel=1e-10)
    # two-sided coverage F(X(n+1-r)) - F(X(r)) ~ Beta(n + 1 - 2r, 2r)
    for r in (1, 2, 4):
        assert stats.two_sided_confidence(n, r, p) == pytest.approx(sst.beta.sf(p, n + 1 - 2 * r, 2 * r), rel=1e-10)


def test_tolerance_bound_achieves_its_confidence_in_simulation():
    rng = np.random.default_rng(7)
    n, p, g = 60, 0.9, 0.95
    b = stats.tolerance_bound(rng.standard_normal(n), p, g, "upper")
    assert b["sufficient"]
    q = sst.norm.ppf(p)
    hits = 0
    reps = 4000
    x = np.sort(rng.standard_normal((reps, n)), axis=1)
    hits = np.mean(x[:, b["rank"] - 1] >= q)
    se = math.sqrt(b["achieved_confidence"] * (1 - b["achieved_confidence"]) / reps)
    assert abs(hits - b["achieved_confidence"]) < 4 * se
    assert b["achieved_confidence"] >= g


def test_tolerance_bound_picks_the_stated_order_statistic():
    rng = np.random.default_rng(3)
    v = rng.permutation(np.arange(1.0, 301.0))  # X(k) = k
    up = stats.tolerance_bound(v, 0.95, 0.9, "upper")
    lo = stats.tolerance_bound(v, 0.95, 0.9, "lower")
    two = stats.tolerance_bound(v, 0.95, 0.9, "two")
    assert up["upper"] == up["rank"]
    assert lo["lower"] == lo["rank"] == 301 - up["rank"]
    assert (two["lower"], two["upper"]) == (two["rank"], 301 - two["rank"])


def test_too_few_runs_says_so_with_the_number_needed():
    b = stats.tolerance_bound(np.arange(500.0), 0.9973, 0.95, "upper")
    assert not b["sufficient"] and np.isnan(b["upper"])
    assert b["runs_needed"] == 1109 and "1109 runs are needed" in b["statement"]
    t = stats.tolerance_bound(np.arange(1500.0), 0.9973, 0.95, "two")
    assert not t["sufficient"] and t["runs_needed"] == 1756
    assert stats.tolerance_bound(np.arange(1500.0), 0.9973, 0.95, "upper")["sufficient"]
    assert not stats.tolerance_bound([], 0.9, 0.9)["sufficient"]


def test_max_coverage_inverts_runs_needed():
    for n in (59, 192, 500, 1109):
        c1, c2 = stats.max_coverage(n, 0.95, "one"), stats.max_coverage(n, 0.95, "two")
        assert 1 - c1 ** n == pytest.approx(0.95)
        assert sst.binom.cdf(n - 2, n, c2) == pytest.approx(0.95)
        assert stats.runs_needed(c1 - 1e-9, 0.95, "one") <= n < stats.runs_needed(c1 + 1e-6, 0.95, "one")
    assert stats.max_coverage(500, 0.95) < 0.9973 < stats.max_coverage(1109, 0.95)


# ----------------------------------------------------------------------------- failures


def test_clopper_pearson_against_the_beta_quantiles_and_its_definition():
    for k, n in [(0, 50), (3, 50), (25, 50), (50, 50), (120, 500)]:
        lo, hi = stats.clopper_pearson(k, n, 0.95)
        ref_lo = 0.0 if k == 0 else sst.beta.ppf(0.025, k, n - k + 1)
        ref_hi = 1.0 if k == n else sst.beta.ppf(0.975, k + 1, n - k)
        assert lo == pytest.approx(ref_lo, abs=1e-9) and hi == pytest.approx(ref_hi, abs=1e-9)
        if k > 0:  # P[X >= k | lo] = 2.5 %
            assert sst.binom.sf(k - 1, n, lo) == pytest.approx(0.025, rel=1e-5)
        if k < n:  # P[X <= k | hi] = 2.5 %
            assert sst.binom.cdf(k, n, hi) == pytest.approx(0.025, rel=1e-5)


def test_failure_rate_and_reasons_from_a_dataset(tmp_path):
    df = S.make_runs(200, fail_every=8)
    df.loc[df.index[::50], "status"] = "guidance_not_converged"
    S.write_dataset(tmp_path / "d", df)
    ds = stats.load(tmp_path / "d")
    fr = stats.failure_rate(ds)
    k = int((df["status"] != "ok").sum())
    assert (fr["n_runs"], fr["n_failed"], fr["n_ok"]) == (200, k, 200 - k)
    assert (fr["ci_low"], fr["ci_high"]) == pytest.approx(stats.clopper_pearson(k, 200))
    by = stats.failures_by_reason(ds)
    vc = df["status"].value_counts()
    assert by["count"].to_dict() == vc.to_dict()
    assert by.index[0] == "ok"
    assert by["fraction"].sum() == pytest.approx(1.0)


# ----------------------------------------------------------------------------- summary, reader


def test_reader_joins_parts_and_summary_matches_numpy_over_ok_runs(tmp_path):
    df = S.make_runs(150, fail_every=7)
    S.write_dataset(tmp_path / "d", df.sample(frac=1.0, random_state=0), chunk=40)  # shuffled, 4 parts
    assert len(list((tmp_path / "d" / "runs").glob("part-*.parquet"))) == 4
    d = stats.load(tmp_path / "d")
    runs, man = d.runs, d.manifest
    assert runs["run_id"].tolist() == list(range(150)) and man["dataset_version"] == 1
    sm = stats.summary(tmp_path / "d", ["eps_vk", "time_of_flight"])
    ok = df[df["status"] == "ok"]
    for c in ("eps_vk", "time_of_flight"):
        x = ok[c].to_numpy()
        assert sm.loc[c, "n"] == x.size
        assert sm.loc[c, "mean"] == pytest.approx(x.mean())
        assert sm.loc[c, "std"] == pytest.approx(x.std(ddof=1))
        for p in stats.PERCENTILES:
            assert sm.loc[c, f"p{p:g}"] == pytest.approx(np.percentile(x, p))
        assert sm.loc[c, "min"] == x.min() and sm.loc[c, "max"] == x.max()
        assert sm.loc[c, "mean+3sigma"] == pytest.approx(x.mean() + 3 * x.std(ddof=1))
    assert sm.loc["time_of_flight", "nominal"] == 201.0
    assert sm.loc["time_of_flight", "min"] > 0  # the failed runs' -5000 is not an insertion


def test_one_reader_for_every_dataset_and_an_empty_runs_directory_is_no_dataset(tmp_path, capsys):
    # mc.dataset.load_dataset is the one reader: the statistics read the same table, and only the part files
    import mc
    from mc.cli import main
    from mc.errors import InputError

    df = S.make_runs(30, fail_every=4)
    d = S.write_dataset(tmp_path / "d", df, chunk=8)
    pd.DataFrame({"x": [1.0]}).to_parquet(d / "runs" / "notes.parquet")  # not a part: not read
    pd.testing.assert_frame_equal(stats.load(d).runs.drop(columns=["status", "reason"]),
                                  mc.load_dataset(d).drop(columns=["status", "reason"]), check_dtype=False)
    assert len(mc.load_dataset(d)) == 30 and "x" not in mc.load_dataset(d)
    # a campaign whose first part is not written yet: an error naming the directory, not a 0-run dataset
    e = S.write_dataset(tmp_path / "e", df)
    for f in (e / "runs").iterdir():
        f.unlink()
    for read in (mc.load_dataset, stats.load):
        with pytest.raises(InputError, match="no run is written yet"):
            read(e)
    assert main(["report", str(e)]) == 2 and "no run is written yet" in capsys.readouterr().err
    # a dataset that plans no run at all is one: an empty table with the schema's columns
    z = S.write_dataset(tmp_path / "z", df.head(0))
    assert len(mc.load_dataset(z)) == 0 and "eps_vk" in mc.load_dataset(z) and len(stats.load(z).runs) == 0
    # neither a manifest nor a part: not a dataset
    (tmp_path / "n" / "runs").mkdir(parents=True)
    with pytest.raises(InputError, match="holds no campaign dataset"):
        mc.load_dataset(tmp_path / "n")
    with pytest.raises(FileNotFoundError):
        mc.load_dataset(tmp_path / "missing")


def test_summary_of_degenerate_columns():
    df = S.make_runs(5)
    df["eps_rm"] = 0.25
    df.loc[1:, "status"] = "ground_impact"
    sm = stats.summary(stats.from_frame(df, S.manifest_for(df)), ["eps_rm", "eps_vk"])
    assert sm.loc["eps_vk", "n"] == 1 and np.isnan(sm.loc["eps_vk", "std"])
    assert "one value" in sm.loc["eps_vk", "note"]
    df.loc[:, "status"] = "ok"
    sm = stats.summary(stats.from_frame(df, S.manifest_for(df)), ["eps_rm"])
    assert sm.loc["eps_rm", "std"] == 0 and sm.loc["eps_rm", "note"] == "constant"


# ----------------------------------------------------------------------------- requirements


def brute_requirement(df, out, lo, hi, use_abs, p, g):
    ok = df["status"] == "ok"
    x = df[out].abs() if use_abs else df[out]
    meets = ok & (x >= (lo if lo is not None else -np.inf)) & (x <= (hi if hi is not None else np.inf))
    n, v = len(df), int((~meets).sum())
    P, G = Fraction(p).limit_denominator(100000), Fraction(g).limit_denominator(100000)
    shown = exact_cdf(n - v - 1, n, P) >= G
    possible = exact_cdf(n - 1, n, P) >= G
    violated = v > 0 and exact_cdf(n - v, n, P) < 1 - G
    if shown:
        return v, "PASS"
    if violated:
        return v, "FAIL"
    return v, "NOT DEMONSTRATED" if possible else "INSUFFICIENT RUNS"


@pytest.mark.parametrize("req", [
    {"name": "a", "output": "eps_vk", "abs": True, "max": 25.0, "coverage": 0.9, "confidence": 0.9},
    {"name": "b", "output": "eps_vk", "abs": True, "max": 35.0, "coverage": 0.95, "confidence": 0.9},
    {"name": "c", "output": "perigee_alt", "min": 218e3, "coverage": 0.9, "confidence": 0.95},
    {"name": "d", "output": "perigee_alt", "min": 200e3, "coverage": 0.9973, "confidence": 0.95},
    {"name": "e", "output": "eps_rm", "min": -0.15, "max": 0.2, "coverage": 0.8, "confidence": 0.95},
    {"name": "f", "output": "eps_vk", "abs": True, "max": 30.0, "coverage": 0.96, "confidence": 0.9},
    {"name": "g", "output": "eps_rm", "max": 0.1, "coverage": 0.9973, "confidence": 0.95},
])
def test_requirements_against_exact_binomial_with_failures_counted(req):
    df = S.make_runs(250, fail_every=25)
    ds = stats.from_frame(df, S.manifest_for(df, requirements=[req]))
    r = stats.evaluate_requirements(ds).iloc[0]
    v, verdict = brute_requirement(df, req["output"], req.get("min"), req.get("max"), req.get("abs", False),
                                   req["coverage"], req["confidence"])
    assert r["n_violations"] == v and r["verdict"] == verdict
    assert r["n_failed"] == 10 and r["n_violations"] >= 10
    needed = stats.runs_needed(req["coverage"], req["confidence"])
    assert r["runs_needed"] == needed
    if len(df) >= needed:
        # the order statistic used agrees with the count: inside the limit iff PASS
        if "max" in req and "min" not in req:
            assert (r["bound"] <= req["max"]) == (verdict == "PASS")
        elif "min" in req and "max" not in req:
            assert (r["bound"] >= req["min"]) == (verdict == "PASS")
        else:
            assert (r["bound"] <= 0) == (verdict == "PASS")
    else:
        assert r["rank"] is None and np.isnan(r["bound"])
    # and the one-sided Clopper-Pearson bounds on P(meet) agree with the exact sums
    assert (r["p_lower"] >= req["coverage"]) == (verdict == "PASS")
    assert (r["p_upper"] < req["coverage"]) == (verdict == "FAIL")
    assert r["passed"] == (verdict == "PASS")


def test_failed_runs_turn_a_pass_into_a_fail():
    df = S.make_runs(400)
    req = {"name": "vk", "output": "eps_vk", "abs": True, "max": 1e6, "coverage": 0.99, "confidence": 0.9}
    ds = stats.from_frame(df, S.manifest_for(df))
    assert stats.evaluate_requirement(req, ds)["verdict"] == "PASS"
    # 400 clean runs cannot show 99.73 % / 95 % (1,109 needed) -- and nothing is shown violated
    r = stats.evaluate_requirement(dict(req, coverage=0.9973, confidence=0.95), ds)
    assert r["verdict"] == "INSUFFICIENT RUNS" and not r["passed"] and r["runs_needed"] == 1109
    assert "1109 runs are needed" in r["explanation"]
    df.loc[df.index[:8], "status"] = "propellant_depleted"  # outputs still tiny: the state at failure
    df.loc[df.index[:8], "eps_vk"] = 0.0
    r = stats.evaluate_requirement(req, stats.from_frame(df, S.manifest_for(df)))
    assert r["verdict"] == "FAIL" and r["n_violations"] == 8 and r["n_violations_ok"] == 0


def test_requirement_on_a_missing_output_is_not_evaluated():
    df = S.make_runs(20).drop(columns=["perigee_alt"])
    r = stats.evaluate_requirement({"output": "perigee_alt", "min": 2e5}, stats.from_frame(df))
    assert r["verdict"] == "NOT EVALUATED" and "not in the dataset" in r["explanation"]


# ----------------------------------------------------------------------------- correlations


def constructed():
    rng = np.random.default_rng(11)
    n = 400
    x = rng.standard_normal(n)
    u = rng.standard_normal(n)
    df = pd.DataFrame({"run_id": np.arange(n), "status": "ok", "reason": "",
                       "in_x": x, "in_u": u, "in_const": 5.0,
                       "lin": 2 * x + 1,                # Pearson 1
                       "neg": -3 * x,                   # Pearson -1
                       "cube": x ** 3,                  # Spearman 1, Pearson < 1
                       "mix": 0.6 * x + 0.8 * u})       # Pearson ~0.6 with x, ~0.8 with u
    man = {"inputs": [{"column": c, "unit": "-"} for c in ("in_x", "in_u", "in_const")],
           "outputs": [{"name": c, "unit": "-"} for c in ("lin", "neg", "cube", "mix")]}
    return df, man


def test_correlations_known_values_and_against_pandas_and_scipy():
    df, man = constructed()
    # failed runs with garbage outputs must not change anything
    bad = df.head(30).copy()
    bad["status"] = "non_finite_state"
    bad[["lin", "neg", "cube", "mix"]] = 1e9
    bad["run_id"] += 1000
    ds = stats.from_frame(pd.concat([df, bad], ignore_index=True), man)
    cols = ["lin", "neg", "cube", "mix"]
    P = stats.correlation_matrix(ds, cols=cols, method="pearson")
    Sp = stats.correlation_matrix(ds, cols=cols, method="spearman")
    assert P.loc["in_x", "lin"] == pytest.approx(1.0) and P.loc["in_x", "neg"] == pytest.approx(-1.0)
    assert Sp.loc["in_x", "cube"] == pytest.approx(1.0) and P.loc["in_x", "cube"] < 0.95
    assert P.loc["in_x", "mix"] == pytest.approx(0.6, abs=0.08) and P.loc["in_u", "mix"] == pytest.approx(0.8, abs=0.08)
    assert P.loc["in_const"].isna().all()  # constant input: undefined, not zero
    ref = df[["in_x", "in_u", "in_const"] + cols].corr()
    pd.testing.assert_frame_equal(P.loc[["in_x", "in_u"], cols], ref.loc[["in_x", "in_u"], cols],
                                  check_names=False)
    for i in ("in_x", "in_u"):
        for o in cols:
            assert P.loc[i, o] == pytest.approx(sst.pearsonr(df[i], df[o]).statistic, abs=1e-12)
            assert Sp.loc[i, o] == pytest.approx(sst.spearmanr(df[i], df[o]).statistic, abs=1e-12)
    oo = stats.output_correlation(ds, cols, "spearman")
    pd.testing.assert_frame_equal(oo, df[cols].corr("spearman"), check_names=False)


def test_r_critical_is_the_5_percent_threshold():
    n = 500
    rc = stats.r_critical(n)
    t = rc * math.sqrt((n - 2) / (1 - rc * rc))
    assert 2 * sst.t.sf(t, n - 2) == pytest.approx(0.05, rel=1e-9)
    assert rc == pytest.approx(0.0877, abs=1e-3)


def test_strongest_pairs_and_thesis_mapping():
    df = S.make_runs(300)
    ds = stats.from_frame(df, S.manifest_for(df))
    sp = stats.strongest_pairs(ds, 3)
    assert sp.iloc[0]["r"] == pytest.approx(1.0) or abs(sp.iloc[0]["r"]) > 0.9
    assert {"vehicle.liftoff_mass_kg", "vehicle.stage[1].isp_s"} <= set(sp["input"])
    long = stats.thesis_correlation_comparison(ds)
    assert len(long) == 9 * 6
    row = long[(long["input"] == "Isp") & (long["output"] == "eps_vl")].iloc[0]
    assert row["column"] == "vehicle.stage[1].isp_s" and row["this"] == pytest.approx(-1.0)
    assert row["thesis"] == -0.03 and row["difference"] == pytest.approx(row["this"] + 0.03)
    w = stats.thesis_matrix_side_by_side(ds)
    assert w.shape == (9, 6) and w.loc["m0", "time_of_flight"].endswith("/ +0.76")


# ----------------------------------------------------------------------------- comparison


def test_compare_pairs_runs_with_the_same_inputs():
    a = S.make_runs(200, fail_every=20)
    b = a.copy()
    b["status"] = "ok"
    b["eps_vk"] = a["eps_vk"] * 0.5
    A = stats.from_frame(a, S.manifest_for(a, name="A"))
    B = stats.from_frame(b, S.manifest_for(b, name="B"))
    res = stats.compare_datasets(A, B)
    assert res["pairing"].loc[0, "paired"] == 190  # ok in both
    ok = a["status"] == "ok"
    d = (b.loc[ok, "eps_vk"] - a.loc[ok, "eps_vk"])
    assert res["paired"].loc["eps_vk", "mean_diff"] == pytest.approx(d.mean())
    assert res["paired"].loc["eps_vk", "std_diff"] == pytest.approx(d.std())
    assert res["paired"].loc["eps_rm", "max_diff"] == 0.0
    ks = sst.ks_2samp(a.loc[ok, "eps_vk"], b["eps_vk"])
    assert res["ks"].loc["eps_vk", "ks_statistic"] == pytest.approx(ks.statistic)
    assert res["ks"].loc["eps_vk", "p_value"] == pytest.approx(ks.pvalue)
    assert res["status"].loc["propellant_depleted", "ok"] == 10
    # different sampled inputs: nothing is paired
    c = S.make_runs(200, seed=99)
    res2 = stats.compare_datasets(A, stats.from_frame(c, S.manifest_for(c, name="C")))
    assert res2["pairing"].loc[0, "paired"] == 0 and res2["paired"].empty
