"""The INS under a launcher of schema version 2 (`[navigation]`, the same section as version 1): the
engine model's steps and the open-loop steering with the INS beside the truth
(core.dynamics._rk4_gen_ins), against perfect navigation bit for bit with every error zero, a fixed
accelerometer bias against the closed-form Schuler response, and the guidance steering the
navigated state onto the target (the truth's insertion error is minus the navigation error)."""
import math

import numpy as np
import pytest

from conftest import CAMPAIGNS
from core.flight import simulate_batch
from core.params import OUT_DTYPE, STATUS
from mc.cli import main
from mc.inputs.scenario import load_scenario

G0 = 9.80665


def _with_nav(tmp_path, src, nav, name="s"):
    text = src.read_text() if hasattr(src, "read_text") else src
    p = tmp_path / f"{name}.toml"
    p.write_text(text + "\n" + nav + "\n")
    return p


ZERO_INS = '[navigation]\nmodel = "ins"'


@pytest.mark.parametrize("src", ["delta-iii.toml", "smallsat-airlaunch.toml"])
def test_an_ins_with_every_error_zero_flies_the_perfect_runs_bits(tmp_path, src):
    """The Delta III (open loop from the pad, PEG on held thrust) and the air launch (a pitch program
    on an engine with an exit area, PEG on the upper stage): an INS whose errors are all zero gives
    every output of perfect navigation bit for bit."""
    a = simulate_batch(load_scenario(CAMPAIGNS / src).records(1))[0]
    b = simulate_batch(load_scenario(_with_nav(tmp_path, CAMPAIGNS / src, ZERO_INS)).records(1))[0]
    assert STATUS[int(a["status"])] == "ok"
    for f in OUT_DTYPE.names:
        if f.startswith("nav_err"):
            assert b[f] == 0.0, f
            continue
        assert (a[f] == b[f]) or (np.isnan(a[f]) and np.isnan(b[f])), f


OPEN_LOOP = """
schema_version = 2
[environment]
atmosphere = "none"
earth_rotation = false
[vehicle]
payload_mass_kg = 3000.0
reference_area_m2 = 1.0
cd = 0.0
[[vehicle.engine_set]]
name = "s1"
thrust_vac_n = 300000.0
isp_s = 300.0
propellant_kg = 18000.0
dry_mass_kg = 1500.0
exit_area_m2 = 0.3
[[sequence]]
event = "ignite"
set = "s1"
at = "liftoff"
[release]
altitude_m = 12000.0
speed_m_s = 250.0
drop_s = 4.0
latitude_deg = 10.0
azimuth_deg = 70.0
pitch_table = { time_s = [0.0, 20.0, 60.0, 120.0], pitch_deg = [60.0, 55.0, 30.0, 10.0] }
[target]
altitude_m = 400000.0
[guidance]
law = "open-loop"
[simulation]
step_s = 0.5
max_time_s = 1000.0
"""


def test_a_fixed_accelerometer_bias_grows_as_the_schuler_response(tmp_path):
    """A 1000 micro-g bias along x, nothing else, over the 4 s drop and the 180 s open-loop burn: the
    navigated position's error is ``b / w^2 (1 - cos w t)`` along the bias (w^2 = mu / r^3, the
    Schuler frequency at the mean radius), 0.5 b t^2 = 166 m less 0.4 %; to 1 %."""
    nav = ZERO_INS + "\n[navigation.fixed]\naccel_bias_micro_g = { x = 1000.0 }"
    sc = load_scenario(_with_nav(tmp_path, OPEN_LOOP, nav))
    o = simulate_batch(sc.records(1))[0]
    b = 1000e-6 * G0
    t = 4.0 + float(o["time_of_flight"])
    r = 0.5 * (6378137.0 + 12000.0 + 6378137.0 + float(o["altitude"]))
    w = math.sqrt(3.986004418e14 / r ** 3)
    want = b / w ** 2 * (1.0 - math.cos(w * t))
    got = math.sqrt(o["nav_err_rk"] ** 2 + o["nav_err_rl"] ** 2 + o["nav_err_rm"] ** 2)
    assert got == pytest.approx(want, rel=0.01)
    vgot = math.sqrt(o["nav_err_vk"] ** 2 + o["nav_err_vl"] ** 2 + o["nav_err_vm"] ** 2)
    assert vgot == pytest.approx(b / w * math.sin(w * t), rel=0.01)


