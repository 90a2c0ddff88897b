"""The Envelope report section: gridding, the boundary against hand-made status grids, the reach table,
and the section present only in reports of grid campaigns (1-3 axes), with --compare maps."""
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402

import mc  # noqa: E402
from mc.analysis import envelope as env  # noqa: E402
import mc.report.sections.envelope as env_section  # noqa: E402
from mc.analysis import stats  # noqa: E402
from mc.report import write_report  # noqa: E402

from conftest import write_campaign  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
COMPARISON = ROOT / "campaigns" / "thesis-comparison.toml"


def seg_set(segs):
    return {tuple(sorted((tuple(map(float, a)), tuple(map(float, b))))) for a, b in segs}


# ---- the boundary on hand-made grids -----------------------------------------------------------
@pytest.mark.flight_free
def test_cell_edges_half_way_between_levels():
    assert np.array_equal(env.cell_edges([0.0, 1.0, 3.0]), [-0.5, 0.5, 2.0, 4.0])
    assert np.array_equal(env.cell_edges([10.0, 20.0]), [5.0, 15.0, 25.0])


@pytest.mark.flight_free
def test_boundary_segments_of_a_hand_made_status_grid():
    # x levels 0, 1, 2 (edges -0.5, 0.5, 1.5, 2.5); y levels 0, 10, 20 (edges -5, 5, 15, 25)
    st = np.array([["ok", "ok", "ground_impact"],          # x = 0: y = 0, 10 reached
                   ["ok", "missed_orbit", "ground_impact"],  # x = 1: y = 0 reached
                   [env.MISSING, "propellant_depleted", "ground_impact"]], dtype=object)  # x = 2: nothing
    ok = env.reached(st)
    assert ok.tolist() == [[1, 1, 0], [1, 0, 0], [-1, 0, 0]]
    got = seg_set(env.boundary_segments(ok, [0.0, 1.0, 2.0], [0.0, 10.0, 20.0]))
    want = seg_set([((0.5, 5.0), (0.5, 15.0)),     # (0,10) reached, (1,10) not: their shared vertical edge
                    ((-0.5, 15.0), (0.5, 15.0)),   # (0,10) reached, (0,20) not
                    ((0.5, 5.0), (1.5, 5.0))])     # (1,0) reached, (1,10) not
    # no edge next to the missing point (2, 0), none between two failures of different reasons
    assert got == want


@pytest.mark.flight_free
def test_boundary_closes_around_an_island_and_is_empty_when_uniform():
    ok = np.zeros((3, 3), dtype=np.int8)
    ok[1, 1] = 1
    got = seg_set(env.boundary_segments(ok, [0.0, 1.0, 2.0], [0.0, 1.0, 2.0]))
    assert got == seg_set([((0.5, 0.5), (0.5, 1.5)), ((1.5, 0.5), (1.5, 1.5)),
                           ((0.5, 0.5), (1.5, 0.5)), ((0.5, 1.5), (1.5, 1.5))])
    assert env.boundary_segments(np.ones((2, 4)), [0, 1], [0, 1, 2, 3]) == []
    # 1-D: half way between neighbours of which exactly one reached orbit
    assert env.boundary_points([0, 1, 1, 0, -1], [-10.0, 0.0, 10.0, 30.0, 40.0]) == [-5.0, 20.0]


