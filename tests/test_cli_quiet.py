"""``--quiet`` means quiet, for every sub-command: nothing on stdout or stderr, the same exit status and files;
errors still get their one line; what ``--json`` asks for is still printed."""
import json

import pytest

import mc
from conftest import CAMPAIGNS
from mc.cli import COMMANDS, build_parser, main

NOMINAL = CAMPAIGNS / "thesis-mc-nominal.toml"
SMALL = f"""schema_version = 1
name = "quiet"
scenario = "{NOMINAL}"
runs = 8
seed = 3
sampling = "random"
chunk_size = 4

[[dispersion]]
name = "m0"
path = "vehicle.liftoff_mass_kg"
distribution = {{ dist = "normal", sigma = 10.0 }}
group = "mass"

[[dispersion]]
name = "vx0"
path = "release.velocity_m_s.x"
distribution = {{ dist = "uniform", nominal = 300.0, half_width = 30.0 }}
group = "release"
"""


def _subcommands():
    p = build_parser()
    sub = next(a for a in p._actions if a.dest == "command")
    return sub.choices


def test_every_subcommand_has_quiet():
    choices = _subcommands()
    assert set(choices) == {"simulate", "run", "rerun", "report", "compare", "reach", "budget"}
    assert len(COMMANDS) == 6
    for name, parser in choices.items():
        opts = {s for a in parser._actions for s in a.option_strings}
        assert "--quiet" in opts, name


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    d = tmp_path_factory.mktemp("quiet")
    f = d / "c.toml"
    f.write_text(SMALL)
    return d, f


def _quiet(capsys, argv, status=0):
    assert main(argv) == status, capsys.readouterr()
    out = capsys.readouterr()
    return out.out, out.err


def test_run_rerun_report_budget_simulate_print_nothing_when_quiet(campaign, capsys):
    d, f = campaign
    assert _quiet(capsys, ["run", str(f), "--out", str(d / "ds"), "--jobs", "1", "--quiet"]) == ("", "")
    assert len(mc.load_dataset(d / "ds")) == 8
    assert _quiet(capsys, ["rerun", str(d / "ds"), "--run", "3", "--quiet"]) == ("", "")
    assert _quiet(capsys, ["report", str(d / "ds"), "--out", str(d / "rep"), "--jobs", "1", "--quiet"]) == ("", "")
    assert (d / "rep" / "report.html").is_file()
    assert _quiet(capsys, ["budget", str(f), "--out", str(d / "b"), "--jobs", "1", "--quiet"]) == ("", "")
    assert (d / "b" / "budget" / "table.csv").is_file()
    assert _quiet(capsys, ["simulate", str(NOMINAL), "--quiet"]) == ("", "")
    # without --quiet each says what it did
    main(["report", str(d / "ds"), "--out", str(d / "rep2"), "--jobs", "1"])
    assert capsys.readouterr().out.startswith("wrote ")
    main(["simulate", str(NOMINAL)])
    assert "time of flight" in capsys.readouterr().out


def test_json_is_still_printed_and_errors_still_get_their_line(campaign, capsys):
    d, f = campaign
    out, err = _quiet(capsys, ["simulate", str(NOMINAL), "--json", "--quiet"])
    assert json.loads(out)["status"] == "ok" and err == ""
    if not (d / "ds").is_dir():
        main(["run", str(f), "--out", str(d / "ds"), "--jobs", "1", "--quiet"])
        capsys.readouterr()
    out, _ = _quiet(capsys, ["rerun", str(d / "ds"), "--run", "2", "--json", "--quiet"])
    assert json.loads(out)["reproduced"] is True
    out, err = _quiet(capsys, ["report", str(d / "nowhere"), "--quiet"], status=2)
    assert out == "" and err.startswith("error: command line: DATASET: ") and len(err.strip().splitlines()) == 1


def test_reach_and_compare_are_quiet(tmp_path, capsys, monkeypatch):
    # reach's solves take minutes: its command around them, with the study replaced
    import mc.cli.reach as R

    monkeypatch.setattr(R, "run_reach", lambda *a, progress=None, **k: (progress(1, 2), progress(2, 2), {"ok": 2})[-1])
    assert _quiet(capsys, ["reach", "c.toml", "--out", str(tmp_path / "r"), "--quiet"]) == ("", "")
    main(["reach", "c.toml", "--out", str(tmp_path / "r")])
    out = capsys.readouterr()
    assert "2 within reach" in out.out and "2/2 points" in out.err
    # compare --quiet: tests/test_compare_figures.py (a real run, stdout and stderr empty)
