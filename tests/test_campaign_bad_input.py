"""Malformed campaigns and options: one line naming file, key and problem; exit 2; nothing created."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

from mc.cli import main

ROOT = Path(__file__).resolve().parents[1]
NOMINAL = ROOT / "campaigns" / "thesis-mc-nominal.toml"

GOOD = f"""schema_version = 1
scenario = "{NOMINAL}"
runs = 10
seed = 1
sampling = "random"

[[dispersion]]
name = "isp"
paths = ["vehicle.stage[1].isp_s", "vehicle.stage[2].isp_s"]
distribution = {{ dist = "normal", mean = 405.0, sigma = 5.0 }}

[[dispersion]]
name = "mdot"
path = "vehicle.stage[1].mass_flow_kg_s"
distribution = {{ dist = "uniform", low = 28.0, high = 32.0 }}
"""

OVR = "\n[overrides]\n{}\n"
CORR = "\n[correlation]\nnames = [\"isp\", \"mdot\"]\nmatrix = {m}\n"

CASES = [
    # (id, transform of GOOD, key, text)
    ("unknown-dist", lambda t: t.replace('dist = "normal"', 'dist = "gaussian"'),
     "dispersion[1].distribution.dist", "unknown distribution 'gaussian'"),
    ("unknown-scipy", lambda t: t.replace('dist = "normal", mean = 405.0, sigma = 5.0', 'scipy = "nope"'),
     "dispersion[1].distribution.scipy", "unknown distribution 'nope'"),
    ("unknown-path", lambda t: t.replace("vehicle.stage[1].mass_flow_kg_s", "vehicle.stage[3].mass_flow_kg_s"),
     "dispersion[2].path", "unknown parameter path"),
    ("no-knowledge", lambda t: t.replace('path = "vehicle.stage[1].mass_flow_kg_s"',
                                         'path = "release.x_m"\napplies_to = "guidance"'),
     "dispersion[2].path", "the guidance has no knowledge"),
    ("bad-applies", lambda t: t.replace('name = "mdot"', 'name = "mdot"\napplies_to = "vehicle"'),
     "dispersion[2].applies_to", "must be one of"),
    ("zero-sigma", lambda t: t.replace("sigma = 5.0", "sigma = 0.0"), "dispersion[1].distribution.sigma", "> 0"),
    ("negative-sigma", lambda t: t.replace("sigma = 5.0", "sigma = -5.0"), "dispersion[1].distribution.sigma", "> 0"),
    ("low-ge-high", lambda t: t.replace("low = 28.0", "low = 33.0"), "dispersion[2].distribution.low", "< high"),
    ("corr-asym", lambda t: t + CORR.format(m="[[1.0, 0.5], [0.4, 1.0]]"), "correlation.matrix", "not symmetric"),
    ("corr-not-pd", lambda t: t + CORR.format(m="[[1.0, 1.0], [1.0, 1.0]]"), "correlation.matrix",
     "not positive definite"),
    ("corr-shape", lambda t: t + CORR.format(m="[[1.0, 0.5]]"), "correlation.matrix", "2 x 2"),
    ("corr-name", lambda t: t + CORR.format(m="[[1.0, 0.5], [0.5, 1.0]]").replace('"mdot"]', '"m0"]'),
     "correlation.names", "'m0' is not a dispersion name"),
    ("runs-zero", lambda t: t.replace("runs = 10", "runs = 0"), "runs", "must be > 0"),
    ("runs-negative", lambda t: t.replace("runs = 10", "runs = -3"), "runs", "must be > 0"),
    ("runs-type", lambda t: t.replace("runs = 10", 'runs = "10"'), "runs", "must be an integer"),
    ("seed-type", lambda t: t.replace("seed = 1", "seed = 1.5"), "seed", "must be an integer"),
    ("sampling", lambda t: t.replace('"random"', '"halton"'), "sampling", "must be one of"),
    ("missing-dispersions", lambda t: t.split("[[dispersion]]")[0], "dispersion", "missing required section"),
    ("missing-scenario", lambda t: t.replace(f'scenario = "{NOMINAL}"\n', ""), "scenario", "missing required key"),
    ("scenario-not-found", lambda t: t.replace(str(NOMINAL), "nowhere.toml"), "scenario", "not found"),
    ("unknown-top-key", lambda t: "sead = 3\n" + t, "sead", "unknown key"),
    ("unknown-dispersion-key", lambda t: t.replace('name = "isp"', 'name = "isp"\nunits = "s"'),
     "dispersion[1].units", "unknown key"),
    ("schema-version", lambda t: t.replace("schema_version = 1", "schema_version = 2"), "schema_version", "must be 1"),
    ("dup-path", lambda t: t.replace("vehicle.stage[1].mass_flow_kg_s", "vehicle.stage[1].isp_s"),
     "dispersion[2].path", "already dispersed"),
    ("requirement-output", lambda t: t + '\n[[requirement]]\nname = "r"\noutput = "eps_vw"\nmax = 1.0\n',
     "requirement[1].output", "unknown output"),
    ("requirement-limits", lambda t: t + '\n[[requirement]]\nname = "r"\noutput = "eps_vk"\n',
     "requirement[1].max", "min and/or max"),
    ("requirement-coverage", lambda t: t + '\n[[requirement]]\nname = "r"\noutput = "eps_vk"\nmax = 1.0\n'
                                           'coverage = 1.0\n', "requirement[1].coverage", "0 < coverage < 1"),
    # [overrides]: applied to the scenario before its validation; errors name the CAMPAIGN file
    ("override-unknown-key", lambda t: t + OVR.format('"guidance.lawx" = "igm-flight"'),
     'overrides."guidance.lawx"', "unknown key"),
    ("override-unknown-section", lambda t: t + OVR.format('"guidnce.law" = "igm-flight"'),
     'overrides."guidnce.law"', "unknown key"),
    ("override-bad-law", lambda t: t + OVR.format('"guidance.law" = "pid"'),
     'overrides."guidance.law"', "must be one of"),
    ("override-bad-type", lambda t: t + OVR.format('"sensor.noise_m_s2" = "loud"'),
     'overrides."sensor.noise_m_s2"', "must be a number"),
    ("override-negative", lambda t: t + OVR.format('"sensor.noise_m_s2" = -0.1'),
     'overrides."sensor.noise_m_s2"', "must be >= 0"),
    ("override-bias-axis", lambda t: t + OVR.format('"sensor.bias_m_s2.w" = 0.0'),
     'overrides."sensor.bias_m_s2.w"', "unknown key (allowed: x, y, z)"),
    ("override-stage-index", lambda t: t + OVR.format('"vehicle.stage[3].isp_s" = 400.0'),
     'overrides."vehicle.stage[3].isp_s"', "index 3 is not in 1 .. 2"),
    ("override-not-a-table", lambda t: t + OVR.format('"guidance.law.x" = 1.0'),
     'overrides."guidance.law.x"', "guidance.law is not a table"),
    ("override-unquoted", lambda t: t + OVR.format('guidance.law = "igm-flight"'),
     "overrides.guidance", "quoted dotted scenario key"),
    ("override-breaks-scenario", lambda t: t + OVR.format('"vehicle.stage[2].propellant_kg" = 6000.0'),
     "overrides", "vehicle.liftoff_mass_kg: must exceed the loaded propellant"),
    ("inline-scenario", lambda t: t.replace(f'scenario = "{NOMINAL}"\n', "").replace(
        "[[dispersion]]", '[scenario]\nschema_version = 1\n[scenario.vehicle]\nliftoff_mass_kg = -1.0\n\n'
        "[[dispersion]]", 1), "scenario.release", "missing required section"),
]


@pytest.mark.flight_free
@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_bad_campaign_one_line_exit_2_nothing_created(tmp_path, capsys, case):
    _, change, key, text = case
    f = tmp_path / "bad.toml"
    f.write_text(change(GOOD))
    out = tmp_path / "out"
    assert main(["run", str(f), "--out", str(out)]) == 2
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1, cap.err
    assert lines[0].startswith(f"error: {f}: {key}: "), lines[0]
    assert text in lines[0]
    assert not out.exists() and cap.out == ""


def test_good_campaign_of_these_tests_runs(tmp_path, capsys):
    f = tmp_path / "good.toml"
    f.write_text(GOOD)
    assert main(["run", str(f), "--out", str(tmp_path / "out")]) == 0  # its summary line read
    assert "10 runs" in capsys.readouterr().out


@pytest.mark.parametrize("argv, key, text", [
    (["--runs", "0"], "--runs", "must be > 0"),
    (["--seed", "-1"], "--seed", "must be >= 0"),
    (["--jobs", "0"], "--jobs", "positive integer"),
])
@pytest.mark.flight_free
def test_bad_options(tmp_path, capsys, argv, key, text):
    f = tmp_path / "good.toml"
    f.write_text(GOOD)
    assert main(["run", str(f), "--out", str(tmp_path / "out")] + argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"error: command line: {key}: ") and text in err[0]
    assert not (tmp_path / "out").exists()


@pytest.mark.flight_free
def test_unwritable_out_dir_and_unreadable_files(tmp_path, capsys):
    f = tmp_path / "good.toml"
    f.write_text(GOOD)
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    assert main(["run", str(f), "--out", str(blocker / "sub" / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "command line: --out: cannot create" in err and "not a directory" in err
    assert not (blocker.parent / "sub").exists()
    assert main(["run", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "o")]) == 2
    assert "missing.toml: cannot read file" in capsys.readouterr().err
    (tmp_path / "broken.toml").write_text("runs = [1,\n")
    assert main(["run", str(tmp_path / "broken.toml"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {tmp_path / 'broken.toml'}: not valid TOML") and err.count("\n") == 1
    (tmp_path / "binary.toml").write_bytes(b"\xff\xfe\x00")
    assert main(["run", str(tmp_path / "binary.toml"), "--out", str(tmp_path / "o")]) == 2
    capsys.readouterr()
    assert not (tmp_path / "o").exists()
    if os.geteuid() != 0:  # root may write anywhere
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o555)
        assert main(["run", str(f), "--out", str(ro / "out")]) == 2
        assert "not writable" in capsys.readouterr().err


@pytest.mark.flight_free
def test_real_process_exit_status_and_no_traceback(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text(GOOD.replace("sigma = 5.0", "sigma = 0"))
    p = subprocess.run([sys.executable, "-m", "mc", "run", str(f), "--out", str(tmp_path / "out")],
                       cwd=tmp_path, env=dict(os.environ, PYTHONPATH=str(ROOT)), capture_output=True, text=True)
    assert p.returncode == 2 and p.stdout == ""
    assert p.stderr == f"error: {f}: dispersion[1].distribution.sigma: must be > 0 (got 0.0)\n"
    assert not (tmp_path / "out").exists()


def test_inline_scenario_runs_and_reruns(tmp_path, capsys):
    import re

    body = re.sub(r"(?m)^\[(\[?)([a-z_.]+)\]", r"[\1scenario.\2]", NOMINAL.read_text())
    text = GOOD.replace(f'scenario = "{NOMINAL}"\n', "") + "\n[scenario]\n" + body
    f = tmp_path / "inline.toml"
    f.write_text(text)
    assert main(["run", str(f), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    assert main(["rerun", str(tmp_path / "out"), "--run", "4", "--json"]) == 0
    assert '"reproduced": true' in capsys.readouterr().out
