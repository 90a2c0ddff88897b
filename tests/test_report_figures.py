"""The report's new figures are drawn from the data: the trajectory bundle, the insertion ellipses and the
comparison of two datasets on readable scales -- values read back from the figures' artists and checked
against the datasets (recomputed here independently), and no text of any figure overlapping another.

Datasets: the shipped thesis campaign (which records decimated trajectories) and the flight-IGM campaign on
the same sampled inputs, both at 100 runs (about 38 successful thesis runs and 62 ``missed_orbit``).
"""
import re

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402

import figure_text as F  # noqa: E402
import mc  # noqa: E402
import synth_dataset as S  # noqa: E402
from conftest import CAMPAIGNS  # noqa: E402
from mc.analysis import insertion, stats  # noqa: E402
from mc.analysis import trajectories as TR  # noqa: E402
from mc.report import plots, write_report  # noqa: E402
from mc.report import trajectory_plots as TP  # noqa: E402

RUNS = 100


@pytest.fixture(scope="module")
def datasets(tmp_path_factory):
    d = tmp_path_factory.mktemp("figs")
    mc.run_campaign(CAMPAIGNS / "thesis-monte-carlo.toml", d / "thesis", runs=RUNS, jobs=1)
    mc.run_campaign(CAMPAIGNS / "flight-igm-monte-carlo.toml", d / "flight", runs=RUNS, jobs=1)
    return stats.load(d / "thesis"), stats.load(d / "flight")


@pytest.fixture(autouse=True)
def _close():
    yield
    plt.close("all")


def _curves(ds, ids):
    """{run id: stored time history} through the dataset's own one-file-at-a-time reader."""
    t = mc.dataset.load_trajectories(ds.path, ids)
    return {i: g for i, g in t.groupby("run_id")}


# ---- the trajectory bundle -------------------------------------------------------------------------------------

def test_the_campaign_records_every_run_and_the_bundle_reads_them_all(datasets):
    ds, _ = datasets
    assert ds.manifest["output"] == {"trajectories": "decimated", "every": 10, "runs": []}
    ids = mc.dataset.trajectory_ids(ds.path)
    assert ids.tolist() == list(range(RUNS))
    got = mc.dataset.read_trajectory_columns(ds.path, [3, 0, 57], ("t", "altitude"))
    ref = _curves(ds, [0, 3, 57])
    assert sorted(got) == [0, 3, 57]
    for i in (0, 3, 57):
        assert np.array_equal(got[i], ref[i][["t", "altitude"]].to_numpy())


def test_bands_are_the_percentiles_of_the_successful_runs_still_flying(datasets):
    ds, _ = datasets
    b = TR.bundle(ds.path, ds.runs)
    ok_ids = ds.ok["run_id"].tolist()
    assert b.ok_ids.tolist() == sorted(ok_ids) and b.has_bands and len(ok_ids) >= TR.MIN_RUNS_FOR_BANDS
    assert b.failed_stored == {"missed_orbit": len(ds.failed)}
    assert sum(len(v) for v in b.failed.values()) == len(ds.failed)
    ref = _curves(ds, ok_ids)
    # the time grid: 1 s steps from the release; checked at some points against np.percentile of np.interp
    assert b.time[0] == pytest.approx(0.0) and np.allclose(np.diff(b.time)[:-1], TR.TIME_STEP_S)
    for j in (0, 40, 150, len(b.time) - 1):
        g = b.time[j]
        vals = [np.interp(g, c["t"], c["altitude"]) for c in ref.values() if c["t"].iloc[0] <= g <= c["t"].iloc[-1]]
        assert len(vals) == b.flying["time"][j] >= TR.MIN_RUNS_FOR_BANDS
        assert np.allclose(b.bands["altitude"][:, j], np.percentile(vals, TR.BAND_PERCENTILES))
        speed = [np.interp(g, c["t"], np.sqrt(c["vx"] ** 2 + c["vy"] ** 2 + c["vz"] ** 2)) for c in ref.values()
                 if c["t"].iloc[0] <= g <= c["t"].iloc[-1]]
        assert np.allclose(b.bands["speed"][:, j], np.percentile(speed, TR.BAND_PERCENTILES))
    # the last grid time still has MIN_RUNS_FOR_BANDS runs flying, and all of them up to the first cut-off
    ends = np.sort([c["t"].iloc[-1] for c in ref.values()])
    assert b.time[-1] == ends[-TR.MIN_RUNS_FOR_BANDS]
    assert (b.flying["time"][b.time <= ends[0]] == len(ok_ids)).all()
    # every successful run's end is its cut-off: the runs table's time of flight, altitude and speed
    ok = ds.ok.sort_values("run_id")
    assert np.allclose(b.ok_ends["t"], ok["time_of_flight"], rtol=1e-12)
    assert np.allclose(b.ok_ends["altitude"], ok["altitude"], rtol=0, atol=1e-6)
    assert np.allclose(b.ok_ends["speed"], np.sqrt(ok["vx"] ** 2 + ok["vy"] ** 2 + ok["vz"] ** 2), atol=1e-9)


