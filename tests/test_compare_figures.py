"""``mc compare``'s figures a planner reads: altitude against downrange, and altitude, speed, flight-path angle
and thrust direction against time, every method on one set of axes with its end point marked, drawn from
``trajectories.parquet`` (values read back from the figures' lines); the thesis-style xyz figures only with
``--xyz``, and an axis that carries no information (z on a planar case) not drawn.

The comparison is flown on the Table 4.1 case with ``--methods igm,peg`` (both IGM forms and PEG: a few
seconds; the optimum and E guidance are ``tests/test_compare.py``'s, whose run draws every figure too).
"""
import subprocess
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402

import figure_text as F  # noqa: E402
from conftest import CAMPAIGNS, ROOT  # noqa: E402
from mc.report import trajectory_plots as TP  # noqa: E402

CASE = CAMPAIGNS / "thesis-comparison.toml"
METHODS = ["IGM", "IGM linear-tangent", "PEG"]


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    out = tmp_path_factory.mktemp("cmpfig") / "out"
    p = subprocess.run([sys.executable, "-m", "mc", "compare", str(CASE), "--out", str(out), "--methods", "igm,peg",
                        "--quiet"], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    assert p.stdout == "" and p.stderr == ""  # --quiet: nothing printed, the files are the result
    return out, pd.read_parquet(out / "trajectories.parquet")


@pytest.fixture(autouse=True)
def _close():
    yield
    plt.close("all")


def _downrange(d):
    """Downrange recomputed here: the Earth's radius times the angle travelled in the xy plane."""
    x, y, z = d["x"].to_numpy(), d["y"].to_numpy(), d["z"].to_numpy()
    re_ = np.sqrt(x[0] ** 2 + y[0] ** 2 + z[0] ** 2) - d["altitude"].iloc[0]
    return re_ * (np.arctan2(x, y) - np.arctan2(x[0], y[0]))


def test_the_planner_figures_are_written_and_the_xyz_ones_only_on_request(compared):
    out, tdf = compared
    assert list(dict.fromkeys(tdf["method"])) == METHODS
    for f in ("altitude_downrange.png", "time_histories.png", "thrust.png"):
        assert (out / f).stat().st_size > 10_000, f
    for f in ("position.png", "velocity.png", "steering.png"):
        assert not (out / f).exists(), f


def test_altitude_against_downrange_for_every_method_with_its_end_marked(compared):
    _, tdf = compared
    fig = TP.methods_altitude_downrange(tdf, name="thesis-comparison")
    assert len(fig.axes) == 1  # planar: no crossrange panel
    assert F.overlapping_texts(fig) == []
    for m in METHODS:
        d = tdf[tdf["method"] == m]
        line = F.one(fig, f"method:{m}:altitude_downrange")
        assert F.allclose(line.get_xdata(), _downrange(d) / 1e3, rtol=1e-12, atol=1e-9)
        assert F.allclose(line.get_ydata(), d["altitude"] / 1e3)
        end = F.one(fig, f"end:{m}:altitude_downrange")
        assert F.allclose(end.get_xydata(), [[_downrange(d)[-1] / 1e3, d["altitude"].iloc[-1] / 1e3]])
    # the three insertions are where the table says: the cut-off altitude 270 km, PEG and the tangent form
    # farther downrange than the thesis IGM (its insertion range angle 2.09 deg, PEG's 3.49 deg)
    ends = {m: F.one(fig, f"end:{m}:altitude_downrange").get_xydata()[0] for m in METHODS}
    assert all(abs(e[1] - 270.0) < 0.01 for e in ends.values())
    assert ends["IGM"][0] < ends["PEG"][0] < ends["IGM linear-tangent"][0]
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert legend == METHODS


def test_time_histories_draw_altitude_speed_flight_path_angle_and_thrust_direction(compared):
    _, tdf = compared
    fig = TP.methods_time_histories(tdf)
    assert [ax.get_ylabel() for ax in fig.axes] == ["altitude [km]", "speed (inertial) [km/s]",
                                                    "flight-path angle [deg]",
                                                    "thrust pitch above the local horizontal [deg]"]
    assert F.overlapping_texts(fig) == []
    for m in METHODS:
        d = tdf[tdf["method"] == m]
        t = d["t"].to_numpy()
        v = np.sqrt(d["vx"] ** 2 + d["vy"] ** 2 + d["vz"] ** 2).to_numpy()
        assert F.allclose(F.one(fig, f"method:{m}:speed").get_xydata(), np.c_[t, v / 1e3])
        # flight-path angle: the radial velocity against the horizontal one, recomputed here
        r = d[["x", "y", "z"]].to_numpy()
        vel = d[["vx", "vy", "vz"]].to_numpy()
        vr = np.einsum("ij,ij->i", r, vel) / np.linalg.norm(r, axis=1)
        fpa = np.degrees(np.arctan2(vr, np.sqrt(v ** 2 - vr ** 2)))
        got = F.one(fig, f"method:{m}:flight_path_angle").get_ydata()
        fwd = got < 89.0  # where it moves downrange (the thesis IGM climbs past the vertical for a while)
        assert F.allclose(got[fwd], fpa[fwd], atol=1e-9)
        # thrust pitch above the local horizontal: the xyz pitch plus the angle travelled (planar case)
        theta = np.arctan2(d["x"], d["y"]).to_numpy()
        pitch = np.degrees(np.angle(np.exp(1j * (d["pitch_xyz"].to_numpy() + theta))))
        assert F.allclose(F.one(fig, f"method:{m}:thrust_pitch").get_ydata(), pitch, atol=1e-9)
        end = F.one(fig, f"end:{m}:altitude").get_xydata()[0]
        assert end[0] == pytest.approx(t[-1]) and end[1] == pytest.approx(d["altitude"].iloc[-1] / 1e3)
    # the thesis IGM flies back uprange for a while after the release (its flight-path angle passes 90 deg)
    assert np.nanmax(F.one(fig, "method:IGM:flight_path_angle").get_ydata()) > 90.0


def test_an_axis_without_information_is_not_drawn_and_one_with_it_is(compared):
    _, tdf = compared
    assert (tdf["z"] == 0).all()  # the Table 4.1 case is planar
    pos = TP.methods_xyz(tdf, "position")
    assert [ax.get_ylabel() for ax in pos.axes] == ["x [km]", "y [km] (from the Earth's centre)"]
    assert "not drawn (constant): z" in pos.texts[0].get_text()
    assert F.overlapping_texts(pos) == []
    steer = TP.methods_xyz(tdf, "steering")
    assert len(steer.axes) == 1
    # out of the plane: a crossrange drift gives the crossrange panels (a straight-line offset of 1 km)
    tilted = tdf.copy()
    tilted["z"] = 1e3 * (tilted["t"] - tilted["t"].min()) / np.ptp(tilted["t"])
    tilted["yaw_xyz"] = 0.01
    fig = TP.methods_time_histories(tilted)
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert "crossrange [km]" in labels and "thrust out of the xy plane [deg]" in labels
    ad = TP.methods_altitude_downrange(tilted)
    assert len(ad.axes) == 2 and ad.axes[1].get_ylabel() == "crossrange [km]"
    assert F.overlapping_texts(fig) == [] and F.overlapping_texts(ad) == []


def test_xyz_figures_on_request(compared, tmp_path):
    out, tdf = compared
    names = TP.compare_figures(tdf, tmp_path, xyz=True, name="thesis-comparison")
    assert names == ["altitude_downrange.png", "time_histories.png", "thrust.png", "position.png", "velocity.png",
                     "steering.png"]
    assert all((tmp_path / n).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for n in names)
    th = TP.methods_thrust(tdf)
    for m in METHODS:
        d = tdf[tdf["method"] == m]
        assert F.allclose(F.one(th, f"method:{m}:thrust").get_ydata(), d["thrust"] / 1e3)
    assert F.overlapping_texts(th) == []


@pytest.fixture(scope="module")
def launcher(tmp_path_factory):
    """``mc compare`` of a launcher (Delta III, vehicle description 2): its PEG flight beside the multi-phase
    optimum."""
    out = tmp_path_factory.mktemp("cmpd3") / "out"
    p = subprocess.run([sys.executable, "-m", "mc", "compare", str(CAMPAIGNS / "delta-iii.toml"), "--out", str(out),
                        "--quiet"], cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stderr
    return out, pd.read_parquet(out / "trajectories.parquet")


def test_a_launchers_optimum_brings_its_own_thrust_and_direction(launcher):
    out, tdf = launcher
    assert list(dict.fromkeys(tdf["method"])) == ["PEG", "optimal"]
    opt = tdf[tdf["method"] == "optimal"]
    burn = opt["thrust"] > 0
    assert burn.mean() > 0.9 and np.isfinite(opt.loc[burn, "pitch_xyz"]).all()
    assert opt["thrust"].max() == pytest.approx(tdf.loc[tdf["method"] == "PEG", "thrust"].max(), rel=0.05)
    fig = TP.methods_time_histories(tdf, name="delta-iii")
    assert F.overlapping_texts(fig) == []
    y = F.one(fig, "method:optimal:thrust_pitch").get_ydata()
    assert np.isfinite(y).sum() > 0.9 * len(y) and np.nanmax(y) > 20.0  # deg above the local horizontal
    # the pad's six-digit kilograms as tonnes, the labels clear of each other
    fig = TP.methods_thrust(tdf, name="delta-iii")
    assert F.overlapping_texts(fig) == []
    m = F.one(fig, "method:PEG:mass")
    assert F.allclose(m.get_ydata(), tdf.loc[tdf["method"] == "PEG", "mass"] / 1e3)
    assert "mass [t]" in [ax.get_ylabel() for ax in fig.axes]
    for f in ("altitude_downrange.png", "time_histories.png", "thrust.png"):
        assert (out / f).stat().st_size > 10_000, f
