"""Sensitivity designs and indices (mc.analysis.sensitivity, stats.sensitivity) against known answers.

The datasets here are written by the engine's own part writer (``engine.write_part``)
from the inputs a parsed campaign draws (``Campaign.sample``: the design the
engine would fly), with outputs that are known functions of those inputs
(Ishigami, linear), so the indices read back through ``stats.sensitivity`` have
analytic values.
"""
import json
import math
from pathlib import Path

import numpy as np
import pytest

from core.params import OUT_DTYPE, OUTPUTS, STATUS, STATUS_MISSED
from mc import dataset as dsm
from mc.analysis import stats
from mc.inputs.campaign import parse_campaign
from mc.engine.worker import write_part
from mc.errors import InputError

from fixtures.cli import mc_in_process
from fixtures.session import PROCESSES

ROOT = Path(__file__).resolve().parents[1]
NOMINAL = ROOT / "campaigns" / "thesis-mc-nominal.toml"
A_ISH, B_ISH = 7.0, 0.1
#: the Ishigami function's indices for a = 7, b = 0.1 (Saltelli et al. 2008, Global Sensitivity Analysis)
ISHIGAMI_S1 = (0.3139, 0.4424, 0.0)
ISHIGAMI_ST = (0.5576, 0.4424, 0.2437)
#: three parameters whose nominal is 0, dispersed U(-pi, pi): the Ishigami inputs
ISH_PATHS = ("release.x_m", "release.z_m", "release.velocity_m_s.z")


def campaign_text(sampling="sobol-indices", table="base_samples = 4096", paths=ISH_PATHS, extra="", seed=11):
    disp = "".join(f"""
[[dispersion]]
name = "x{i + 1}"
path = "{p}"
distribution = {{ dist = "uniform", low = {-math.pi!r}, high = {math.pi!r} }}
""" for i, p in enumerate(paths))
    return f"""
schema_version = 1
name = "ishigami"
scenario = "{NOMINAL}"
seed = {seed}
sampling = "{sampling}"
chunk_size = 4096
[sensitivity]
{table}
{disp}
{extra}
"""


def ishigami(x1, x2, x3, a=A_ISH, b=B_ISH):
    return np.sin(x1) + a * np.sin(x2) ** 2 + b * x3 ** 4 * np.sin(x1)


def write_design_dataset(path, camp, outputs_of):
    """Write ``camp``'s design as a dataset: inputs from ``camp.sample()``, outputs from ``outputs_of``.

    ``outputs_of(X)`` gets the factor values ``(runs, D)`` and returns ``(outputs dict, status codes)``.
    """
    values, seeds = camp.sample()
    inputs = camp.inputs()
    X = np.column_stack([values[d.columns()[0][0]] for d in camp.dispersions])
    outs, status = outputs_of(X)
    rec = np.zeros(camp.runs, dtype=OUT_DTYPE)
    for k, v in outs.items():
        rec[k] = v
    rec["status"] = status
    path = Path(path)
    (path / dsm.RUNS).mkdir(parents=True)
    for k in range(camp.n_chunks):
        ids = camp.chunk_ids(k)
        write_part(path, k, inputs, ids, {c: v[ids] for c, v in values.items()}, seeds[ids], rec[ids], {}, [])
    man = {"dataset_version": dsm.DATASET_VERSION, **camp.manifest_fields(),
           "outputs": [{"name": n, "unit": u, "description": d} for n, u, d in OUTPUTS],
           "status_names": {str(c): s for c, s in STATUS.items()}, "complete": True}
    dsm.write_manifest(path, man)
    return path


def _ish_outputs(fail=None):
    def f(X):
        y = ishigami(X[:, 0], X[:, 1], X[:, 2])
        status = np.zeros(len(y), dtype=np.int32)
        out = {"time_of_flight": y, "eps_rl": X[:, 0] + 2.0 * X[:, 1]}
        if fail is not None:
            bad = fail(X)
            status[bad] = STATUS_MISSED
            for v in out.values():
                v[bad] = -5000.0  # the state at a failure: must not be used
        return out, status
    return f