def test_downrange_is_the_surface_arc_in_the_xy_plane():
    re_, h = 6.378e6, 2.0e5
    ang = np.radians([0.0, 1.0, 2.5])
    r = re_ + h
    g = TR.ascent_geometry(r * np.sin(ang + 0.01), r * np.cos(ang + 0.01), np.zeros(3), [1.0, 0, -1.0], [0, 1.0, 1.0],
                           [0, 0, 0], [h] * 3)
    assert np.allclose(g["downrange"], re_ * ang)
    # velocity (1, 0) at theta = 0.01 rad downrange: the local horizontal has turned down by 0.01 rad, so it
    # climbs at 0.01 rad; (0, 1) is up and leaning back uprange; (-1, 1) back up
    assert g["flight_path_angle"][0] == pytest.approx(0.01, abs=1e-12)
    th = np.degrees(ang + 0.01)
    assert np.degrees(g["flight_path_angle"][1:]) == pytest.approx([90.0 + th[1], 135.0 + th[2]])
    pitch, out = TR.thrust_angles([np.pi / 2, 0.0], [0.0, 0.3], [0.0, 0.0], [r, r], [0.0, 0.0])
    assert np.allclose(np.degrees(pitch), [90.0, 0.0]) and np.allclose(out, [0.0, 0.3])


def test_the_bundle_figure_draws_the_bands_the_failed_runs_and_the_ends(datasets):
    ds, _ = datasets
    b = TR.bundle(ds.path, ds.runs)
    fig = TP.bundle(b, ds.name)
    assert F.overlapping_texts(fig) == []
    med = F.one(fig, "median:altitude")
    assert F.allclose(med.get_xdata(), b.time) and F.allclose(med.get_ydata(), b.bands["altitude"][2] / 1e3)
    for key, (lo, hi) in (("band_outer", (0, 4)), ("band_inner", (1, 3))):
        x, low, up = F.fill_between_bounds(F.one(fig, f"{key}:speed"))
        assert F.allclose(x, b.time) and F.allclose(low, b.bands["speed"][lo] / 1e3)
        assert F.allclose(up, b.bands["speed"][hi] / 1e3)
    x, low, up = F.fill_between_bounds(F.one(fig, "band_outer:altitude_downrange"))
    assert F.allclose(x, b.downrange / 1e3) and F.allclose(up, b.bands["altitude_downrange"][4] / 1e3)
    # every failed run, whole, in its status colour: its stored altitude and dynamic pressure against time
    failed = sorted(ds.failed["run_id"])
    ref = _curves(ds, failed)
    for key, col, f in (("altitude", "altitude", 1e-3), ("q", "q", 1e-3)):
        lc = F.one(fig, f"failed:missed_orbit:{key}")
        segs = lc.get_segments()
        assert len(segs) == len(failed)
        assert all(F.allclose(s, np.c_[ref[i]["t"], ref[i][col] * f]) for s, i in zip(segs, failed))
        assert matplotlib.colors.same_color(lc.get_colors()[0][:3], TP.STATUS_COLORS["missed_orbit"])
    ends = F.one(fig, "ok_end:altitude")
    assert F.allclose(ends.get_xdata(), ds.ok.sort_values("run_id")["time_of_flight"])
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert f"missed_orbit ({len(failed)} runs; x: its end)" in legend
    assert f"median of the {len(ds.ok)} successful runs" in legend


