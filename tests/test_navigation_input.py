"""The [navigation] section and the budget groups: records, units, presets, and bad input (one line, exit 2)."""
import math
from pathlib import Path

import numpy as np
import pytest

from core.nav import ins as nav
from mc.cli import main
from mc.inputs.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
NOMINAL = ROOT / "campaigns" / "thesis-mc-nominal.toml"

INS = """
"navigation.model" = "ins"
"navigation.grade" = "tactical"
"navigation.alignment_tilt_mrad" = 0.3
"navigation.alignment_heading_mrad" = 2.0
"navigation.handover_position_m" = 7.5
"navigation.handover_velocity_m_s" = 0.075
"""

GOOD = f"""schema_version = 1
scenario = "{NOMINAL}"
runs = 4
seed = 1
sampling = "random"

[overrides]
{INS}
[[dispersion]]
name = "isp"
paths = ["vehicle.stage[1].isp_s", "vehicle.stage[2].isp_s"]
distribution = {{ dist = "normal", mean = 405.0, sigma = 5.0 }}
group = "propulsion"

[[dispersion]]
name = "abx"
path = "navigation.fixed.accel_bias_micro_g.x"
distribution = {{ dist = "normal", mean = 0.0, sigma = 100.0 }}
group = "navigation"
"""


def _scenario(tmp_path, nav_text):
    text = NOMINAL.read_text().replace('[navigation]\nmodel = "perfect"\n', "[navigation]\n" + nav_text + "\n")
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


def test_perfect_by_default_and_no_navigation_parameters():
    sc = load_scenario(NOMINAL)
    assert sc.data["navigation"]["model"] == "perfect"
    R = sc.records(2, seeds=[1, 2])
    assert not R["nav_on"].any() and not R["nav_sigma"].any() and not R["nav_fixed"].any()
    assert not any(p.startswith("navigation.") for p in sc.parameters())


def test_ins_records_in_si_from_the_grade_and_the_section(tmp_path):
    p = _scenario(tmp_path, 'model = "ins"\ngrade = "tactical"\ngyro_bias_deg_h = 1.0\n'
                            'alignment_heading_mrad = 2.0\n[navigation.fixed]\n'
                            'accel_bias_micro_g = { x = 50.0 }\naccel_misalignment_mrad = { zx = 0.4 }\n')
    sc = load_scenario(p)
    R = sc.records(3, seeds=[4, 5, 6])
    assert (R["nav_on"] == 1).all() and (R["nav_draw"] == nav.DRAW_ALL).all()
    s = R["nav_sigma"][0]
    assert s[nav.SIG_GYRO] == pytest.approx(math.radians(1.0) / 3600.0, rel=1e-15)  # the section's, not the grade's 3
    assert s[nav.SIG_ARW] == pytest.approx(math.radians(0.15) / 60.0, rel=1e-15)  # deg/sqrt(h) -> rad/sqrt(s)
    assert s[nav.SIG_ACC_BIAS] == pytest.approx(750e-6 * 9.80665, rel=1e-15)
    assert s[nav.SIG_ACC_SCALE] == pytest.approx(300e-6, rel=1e-15)
    assert s[nav.SIG_VRW] == pytest.approx(0.05 / 60.0, rel=1e-15)  # m/s/sqrt(h) -> m/s/sqrt(s)
    assert s[nav.SIG_HEADING] == pytest.approx(2e-3) and s[nav.SIG_TILT] == 0.0 and s[nav.SIG_DR0] == 0.0
    f = R["nav_fixed"][0]
    assert f[nav.FX_BA] == pytest.approx(50e-6 * 9.80665) and f[nav.FX_BA + 1] == 0.0
    assert f[nav.FX_MIS + nav.MIS_IJ.index((2, 0))] == pytest.approx(4e-4)
    assert (R["nav_mu"] == sc.data["environment"]["mu_m3_s2"]).all()
    # a scenario flown alone draws nothing; draw = false neither
    assert sc.records(1)["nav_draw"][0] == 0
    p2 = _scenario(tmp_path, 'model = "ins"\ngrade = "tactical"\ndraw = false\n')
    assert load_scenario(p2).records(2, seeds=[1, 2])["nav_draw"].sum() == 0
    p3 = _scenario(tmp_path, 'model = "ins"\ngrade = "tactical"\ndraw = ["gyro_bias_deg_h", "handover_position_m"]\n')
    assert (load_scenario(p3).records(2, seeds=[1, 2])["nav_draw"] == (1 << nav.SIG_GYRO) | (1 << nav.SIG_DR0)).all()
    # every navigation parameter is a path
    P = sc.parameters()
    for k in ("navigation.gyro_bias_deg_h", "navigation.fixed.accel_bias_micro_g.z",
              "navigation.fixed.accel_misalignment_mrad.yz", "navigation.gravity_mu_m3_s2"):
        assert k in P
    R = sc.records(2, truth={"navigation.fixed.handover_position_m.y": [3.0, -4.0]}, seeds=[1, 2])
    assert list(R["nav_fixed"][:, nav.FX_DR0 + 1]) == [3.0, -4.0]


