"""sampling = "grid": levels parsing, the full-factorial order, the run count, bad levels (one line,
exit 2, nothing created), and resume / --jobs / Dask / rerun bit-identity as for the other samplings."""
import itertools
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import mc
from mc.inputs.campaign import parse_campaign
from mc.cli import main

from fixtures.session import PROCESSES
from mc.inputs.sampling import GRID_ORDER, grid_points

ROOT = Path(__file__).resolve().parents[1]
NOMINAL = ROOT / "campaigns" / "thesis-mc-nominal.toml"

GRID = f"""schema_version = 1
name = "g"
scenario = "{NOMINAL}"
seed = 5
sampling = "grid"
chunk_size = 4

[[dispersion]]
name = "m0"
path = "vehicle.liftoff_mass_kg"
levels = [6480.0, 6500.0, 6520.0]

[[dispersion]]
name = "mdot"
paths = ["vehicle.stage[1].mass_flow_kg_s", "vehicle.stage[2].mass_flow_kg_s"]
start = 28.0
stop = 32.0
num = 5

[[dispersion]]
name = "vx0"
path = "release.velocity_m_s.x"
levels = [250.0, 350.0]
"""


def write(d, text=GRID, name="g.toml"):
    p = Path(d) / name
    p.write_text(text)
    return p


def part_bytes(d):
    return {f.name: f.read_bytes() for f in sorted((Path(d) / "runs").glob("part-*.parquet"))}


# ---- the order and the levels ------------------------------------------------------------------
@pytest.mark.flight_free
def test_grid_points_is_the_product_in_file_order_first_dimension_slowest():
    lv = [[1.0, 2.0, 3.0], [10.0, 20.0], [-1.0, 0.0, 5.0, 7.0]]
    ref = np.array(list(itertools.product(*lv)))  # nested loops in file order: the last runs fastest
    got = grid_points(lv)
    assert got.shape == (24, 3) and np.array_equal(got, ref)
    # run i holds the levels numpy.unravel_index(i, shape) (the documented order)
    for i in (0, 5, 13, 23):
        idx = np.unravel_index(i, (3, 2, 4))
        assert list(got[i]) == [lv[j][idx[j]] for j in range(3)]
    assert "first dispersion varies slowest" in GRID_ORDER
    assert np.array_equal(grid_points([[4.0]]), [[4.0]])


@pytest.mark.flight_free
def test_levels_parsed_run_count_and_values_in_the_documented_order():
    c = parse_campaign(GRID, "g.toml")
    assert c.sampling == "grid" and c.grid_shape == (3, 5, 2) and c.runs == 30
    assert [d.levels for d in c.dispersions] == [[6480.0, 6500.0, 6520.0], [28.0, 29.0, 30.0, 31.0, 32.0],
                                                 [250.0, 350.0]]
    values, seeds = c.sample()
    rows = list(itertools.product([6480.0, 6500.0, 6520.0], [28.0, 29.0, 30.0, 31.0, 32.0], [250.0, 350.0]))
    assert list(zip(values["vehicle.liftoff_mass_kg"], values["vehicle.stage[1].mass_flow_kg_s"],
                    values["release.velocity_m_s.x"])) == rows
    # one level applied to every path of the dispersion
    assert np.array_equal(values["vehicle.stage[1].mass_flow_kg_s"], values["vehicle.stage[2].mass_flow_kg_s"])
    assert len(np.unique(seeds)) == 30
    g = c.manifest_fields()["grid"]
    assert g["dispersions"] == ["m0", "mdot", "vx0"] and g["shape"] == [3, 5, 2] and g["order"] == GRID_ORDER
    assert g["levels"][1] == [28.0, 29.0, 30.0, 31.0, 32.0]
    assert c.inputs()[0]["distribution"] == {"levels": [6480.0, 6500.0, 6520.0]}
    # start/stop/num: evenly spaced, both ends included (checked by hand: 0.25 steps)
    c2 = parse_campaign(GRID.replace("start = 28.0\nstop = 32.0\nnum = 5", "start = 0.0\nstop = 1.0\nnum = 5")
                        .replace("vehicle.stage[1].mass_flow_kg_s\", \"vehicle.stage[2].mass_flow_kg_s",
                                 "environment.density_scale"), "g.toml")
    assert c2.dispersions[1].levels == [0.0, 0.25, 0.5, 0.75, 1.0]
    # a runs key that agrees is accepted
    assert parse_campaign(GRID.replace('seed = 5', 'seed = 5\nruns = 30'), "g.toml").runs == 30
    # a non-grid campaign's manifest has no grid entry (existing manifests unchanged)
    assert "grid" not in parse_campaign(GRID.replace('"grid"', '"random"').replace("levels = [6480.0, 6500.0, 6520.0]",
        'distribution = { dist = "normal", sigma = 1.0 }').replace(
        "start = 28.0\nstop = 32.0\nnum = 5", 'distribution = { dist = "normal", sigma = 1.0 }').replace(
        "levels = [250.0, 350.0]", 'distribution = { dist = "normal", sigma = 1.0 }').replace(
        "seed = 5", "seed = 5\nruns = 3"), "r.toml").manifest_fields()