def test_the_dynamic_pressure_panel_ends_where_q_has_fallen_for_good(datasets):
    ds, _ = datasets
    b = TR.bundle(ds.path, ds.runs)
    t0, cut = TP.q_extent(b)
    # recomputed here: the last time any drawn curve's q is above 1 % of the highest, 15 % on, rounded up to 10 s
    curves = [(b.time, b.bands["q"][4])] + [(c["t"], c["q"]) for cs in b.failed.values() for c in cs]
    peak = max(np.nanmax(q) for _, q in curves)
    last = max(t[np.flatnonzero(q > 0.01 * peak)[-1]] for t, q in curves if np.any(q > 0.01 * peak))
    assert t0 == pytest.approx(b.time[0]) and cut == pytest.approx(np.ceil((t0 + (last - t0) * 1.15) / 10) * 10)
    assert cut < 0.7 * b.time[-1]  # the thesis's q is nil after ~110 s of a 200 s flight
    fig = TP.bundle(b, ds.name)
    ax = next(a for a in fig.axes if a.get_title().startswith("dynamic pressure"))
    assert ax.get_xlim()[1] == pytest.approx(cut) and f"to {cut:.0f} s" in ax.get_title()
    med = F.one(fig, "median:q")  # the data stay whole: only the view ends
    assert F.allclose(med.get_xdata(), b.time) and F.allclose(med.get_ydata(), b.bands["q"][2] / 1e3)
    assert F.overlapping_texts(fig) == []


def test_few_successful_runs_are_drawn_one_by_one(datasets):
    ds, _ = datasets
    runs = ds.runs.copy()
    keep = runs.index[runs["status"] == "ok"][:5]
    runs.loc[~runs.index.isin(keep), "status"] = "ground_impact"  # pretend: 5 ok, the rest failed
    b = TR.bundle(ds.path, runs)
    assert not b.has_bands and len(b.ok_curves) == 5
    fig = TP.bundle(b, "five")
    segs = F.one(fig, "ok_runs:altitude").get_segments()
    ref = _curves(ds, sorted(runs.loc[keep, "run_id"]))
    assert all(F.allclose(s, np.c_[c["t"], c["altitude"] / 1e3]) for s, c in zip(segs, ref.values()))
    assert len(F.one(fig, "failed:ground_impact:q").get_segments()) == RUNS - 5
    assert F.overlapping_texts(fig) == []


# ---- insertion dispersion ----------------------------------------------------------------------------------------

def test_insertion_pairs_follow_the_requirements():
    outs = list(stats.KLM_OUTPUTS) + ["perigee_alt", "apogee_alt"]
    assert insertion.pairs(outs, [{"output": "eps_vk"}, {"output": "perigee_alt"}]) == [
        ("perigee_alt", "apogee_alt"), ("eps_vk", "eps_vl")]
    assert insertion.pairs(outs, []) == [("perigee_alt", "apogee_alt"), ("eps_vl", "eps_vm")]
    assert insertion.pairs(outs, [{"output": "eps_rl"}, {"output": "eps_vl"}]) == [
        ("perigee_alt", "apogee_alt"), ("eps_vk", "eps_vl"), ("eps_vl", "eps_vm"), ("eps_rl", "eps_rm")]


def test_element_errors_the_requirements_name_are_paired_two_by_two():
    outs = list(stats.KLM_OUTPUTS) + ["perigee_alt", "apogee_alt"] + list(insertion.ELEMENT_ERRORS)
    req = [{"output": o} for o in ("sma_error", "ecc_error", "inc_error", "argp_error", "final_mass")]
    # the Delta III campaign's requirements: the shape pair and the plane/argument pair, no klm default
    assert insertion.pairs(outs, req) == [("perigee_alt", "apogee_alt"), ("sma_error", "ecc_error"),
                                          ("inc_error", "argp_error")]
    # one named element alone is drawn against its partner; a named klm output keeps its pair
    assert insertion.pairs(outs, [{"output": "inc_error"}, {"output": "eps_vk"}]) == [
        ("perigee_alt", "apogee_alt"), ("inc_error", "node_error"), ("eps_vk", "eps_vl")]
    # an element error without a finite value (argp of a free argument) takes no part
    ok = pd.DataFrame({"sma_error": [1.0, 2.0], "argp_error": [np.nan, np.nan], "ecc_error": [0.1, 0.2]})
    assert insertion.drawable(ok, ["sma_error", "argp_error", "ecc_error", "absent"]) == ["sma_error", "ecc_error"]
    assert insertion.pairs(["sma_error"], [{"output": "sma_error"}]) == []