def _close(est, conf, exact, floor=0.012):
    """Estimate within its own 95 % interval (widened by 50 %, and a floor for near-zero intervals)."""
    return abs(est - exact) <= 1.5 * conf + floor


@pytest.fixture(scope="module")
def ishigami_ds(tmp_path_factory):
    camp = parse_campaign(campaign_text(), "ishigami.toml")
    assert camp.runs == 4096 * (3 + 2)
    return stats.load(write_design_dataset(tmp_path_factory.mktemp("ish") / "ds", camp, _ish_outputs()))


@pytest.mark.flight_free
def test_ishigami_indices_through_the_dataset(ishigami_ds):
    res = stats.sensitivity(ishigami_ds)
    t = res.table("time_of_flight")
    assert list(t.index) == ["x1", "x2", "x3"]
    for j, name in enumerate(t.index):
        r = t.loc[name]
        assert _close(r.S1, r.S1_conf, ISHIGAMI_S1[j]), (name, r.S1, r.S1_conf)
        assert _close(r.ST, r.ST_conf, ISHIGAMI_ST[j]), (name, r.ST, r.ST_conf)
        assert 0 < r.S1_conf < 0.05 and 0 < r.ST_conf < 0.05
    # a linear output x1 + 2 x2 of equal-variance inputs: S1 = ST = 1/5, 4/5, 0
    lin = res.table("eps_rl")
    for name, exact in zip(("x1", "x2", "x3"), (0.2, 0.8, 0.0)):
        assert _close(lin.loc[name].S1, lin.loc[name].S1_conf, exact)
        assert _close(lin.loc[name].ST, lin.loc[name].ST_conf, exact)
    o = res.outputs.set_index("output")
    assert o.loc["time_of_flight", "n_failed"] == 0 and o.loc["time_of_flight", "blocks_used"] == 4096
    assert "whole design" in o.loc["time_of_flight", "treatment"]
    assert "every run of the design has a value" in res.statement("time_of_flight")
    # the failure indicator has no failure to apportion; a constant output neither
    assert "no failed run" in o.loc["failed", "note"]
    assert "constant" in o.loc["eps_vm", "note"] and res.table("eps_vm").S1.isna().all()
    # same dataset, same intervals (the bootstrap is seeded from the campaign seed)
    again = stats.sensitivity(ishigami_ds)
    assert again.indices.equals(res.indices)


def _restricted_ishigami(c):
    """Exact Sobol' indices of Ishigami with x1 ~ U(-pi, c) (x2, x3 ~ U(-pi, pi)).

    Y = sin x1 (1 + b x3^4) + a sin^2 x2: with s = sin x1, g = 1 + b x3^4,
    V1 = E[g]^2 Var s, V2 = a^2 / 8, V3 = E[s]^2 Var g, V13 = Var s Var g.
    """
    lo, a, b, pi = -math.pi, A_ISH, B_ISH, math.pi
    w = c - lo
    ms = (math.cos(lo) - math.cos(c)) / w
    ms2 = 0.5 - (math.sin(2 * c) - math.sin(2 * lo)) / (4 * w)
    vs = ms2 - ms ** 2
    mg = 1 + b * pi ** 4 / 5
    vg = b ** 2 * (pi ** 8 / 9 - pi ** 8 / 25)
    V1, V2, V3, V13 = mg ** 2 * vs, a ** 2 / 8, ms ** 2 * vg, vs * vg
    V = V1 + V2 + V3 + V13
    return (V1 / V, V2 / V, V3 / V), ((V1 + V13) / V, V2 / V, (V3 + V13) / V)


@pytest.mark.flight_free
def test_restricted_ishigami_reference_reduces_to_the_known_indices():
    s1, st = _restricted_ishigami(math.pi)
    assert np.allclose(s1, ISHIGAMI_S1, atol=1e-4) and np.allclose(st, ISHIGAMI_ST, atol=1e-4)