# ---- bad levels: one clear line, exit 2, nothing created -----------------------------------------
L1 = "levels = [6480.0, 6500.0, 6520.0]"
SSN = "start = 28.0\nstop = 32.0\nnum = 5"
BAD = [
    ("empty", lambda t: t.replace(L1, "levels = []"), "dispersion[1].levels", "is empty"),
    ("unsorted", lambda t: t.replace(L1, "levels = [6500.0, 6480.0, 6520.0]"), "dispersion[1].levels",
     "is not sorted (6500.0 before 6480.0)"),
    ("duplicated", lambda t: t.replace(L1, "levels = [6480.0, 6500.0, 6500.0]"), "dispersion[1].levels",
     "lists 6500.0 twice"),
    ("non-numeric", lambda t: t.replace(L1, 'levels = [6480.0, "heavy"]'), "dispersion[1].levels",
     "must be finite numbers, got 'heavy'"),
    ("bool", lambda t: t.replace(L1, "levels = [true]"), "dispersion[1].levels", "must be finite numbers"),
    ("nan", lambda t: t.replace(L1, "levels = [6480.0, nan]"), "dispersion[1].levels", "must be finite numbers"),
    ("not-an-array", lambda t: t.replace(L1, "levels = 6480.0"), "dispersion[1].levels", "must be an array"),
    ("outside-domain", lambda t: t.replace(L1, "levels = [-10.0, 6500.0]"), "dispersion[1].levels",
     "level -10.0 is outside the domain of 'vehicle.liftoff_mass_kg' (must be > 0)"),
    ("outside-domain-linspace", lambda t: t.replace(SSN, "start = -2.0\nstop = 32.0\nnum = 5"),
     "dispersion[2].start", "level -2.0 is outside the domain of 'vehicle.stage[1].mass_flow_kg_s'"),
    ("outside-domain-fpa", lambda t: t.replace("release.velocity_m_s.x", "release.altitude_m").replace(
        "levels = [250.0, 350.0]", "levels = [-5.0, 10000.0]"), "dispersion[3].levels",
     "outside the domain of 'release.altitude_m' (must be >= 0)"),
    ("start-after-stop", lambda t: t.replace(SSN, "start = 32.0\nstop = 28.0\nnum = 5"), "dispersion[2].stop",
     "must be > start"),
    ("num-zero", lambda t: t.replace(SSN, "start = 28.0\nstop = 32.0\nnum = 0"), "dispersion[2].num",
     "integer >= 1"),
    ("num-float", lambda t: t.replace(SSN, "start = 28.0\nstop = 32.0\nnum = 5.0"), "dispersion[2].num",
     "integer >= 1"),
    ("start-text", lambda t: t.replace(SSN, 'start = "a"\nstop = 32.0\nnum = 5'), "dispersion[2].start",
     "must be a finite number"),
    ("stop-missing", lambda t: t.replace(SSN, "start = 28.0\nnum = 5"), "dispersion[2].stop",
     "start/stop/num need all three"),
    ("both-forms", lambda t: t.replace(SSN, SSN + "\nlevels = [28.0]"), "dispersion[2].start",
     "either levels = [...] or start/stop/num"),
    ("no-levels", lambda t: t.replace(SSN, ""), "dispersion[2].levels", "needs levels = [...] or start/stop/num"),
    ("mixed-distribution", lambda t: t.replace(SSN, 'distribution = { dist = "uniform", half_width = 2.0 }'),
     "dispersion[2].distribution", "takes levels, not a distribution"),
    ("correlated", lambda t: t + '\n[correlation]\nnames = ["m0", "mdot"]\nmatrix = [[1.0, 0.5], [0.5, 1.0]]\n',
     "correlation", "no distributions to correlate"),
    ("runs-disagree", lambda t: t.replace("seed = 5", "seed = 5\nruns = 500"), "runs",
     "is 500 but sampling = 'grid' fixes the run count (3 x 5 x 2 = 30): remove runs or set runs = 30"),
    ("levels-in-random", lambda t: t.replace('"grid"', '"random"').replace("seed = 5", "seed = 5\nruns = 3"),
     "dispersion[1].levels", 'levels are for sampling = "grid"'),
]