def _gto_dataset(n=400, seed=3):
    """A launcher's insertions into GTO, shaped as the Delta III campaign's: perigee 180 km, apogee 35,786 km
    within a km, a semi-major axis error of 100 m nearly proportional to an eccentricity error of 1e-6, plane
    and argument errors of nrad and urad; requirements on the elements far beyond the runs but one."""
    rng = np.random.default_rng(seed)
    da = rng.normal(50.0, 120.0, n)
    df = pd.DataFrame({
        "run_id": np.arange(n), "status": "ok",
        "perigee_alt": 179_873.0 + rng.normal(0.0, 8.0, n), "apogee_alt": 35_786_200.0 + 2.0 * da,
        "sma_error": da, "ecc_error": 1.2e-8 * da + rng.normal(0.0, 2e-8, n),
        "inc_error": rng.normal(-2.5e-8, 6e-8, n), "argp_error": rng.normal(-2e-6, 1.5e-5, n),
        "final_mass": rng.normal(7300.0, 20.0, n)})
    req = [{"name": "semi-major axis", "output": "sma_error", "abs": True, "max": 20000.0},
           {"name": "eccentricity", "output": "ecc_error", "abs": True, "max": 0.002},
           {"name": "inclination", "output": "inc_error", "abs": True, "max": 2e-7},
           {"name": "argument of perigee", "output": "argp_error", "abs": True, "max": 0.00349066}]
    return stats.from_frame(df, {"name": "gto", "requirements": req})


def test_the_insertion_figure_of_a_gto_campaign_pairs_its_elements_on_readable_scales():
    ds = _gto_dataset()
    pairs = insertion.pairs(insertion.drawable(ds.ok, ds.outputs), ds.requirements)
    assert pairs == [("perigee_alt", "apogee_alt"), ("sma_error", "ecc_error"), ("inc_error", "argp_error")]
    fig = plots.insertion_dispersion(ds, pairs)
    assert F.overlapping_texts(fig) == []  # the apogee's 7-digit tick labels and its label inside the figure
    ok = ds.ok
    # eccentricity drawn in units of 1e-6, the angles with SI prefixes (nrad, urad)
    pts = F.one(fig, "runs:sma_error:ecc_error").get_offsets()
    assert F.allclose(pts, np.c_[ok["sma_error"], ok["ecc_error"] * 1e6])
    pts = F.one(fig, "runs:inc_error:argp_error").get_offsets()
    assert F.allclose(pts, np.c_[ok["inc_error"] * 1e9, ok["argp_error"] * 1e6])
    labels = {ax.get_title(): (ax.get_xlabel(), ax.get_ylabel()) for ax in fig.axes}
    assert labels["eccentricity error against semi-major axis error"] == (
        "semi-major axis error [m]", "eccentricity error [\u00d710\u207b\u2076]")
    assert labels["argument of perigee error against inclination error"] == (
        "inclination error [nrad]", "argument of perigee error [\u00b5rad]")
    # a strongly correlated pair in units 1e10 apart still has its ellipse (judged on the correlation)
    ell = F.one(fig, "ellipse:sma_error:ecc_error")
    p = np.c_[ell.get_xdata(), ell.get_ydata() / 1e6]
    xy = ok[["sma_error", "ecc_error"]].to_numpy()
    c, m = np.cov(xy.T), xy.mean(axis=0)
    d = ((p - m) / xy.std(axis=0, ddof=1)).T
    cs = c / np.outer(xy.std(axis=0, ddof=1), xy.std(axis=0, ddof=1))
    assert np.allclose(np.einsum("ij,ij->j", d, np.linalg.solve(cs, d)), 9.0)
    # |inc_error| <= 200 nrad drawn (near the runs), the others named in the notes
    assert sorted(a.get_xdata()[0] for a in F.by_gid(fig, "requirement:inc_error")) == pytest.approx([-200.0, 200.0])
    assert F.by_gid(fig, "requirement:sma_error") == [] and F.by_gid(fig, "requirement:argp_error") == []
    note = " ".join(t.get_text() for ax in fig.axes for t in ax.texts)
    assert "|sma_error| \u2264 20 km" in note and "|argp_error| \u2264" in note