@pytest.mark.flight_free
def test_failed_runs_in_a_product_region_give_the_indices_conditional_on_success(tmp_path):
    c = 1.0  # runs with x1 > 1 "fail": the success region is a product set (an interval of x1)
    camp = parse_campaign(campaign_text(), "ishigami.toml")
    ds = stats.load(write_design_dataset(tmp_path / "ds", camp, _ish_outputs(lambda X: X[:, 0] > c)))
    res = stats.sensitivity(ds)
    o = res.outputs.set_index("output")
    tof = o.loc["time_of_flight"]
    n_fail = int(np.count_nonzero(ds.runs["status"] != "ok"))
    assert tof.n_failed == n_fail > 0 and tof.n_missing == n_fail
    # a block is complete exactly when A_i and B_i succeed: no cross failure
    assert tof.cross_failures == 0
    p = (c + math.pi) / (2 * math.pi)
    assert abs(tof.blocks_used / 4096 - p * p) < 0.03
    assert "conditional" in tof.treatment and "approximate" not in tof.treatment
    assert f"{n_fail} of {camp.runs} runs have no value" in res.statement("time_of_flight")
    assert f"{tof.blocks_used} of 4096 base samples" in res.statement("time_of_flight")
    s1, st = _restricted_ishigami(c)
    t = res.table("time_of_flight")
    for j, name in enumerate(("x1", "x2", "x3")):
        assert _close(t.loc[name].S1, t.loc[name].S1_conf, s1[j]), (name, t.loc[name].S1, s1[j])
        assert _close(t.loc[name].ST, t.loc[name].ST_conf, st[j]), (name, t.loc[name].ST, st[j])
    # the failure indicator 1{x1 > c} depends on x1 alone: S1 = ST = 1 for x1, exactly 0 for the others
    f = res.table("failed")
    assert _close(f.loc["x1"].S1, f.loc["x1"].S1_conf, 1.0) and _close(f.loc["x1"].ST, f.loc["x1"].ST_conf, 1.0)
    assert (f.loc[["x2", "x3"], ["S1", "ST"]].to_numpy() == 0).all()


@pytest.mark.flight_free
def test_failures_driven_by_a_combination_of_inputs_are_flagged(tmp_path):
    camp = parse_campaign(campaign_text(table="base_samples = 256"), "ishigami.toml")
    ds = stats.load(write_design_dataset(tmp_path / "ds", camp,
                                         _ish_outputs(lambda X: X[:, 0] + X[:, 1] > 2.0)))
    o = stats.sensitivity(ds).outputs.set_index("output").loc["time_of_flight"]
    assert o.cross_failures > 0 and "approximate" in o.treatment


@pytest.mark.flight_free
def test_every_run_failed_computes_nothing_for_continuous_outputs(tmp_path):
    camp = parse_campaign(campaign_text(table="base_samples = 64"), "ishigami.toml")
    ds = stats.load(write_design_dataset(tmp_path / "ds", camp, _ish_outputs(lambda X: X[:, 0] > -10)))
    res = stats.sensitivity(ds)
    o = res.outputs.set_index("output")
    assert "not computed" in o.loc["time_of_flight", "note"] and res.table("time_of_flight").S1.isna().all()
    assert "every run failed" in o.loc["failed", "note"]


@pytest.mark.flight_free
def test_second_order_indices_of_ishigami(tmp_path):
    # S2(x1, x3) = V13 / V = 0.2437 - 0 (ST3 - S13); the other pairs have no interaction
    camp = parse_campaign(campaign_text(table="base_samples = 4096\nsecond_order = true"), "ishigami.toml")
    assert camp.runs == 4096 * (2 * 3 + 2)
    res = stats.sensitivity(write_design_dataset(tmp_path / "ds", camp, _ish_outputs()))
    s2 = res.second_order[res.second_order.output == "time_of_flight"].set_index(["input_1", "input_2"])
    for pair, exact in ((("x1", "x2"), 0.0), (("x1", "x3"), ISHIGAMI_ST[2]), (("x2", "x3"), 0.0)):
        r = s2.loc[pair]
        assert abs(r.S2 - exact) <= 1.5 * r.S2_conf + 0.02, (pair, r.S2, r.S2_conf)
    t = res.table("time_of_flight")
    assert _close(t.loc["x1"].S1, t.loc["x1"].S1_conf, ISHIGAMI_S1[0])


