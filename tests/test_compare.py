"""``python -m mc compare``: IGM, E guidance and the optimal reference on the thesis's Table 4.1 case.

The command runs in this process (``fixtures.cli``: exit status, stdout and stderr as ``python -m mc``
has them); the module's tests run on one xdist worker, which solves the comparison once.
"""
import math
from pathlib import Path

import pandas as pd
import pytest

from fixtures.cli import mc_in_process

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "campaigns" / "thesis-comparison.toml"

pytestmark = pytest.mark.xdist_group("compare")


def _run(*args):
    return mc_in_process(*args, cwd=ROOT)


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    out = tmp_path_factory.mktemp("cmp") / "thesis-comparison"
    p = _run("compare", CASE, "--out", out, "--intervals", 42, "--xyz")  # the table printed; every figure
    assert p.returncode == 0, p.stderr
    return out, p.stdout


@pytest.mark.slow
def test_files_and_table(compared):
    out, stdout = compared
    for f in ("comparison.csv", "comparison.parquet", "trajectories.parquet", "altitude_downrange.png",
              "time_histories.png", "thrust.png", "position.png", "velocity.png", "steering.png", "comparison.txt"):
        assert (out / f).is_file() and (out / f).stat().st_size > 0, f
    df = pd.read_csv(out / "comparison.csv")
    assert list(df.columns[:2]) == ["method", "status"]
    assert list(df["method"]) == ["IGM", "IGM linear-tangent", "PEG", "E guidance", "optimal (insertion free)",
                                 "optimal (IGM's insertion point)"]
    assert (df["status"] == "ok").all()
    pq = pd.read_parquet(out / "comparison.parquet")
    assert list(pq["method"]) == list(df["method"])
    assert "IGM" in stdout and "optimal (insertion free)" in stdout


@pytest.mark.slow
def test_expected_shape(compared):
    """The optimum is no worse than IGM; E guidance saves propellant only by throttling (thesis 4.1)."""
    out, _ = compared
    df = pd.read_csv(out / "comparison.csv").set_index("method")
    igm = df.loc["IGM"]
    free = df.loc["optimal (insertion free)"]
    held = df.loc["optimal (IGM's insertion point)"]
    eg = df.loc["E guidance"]
    assert free["propellant_used"] <= igm["propellant_used"]
    # the tangent form spends less than the angle form (independent code: 6113.5 against 6159.8 kg),
    # and the optimum, warm-started from it (the IGM row of least propellant), is below both
    tan = df.loc["IGM linear-tangent"]
    assert tan["propellant_used"] < igm["propellant_used"] - 30.0
    assert free["propellant_used"] <= tan["propellant_used"]
    assert "IGM linear-tangent" in free["note"] and "within the vehicle's propellant" in free["note"]
    # PEG: within 0.5 % of the free optimum, below both IGM forms (tests/test_peg.py for its own checks)
    peg = df.loc["PEG"]
    assert free["propellant_used"] - 0.5 <= peg["propellant_used"] <= 1.005 * free["propellant_used"]
    assert peg["propellant_used"] < tan["propellant_used"]
    assert held["propellant_used"] <= igm["propellant_used"]
    assert free["propellant_used"] <= held["propellant_used"] + 1e-6  # fewer constraints, no worse
    # held to IGM's end point the optimum is within a fraction of a percent of IGM (thesis: 0.1 %)
    assert (igm["propellant_used"] - held["propellant_used"]) / igm["propellant_used"] < 0.005
    assert held["insertion_range_angle"] == pytest.approx(igm["insertion_range_angle"], abs=1e-6)
    # E guidance: to IGM's time of flight, cheaper, and its thrust varies (throttles) while IGM's does not
    assert eg["time_of_flight"] == pytest.approx(igm["time_of_flight"], abs=1e-6)
    assert eg["propellant_used"] < igm["propellant_used"]
    assert eg["thrust_max"] > 1.5 * eg["thrust_min"]
    assert igm["thrust_max"] == pytest.approx(igm["thrust_min"], rel=1e-9)
    # every method meets the target orbit (klm insertion errors)
    for m, r in df.iterrows():
        assert abs(r["eps_rl"]) < 1.0 and abs(r["eps_rm"]) < 1.0, m
        assert math.hypot(r["eps_vk"], r["eps_vl"]) < 0.1 and abs(r["eps_vm"]) < 0.1, m
        assert r["wall_time"] > 0.0