def _legend(fig):
    return [t.get_text() for leg in fig.legends for t in leg.get_texts()]


def test_the_legend_names_requirement_limits_only_where_some_are_drawn():
    ds = _gto_dataset()
    pairs = [("sma_error", "ecc_error"), ("inc_error", "argp_error")]
    assert "requirement limit" in _legend(plots.insertion_dispersion(ds, pairs))  # |inc_error| <= 200 nrad drawn
    fig = plots.insertion_dispersion(ds, pairs[:1])  # 20 km and 0.002: beyond the axes, named in the note
    assert "sample mean" in _legend(fig) and "requirement limit" not in _legend(fig)
    assert F.by_gid(fig, "requirement:sma_error") == [] and F.overlapping_texts(fig) == []
    ds.manifest["requirements"] = []
    fig = plots.insertion_dispersion(ds, [("perigee_alt", "apogee_alt")])
    assert "sample mean" in _legend(fig) and "requirement limit" not in _legend(fig)
    assert F.overlapping_texts(fig) == []


def test_the_ellipse_is_the_sample_3_sigma_contour():
    rng = np.random.default_rng(5)
    x = rng.normal(size=4000)
    y = 0.6 * x + 0.3 * rng.normal(size=4000) + 2.0
    e = insertion.ellipse(x, y)
    c = np.cov(np.vstack([x, y]))
    d = np.vstack([e["x"] - x.mean(), e["y"] - y.mean()])
    assert np.allclose(np.einsum("ij,ij->j", d, np.linalg.solve(c, d)), 9.0)
    md2 = np.einsum("ij,ij->j", np.vstack([x - x.mean(), y - y.mean()]),
                    np.linalg.solve(c, np.vstack([x - x.mean(), y - y.mean()])))
    assert e["outside"] == int((md2 > 9).sum())
    assert e["outside"] / 4000 == pytest.approx(1 - insertion.gaussian_share(3.0), abs=0.005)  # 1.1 %
    assert insertion.ellipse(x, 2 * x) is None and insertion.ellipse(x[:2], y[:2]) is None


def test_the_insertion_figure_draws_the_runs_the_ellipse_and_the_limits(datasets):
    ds, _ = datasets
    fig = plots.insertion_dispersion(ds)
    assert F.overlapping_texts(fig) == []
    ok = ds.ok
    pts = F.one(fig, "runs:perigee_alt:apogee_alt").get_offsets()
    assert F.allclose(pts, np.c_[ok["perigee_alt"], ok["apogee_alt"]] / 1e3)  # drawn in km
    ell = F.one(fig, "ellipse:perigee_alt:apogee_alt")
    p = np.c_[ell.get_xdata(), ell.get_ydata()] * 1e3
    xy = ok[["perigee_alt", "apogee_alt"]].to_numpy()
    c, m = np.cov(xy.T), xy.mean(axis=0)
    d = (p - m).T
    assert np.allclose(np.einsum("ij,ij->j", d, np.linalg.solve(c, d)), 9.0)
    assert F.allclose(F.one(fig, "mean:perigee_alt:apogee_alt").get_xydata(), [m / 1e3])
    # the perigee requirement (>= 200 km) as a vertical line at 200 km; |eps_vk|, |eps_vl| <= 5 m/s as a box
    lim = F.one(fig, "requirement:perigee_alt")
    assert F.allclose(lim.get_xdata(), [200.0, 200.0])
    box = F.by_gid(fig, "requirement:eps_vk")
    assert sorted(a.get_xdata()[0] for a in box) == [-5.0, 5.0]
    # the count of runs outside the ellipse, as the panel writes it
    dd = (xy - m).T
    out = int((np.einsum("ij,ij->j", dd, np.linalg.solve(c, dd)) > 9).sum())
    notes = [t.get_text() for ax in fig.axes for t in ax.texts]
    assert any(t.startswith(f"{len(ok)} runs, {out} (") for t in notes), notes