def test_the_guidance_steers_the_navigated_state_onto_the_target(tmp_path):
    """Delta III to a 400 km circular orbit on a tactical INS's fixed errors (alignment, gyro and
    accelerometer biases): PEG flies the navigated state into the orbit (a circle: the target's
    radius does not depend on where along it the insertion is), so the truth misses it by minus the navigation
    error, read on the target's axes at the true position (8.8 km, 20 m/s here): they cancel to 2 m and
    5 cm/s, once the two radii's angle is taken out."""
    nav = (ZERO_INS + "\n[navigation.fixed]\nalignment_mrad = { x = 0.3, y = 2.0, z = -0.3 }\n"
           "gyro_bias_deg_h = { x = 3.0, y = -3.0, z = 3.0 }\naccel_bias_micro_g = { x = 750.0, y = -750.0, z = 750.0 }")
    text = (CAMPAIGNS / "delta-iii.toml").read_text()
    text = text[:text.index("[target]")] + "[target]\naltitude_m = 400000.0\n\n" + text[text.index("[guidance]"):]
    o = simulate_batch(load_scenario(_with_nav(tmp_path, text, nav)).records(1))[0]
    assert STATUS[int(o["status"])] == "ok"
    err_v = math.sqrt(o["nav_err_vk"] ** 2 + o["nav_err_vl"] ** 2 + o["nav_err_vm"] ** 2)
    assert err_v > 5.0  # the errors are not small
    r = float(o["altitude"]) + 6378145.0
    v = math.sqrt(3.986012e14 / r)
    horiz2 = o["nav_err_rk"] ** 2 + o["nav_err_rm"] ** 2
    # the navigated radius is the target's: the true one less the error's radial part, less the
    # second-order r (dtheta^2 / 2) of the angle dtheta = |horizontal error| / r between the two radii
    assert o["eps_rl"] + o["nav_err_rl"] == pytest.approx(-horiz2 / (2 * r), abs=2.0)
    assert o["eps_rm"] + o["nav_err_rm"] == pytest.approx(0.0, abs=2.0)
    assert o["eps_vk"] + o["nav_err_vk"] == pytest.approx(0.0, abs=0.05)
    # the radial axes differ by dtheta = err_rk / r: the navigated velocity reads v dtheta on the true one
    assert o["eps_vl"] + o["nav_err_vl"] == pytest.approx(-v * o["nav_err_rk"] / r, abs=0.05)
    assert o["eps_vm"] + o["nav_err_vm"] == pytest.approx(0.0, abs=0.02 * abs(o["nav_err_vm"]))


def test_navigation_parameters_of_a_launcher_are_dispersible_and_checked(tmp_path, capsys):
    from mc.inputs.campaign import load_campaign  # noqa: F401 (the loader the CLI runs)

    scn = _with_nav(tmp_path, CAMPAIGNS / "delta-iii.toml", ZERO_INS + '\ngrade = "t"\n[navigation.grades.t]\n'
                    "accel_bias_micro_g = 100.0\ngyro_bias_deg_h = 1.0", "scn")
    camp = tmp_path / "c.toml"
    camp.write_text('schema_version = 1\nname = "c"\nscenario = "scn.toml"\nruns = 4\nseed = 3\nsampling = "random"\n'
                    '[[dispersion]]\nname = "pay"\npaths = ["vehicle.payload_mass_kg"]\napplies_to = "truth"\n'
                    'distribution = { dist = "normal", mean = 4164.0, sigma = 1.0 }\n')
    out = tmp_path / "o"
    assert main(["run", str(camp), "--out", str(out), "--jobs", "1", "--quiet"]) == 0
    import pandas as pd

    d = pd.read_parquet(out / "runs")
    assert (d["status"] == "ok").all()
    assert d["nav_err_vk"].abs().min() > 0.0 and d["nav_err_vk"].nunique() == 4  # each run its own draw
    bad = tmp_path / "b.toml"
    bad.write_text((CAMPAIGNS / "delta-iii.toml").read_text())
    camp.write_text('schema_version = 1\nname = "c"\nscenario = "b.toml"\nruns = 4\nseed = 3\nsampling = "random"\n'
                    '[[dispersion]]\nname = "ab"\npaths = ["navigation.accel_bias_micro_g"]\napplies_to = "truth"\n'
                    'distribution = { dist = "normal", mean = 100.0, sigma = 10.0 }\n')
    assert main(["run", str(camp), "--out", str(tmp_path / "o2"), "--jobs", "1", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "navigation.model" in err[0], err
