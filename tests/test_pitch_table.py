"""The open-loop pitch program (`pitch_table` of [release] or [launch]): the kernel's flight against
an independent integration of the same equations (scipy's DOP853), and its bad inputs."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from core.flight import simulate_batch
from core.params import STATUS
from mc.inputs.scenario import load_scenario

MU, RE = 3.986004418e14, 6378137.0
T_VAC, ISP, PROP, DRY, M_PAY = 300000.0, 300.0, 18000.0, 1500.0, 3000.0
TT, PP = [0.0, 20.0, 60.0, 120.0], [60.0, 55.0, 30.0, 10.0]

SCENARIO = f"""
schema_version = 2
[environment]
atmosphere = "none"
earth_rotation = false
mu_m3_s2 = {MU!r}
earth_radius_m = {RE!r}
[vehicle]
payload_mass_kg = {M_PAY!r}
reference_area_m2 = 1.0
cd = 0.0
[[vehicle.engine_set]]
name = "s1"
thrust_vac_n = {T_VAC!r}
isp_s = {ISP!r}
propellant_kg = {PROP!r}
dry_mass_kg = {DRY!r}
[[sequence]]
event = "ignite"
set = "s1"
at = "liftoff"
[release]
altitude_m = 12000.0
speed_m_s = 250.0
latitude_deg = 10.0
azimuth_deg = 70.0
PITCH
[target]
altitude_m = 400000.0
[guidance]
law = "open-loop"
[simulation]
step_s = 0.5
max_time_s = 1000.0
"""


def _scenario(tmp_path, pitch):
    p = tmp_path / "s.toml"
    p.write_text(SCENARIO.replace("PITCH", pitch))
    return p


def test_the_kernel_flies_the_pitch_program_as_an_independent_integrator(tmp_path):
    """Vacuum, no rotation: the burn to depletion (180 s) under the table's pitch, measured above the
    local horizontal towards the x axis's azimuth.  The table's points fall on steps (0.5 s), so RK4
    keeps its order: the end states agree to 1 mm and 0.01 mm/s."""
    sc = load_scenario(_scenario(tmp_path, f"pitch_table = {{ time_s = {TT}, pitch_deg = {PP} }}"))
    rec = sc.records(1)
    o = simulate_batch(rec)[0]
    assert STATUS[int(o["status"])] in ("ok", "missed_orbit")  # burnout is the open-loop law's cut-off
    g0 = 9.80665
    mdot = T_VAC / (ISP * g0)
    t_b = PROP / mdot
    m0 = M_PAY + PROP + DRY

    def f(t, y):
        r, v = y[:3], y[3:6]
        rn = np.linalg.norm(r)
        u = r / rn
        d = np.array([1.0, 0.0, 0.0]) - u[0] * u
        d /= np.linalg.norm(d)
        th = math.radians(np.interp(t, TT, PP))
        a = T_VAC / y[6] * (math.cos(th) * d + math.sin(th) * u) - MU * r / rn ** 3
        return np.concatenate([v, a, [-mdot]])

    y0 = np.concatenate([rec["r0"][0], rec["v0"][0], [m0]])
    s = solve_ivp(f, (0.0, t_b), y0, method="DOP853", rtol=1e-12, atol=1e-9,
                  t_eval=[t_b], first_step=0.1, max_step=1.0)
    r_ref, v_ref = s.y[:3, -1], s.y[3:6, -1]
    r = np.array([o["rx"], o["ry"], o["rz"]])
    v = np.array([o["vx"], o["vy"], o["vz"]])
    assert float(o["time_of_flight"]) == pytest.approx(t_b, abs=1e-9)
    assert np.linalg.norm(r - r_ref) < 1e-3  # 3.7e-6 m measured
    assert np.linalg.norm(v - v_ref) < 1e-5  # 1.0e-7 m/s


@pytest.mark.parametrize("pitch, key, words", [
    ("pitch_table = { time_s = [0.0, 10.0], pitch_deg = [10.0] }", "release.pitch_table.pitch_deg", "as many values"),
    ("pitch_table = { time_s = [5.0, 5.0], pitch_deg = [10.0, 20.0] }", "release.pitch_table.time_s", "increase strictly"),
    ("pitch_table = { time_s = [0.0, 10.0], pitch_deg = [10.0, 95.0] }", "release.pitch_table.pitch_deg", "-90 .. 90"),
    ("pitch_table = { time_s = [0.0], pitch = [10.0] }", "release.pitch_table.pitch", "unknown key"),
])
def test_bad_pitch_tables_get_one_line(tmp_path, capsys, pitch, key, words):
    from mc.cli import main

    assert main(["simulate", str(_scenario(tmp_path, pitch))]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and key in err[0] and words in err[0], err