def _morris_exact(f, d, p, j):
    """Exact mu*, mu of factor j: the mean of |EE|, EE over every pair of grid points one step apart in x_j.

    Morris (1991): an elementary effect of a p-level design (step Delta = p / (2 (p - 1)) of the grid) is a
    draw from the uniform distribution over the pairs with x_j in the lower p / 2 levels and the other
    factors anywhere on the grid.  Levels map to the quantiles (k + 1/2) / p, here of U(-pi, pi).
    """
    import itertools

    q = (np.arange(p) + 0.5) / p
    x = -math.pi + 2 * math.pi * q
    half = p // 2
    ee = []
    for combo in itertools.product(range(p), repeat=d - 1):
        for k in range(half):
            lo = list(combo[:j]) + [k] + list(combo[j:])
            hi = list(lo)
            hi[j] = k + half
            ee.append((f(*x[hi]) - f(*x[lo])) / (p / (2 * (p - 1))))
    ee = np.array(ee)
    return np.abs(ee).mean(), ee.mean()


@pytest.mark.flight_free
def test_morris_mu_star_of_ishigami(tmp_path):
    camp = parse_campaign(campaign_text("morris", "trajectories = 1000\nlevels = 4"), "ishigami.toml")
    assert camp.runs == 1000 * 4
    res = stats.sensitivity(write_design_dataset(tmp_path / "ds", camp, _ish_outputs()))
    t = res.table("time_of_flight")
    for j, name in enumerate(("x1", "x2", "x3")):
        mu_star, mu = _morris_exact(ishigami, 3, 4, j)
        r = t.loc[name]
        assert abs(r.mu_star - mu_star) <= 1.5 * r.mu_star_conf + 0.02 * mu_star, (name, r.mu_star, mu_star)
    # x3 enters as b x3^4 sin x1: effects of both signs (with sin x1), mu ~ 0 while mu* is large
    assert abs(t.loc["x3"].mu) < 0.1 * t.loc["x3"].mu_star and t.loc["x3"].mu_star > 3
    # x2 enters as sin^2 x2, of period pi: a Morris step moves an input by half its probability range,
    # pi for U(-pi, pi), so every elementary effect of x2 is 0 (the reference says so too): Morris' aliasing
    assert _morris_exact(ishigami, 3, 4, 1)[0] < 1e-12 and t.loc["x2"].mu_star < 1e-12
    # linear output: every elementary effect is exact, sigma 0
    lin = res.table("eps_rl")
    for name, b in zip(("x1", "x2", "x3"), (1.0, 2.0, 0.0)):
        step = 2 * math.pi / 2  # a step moves the quantile by 1/2: pi for U(-pi, pi)
        assert lin.loc[name].mu_star == pytest.approx(b * step / (4 / 6), rel=1e-9, abs=1e-9)
        assert lin.loc[name].sigma == pytest.approx(0.0, abs=1e-9)


@pytest.mark.flight_free
def test_morris_levels_are_quantile_midpoints():
    camp = parse_campaign(campaign_text("morris", "trajectories = 10\nlevels = 6"), "ishigami.toml")
    values, _ = camp.sample()
    got = np.unique(values["release.x_m"])
    assert np.allclose(got, -math.pi + 2 * math.pi * (np.arange(6) + 0.5) / 6, rtol=0, atol=1e-12)


@pytest.mark.flight_free
def test_noise_seeds_follow_the_design_blocks():
    camp = parse_campaign(campaign_text(table="base_samples = 8"), "ishigami.toml")
    _, seeds = camp.sample()
    S = seeds.reshape(8, 5)  # A, AB_1, AB_2, AB_3, B
    assert (S[:, :4] == S[:, :1]).all() and (S[:, 4] != S[:, 0]).all()
    assert len(np.unique(S[:, 0])) == 8 and len(np.unique(S[:, 4])) == 8
    m = parse_campaign(campaign_text("morris", "trajectories = 6\nlevels = 4"), "ishigami.toml")
    _, ms = m.sample()
    assert (ms.reshape(6, 4) == ms.reshape(6, 4)[:, :1]).all() and len(np.unique(ms)) == 6