def test_a_limit_far_beyond_the_runs_is_named_not_drawn(datasets):
    _, fl = datasets  # flight IGM: |eps_vk| of a few cm/s against a 5 m/s limit
    fig = plots.insertion_dispersion(fl, [("eps_vk", "eps_vl")])
    assert F.by_gid(fig, "requirement:eps_vk") == [] and F.by_gid(fig, "requirement:eps_vl") == []
    note = " ".join(t.get_text() for ax in fig.axes for t in ax.texts)
    assert "beyond the axes: |eps_vk| \u2264 5 m/s; |eps_vl| \u2264 5 m/s" in note
    assert fig.axes[0].get_xlabel() == "eps_vk (downrange velocity) [mm/s]"  # a prefix, not 0.01 m/s ticks
    pts = F.one(fig, "runs:eps_vk:eps_vl").get_offsets()
    assert F.allclose(pts, fl.ok[["eps_vk", "eps_vl"]].to_numpy() * 1e3)


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_insertion_figure_text_never_overlaps(datasets, n):
    ds, _ = datasets
    pairs = [("perigee_alt", "apogee_alt"), ("eps_vk", "eps_vl"), ("eps_vl", "eps_vm"), ("eps_rl", "eps_rm")][:n]
    assert F.overlapping_texts(plots.insertion_dispersion(ds, pairs)) == []


# ---- two datasets on readable scales --------------------------------------------------------------------------

def test_spreads_ten_times_apart_are_drawn_as_ecdfs_of_abs_value(datasets):
    a, b = datasets
    sp = stats.compare_spreads(a, b)
    assert sp.loc["time_of_flight", "mode"] == "overlay"
    assert (sp.loc[["eps_rl", "eps_vk", "eps_vl", "eps_vm"], "mode"] == "ecdf").all()
    assert (sp.loc["eps_vk", "ratio"] > 100)
    wa = np.subtract(*np.percentile(a.ok["eps_vk"], [97.5, 2.5]))
    assert sp.loc["eps_vk", "spread_a"] == pytest.approx(wa)
    fig = plots.compare_distributions(a, b, spreads=sp)
    assert F.overlapping_texts(fig) == []
    for k, d in (("A", a), ("B", b)):
        line = F.one(fig, f"ecdf:{k}:eps_vk")
        v = np.sort(np.abs(d.ok["eps_vk"].to_numpy()))
        assert F.allclose(line.get_xdata()[1:], v)
        assert F.allclose(line.get_ydata()[1:], np.arange(1, v.size + 1) / v.size)
        assert line.axes.get_xscale() == "log"
        st = F.one(fig, f"hist:{k}:time_of_flight")
        edges = st.get_data().edges
        assert np.array_equal(st.get_data().values, np.histogram(d.ok["time_of_flight"], edges)[0])
    # the requirement |eps_vk| <= 5 m/s on the ECDF's axis, between the two
    assert [ln.get_xdata()[0] for ln in F.by_gid(fig, "requirement")
            if ln.axes is F.one(fig, "ecdf:A:eps_vk").axes] == [5.0]


def test_an_offset_quantity_gets_panels_of_its_own():
    ra = S.make_runs(300, seed=3)
    rb = S.make_runs(300, seed=4)
    rb["time_of_flight"] = 201.0 + 0.002 * (rb["time_of_flight"] - 201.0)  # 500 times narrower, about 201 s
    a, b = stats.from_frame(ra, {"campaign_name": "wide"}), stats.from_frame(rb, {"campaign_name": "narrow"})
    sp = stats.compare_spreads(a, b, ["time_of_flight", "eps_vk"])
    assert sp.loc["time_of_flight", "mode"] == "separate"
    fig = plots.compare_distributions(a, b, spreads=sp)
    ha, hb = F.one(fig, "hist:A:time_of_flight"), F.one(fig, "hist:B:time_of_flight")
    assert ha.axes is not hb.axes
    lo, hi = hb.axes.get_xlim()
    assert hi - lo < 0.05 * (b.ok["time_of_flight"].max() - b.ok["time_of_flight"].min()) * 1000  # its own scale
    assert F.overlapping_texts(fig) == []


