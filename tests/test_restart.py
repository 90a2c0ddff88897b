"""A guided coast and restart (issue 28, items 1-2): burn 1 to the transfer orbit, a conic coast of
the guidance's length, burn 2 to the target (core/flight/restart.py, docs/vehicles.md "Coasts and
restarts").

* the kernel's coast conserves energy and angular momentum (vacuum) to 1e-9 relative;
* a very-high-thrust two-burn transfer from 200 km to 500 km circular approaches the impulsive
  Hohmann figures (shared/notes/vehicles-and-missions.md, section 4a: 86.29 + 85.34 m/s, a
  2746.1 s coast), and lower thrust never costs less;
* the thesis's vehicle reaches 500 km with one restart (campaigns/thesis-restart.toml);
* bad input: one line naming the key, exit 2, nothing written.
"""
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from core.flight import simulate_one
from core.params import STATUS
from mc.cli import main
from mc.inputs.launcher import LauncherScenario

ROOT = Path(__file__).resolve().parents[1]
THESIS = ROOT / "campaigns" / "thesis-restart.toml"
MU, RE, G0 = 3.986004418e14, 6378137.0, 9.80665
ISP = 300.0
M0 = 1500.0

HOHMANN = """
schema_version = 2
name = "hohmann"
[environment]
atmosphere = "none"
earth_rotation = false
[vehicle]
payload_mass_kg = 1000.0
reference_area_m2 = 1.0
cd = 0.0
[[vehicle.engine_set]]
name = "upper"
thrust_vac_n = {thrust}
isp_s = 300.0
propellant_kg = 500.0
ignitions = 2
[[sequence]]
event = "ignite"
set = "upper"
at = "liftoff"
[[sequence]]
event = "restart"
set = "upper"
min_coast_s = 0.0
max_coast_s = 5000.0
min_perigee_altitude_m = 200000.0
[release]
altitude_m = 200000.0
speed_m_s = {speed}
[target]
altitude_m = 500000.0
[guidance]
law = "peg"
update_period_s = {upd}
hold_time_to_go_s = {hold}
cutoff_arm_time_to_go_s = {arm}
max_iterations = 100
tolerance_s = 1e-7
[guidance.peg]
downrange = "transversality"
[simulation]
step_s = 0.5
max_time_s = 4000.0
"""


def _hohmann_record(accel):
    """The 200 -> 500 km transfer's record at an initial thrust acceleration ``accel`` (m/s^2):
    a 200 km circular orbit (the release), a stage of 1500 kg (300 s), one restart."""
    tb = M0 * (1.0 - math.exp(-86.3 / (ISP * G0))) / (accel * M0 / (ISP * G0))  # burn 1, s
    text = HOHMANN.format(thrust=accel * M0, speed=math.sqrt(MU / (RE + 200e3)), upd=tb / 10.0,
                          hold=tb / 40.0, arm=tb / 2.0)
    sc = LauncherScenario.from_data(tomllib.loads(text), "hohmann.toml")
    return sc.records(1)


def _burns(o):
    """Delta-v of the two burns (m/s) from the masses: ``vex ln(m_a / m_b)``."""
    vex = ISP * G0
    m1 = M0 - o["propellant_burn1"]
    return vex * math.log(M0 / m1), vex * math.log(m1 / o["final_mass"])


@pytest.fixture(scope="module")
def transfers():
    """The transfer at 1, 2, 10, 50 and 200 m/s^2 (the last with its time history; at 0.5 m/s^2, a 170 s
    burn, PEG's first, cold, solution does not converge in 300 iterations)."""
    res = {}
    for a in (1.0, 2.0, 10.0, 50.0, 200.0):
        out, traj = simulate_one(_hohmann_record(a), trajectory=(a == 200.0))
        res[a] = (out[0], traj)
    return res


def test_a_very_high_thrust_transfer_approaches_hohmann(transfers):
    o, _ = transfers[200.0]
    assert STATUS[int(o["status"])] == "ok"
    dv1, dv2 = _burns(o)
    # the impulsive figures (shared notes, section 4a): 86.29 + 85.34 m/s, a 2746.1 s coast
    assert abs(dv1 - 86.29) < 0.02 and abs(dv2 - 85.34) < 0.02, (dv1, dv2)
    burn2 = o["time_of_flight"] - o["cutoff1_time"] - o["coast_time"]
    # burn 1 ends at the transfer orbit's perigee, burn 2 is centred on its apoapsis: half its period
    assert abs(o["coast_time"] + 0.5 * burn2 - 2746.1) < 0.1, (o["coast_time"], burn2)
    assert abs(o["perigee_alt"] - 500e3) < 10.0 and abs(o["apogee_alt"] - 500e3) < 10.0
    assert abs(o["transfer_perigee_alt"] - 200e3) < 10.0 and abs(o["transfer_apogee_alt"] - 500e3) < 100.0