@pytest.mark.flight_free
def test_not_a_sensitivity_dataset_is_refused(tmp_path):
    from synth_dataset import make_runs, write_dataset

    p = write_dataset(tmp_path / "plain", make_runs(50))
    with pytest.raises(InputError, match="not a sensitivity design"):
        stats.sensitivity(p)


@pytest.mark.flight_free
def test_incomplete_or_tampered_dataset_is_refused(tmp_path):
    camp = parse_campaign(campaign_text(table="base_samples = 64"), "ishigami.toml")
    p = write_design_dataset(tmp_path / "ds", camp, _ish_outputs())
    loaded = stats.load(p)
    runs, man = loaded.runs, loaded.manifest
    with pytest.raises(InputError, match="holds 300"):
        stats.sensitivity(stats.from_frame(runs.iloc[:300], man, str(p)))
    swapped = runs.copy()
    swapped.loc[[1, 2], "release.x_m"] = swapped.loc[[2, 1], "release.x_m"].to_numpy()
    with pytest.raises(InputError, match="not a sobol-indices design"):
        stats.sensitivity(stats.from_frame(swapped, man, str(p)))


# ---------------------------------------------------------------------------------- campaign files
@pytest.mark.parametrize("sampling,table,extra,key,msg", [
    ("sobol-indices", "base_samples = 1000", "", "sensitivity.base_samples", "power of two"),
    ("sobol-indices", "base_samples = 4", "", "sensitivity.base_samples", "too small"),
    ("sobol-indices", "base_samples = 8\nsecond_order = true", "", "sensitivity.base_samples", "second-order"),
    ("sobol-indices", "", "", "sensitivity.base_samples", "missing"),
    ("sobol-indices", "base_samples = 64\nsecnd_order = true", "", "sensitivity.secnd_order", "unknown key"),
    ("sobol-indices", "base_samples = 64\nsecond_order = 1", "", "sensitivity.second_order", "true or false"),
    ("morris", "trajectories = 1", "", "sensitivity.trajectories", ">= 2"),
    ("morris", "trajectories = 10\nlevels = 5", "", "sensitivity.levels", "even"),
    ("sobol-indices", "base_samples = 64", "runs = 100", "runs", "has 320 runs"),
    ("sobol-indices", "base_samples = 64",
     '[correlation]\nnames = ["x1", "x2"]\nmatrix = [[1.0, 0.5], [0.5, 1.0]]', "correlation", "independent"),
    ("sobl-indices", "base_samples = 64", "", "sampling", "must be one of"),
])
@pytest.mark.flight_free
def test_bad_sensitivity_campaigns(tmp_path, sampling, table, extra, key, msg):
    text = campaign_text(sampling, table)
    if extra.startswith("runs"):
        text = text.replace("seed = 11", "seed = 11\n" + extra)
    else:
        text += extra
    with pytest.raises(InputError) as e:
        parse_campaign(text, "c.toml")
    assert e.value.key == key and msg in e.value.message, e.value.line()


@pytest.mark.flight_free
def test_sensitivity_table_without_a_sensitivity_method_is_refused():
    text = campaign_text("random", "base_samples = 64").replace("seed = 11", "seed = 11\nruns = 10")
    with pytest.raises(InputError, match=r"only used with sampling = 'sobol-indices' or 'morris'"):
        parse_campaign(text, "c.toml")


@pytest.mark.flight_free
def test_runs_given_and_consistent_is_accepted():
    text = campaign_text(table="base_samples = 64").replace("seed = 11", "seed = 11\nruns = 320")
    assert parse_campaign(text, "c.toml").runs == 320