@pytest.mark.slow
def test_trajectories(compared):
    out, _ = compared
    t = pd.read_parquet(out / "trajectories.parquet")
    assert set(t["method"]) == {"IGM", "IGM linear-tangent", "PEG", "E guidance", "optimal (insertion free)",
                               "optimal (IGM's insertion point)"}
    for m, d in t.groupby("method"):
        assert d["t"].is_monotonic_increasing, m
        burning = d[d["thrust"] > 0]
        assert burning["pitch_xyz"].notna().mean() > 0.95, m
        # the last row is the insertion: near the 270 km circular orbit speed for every method
        v = math.sqrt(d["vx"].iloc[-1] ** 2 + d["vy"].iloc[-1] ** 2 + d["vz"].iloc[-1] ** 2)
        assert v == pytest.approx(7740.0, rel=0.01), m


def test_bad_input_writes_nothing(tmp_path):
    out = tmp_path / "x"
    p = _run("compare", CASE, "--out", out, "--methods", "igm,pid")
    assert p.returncode == 2 and "--methods" in p.stderr and "pid" in p.stderr
    assert not out.exists()
    p = _run("compare", tmp_path / "missing.toml", "--out", out)
    assert p.returncode == 2 and "missing.toml" in p.stderr
    assert not out.exists()
    full = tmp_path / "full"
    full.mkdir()
    (full / "keep.txt").write_text("x")
    p = _run("compare", CASE, "--out", full)
    assert p.returncode == 2 and "--out" in p.stderr
    assert sorted(x.name for x in full.iterdir()) == ["keep.txt"]
    assert not [x for x in tmp_path.iterdir() if x.name.startswith(".")]


@pytest.mark.slow
def test_400_km_with_the_drop_no_igm_row_flies(tmp_path):
    """From the Table 4.1 release to 400 km: the angle form crashes, the tangent form runs out of
    propellant (the independent code: 3.8 kg short), E guidance has no IGM flight to take; the
    optimum still converges (warm-started from PEG, the law reaching the orbit with the least
    propellant, the load lifted) and says the orbit IS within the vehicle's propellant."""
    text = CASE.read_text().replace("altitude_m = 270000.0", "altitude_m = 400000.0")
    assert "altitude_m = 400000.0" in text
    f = tmp_path / "c400.toml"
    f.write_text(text)
    out = tmp_path / "out"
    p = _run("compare", f, "--out", out, "--intervals", 42, "--quiet")
    assert p.returncode == 0, p.stderr
    df = pd.read_csv(out / "comparison.csv").set_index("method")
    assert list(df.index) == ["IGM", "IGM linear-tangent", "PEG", "optimal (insertion free)"]
    assert df.loc["IGM", "status"] == "ground_impact"
    assert df.loc["IGM linear-tangent", "status"] == "propellant_depleted"
    assert df.loc["PEG", "status"] == "ok"  # reaches it, with the optimum's propellant to 0.01 %
    opt = df.loc["optimal (insertion free)"]
    assert opt["status"] == "ok" and bool(opt["converged"])
    assert "within the vehicle's propellant" in opt["note"] and "peg (the best law reaching the orbit)" in opt["note"]
    assert opt["propellant_used"] < 6350.0  # the loaded 4800 + 1550 kg
    assert abs(opt["eps_rl"]) < 1e-3 and math.hypot(opt["eps_vk"], opt["eps_vl"]) < 1e-6