def test_the_paired_differences_stay_b_minus_a_run_by_run(datasets):
    a, b = datasets
    fig = plots.paired_differences(a, b)
    assert F.overlapping_texts(fig) == []
    ra, rb = a.runs.set_index("run_id"), b.runs.set_index("run_id")
    ids = ra.index[(ra["status"] == "ok") & (rb["status"] == "ok")]  # same seed and inputs run by run
    for c in ("time_of_flight", "eps_vk"):
        st = F.one(fig, f"paired:{c}")
        d = (rb.loc[ids, c] - ra.loc[ids, c]).to_numpy()
        assert np.array_equal(st.get_data().values, np.histogram(d, st.get_data().edges)[0])
    assert f"over the {len(ids)} runs with the same inputs" in fig.texts[0].get_text()


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 7, 9, 12])
def test_comparison_text_never_overlaps_at_any_number_of_outputs(datasets, n):
    a, b = datasets
    outs = (list(stats.KLM_OUTPUTS) + ["perigee_alt", "apogee_alt", "propellant_used", "final_mass", "max_q",
                                       "inc_target"])[:n]
    fig = plots.compare_distributions(a, b, outs)
    assert F.overlapping_texts(fig) == []
    assert fig.get_size_inches()[0] <= 14.0  # three panels a row at most


# ---- the report --------------------------------------------------------------------------------------------------

def test_the_report_opens_with_the_bundle_and_the_ellipse_and_compares_readably(datasets, tmp_path):
    a, b = datasets
    path = write_report(a.path, tmp_path / "rep", other=b.path, workers=1)
    html = path.read_text()
    assert "could not be computed" not in html and "could not be drawn" not in html
    keys = re.findall(r'<h2 id="([a-z]+)"', html)
    assert keys[:4] == ["glance", "trajectories", "insertion", "requirements"]
    figs = tmp_path / "rep" / "figures"
    for f in ("trajectory_bundle.png", "insertion_dispersion.png", "compare_histograms.png", "compare_paired.png"):
        assert (figs / f).stat().st_size > 10_000, f
    assert f"Time histories stored for {RUNS} of {RUNS} runs (decimated, every 10th integrator step)" in html
    assert "over the successful runs still flying there" in html
    t = pd.read_csv(tmp_path / "rep" / "tables" / "insertion_ellipses.csv")
    assert list(t["x"]) == ["perigee_alt", "eps_vk", "eps_vl", "eps_rl"] and (t["runs"] == len(a.ok)).all()
    sp = pd.read_csv(tmp_path / "rep" / "tables" / "compare_spreads.csv").set_index("output")
    assert sp.loc["eps_vk", "mode"] == "ecdf" and "ECDFs of |value|, log axis" in html
    # a dataset without time histories has no bundle section, and the report says nothing about one
    flight = write_report(b.path, tmp_path / "rep2", workers=1).read_text()
    assert 'id="trajectories"' not in flight and 'id="insertion"' in flight


# ---- the bundle drawn early, in a child of its own -------------------------------------------------------------

def _line_fig(k):
    fig, ax = plt.subplots(figsize=(2, 1.5))
    ax.plot([0, 1, 2], [0, k, 2 * k])
    return fig


def test_an_early_figure_gives_the_bytes_of_one_drawn_here():
    from mc.report import render

    here = render.draw(lambda: _line_fig(3))
    early = render.Early(lambda: _line_fig(3), workers=2)
    assert early.proc is not None or not hasattr(__import__("os"), "fork")
    assert early.result() == here and here[1] is None
    assert render.Early(lambda: _line_fig(3), workers=1).result() == here  # no child: drawn when asked


def test_an_early_child_that_dies_leaves_its_figure_to_this_process():
    import os

    from mc.report import render

    pid = os.getpid()

    def job():
        if os.getpid() != pid:
            os._exit(3)
        return _line_fig(5)
    got = render.Early(job, workers=2).result()
    assert got == render.draw(lambda: _line_fig(5))


def test_the_report_is_the_same_with_the_bundle_drawn_early_or_not(datasets, tmp_path):
    a, _ = datasets
    one = write_report(a.path, tmp_path / "one", workers=1)
    two = write_report(a.path, tmp_path / "two", workers=2)
    for f in sorted((tmp_path / "one" / "figures").glob("*.png")):
        assert f.read_bytes() == (tmp_path / "two" / "figures" / f.name).read_bytes(), f.name
    strip = lambda h: re.sub(r"report written</b> [^ <]+", "", h)  # noqa: E731
    assert strip(one.read_text()) == strip(two.read_text())