@pytest.mark.flight_free
def test_cli_bad_input_exit_2_and_nothing_written(tmp_path):
    bad = tmp_path / "c.toml"
    bad.write_text(campaign_text(table="base_samples = 1000"))
    out = tmp_path / "out"
    p = mc_in_process("run", bad, "--out", out, cwd=ROOT)
    assert p.returncode == 2, p.stderr
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "sensitivity.base_samples" in lines[0] and "power of two" in lines[0]
    assert not out.exists()
    good = tmp_path / "g.toml"
    good.write_text(campaign_text(table="base_samples = 64"))
    p = mc_in_process("run", good, "--out", out, "--runs", "10", cwd=ROOT)
    assert p.returncode == 2 and "--runs" in p.stderr and "320 runs" in p.stderr and not out.exists()


# ---------------------------------------------------------------------------------- flown designs
def _flown(tmp_path, name="sens", sampling="sobol-indices", table="base_samples = 8", runs=40):
    from conftest import write_campaign

    p = write_campaign(tmp_path, name=name, runs=runs, seed=5, sampling=sampling, chunk=8, requirement=False,
                       extra=f"[sensitivity]\n{table}\n")
    return p


def _parts(d):
    return {f.name: f.read_bytes() for f in sorted((Path(d) / "runs").glob("part-*.parquet"))}


@pytest.mark.xdist_group(PROCESSES)
@pytest.mark.slow
def test_sensitivity_campaign_bit_identical_across_jobs_backends_resume_and_rerun(tmp_path, capsys):
    import mc
    from mc.cli import main

    camp = _flown(tmp_path)
    ref = tmp_path / "j1"
    res = mc.run_campaign(camp, ref, jobs=1)
    assert res.n_runs == 40 and res.complete
    man = dsm.read_manifest(ref)
    assert man["sampling"] == "sobol-indices" and man["sampling_options"] == {"base_samples": 8,
                                                                               "second_order": False}
    mc.run_campaign(camp, tmp_path / "j2", jobs=2)
    assert _parts(tmp_path / "j2") == _parts(ref)
    assert (tmp_path / "j2" / "samples.parquet").read_bytes() == (ref / "samples.parquet").read_bytes()
    # an interrupted dataset (two parts missing) resumed: the same bytes
    d = tmp_path / "resumed"
    mc.run_campaign(camp, d, jobs=1)
    for k in (1, 3):
        dsm.part_path(d, k).unlink()
    r = mc.run_campaign(camp, d, resume=True, jobs=2)
    assert r.chunks_run == 2 and _parts(d) == _parts(ref)
    pytest.importorskip("distributed")
    dd = tmp_path / "dask"
    assert main(["run", str(camp), "--out", str(dd), "--backend", "dask", "--jobs", "2", "--quiet"]) == 0
    assert _parts(dd) == _parts(ref)
    capsys.readouterr()
    df = stats.load(ref).runs
    for rid in (0, 4, 39):  # an A row, a B row, the last B row
        assert main(["rerun", str(ref), "--run", str(rid), "--json"]) == 0
        assert json.loads(capsys.readouterr().out)["reproduced"] is True
    assert df["seed"].iloc[0] == df["seed"].iloc[3] != df["seed"].iloc[4]
    res = stats.sensitivity(ref, num_resamples=100)
    assert set(res.indices["input"]) == {"m0", "mdot", "vx0"}


def test_morris_campaign_flies_and_screens(tmp_path):
    import mc

    camp = _flown(tmp_path, "morris", "morris", "trajectories = 4\nlevels = 4", runs=16)
    d = tmp_path / "m"
    mc.run_campaign(camp, d, jobs=1)
    res = stats.sensitivity(d, num_resamples=100)
    assert res.method == "morris" and len(res.indices) == 3 * len(res.outputs)


