"""Designed samples (grid, Saltelli, Morris points) are not independent draws from the dispersions: the
statistics that claim a probability of flight (failure-rate interval, requirement verdicts, Wilks bounds)
are withheld for them, and the same quantities are given for a random campaign over the same inputs."""
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import mc  # noqa: E402
from mc.analysis import stats  # noqa: E402
from mc.report import write_report  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
COMPARISON = ROOT / "campaigns" / "thesis-comparison.toml"

REQ = """
[[requirement]]
name = "velocity error"
output = "eps_vk"
abs = true
max = 5.0
coverage = 0.9
confidence = 0.5
"""

GRID = f"""schema_version = 1
name = "g"
scenario = "{COMPARISON}"
seed = 1
sampling = "grid"
chunk_size = 8

[[dispersion]]
name = "alt"
path = "target.altitude_m"
levels = [250000.0, 270000.0, 290000.0, 600000.0]
""" + REQ

RANDOM = f"""schema_version = 1
name = "r"
scenario = "{COMPARISON}"
seed = 1
runs = 8
sampling = "random"
chunk_size = 8

[[dispersion]]
name = "alt"
path = "target.altitude_m"
distribution = {{ dist = "uniform", nominal = 270000.0, half_width = 20000.0 }}
""" + REQ


def _run(tmp_path, name, text):
    f = tmp_path / f"{name}.toml"
    f.write_text(text)
    mc.run_campaign(f, tmp_path / name)
    return stats.load(tmp_path / name)


def test_design_withholds_probability_statements_and_random_gives_them(tmp_path):
    g = _run(tmp_path, "g", GRID)
    assert g.design == "grid"
    st = g.runs["status"].tolist()
    assert st[:3] == ["ok"] * 3 and st[3] != "ok"  # 600 km is beyond the vehicle: one failed design point
    fr = stats.failure_rate(g)
    assert fr["n_failed"] == 1 and fr["rate"] == 0.25 and np.isnan(fr["ci_low"]) and np.isnan(fr["ci_high"])
    assert np.isnan(stats.failures_by_reason(g)["ci_low"]).all()
    req = stats.evaluate_requirements(g).iloc[0]
    assert req["verdict"] == "NOT EVALUATED" and not req["passed"]
    assert req["n_violations"] == 1 and "1 of 4 design points" in req["explanation"]
    rep = tmp_path / "rep_g"
    page = write_report(g.path, rep).read_text()
    assert "Not a Monte Carlo sample" in page and "failed design points" in page
    assert "Clopper-Pearson interval [" not in page
    assert "tolerance_bounds.csv" not in {p.name for p in (rep / "tables").glob("*.csv")}
    assert (rep / "tables" / "requirements.csv").is_file()

    r = _run(tmp_path, "r", RANDOM)
    assert r.design is None
    fr = stats.failure_rate(r)
    assert 0.0 <= fr["ci_low"] <= fr["rate"] <= fr["ci_high"] <= 1.0
    # 8 runs inside the reach, none violating: 0.9 coverage at 0.5 confidence needs 7 runs -> PASS
    assert stats.evaluate_requirements(r).iloc[0]["verdict"] == "PASS"
    rep = tmp_path / "rep_r"
    page = write_report(r.path, rep).read_text()
    assert "Not a Monte Carlo sample" not in page and (rep / "tables" / "tolerance_bounds.csv").is_file()


@pytest.mark.flight_free
def test_every_design_method_is_flagged_and_no_random_one():
    from mc.inputs.sampling import METHODS

    for name, m in METHODS.items():
        ds = stats.Dataset(path="x", runs=None, manifest={"sampling": name})
        assert (ds.design is not None) == (name in ("grid", "sobol-indices", "morris")), name
