"""Plane targeting (issue 28, item 3): a target inclination (or a sun-synchronous one from J2), the
heading that puts the vehicle in that plane north or south with the Earth's rotation taken out, and
PEG nulling the out-of-plane error.

References: the J2 nodal rate checked against an orbit integrated with J2 gravity (scipy); the
launch-heading correction against the velocity triangle it solves; flights of the Delta III file
(campaigns/delta-iii.toml, retargeted) whose insertion is judged by the kernel's osculating elements.
"""
import math
import re

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from conftest import CAMPAIGNS
from core.flight import simulate_batch
from core.models.frames import SUN_MEAN_MOTION, launch_heading, sun_synchronous_inclination
from core.params import STATUS
from mc.cli import main
from mc.inputs.scenario import load_scenario

MU, RE, J2 = 3.986004418e14, 6378137.0, 1.08262668e-3


@pytest.mark.parametrize("h_km, i_deg", [(500.0, 97.40), (600.0, 97.79), (800.0, 98.60), (1000.0, 99.48)])
def test_sun_synchronous_inclination_is_the_published_one(h_km, i_deg):
    # Wertz & Larson, Space Mission Analysis and Design, Fig. 6-8 / the table of sun-synchronous
    # circular orbits (two decimals)
    i = math.degrees(sun_synchronous_inclination(RE + h_km * 1e3, 0.0, MU, RE, J2))
    assert i == pytest.approx(i_deg, abs=0.006)


def test_sun_synchronous_node_turns_with_the_sun_under_integrated_j2():
    """An orbit at the derived inclination, integrated with J2 gravity for 15 revolutions: its mean
    node rate (from the angular momentum's direction) is the Sun's 360 deg per year within 1 %
    (the short-period terms average out over whole revolutions)."""
    a = RE + 700e3
    i = sun_synchronous_inclination(a, 0.0, MU, RE, J2)

    def f(t, y):
        r = y[:3]
        rn = np.linalg.norm(r)
        z2 = (r[2] / rn) ** 2
        k = 1.5 * J2 * MU * RE ** 2 / rn ** 5
        acc = -MU * r / rn ** 3 + k * r * np.array([5 * z2 - 1, 5 * z2 - 1, 5 * z2 - 3])
        return np.concatenate([y[3:], acc])

    v = math.sqrt(MU / a)
    y0 = [a, 0.0, 0.0, 0.0, v * math.cos(i), v * math.sin(i)]
    period = 2 * math.pi * math.sqrt(a ** 3 / MU)
    t_end = 15 * period
    s = solve_ivp(f, (0, t_end), y0, rtol=1e-11, atol=1e-6, t_eval=np.linspace(0, t_end, 1501))
    h = np.cross(s.y[:3].T, s.y[3:].T)
    raan = np.unwrap(np.arctan2(h[:, 0], -h[:, 1]))
    rate = np.polyfit(s.t, raan, 1)[0]
    assert rate == pytest.approx(SUN_MEAN_MOTION, rel=0.01)


@pytest.mark.parametrize("az_deg", [45.0, 100.0, -10.0, 190.0])
def test_launch_heading_adds_the_sites_speed_to_give_the_inertial_azimuth(az_deg):
    az, v, vs = math.radians(az_deg), 7700.0, 408.0
    hd = launch_heading(az, v, vs)
    # Earth-relative velocity along the heading, of the size that makes the inertial speed v
    north, east = math.cos(hd), math.sin(hd)
    # solve |u (north, east) + (0, vs)| = v for u > 0
    b = 2 * vs * east
    u = (-b + math.sqrt(b * b - 4 * (vs * vs - v * v))) / 2
    vi = np.array([u * north, u * east + vs])
    assert np.linalg.norm(vi) == pytest.approx(v, rel=1e-12)
    assert math.atan2(vi[1], vi[0]) == pytest.approx(math.atan2(math.sin(az), math.cos(az)), abs=1e-12)


def _retarget(tmp_path, target, launch_extra=None, name="t"):
    text = (CAMPAIGNS / "delta-iii.toml").read_text()
    i, j = text.index("[target]"), text.index("[guidance]")
    text = text[:i] + "[target]\n" + target + "\n" + text[j:]
    if launch_extra:
        text = text.replace("[launch]\n", "[launch]\n" + launch_extra + "\n")
    p = tmp_path / f"{name}.toml"
    p.write_text(text)
    return p