@pytest.mark.flight_free
def test_weighted_bootstrap_agrees_with_salib_analyze():
    """Point estimates equal SALib's analyze exactly; the intervals agree to the bootstrap's noise.

    With 2000 resamples the relative standard error of a bootstrap standard deviation is about
    1 / sqrt(2 x 2000) = 1.6 %, so two independent bootstraps agree within 10 % (6 of those errors).
    """
    from SALib.analyze import sobol as salib_sobol
    from SALib.sample import sobol as salib_sample

    from mc.analysis import sensitivity as sens

    problem = {"num_vars": 3, "names": ["a", "b", "c"], "bounds": [[-math.pi, math.pi]] * 3}
    X = salib_sample.sample(problem, 1024, calc_second_order=True, seed=np.random.default_rng(4))
    y = ishigami(X[:, 0], X[:, 1], X[:, 2])
    ref = salib_sobol.analyze(problem, y, calc_second_order=True, num_resamples=2000, seed=9)
    old = sens.BOOTSTRAP_CHUNK
    try:
        sens.BOOTSTRAP_CHUNK = 1024 * 37  # several chunks of 37 resample weights
        got = sens.sobol_indices(y, 3, True, 0.95, 2000, 9)
    finally:
        sens.BOOTSTRAP_CHUNK = old
    for k in ("S1", "ST"):
        assert np.array_equal(got[k], ref[k])
        assert np.allclose(got[k + "_conf"], ref[k + "_conf"], rtol=0.1)
    iu = np.triu_indices(3, 1)
    assert np.array_equal(got["S2"][iu], ref["S2"][iu])
    assert np.allclose(got["S2_conf"][iu], ref["S2_conf"][iu], rtol=0.1)


