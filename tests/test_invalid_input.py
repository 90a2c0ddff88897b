"""Sampled values outside the domain the scenario loader enforces are ``invalid_input`` rows (not
flown, the campaign goes on); a dispersion that puts probability outside a domain is warned about
at load with that probability (from its cdf), and refused if all of it is outside.

The domains are one table (``mc.inputs.scenario.SECTIONS`` holds ``Domain`` objects, which the loader, the
sampled-value check and the load-time warning all use); the references here are plain numpy and
``math.erfc``, not that code.
"""
import math
import warnings

import numpy as np
import pandas as pd
import pytest

from conftest import CAMPAIGNS, ROOT
from fixtures.cli import mc_in_process
from fixtures.session import PROCESSES

from core.params import STATUS, STATUS_INVALID

SCEN = CAMPAIGNS / "thesis-mc-nominal.toml"


def _campaign(d, body, runs=40, name="c", chunk=10, seed=5):
    p = d / f"{name}.toml"
    p.write_text(f'schema_version = 1\nname = "{name}"\nscenario = "{SCEN}"\nruns = {runs}\nseed = {seed}\n'
                 f'sampling = "random"\nchunk_size = {chunk}\n\n' + body)
    return p


MDOT = """[[dispersion]]
name = "mdot"
paths = ["vehicle.stage[1].mass_flow_kg_s", "vehicle.stage[2].mass_flow_kg_s"]
distribution = { dist = "uniform", nominal = 30.0, half_width = 40.0 }
"""


def _mc(*args):
    """``python -m mc ARGS`` in this process (fixtures.cli: exit status, stdout, stderr)."""
    return mc_in_process(*args, cwd=ROOT)


@pytest.mark.flight_free
def test_status_is_new_and_last():
    assert STATUS[STATUS_INVALID] == "invalid_input" and STATUS_INVALID == max(STATUS)


@pytest.mark.flight_free
def test_one_domain_table():
    # the loader's check of a key and the sampled-value check are the same object
    from mc.inputs.scenario import SECTIONS, Domain, parameter_domain

    assert parameter_domain("vehicle.stage[2].mass_flow_kg_s") is SECTIONS["stage"]["mass_flow_kg_s"][3]
    assert parameter_domain("vehicle.stage[1].isp_s", "guidance") is SECTIONS["knowledge_stage"]["isp_s"][3]
    assert parameter_domain("vehicle.liftoff_mass_kg", "guidance") is SECTIONS["knowledge"]["liftoff_mass_kg"][3]
    assert parameter_domain("sensor.scale_factor") is SECTIONS["sensor"]["scale_factor"][3]
    for sec in SECTIONS.values():
        for key, (types, _, _, check) in sec.items():
            if types in ((int, float), int):
                assert isinstance(check, Domain), key


def test_mass_flow_30_pm_40_is_not_flown_where_negative(tmp_path):
    """The issue's case: U(30 +/- 40) kg/s puts 10/80 of its runs at mdot <= 0."""
    camp = _campaign(tmp_path, MDOT)
    out = tmp_path / "out"
    r = _mc("run", camp, "--out", out, "--jobs", "1")
    assert r.returncode == 0, r.stderr
    # one warning line, with the analytic probability 10/80 = 0.125
    warn = [ln for ln in r.stderr.splitlines() if ln.startswith("warning:")]
    assert len(warn) == 1 and "0.125 (12.5 %)" in warn[0] and "dispersion[1].distribution" in warn[0], r.stderr
    df = pd.read_parquet(out / "runs").sort_values("run_id")
    x = df["vehicle.stage[1].mass_flow_kg_s"].to_numpy()
    bad = df["status"] == "invalid_input"
    assert (bad.to_numpy() == (x <= 0)).all() and bad.sum() > 0 and (~bad).sum() > 0
    assert (df.loc[bad, "status_code"] == STATUS_INVALID).all()
    # not flown: no output at all
    outs = ["time_of_flight", "t_event", "propellant_used", "final_mass", "rx", "n_steps"]
    assert df.loc[bad, outs].isna().all().all()
    # the reason names the path, the value (exactly) and the rule
    for _, row in df[bad].iterrows():
        v = row["vehicle.stage[1].mass_flow_kg_s"]
        assert f"vehicle.stage[1].mass_flow_kg_s = {v!r} must be > 0" in row["reason"]
        assert f"vehicle.stage[2].mass_flow_kg_s = {v!r} must be > 0" in row["reason"]
    # the others flew (some fail: a 5 kg/s engine cannot lift 6.5 t), and reproduce on rerun
    assert df.loc[~bad, "t_event"].notna().all()
    i = int(df[bad]["run_id"].iloc[0])
    r = _mc("rerun", out, "--run", i)
    assert r.returncode == 0, r.stderr
    assert "invalid_input" in r.stdout and "must be > 0" in r.stdout and "reproduces" in r.stdout
    assert int(pd.read_json(out / "manifest.json", typ="series")["status_counts"]["invalid_input"]) == int(bad.sum())