def _fly(path):
    sc = load_scenario(path)
    o = simulate_batch(sc.records(1))[0]
    return sc, o


@pytest.fixture(scope="module")
def iss_flights(tmp_path_factory):
    """Delta III to a 400 km circular orbit at 51.6 deg from 28.5 deg: north and south, the heading
    corrected for the Earth's rotation, and headings 3 deg either side of it given explicitly."""
    tmp = tmp_path_factory.mktemp("plane")
    tgt = "altitude_m = 400000.0\ninclination_deg = 51.6"
    out = {}
    for d in ("north", "south"):
        out[d] = _fly(_retarget(tmp, tgt, f'direction = "{d}"', d))
    sc, _ = out["north"]
    heading = math.degrees(sc.data["site"][2])
    for k, dh in (("minus", -3.0), ("plus", 3.0), ("inertial", None)):
        az = math.degrees(sc.data["site"][3]) if dh is None else heading + dh
        out[k] = _fly(_retarget(tmp, tgt, f"azimuth_deg = {az!r}", k))
    return out


def test_peg_flies_into_the_inclined_plane_north_and_south(iss_flights):
    for d in ("north", "south"):
        sc, o = iss_flights[d]
        assert STATUS[int(o["status"])] == "ok", d
        assert abs(math.degrees(o["inc_error"])) < 1e-4, (d, o["inc_error"])
        assert abs(o["sma_error"]) < 1.0 and abs(o["ecc_error"]) < 1e-6
    # north and south: the same inclination, the ascending and the descending pass over the site
    hn = iss_flights["north"][0].target_vectors()[0]
    hs = iss_flights["south"][0].target_vectors()[0]
    assert math.degrees(math.acos(hn[2])) == pytest.approx(51.6, abs=1e-9)
    assert math.degrees(math.acos(hs[2])) == pytest.approx(51.6, abs=1e-9)
    assert np.dot(hn, hs) < 0.99


def test_the_rotation_corrected_heading_costs_least(iss_flights):
    """The heading corrected for the site's 408 m/s eastward speed leaves more propellant than the
    plane's inertial azimuth flown as the heading (2.24 deg off here) and than 3 deg either side."""
    m = {k: float(iss_flights[k][1]["final_mass"]) for k in ("north", "minus", "plus", "inertial")}
    for k in ("minus", "plus", "inertial"):
        assert STATUS[int(iss_flights[k][1]["status"])] == "ok"
        assert m["north"] > m[k], m
    sc = iss_flights["north"][0]
    assert 1.0 < math.degrees(sc.data["site"][3] - sc.data["site"][2]) < 3.0  # 2.24 deg


def test_sun_synchronous_target_flies_to_its_inclination(tmp_path):
    sc, o = _fly(_retarget(tmp_path, "altitude_m = 800000.0\nsun_synchronous = true"))
    i_ss = math.degrees(sun_synchronous_inclination(sc.data["target"]["a"], 0.0, sc.data["environment"]["mu_m3_s2"],
                                                    sc.data["environment"]["earth_radius_m"], J2))
    assert sc.data["target"]["inclination_deg"] == pytest.approx(i_ss, abs=1e-12)
    assert STATUS[int(o["status"])] == "ok"
    assert abs(math.degrees(o["inc_error"])) < 1e-4


@pytest.mark.parametrize("target, key, words", [
    ("altitude_m = 500000.0\nsun_synchronous = true\ninclination_deg = 97.4", "target.sun_synchronous", "not both"),
    ("altitude_m = 7000000.0\nsun_synchronous = true", "target.sun_synchronous", "too slowly"),
    ("altitude_m = 500000.0\ninclination_deg = 10.0", "target.inclination_deg", "cannot be reached"),
])
def test_bad_plane_targets_get_one_line(tmp_path, capsys, target, key, words):
    p = _retarget(tmp_path, target)
    assert main(["simulate", str(p), "--trajectory", str(tmp_path / "traj.parquet")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and key in err[0] and re.search(words, err[0]), err
    assert not (tmp_path / "traj.parquet").exists()