# ---------------------------------------------------------------------------------- report section
def test_report_has_a_sensitivity_section_only_for_sensitivity_campaigns(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from synth_dataset import make_runs, write_dataset

    from mc import report

    # the registered sections (the registry's own entries and predicates), without the slow generic ones
    few = [sec for sec in report.SECTIONS if sec.key in ("glance", "sensitivity", "files")]
    assert len(few) == 3

    def write_report(d, out):
        return report.write_report(d, out, sections=few)

    camp = parse_campaign(campaign_text(table="base_samples = 256"), "ishigami.toml")
    d = write_design_dataset(tmp_path / "sobol", camp, _ish_outputs(lambda X: X[:, 0] > 2.5))
    html_text = write_report(d, tmp_path / "rep").read_text()
    assert '<h2 id="sensitivity">Sensitivity</h2>' in html_text
    sec = html_text.split('<h2 id="sensitivity">')[1].split("<h2 ")[0]
    assert "could not be computed" not in sec
    assert "First-order indices S1" in sec and "Total indices ST" in sec and "failed (0/1)" in sec
    assert "not independent draws" in sec  # the warning about the other sections
    n_fail = int(np.count_nonzero(stats.load(d).runs["status"] != "ok"))
    assert f"{n_fail} of {camp.runs} runs have no value" in sec
    for name in ("failed", "time_of_flight", "eps_rl"):
        assert (tmp_path / "rep" / "figures" / f"sensitivity_{name}.png").is_file()
    assert not (tmp_path / "rep" / "figures" / "sensitivity_eps_vm.png").exists()  # constant: no figure
    t = __import__("pandas").read_csv(tmp_path / "rep" / "tables" / "sensitivity_indices.csv")
    assert set(t["input"]) == {"x1", "x2", "x3"} and {"S1", "S1_conf", "ST", "ST_conf"} <= set(t.columns)
    # Morris
    m = parse_campaign(campaign_text("morris", "trajectories = 20\nlevels = 4"), "ishigami.toml")
    html_m = write_report(write_design_dataset(tmp_path / "morris", m, _ish_outputs()), tmp_path / "rm").read_text()
    sec = html_m.split('<h2 id="sensitivity">')[1].split("<h2 ")[0]
    assert "Morris screening" in sec and "mu*" in sec and "could not be computed" not in sec
    # a plain campaign's report has no such section
    plain = write_report(write_dataset(tmp_path / "plain", make_runs(60)), tmp_path / "rp").read_text()
    assert '<h2 id="sensitivity">' not in plain and not list((tmp_path / "rp" / "figures").glob("sensitivity_*"))


@pytest.mark.flight_free
def test_morris_with_failed_runs_uses_complete_trajectories(tmp_path):
    camp = parse_campaign(campaign_text("morris", "trajectories = 200\nlevels = 4"), "ishigami.toml")
    ds = stats.load(write_design_dataset(tmp_path / "m", camp, _ish_outputs(lambda X: X[:, 2] > 2.0)))
    res = stats.sensitivity(ds, num_resamples=100)
    o = res.outputs.set_index("output").loc["time_of_flight"]
    T = ds.runs["status"].to_numpy().reshape(200, 4)
    complete = int(np.count_nonzero((T == "ok").all(axis=1)))
    assert o.blocks == 200 and o.blocks_used == complete < 200 and o.cross_failures == 0
    assert "complete trajectories only" in o.treatment
    # x3 > 2 fails: only the lowest three levels of x3 (quantiles 1/8 .. 5/8) remain, so the failure
    # indicator moves with x3 alone
    f = res.table("failed")
    assert f.loc["x3"].mu_star > 0 and f.loc["x1"].mu_star == 0 and f.loc["x2"].mu_star == 0


# ---------------------------------------------------------------------------------- thesis dispersions
@pytest.mark.xdist_group(PROCESSES)
@pytest.mark.slow
def test_thesis_dispersions_mass_flow_indices_against_its_correlations(tmp_path):
    """The shipped campaign at N = 2048 (22,528 runs): time of flight's S1 for the true mass flow against r.

    The first-order index is the correlation ratio Var(E[Y | X]) / Var(Y), never below the squared
    Pearson correlation r^2 (equal for a linear dependence): with r = -0.97 (the 500-run campaign,
    successful runs) S1 must lie in [r^2, 1] within its interval, and be the largest.  The failure
    indicator shows where the two views part: failure is a two-sided function of the mass flow (too
    low or too high both miss the orbit), so its correlation with the mass flow is weak while the mass
    flow carries most of its variance.
    """
    import mc

    src = ROOT / "campaigns" / "thesis-sensitivity.toml"
    text = src.read_text()
    assert "base_samples = 262144" in text
    camp = parse_campaign(text.replace("base_samples = 262144", "base_samples = 2048"), str(src))
    d = tmp_path / "thesis-sens"
    mc.run_campaign(camp, d, jobs=2)
    ds = stats.load(d)
    res = stats.sensitivity(ds, outputs=["time_of_flight"], num_resamples=500)
    mdot = "vehicle.stage[1].mass_flow_kg_s"
    runs = ds.runs
    ab = (np.arange(len(runs)) % 11 == 0) | (np.arange(len(runs)) % 11 == 10)  # the A and B rows
    ok = ab & (runs["status"] == "ok").to_numpy()
    r = np.corrcoef(runs.loc[ok, mdot], runs.loc[ok, "time_of_flight"])[0, 1]
    assert -0.99 < r < -0.94, r
    t = res.table("time_of_flight")
    s1, c1 = t.loc["mdot", "S1"], t.loc["mdot", "S1_conf"]
    assert s1 + c1 >= r * r and s1 - c1 <= 1.0, (s1, c1, r)
    assert c1 < 0.2 and t["S1"].idxmax() == "mdot" and t.loc["mdot", "ST"] > 0.8
    # what drives the failures: the mass flow, non-monotonically
    f = res.table("failed")
    rf = np.corrcoef(runs.loc[ab, mdot], (runs.loc[ab, "status"] != "ok").astype(float))[0, 1]
    assert abs(rf) < 0.3 and f.loc["mdot", "S1"] - f.loc["mdot", "S1_conf"] > 0.5, (rf, f.loc["mdot"])
    assert f["ST"].idxmax() == "mdot" and f.loc["mdot", "ST"] > 0.9
    o = res.outputs.set_index("output").loc["time_of_flight"]
    assert o.n_failed == int(np.count_nonzero(runs["status"] != "ok")) > 0 and o.blocks_used < 2048