@pytest.mark.flight_free
def test_gridding_reach_table_from_hand_made_runs():
    man = {"sampling": "grid", "grid": {"dispersions": ["v", "h", "c"], "levels": [[200.0, 300.0],
                                                                                 [1.0, 2.0, 3.0], [7.0]]},
           "inputs": [{"column": "release.speed_m_s", "dispersion": "v", "unit": "m/s"},
                      {"column": "target.altitude_m", "dispersion": "h", "unit": "m"},
                      {"column": "vehicle.cd_scale", "dispersion": "c", "unit": "-"}]}
    rows = [(200.0, 1.0, "ok", 50.0), (200.0, 2.0, "ok", 20.0), (200.0, 3.0, "propellant_depleted", 0.0),
            (300.0, 1.0, "ok", 60.0), (300.0, 2.0, "ground_impact", np.nan), (300.0, 3.0, "ok", 5.0)]
    df = pd.DataFrame(rows[::-1], columns=["release.speed_m_s", "target.altitude_m", "status", env.MARGIN])
    df["vehicle.cd_scale"] = 7.0
    df["run_id"] = np.arange(6)
    ds = stats.from_frame(df, man)
    g = env.grid_of(ds)
    assert [a.column for a in g.axes] == ["release.speed_m_s", "target.altitude_m"] and g.shape == (2, 3)
    assert g.constants == {"vehicle.cd_scale": 7.0}
    st = env.status_grid(g, ds.runs)
    assert st.tolist() == [["ok", "ok", "propellant_depleted"], ["ok", "ground_impact", "ok"]]
    assert np.array_equal(env.gridded(g, ds.runs, env.MARGIN), [[50.0, 20.0, 0.0], [60.0, np.nan, 5.0]],
                          equal_nan=True)
    t = env.reach_table(g, ds.runs)
    assert t["release.speed_m_s"].tolist() == [200.0, 300.0]
    assert t["reached"].tolist() == [2, 2]
    assert t["highest reached target.altitude_m"].tolist() == [2.0, 3.0]
    assert t["lowest reached target.altitude_m"].tolist() == [1.0, 1.0]
    assert t["contiguous"].tolist() == [True, False]
    assert t[f"{env.MARGIN} at highest (kg)"].tolist() == [20.0, 5.0]
    # a missing run is a missing cell
    keep = ~((ds.runs["release.speed_m_s"] == 200.0) & (ds.runs["target.altitude_m"] == 1.0))
    st2 = env.status_grid(g, ds.runs[keep])
    assert st2[0, 0] == env.MISSING and st2[1, 2] == "ok"
    assert env_section.applies(None, ds)
    assert not env_section.applies(None, stats.from_frame(df, {"sampling": "random", "inputs": man["inputs"]}))


@pytest.mark.flight_free
def test_status_colours_fixed_and_distinct():
    c = env_section.colours_for(["missed_orbit", "ok", "something_new", "other_new"])
    assert c["ok"] == env_section.STATUS_COLOURS["ok"] and c["missed_orbit"] == env_section.STATUS_COLOURS["missed_orbit"]
    assert len(set(c.values())) == 4
    assert len(set(env_section.STATUS_COLOURS.values())) == len(env_section.STATUS_COLOURS)


# ---- the section in real reports -----------------------------------------------------------------
GRID = f"""schema_version = 1
name = "{{name}}"
scenario = "{COMPARISON}"
seed = 1
sampling = "grid"
chunk_size = 8
{{over}}
{{disp}}"""
SPEED = '[[dispersion]]\nname = "speed"\npath = "release.speed_m_s"\nlevels = [200.0, 500.0]\n'
ALT = '[[dispersion]]\nname = "alt"\npath = "target.altitude_m"\nlevels = [270000.0, 360000.0]\n'
FPA = '[[dispersion]]\nname = "fpa"\npath = "release.flight_path_angle_deg"\nlevels = [0.0, 10.0]\n'


def grid_dataset(tmp_path, name, disp, over=""):
    f = tmp_path / f"{name}.toml"
    f.write_text(GRID.format(name=name, over=over, disp=disp))
    d = tmp_path / name
    mc.run_campaign(f, d)
    return d


def sections(html):
    import re
    return re.findall(r'<h2 id="([a-z_]+)"', html)


@pytest.mark.slow
def test_envelope_section_only_in_grid_reports_and_compare_maps(tmp_path):
    # a dispersed (random) campaign: no Envelope section
    rnd = tmp_path / "rnd"
    mc.run_campaign(write_campaign(tmp_path, runs=8, chunk=8), rnd)
    page = write_report(rnd, tmp_path / "rep_rnd").read_text()
    assert "envelope" not in sections(page) and ">Envelope<" not in page
    assert not list((tmp_path / "rep_rnd").rglob("envelope*"))
    # a 2-axis grid: status and margin maps, reach table
    a = grid_dataset(tmp_path, "a", SPEED + ALT)
    rep = tmp_path / "rep_a"
    page = write_report(a, rep).read_text()
    assert "envelope" in sections(page)
    assert "This section could not be computed" not in page
    figs = {p.name for p in (rep / "figures").glob("envelope*.png")}
    assert "envelope_status.png" in figs
    reach = pd.read_csv(rep / "tables" / "envelope_reach.csv")
    assert len(reach) == 2 and set(reach["release.speed_m_s"]) == {200.0, 500.0}
    runs = mc.load_dataset(a)
    for v in (200.0, 500.0):
        ok = runs[(runs["release.speed_m_s"] == v) & (runs["status"] == "ok")]["target.altitude_m"]
        got = reach.loc[reach["release.speed_m_s"] == v, "highest reached target.altitude_m"].iloc[0]
        assert (np.isnan(got) and ok.empty) or got == ok.max()
    # --compare with the same grid flown by igm-flight: side-by-side maps and their difference
    b = grid_dataset(tmp_path, "b", SPEED + ALT, over='[overrides]\n"guidance.law" = "igm-flight"\n')
    rep2 = tmp_path / "rep_ab"
    page = write_report(a, rep2, other=b).read_text()
    assert "This section could not be computed" not in page
    assert (rep2 / "figures" / "envelope_compare_status.png").is_file()
    cmp_ = pd.read_csv(rep2 / "tables" / "envelope_compare.csv")
    assert len(cmp_) == 4 and {"status A", "status B", "B - A (kg)"} <= set(cmp_.columns)
    # --compare with a dataset that is no grid: said so, no maps
    page = write_report(a, tmp_path / "rep_arnd", other=rnd).read_text()
    assert "not a grid over the same axes" in page