def test_lower_thrust_never_costs_less(transfers):
    total = []
    for a in sorted(transfers):
        o, _ = transfers[a]
        assert STATUS[int(o["status"])] == "ok", a
        assert abs(o["perigee_alt"] - 500e3) < 100.0 and abs(o["apogee_alt"] - 500e3) < 100.0, a
        total.append(sum(_burns(o)))
    # thrust grows along the list: the cost falls towards the impulsive 171.63 m/s, never below it
    assert all(b <= a + 1e-6 for a, b in zip(total, total[1:])), total
    assert min(total) >= 171.63 - 0.02, total
    assert total[0] > total[-1] + 0.1, total  # 1 m/s^2 pays a visible finite-burn loss


def test_the_kernels_coast_conserves_energy_and_angular_momentum(transfers):
    o, traj = transfers[200.0]
    t = traj[:, 0]
    t1, t2 = o["cutoff1_time"], o["cutoff1_time"] + o["coast_time"]
    c = traj[(t > t1 + 1e-6) & (t < t2 - 1e-6)]
    assert len(c) > 5000  # the coast's steps (0.5 s over 2,746 s)
    r, v = c[:, 1:4], c[:, 4:7]
    energy = 0.5 * np.einsum("ij,ij->i", v, v) - MU / np.linalg.norm(r, axis=1)
    h = np.cross(r, v)
    assert np.max(np.abs(energy / energy[0] - 1.0)) < 1e-9
    assert np.max(np.linalg.norm(h - h[0], axis=1)) / np.linalg.norm(h[0]) < 1e-9
    assert np.all(c[:, 13] == 0.0) and np.ptp(c[:, 7]) == 0.0  # no thrust, no mass flow


def _thesis(edits=None):
    data = tomllib.loads(THESIS.read_text())
    for (sec, key), val in (edits or {}).items():
        if sec == "restart":
            next(e for e in data["sequence"] if e["event"] == "restart")[key] = val
        else:
            data[sec][key] = val
    return LauncherScenario.from_data(data, str(THESIS)).records(1)


def test_the_thesis_vehicle_reaches_500_km_with_one_restart():
    o = simulate_one(_thesis())[0][0]
    assert STATUS[int(o["status"])] == "ok"
    assert abs(o["perigee_alt"] - 500e3) < 100.0 and abs(o["apogee_alt"] - 500e3) < 100.0
    assert o["propellant_used"] < 6350.0  # loaded: direct ascent needs 6,436 kg (issue 28)
    assert 10.0 <= o["coast_time"] <= 4000.0
    assert abs(o["transfer_perigee_alt"] - 150e3) < 10.0 and abs(o["transfer_apogee_alt"] - 500e3) < 1e3
    # burn 2 is centred on the apoapsis: the restart at the time to it less half the burn
    burn2 = o["time_of_flight"] - o["cutoff1_time"] - o["coast_time"]
    assert burn2 > 0.0 and o["propellant_margin"] > 0.0
    left = 1550.0 - (o["propellant_used"] - 4800.0)
    assert abs(o["propellant_margin"] - left) < 1e-6


def test_the_coast_is_clipped_to_its_bounds_and_the_restart_costs_its_propellant():
    base = simulate_one(_thesis())[0][0]
    short = simulate_one(_thesis({("restart", "max_coast_s"): 1000.0}))[0][0]
    assert short["coast_time"] == 1000.0
    costly = _thesis()
    costly["rs_prop"] = costly["g_rs_prop"] = 5.0
    c = simulate_one(costly)[0][0]
    assert STATUS[int(c["status"])] == "ok"
    assert c["propellant_burn1"] == base["propellant_burn1"]  # burn 1 does not know of the restart's cost
    assert c["propellant_used"] > base["propellant_used"] + 5.0 - 0.5