@pytest.mark.parametrize("nav_text, key, text", [
    ('model = "ins"\ngrade = "strategic"\n', "navigation.grade", "unknown preset 'strategic' (this scenario's presets:"),
    ('model = "ins"\ngyro_bias_deg_h = -1.0\n', "navigation.gyro_bias_deg_h", "must be >= 0"),
    ('model = "ins"\n[navigation.grades.x]\naccel_bias_micro_g = -5.0\n', "navigation.grades.x.accel_bias_micro_g",
     "must be >= 0"),
    ('model = "kalman"\n', "navigation.model", "must be one of 'perfect', 'ins'"),
    ('model = "ins"\ngyro_drift = 1.0\n', "navigation.gyro_drift", "unknown key"),
    ('model = "ins"\n[navigation.fixed]\naccel_bias_micro_g = { w = 1.0 }\n', "navigation.fixed.accel_bias_micro_g.w",
     "unknown component"),
    ('model = "ins"\ngroup = ""\n', "navigation.group", "must be a group name"),
    ('model = "ins"\ngravity_mu_m3_s2 = 0.0\n', "navigation.gravity_mu_m3_s2", "must be > 0"),
    ('model = "ins"\ndraw = ["gyro"]\n', "navigation.draw", "'gyro' is not a 1-sigma key"),
    ('model = "ins"\ndraw = 1\n', "navigation.draw", "must be true, false or an array"),
    ('model = "ins"\ngroup = { gyro = "g" }\n', "navigation.group.gyro", "unknown key"),
    ('model = "ins"\ngroup = { gyro_bias_deg_h = "" }\n', "navigation.group.gyro_bias_deg_h", "must be a group name"),
])
@pytest.mark.flight_free
def test_bad_navigation_section(tmp_path, capsys, nav_text, key, text):
    p = _scenario(tmp_path, nav_text)
    assert main(["simulate", str(p)]) == 2
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {p}: {key}: ") and text in lines[0], cap.err
    assert cap.out == ""


@pytest.mark.flight_free
def test_the_old_accelerometer_model_is_refused_with_an_ins(tmp_path, capsys):
    p = _scenario(tmp_path, 'model = "ins"\n')
    p.write_text(p.read_text() + "\n[sensor]\nscale_factor = 1e-4\n")
    assert main(["simulate", str(p)]) == 2
    err = capsys.readouterr().err
    assert "sensor.scale_factor: must be 0 with navigation.model = \"ins\"" in err and err.count("\n") == 1


CASES = [
    ("nav-path-perfect", lambda t: t.replace('"navigation.model" = "ins"', '"navigation.model" = "perfect"'),
     "dispersion[2].path", "is a parameter of the INS, and this scenario's navigation is 'perfect'"),
    ("sensor-path-ins", lambda t: t.replace("navigation.fixed.accel_bias_micro_g.x", "sensor.bias_m_s2.x"),
     "dispersion[2].path", "the accelerometer is the INS's"),
    ("nav-path-guidance", lambda t: t.replace('group = "navigation"', 'group = "navigation"\napplies_to = "both"'),
     "dispersion[2].path", "applies_to must be \"truth\""),
    ("bad-group-name", lambda t: t.replace('group = "propulsion"', 'group = ""'), "dispersion[1].group",
     "must be a group name"),
    ("group-type", lambda t: t.replace('group = "propulsion"', "group = 3"), "dispersion[1].group", "must be a string"),
    ("group-on-nothing", lambda t: t + '\n[budget]\ngroups = ["propulsion", "navigation", "environment"]\n',
     "budget.groups", "group 'environment' is on nothing"),
    ("group-not-listed", lambda t: t + '\n[budget]\ngroups = ["navigation"]\n', "dispersion[1].group",
     "group 'propulsion', which is not in budget.groups"),
    ("budget-output", lambda t: t + '\n[budget]\noutputs = ["eps_vw"]\n', "budget.outputs", "unknown output 'eps_vw'"),
    ("budget-key", lambda t: t + '\n[budget]\ngroup = ["x"]\n', "budget.group", "unknown key"),
    ("override-unknown-preset", lambda t: t.replace('"tactical"', '"tactcal"'), 'overrides."navigation.grade"',
     "unknown preset 'tactcal'"),
    ("override-negative-sigma", lambda t: t.replace('"navigation.handover_position_m" = 7.5',
                                                    '"navigation.handover_position_m" = -7.5'),
     'overrides."navigation.handover_position_m"', "must be >= 0"),
]