@pytest.mark.flight_free
@pytest.mark.parametrize("case", BAD, ids=[c[0] for c in BAD])
def test_bad_grid_one_line_exit_2_nothing_created(tmp_path, capsys, case):
    _, change, key, text = case
    f = write(tmp_path, change(GRID), "bad.toml")
    out = tmp_path / "out"
    assert main(["run", str(f), "--out", str(out)]) == 2
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1, cap.err
    assert lines[0].startswith(f"error: {f}: {key}: "), lines[0]
    assert text in lines[0], lines[0]
    assert not out.exists() and cap.out == ""


def test_runs_on_the_command_line_that_disagree_with_the_grid(tmp_path, capsys):
    f = write(tmp_path)
    assert main(["run", str(f), "--out", str(tmp_path / "o"), "--runs", "10"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["error: command line: --runs: sampling = 'grid' fixes the run count (3 x 5 x 2 = 30); "
                   "leave --runs out"]
    assert not (tmp_path / "o").exists()
    assert main(["run", str(f), "--out", str(tmp_path / "o"), "--runs", "30", "--quiet"]) == 0


# ---- the engine: jobs, resume, rerun, Dask ---------------------------------------------------------
@pytest.mark.xdist_group(PROCESSES)
def test_grid_dataset_jobs_resume_and_rerun_bit_identical(tmp_path, capsys):
    f = write(tmp_path)
    a, b = tmp_path / "j1", tmp_path / "j2"
    ra = mc.run_campaign(f, a, jobs=1)
    mc.run_campaign(f, b, jobs=2)
    assert ra.n_runs == 30 and ra.complete
    pa_, pb = part_bytes(a), part_bytes(b)
    assert len(pa_) == 8 and pa_ == pb
    assert (a / "samples.parquet").read_bytes() == (b / "samples.parquet").read_bytes()
    df = mc.load_dataset(a)
    assert list(df["run_id"]) == list(range(30))
    rows = list(itertools.product([6480.0, 6500.0, 6520.0], [28.0, 29.0, 30.0, 31.0, 32.0], [250.0, 350.0]))
    assert list(zip(df["vehicle.liftoff_mass_kg"], df["vehicle.stage[2].mass_flow_kg_s"],
                    df["release.velocity_m_s.x"])) == rows
    man = json.loads((a / "manifest.json").read_text())
    assert man["sampling"] == "grid" and man["n_runs"] == 30 and man["grid"]["shape"] == [3, 5, 2]
    # resume: parts removed as if interrupted are flown again, the others kept: the same bytes
    for k in ("part-00001.parquet", "part-00006.parquet"):
        (a / "runs" / k).unlink()
    man["complete"] = False
    (a / "manifest.json").write_text(json.dumps(man))
    r = mc.run_campaign(f, a, resume=True, jobs=2)
    assert r.complete and r.chunks_run == 2 and r.chunks_reused == 6
    assert part_bytes(a) == pb
    # rerun of a grid run reproduces its row
    for rid in (0, 17, 29):
        assert main(["rerun", str(a), "--run", str(rid), "--json"]) == 0
        got = json.loads(capsys.readouterr().out)
        assert got["reproduced"] is True and got["status"] == df.loc[rid, "status"]


@pytest.mark.xdist_group(PROCESSES)
def test_grid_on_a_local_dask_cluster_is_bit_identical(tmp_path):
    pytest.importorskip("distributed")
    f = write(tmp_path)
    mc.run_campaign(f, tmp_path / "local", jobs=1)
    assert main(["run", str(f), "--out", str(tmp_path / "dask"), "--backend", "dask", "--jobs", "2",
                 "--quiet"]) == 0
    assert part_bytes(tmp_path / "dask") == part_bytes(tmp_path / "local")
    pd.testing.assert_frame_equal(mc.load_dataset(tmp_path / "dask"), mc.load_dataset(tmp_path / "local"),
                                  check_exact=True)