def test_a_single_burn_scenario_has_no_restart_outputs():
    rec = _thesis()
    rec["rs_on"] = 0
    o = simulate_one(rec)[0][0]
    assert math.isnan(o["coast_time"]) and math.isnan(o["cutoff1_time"]) and math.isnan(o["propellant_burn1"])


BAD = [
    ("a restart with no propellant left", 'restart_propellant_kg = 0.0', 'restart_propellant_kg = 1550.0',
     "vehicle.engine_set[2].restart_propellant_kg", "a restart with no propellant left"),
    ("a coast shorter than its minimum", 'max_coast_s = 4000.0', 'max_coast_s = 5.0',
     "sequence[3].max_coast_s", "shorter than the coast's minimum"),
    ("a coast shorter than its restart", 'restart_time_s = 0.0', 'restart_time_s = 20.0',
     "sequence[3].min_coast_s", "shorter than the restart itself"),
    ("a restart of a set lit once", 'ignitions = 2', 'ignitions = 1',
     "sequence[3].set", "ignitions >= 2"),
    ("a restart at a time", 'max_coast_s = 4000.0', 'max_coast_s = 4000.0\nat = { time_s = 300.0 }',
     "sequence[3].at", "the guidance's"),
    ("a floor above the target", 'min_perigee_altitude_m = 150000.0', 'min_perigee_altitude_m = 600000.0',
     "sequence[3].min_perigee_altitude_m", "not below the target's apoapsis"),
    ("a restart without PEG", 'law = "peg"', 'law = "igm-thesis"', "guidance.law", "flown by PEG"),
]


@pytest.mark.parametrize("case, old, new, key, words", BAD, ids=[c[0] for c in BAD])
def test_bad_restart_input_is_one_line_exit_2_nothing_written(tmp_path, capsys, case, old, new, key, words):
    text = THESIS.read_text()
    assert old in text, "the edit does not apply"
    f = tmp_path / "bad.toml"
    f.write_text(text.replace(old, new, 1))
    camp = tmp_path / "camp.toml"
    camp.write_text('schema_version = 1\nname = "bad"\nscenario = "bad.toml"\nruns = 2\nseed = 1\nsampling = "random"\n'
                    '[[dispersion]]\nname = "payload"\npaths = ["vehicle.payload_mass_kg"]\napplies_to = "truth"\n'
                    'distribution = { dist = "normal", mean = 50.0, sigma = 1.0 }\n')
    for argv in (["simulate", str(f)], ["run", str(camp), "--out", str(tmp_path / "out")]):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith(f"error: {f}: {key}: "), err
        assert words in err[0], err[0]
    assert not (tmp_path / "out").exists()


def test_a_dispersed_thrust_still_reaches_the_orbit():
    """Stage 2's thrust 0.5 % off what the guidance knows: burn 1 misses the transfer orbit's apoapsis
    by up to a km, and burn 2 (half a second) cannot move the position: it is steered along its
    velocity to go (core.guidance.peg.restart_law), so every run reaches a near-circular orbit."""
    sc = LauncherScenario.from_data(tomllib.loads(THESIS.read_text()), str(THESIS))
    thrust = 117679.8 * (1.0 + 0.005 * np.array([-2.0, -1.0, -0.5, 0.5, 1.0, 2.0]))
    recs = sc.records(len(thrust), truth={"vehicle.engine_set[2].thrust_vac_n": thrust})
    from core.flight import simulate_batch

    out = simulate_batch(recs)
    assert all(STATUS[int(s)] == "ok" for s in out["status"]), out["status"]
    assert np.all(np.abs(out["perigee_alt"] - 500e3) < 5e3) and np.all(np.abs(out["apogee_alt"] - 500e3) < 5e3)
    assert np.all(np.abs(out["transfer_perigee_alt"] - 150e3) < 1e3)


def test_the_shipped_restart_files_fly_from_the_command_line(capsys):
    import json

    for f, alt in ((THESIS, 500e3), (ROOT / "campaigns" / "thesis-comparison-restart.toml", 270e3)):
        assert main(["simulate", str(f), "--json"]) == 0
        d = json.loads(capsys.readouterr().out)
        assert d["status"] == "ok" and abs(d["perigee_alt"] - alt) < 100.0 and abs(d["apogee_alt"] - alt) < 100.0
        assert d["coast_time"] > 2000.0 and d["propellant_used"] < 5900.0
