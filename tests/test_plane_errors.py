"""Inclination and node errors against the target plane (outputs inc_error, node_error)."""
import math

import numpy as np

from core.models.frames import axes_eci
from core.flight import simulate_batch
from mc.inputs.scenario import load_scenario
from conftest import CAMPAIGNS


def _reference(o, lat, lon, az):
    """Plain numpy: the orbit normal and the target plane's normal in ECI, their inclinations and nodes."""
    ax = axes_eci(lat, lon, az)  # rows: x, y, z axes in ECI
    r = np.array([o["rx"], o["ry"], o["rz"]])
    v = np.array([o["vx"], o["vy"], o["vz"]])
    h = ax.T @ np.cross(r, v)
    ht = ax.T @ np.array([0.0, 0.0, -1.0])  # the target moves from y towards x: h along -z
    inc = lambda n: math.acos(n[2] / np.linalg.norm(n))  # noqa: E731
    node = lambda n: math.atan2(n[0], -n[1])  # noqa: E731  (z x h)
    dn = (node(h) - node(ht) + math.pi) % (2 * math.pi) - math.pi
    return inc(h) - inc(ht), dn


def test_plane_errors_match_an_independent_computation():
    sc = load_scenario(CAMPAIGNS / "thesis-mc-nominal.toml")
    vz = np.array([0.0, 25.0, -40.0])  # a release velocity out of the target plane: the orbit plane turns
    R = sc.records(3, truth={"release.velocity_m_s.z": vz, "release.z_m": [0.0, 150.0, -100.0]})
    R["tmax"] = 40.0  # stopped early (time limit), before the guidance has turned the plane into the target's
    o = simulate_batch(R)
    for i in range(3):
        di, dn = _reference(o[i], R["lat"][i], R["lon"][i], R["azimuth"][i])
        assert abs(o["inc_error"][i] - di) < 1e-12
        assert abs(o["node_error"][i] - dn) < 1e-12
    # the angle between the planes is at least the inclination error (spherical triangle)
    assert np.all(o["inc_target"] >= np.abs(o["inc_error"]) - 1e-12)
    assert abs(o["inc_error"][0]) < 1e-9 and abs(o["node_error"][0]) < 1e-9  # in the plane
    assert abs(o["inc_error"][1]) > 1e-4 and abs(o["node_error"][2]) > 1e-4


def test_node_error_undefined_for_an_equatorial_target():
    sc = load_scenario(CAMPAIGNS / "thesis-mc-nominal.toml")
    R = sc.records(1)
    R["lat"] = 0.0
    R["azimuth"] = math.pi / 2  # due east from the equator: the target orbit is equatorial
    o = simulate_batch(R)
    assert math.isnan(o["node_error"][0])
    assert abs(o["inc_error"][0] - o["inc"][0]) < 1e-12