@pytest.mark.xdist_group(PROCESSES)
def test_same_rows_with_two_jobs_and_with_dask_parts(tmp_path):
    from mc.engine.run import run_campaign

    camp = _campaign(tmp_path, MDOT, runs=30, chunk=7)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        a = run_campaign(camp, tmp_path / "a", jobs=1)
        b = run_campaign(camp, tmp_path / "b", jobs=2)
    assert a.status_counts == b.status_counts and a.status_counts["invalid_input"] > 0
    da = pd.read_parquet(tmp_path / "a" / "runs").sort_values("run_id").reset_index(drop=True)
    db = pd.read_parquet(tmp_path / "b" / "runs").sort_values("run_id").reset_index(drop=True)
    pd.testing.assert_frame_equal(da, db)


def test_rules_between_parameters_on_samples(tmp_path):
    """Liftoff mass at or below the loaded propellant (6350 kg) is the loader's rule too."""
    body = """[[dispersion]]
name = "m0"
path = "vehicle.liftoff_mass_kg"
distribution = { dist = "normal", mean = 6400.0, sigma = 100.0 }
"""
    camp = _campaign(tmp_path, body, runs=30)
    from mc.engine.run import run_campaign

    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        run_campaign(camp, tmp_path / "o", jobs=1)
    # P[N(6400, 100) <= 6350] = Phi(-0.5), from math.erfc
    p = 0.5 * math.erfc(0.5 / math.sqrt(2))
    msgs = [str(x.message) for x in w if "domain" in str(x.message)]
    assert len(msgs) == 1 and f"{p:.3g}" in msgs[0] and "must be > 6350" in msgs[0], msgs
    df = pd.read_parquet(tmp_path / "o" / "runs")
    bad = df["status"] == "invalid_input"
    assert (bad == (df["vehicle.liftoff_mass_kg"] <= 6350.0)).all() and bad.any()
    assert df.loc[bad, "reason"].str.contains("must exceed the loaded propellant plus jettisoned masses").all()


@pytest.mark.flight_free
def test_warning_probability_of_a_correlated_set_is_the_marginal(tmp_path):
    body = MDOT.replace('{ dist = "uniform", nominal = 30.0, half_width = 40.0 }',
                        '{ dist = "normal", mean = 30.0, sigma = 20.0 }') + """
[[dispersion]]
name = "isp"
path = "vehicle.stage[1].isp_s"
distribution = { dist = "normal", mean = 400.0, sigma = 5.0 }

[correlation]
names = ["mdot", "isp"]
matrix = [[1.0, 0.8], [0.8, 1.0]]
"""
    camp = _campaign(tmp_path, body, runs=200)
    from mc.inputs.campaign import load_campaign

    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        c = load_campaign(camp)
    p = 0.5 * math.erfc(1.5 / math.sqrt(2))  # P[N(30, 20) <= 0] = Phi(-1.5) = 0.0668
    msgs = [str(x.message) for x in w if "domain" in str(x.message)]
    assert len(msgs) == 1 and f"{p:.3g}" in msgs[0], msgs
    # the correlated draws: the rows flagged are exactly those with mdot <= 0
    values, seeds = c.sample()
    from mc.inputs.campaign import RecordBuilder

    inputs = c.inputs()
    X = np.column_stack([values[i["column"]] for i in inputs])
    bad = RecordBuilder(c.scenario, inputs).invalid(X)
    assert set(bad) == set(np.flatnonzero(values["vehicle.stage[1].mass_flow_kg_s"] <= 0))


@pytest.mark.flight_free
def test_all_probability_outside_is_refused(tmp_path):
    body = MDOT.replace("nominal = 30.0, half_width = 40.0", "low = -5.0, high = -1.0").replace(
        '{ dist = "uniform", low', '{ dist = "uniform", low')
    camp = _campaign(tmp_path, body)
    out = tmp_path / "out"
    r = _mc("run", camp, "--out", out)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {camp}: dispersion[1].distribution:"), r.stderr
    assert "all of its probability outside" in lines[0] and "must be > 0" in lines[0]
    assert not out.exists()


@pytest.mark.flight_free
def test_no_warning_for_the_shipped_campaigns():
    # the thesis's normal laws reach their domain's edge only 15 sigma or more away
    from mc.inputs.campaign import load_campaign

    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        for f in ("thesis-monte-carlo", "flight-igm-monte-carlo", "flight-igm-sensor-errors", "example-correlated"):
            load_campaign(CAMPAIGNS / f"{f}.toml")
    assert not [x for x in w if "domain" in str(x.message)]


@pytest.mark.flight_free
def test_non_finite_draw_is_invalid():
    from mc.inputs.scenario import SampleCheck, load_scenario

    sc = load_scenario(SCEN)
    chk = SampleCheck(sc, [{"column": "release.velocity_m_s.x", "path": "release.velocity_m_s.x", "target": "truth"},
                           {"column": "sensor.scale_factor", "path": "sensor.scale_factor", "target": "truth"}])
    X = np.array([[300.0, 0.0], [np.inf, 0.0], [300.0, -1.0], [np.nan, -2.0]])
    got = chk.check(X)
    assert sorted(got) == [1, 2, 3]
    assert "release.velocity_m_s.x = inf must be a finite number" in got[1]
    assert "sensor.scale_factor = -1.0 must be > -1" in got[2]
    assert "nan must be a finite number" in got[3] and "-2.0 must be > -1" in got[3]