def test_envelope_one_axis_line_plot_and_three_axes_panels(tmp_path):
    one = grid_dataset(tmp_path, "one", FPA)
    rep = tmp_path / "rep1"
    page = write_report(one, rep).read_text()
    assert "envelope" in sections(page) and (rep / "figures" / "envelope.png").is_file()
    three = grid_dataset(tmp_path, "three", SPEED + ALT + FPA)
    g = env.grid_of(stats.load(three))
    assert g.shape == (2, 2, 2)
    fig = env_section.status_map(g, env.status_grid(g, stats.load(three).runs))
    assert len([ax for ax in fig.axes if ax.get_title()]) == 2  # one panel per FPA level
    rep3 = tmp_path / "rep3"
    page = write_report(three, rep3).read_text()
    assert "envelope" in sections(page) and "This section could not be computed" not in page


@pytest.mark.flight_free
def test_shipped_envelope_campaigns_validate_and_the_optimum_grids_are_subgrids():
    from mc.inputs.campaign import load_campaign

    files = sorted((ROOT / "campaigns" / "envelope").glob("*.toml"))
    camps = {f.stem: load_campaign(f) for f in files}
    assert len(camps) == 18
    forms = {"angle": "linear-angle", "tangent": "linear-tangent"}
    for name, c in camps.items():
        assert c.sampling == "grid" and c.name == name
        rot = name.endswith("-rotating")
        assert c.scenario.data["environment"]["earth_rotation"] is rot
        if name.startswith("optimum-"):
            continue
        if name.startswith("peg-"):  # PEG: no steering form (docs/peg.md)
            assert c.scenario.data["guidance"]["law"] == "peg"
            rest = name.split("-", 1)[1]
        else:
            law, form, rest = name.split("-")[0] + "-" + name.split("-")[1], name.split("-")[2], name.split("-", 3)[3]
            assert c.scenario.data["guidance"]["law"] == law
            assert c.scenario.data["guidance"]["steering"] == forms[form]
        # the optimum over the same axes and Earth: its levels are levels of this grid (--compare maps them)
        opt = camps["optimum-" + rest]
        assert [d.paths for d in opt.dispersions] == [d.paths for d in c.dispersions]
        for a, b in zip(c.dispersions, opt.dispersions):
            assert set(b.levels) <= set(a.levels), (name, b.levels)


@pytest.mark.slow
def test_run_script_flies_a_study_and_draws_its_reach(tmp_path):
    import subprocess
    import sys

    out = tmp_path / "env"
    fig = tmp_path / "reach.png"
    p = subprocess.run([sys.executable, str(ROOT / "campaigns" / "envelope" / "run.py"), "--out", str(out),
                        "--only", "igm-thesis-tangent-fpa", "--no-optimum", "--no-reports", "--jobs", "1",
                        "--figure", str(fig)], capture_output=True, text=True, cwd=tmp_path, timeout=900)
    assert p.returncode == 0, p.stderr
    assert "igm-thesis-tangent-fpa-altitude: 279 runs" in p.stdout and fig.is_file()
    reach = pd.read_csv(out / "reach.csv")
    assert set(reach["law"]) == {"igm-thesis-tangent"} and len(reach) == 9
    runs = mc.load_dataset(out / "igm-thesis-tangent-fpa-altitude")
    for fpa, high in zip(reach["x"], reach["highest_reached_m"]):
        ok = runs[(runs["release.flight_path_angle_deg"] == fpa) & (runs["status"] == "ok")]["target.altitude_m"]
        assert high == ok.max()
    # a second call keeps the complete dataset
    p = subprocess.run([sys.executable, str(ROOT / "campaigns" / "envelope" / "run.py"), "--out", str(out),
                        "--only", "igm-thesis-tangent-fpa", "--no-optimum", "--no-reports", "--figure", str(fig)],
                       capture_output=True, text=True, cwd=tmp_path, timeout=900)
    assert p.returncode == 0 and "complete, kept" in p.stdout