@pytest.mark.flight_free
@pytest.mark.parametrize("command", ["run", "budget"])
@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_bad_campaign_one_line_exit_2_nothing_created(tmp_path, capsys, case, command):
    _, change, key, text = case
    f = tmp_path / "bad.toml"
    f.write_text(change(GOOD))
    out = tmp_path / "out"
    assert main([command, str(f), "--out", str(out)]) == 2
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1, cap.err
    assert lines[0].startswith(f"error: {f}: {key}: "), lines[0]
    assert text in lines[0], lines[0]
    assert not out.exists() and cap.out == ""


@pytest.mark.flight_free
def test_groups_of_a_campaign():
    from mc.inputs.campaign import budget_groups, parse_campaign

    c = parse_campaign(GOOD, "good.toml")
    ins = ["ins:" + k for k in ("alignment_tilt_mrad", "alignment_heading_mrad", "gyro_bias_deg_h",
                                "angle_random_walk_deg_rt_h", "accel_bias_micro_g", "accel_scale_factor_ppm",
                                "accel_misalignment_mrad", "velocity_random_walk_m_s_rt_h", "handover_position_m",
                                "handover_velocity_m_s")]
    assert budget_groups(c.dispersions, c.scenario) == {"propulsion": ["isp"], "navigation": ["abx"] + ins}
    # the INS's draws form its group even when no dispersion carries it; an ungrouped dispersion is its own
    c = parse_campaign(GOOD.replace('group = "navigation"\n', "").replace('group = "propulsion"', ""), "g.toml")
    assert budget_groups(c.dispersions, c.scenario) == {"isp": ["isp"], "abx": ["abx"], "navigation": ins}
    # the INS's sources split among groups; a source of zero sigma, or not drawn, is in none
    c = parse_campaign(GOOD.replace('"navigation.handover_position_m" = 7.5',
                                    '"navigation.handover_position_m" = 0.0\n"navigation.group" = '
                                    '{ alignment_heading_mrad = "heading", gyro_bias_deg_h = "gyro", '
                                    'default = "rest" }\n"navigation.draw" = ["alignment_heading_mrad", '
                                    '"gyro_bias_deg_h", "accel_bias_micro_g", "handover_position_m"]'), "g.toml")
    assert budget_groups(c.dispersions, c.scenario) == {"propulsion": ["isp"], "navigation": ["abx"],
                                                        "heading": ["ins:alignment_heading_mrad"],
                                                        "gyro": ["ins:gyro_bias_deg_h"],
                                                        "rest": ["ins:accel_bias_micro_g"]}
    assert [i.get("group") for i in parse_campaign(GOOD, "good.toml").inputs()] == ["propulsion"] * 2 + ["navigation"]
    assert "group" not in parse_campaign(GOOD.replace('group = "propulsion"', ""), "g.toml").inputs()[0]


@pytest.mark.flight_free
def test_units_of_navigation_paths():
    from mc.inputs.campaign import unit_of

    assert unit_of("navigation.fixed.accel_bias_micro_g.x") == "micro-g"
    assert unit_of("navigation.fixed.accel_misalignment_mrad.zy") == "mrad"
    assert unit_of("navigation.angle_random_walk_deg_rt_h") == "deg/sqrt(h)"
    assert unit_of("navigation.velocity_random_walk_m_s_rt_h") == "m/s/sqrt(h)"
    assert unit_of("navigation.gyro_bias_deg_h") == "deg/h"
    assert unit_of("navigation.accel_scale_factor_ppm") == "ppm"
    assert unit_of("release.velocity_m_s.x") == "m/s" and unit_of("sensor.bias_m_s2.x") == "m/s^2"


def test_a_sigma_dispersed_below_zero_makes_invalid_input_runs(tmp_path, capsys):
    """A 1-sigma figure is >= 0: runs that draw a negative one are invalid_input rows, not flown."""
    import pandas as pd

    from core.params import STATUS, STATUS_INVALID

    text = GOOD.replace("runs = 4", "runs = 40").replace(
        'path = "navigation.fixed.accel_bias_micro_g.x"', 'path = "navigation.gyro_bias_deg_h"').replace(
        "mean = 0.0, sigma = 100.0", "mean = 1.0, sigma = 1.0")
    f = tmp_path / "neg.toml"
    f.write_text(text)
    out = tmp_path / "out"
    assert main(["run", str(f), "--out", str(out), "--quiet", "--jobs", "1"]) == 0
    assert "navigation.gyro_bias_deg_h" in capsys.readouterr().err  # the campaign's domain warning
    runs = pd.read_parquet(out / "runs")
    drawn = runs["navigation.gyro_bias_deg_h"].to_numpy()
    bad = (runs["status"] == STATUS[STATUS_INVALID]).to_numpy()
    assert bad.any() and (~bad).any()
    assert np.array_equal(bad, drawn < 0.0)
    assert (runs.loc[~bad, "status"] == "ok").all()
