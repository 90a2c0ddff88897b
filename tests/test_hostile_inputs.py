"""Hostile input and faults (issue 27): every case is one line ``error: WHERE: what is wrong``, the promised
exit status, no traceback and nothing written.

The 41 cases of the issue's 13 groups are rows of :data:`CASES`, each run in this process through
``mc.cli.main(argv)`` (stderr and ``SystemExit`` captured): its exit status, its one line and what it must
say, and that nothing was written where it pointed.  The faults that need a process of their own (Ctrl-C
sent to a process group, SIGKILL) are in ``tests/test_interrupts.py``; those that an injected failure
reproduces (a read-only dataset at the end of a run, an error or Ctrl-C in the middle of a report, a
budget family killed and run again) are here, after the table.
"""
import hashlib
import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

import mc
from mc import dataset as ds
from mc.cli import main

ROOT = Path(__file__).resolve().parents[1]
CAMPAIGNS = ROOT / "campaigns"
NOMINAL = CAMPAIGNS / "thesis-mc-nominal.toml"
COMPARISON = CAMPAIGNS / "thesis-comparison.toml"
DELTA = CAMPAIGNS / "delta-iii.toml"  # a scenario of schema version 2 (mc.inputs.launcher)
LONG = "n" * 300  # a name longer than NAME_MAX (255)

SMALL = f"""schema_version = 1
name = "small"
scenario = "{NOMINAL}"
runs = 20
seed = 1
sampling = "random"
chunk_size = 5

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

GRID = f"""schema_version = 1
scenario = "{NOMINAL}"
seed = 1
sampling = "grid"

[[dispersion]]
path = "release.velocity_m_s.x"
levels = [250.0, 300.0]
"""


def _grid(levels):
    """A grid campaign of ``len(levels)`` dimensions of ``num`` levels each (``levels``: the nums)."""
    paths = [("release.velocity_m_s.x", 200.0, 400.0), ("target.altitude_m", 200e3, 400e3),
             ("release.velocity_m_s.y", -100.0, 100.0), ("vehicle.liftoff_mass_kg", 6450.0, 6550.0)]
    text = f'schema_version = 1\nscenario = "{NOMINAL}"\nseed = 1\nsampling = "grid"\n'
    for (p, a, b), n in zip(paths, levels):
        text += f'\n[[dispersion]]\npath = "{p}"\nstart = {a}\nstop = {b}\nnum = {n}\n'
    return text


def _design(sampling, table):
    return (f'schema_version = 1\nscenario = "{NOMINAL}"\nseed = 1\nsampling = "{sampling}"\n\n'
            f"[sensitivity]\n{table}\n"
            '\n[[dispersion]]\nname = "m0"\npath = "vehicle.liftoff_mass_kg"\n'
            'distribution = { dist = "normal", sigma = 10.0 }\n'
            '\n[[dispersion]]\nname = "vx0"\npath = "release.velocity_m_s.x"\n'
            'distribution = { dist = "uniform", nominal = 300.0, half_width = 30.0 }\n')


def _scenario(**subs):
    """The Table 4.1 scenario with ``key = value`` lines replaced (``step_s="1e-300"``)."""
    import re

    text = COMPARISON.read_text()
    for k, v in subs.items():
        text, n = re.subn(rf"(?m)^{k} = [^\n#]*", f"{k} = {v}", text, count=1)
        assert n == 1, k
    return text


def _v2(**subs):
    """The Delta III scenario (schema version 2) with ``key = value`` lines replaced."""
    import re

    text = DELTA.read_text()
    for k, v in subs.items():
        text, n = re.subn(rf"(?m)^{k} = [^\n#]*", f"{k} = {v}", text, count=1)
        assert n == 1, k
    return text


V2_CAMPAIGN = """schema_version = 1
scenario = "{scenario}"
runs = 4
seed = 1
sampling = "random"
{extra}
[[dispersion]]
name = "payload"
path = "vehicle.payload_mass_kg"
distribution = {{ dist = "normal", sigma = 10.0 }}
"""


def run_cli(argv):
    """``mc.cli.main(argv)`` in this process: (exit status, stderr, stdout)."""
    import contextlib
    import io

    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        try:
            code = main([str(a) for a in argv])
        except SystemExit as e:  # argparse
            code = e.code
    return code, err.getvalue(), out.getvalue()


def snapshot(d):
    """Every file under ``d`` (hidden ones too) with its bytes' hash: what a refused command must not change."""
    d = Path(d)
    if not d.exists():
        return None
    return {str(f.relative_to(d)): (hashlib.sha1(f.read_bytes()).hexdigest() if f.is_file() else "dir")
            for f in sorted(d.rglob("*"))}


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """The small campaign (4 parts of 5 runs), its dataset, a grid campaign, files to point at."""
    d = tmp_path_factory.mktemp("hostile")
    (d / "small.toml").write_text(SMALL)
    (d / "grid.toml").write_text(GRID)
    mc.run_campaign(d / "small.toml", d / "ds", jobs=1)
    (d / "afile").write_text("a regular file\n")
    return d


def _copy(base, tmp, name="ds"):
    shutil.copytree(base / "ds", tmp / name)
    return tmp / name


def _manifest(d, edit):
    p = d / "manifest.json"
    m = json.loads(p.read_text())
    edit(m)
    p.write_text(json.dumps(m))


# ---------------------------------------------------------------------------------------------------
# The table: (id, setup(base, tmp) -> argv, exit status, what the line must say, the path that must not change)
# ``{b}`` in an argv is the module's directory, ``{t}`` this case's own; "watch" is a path under {t}
# (or an absolute one) that must be exactly as before.
def _files(t, **texts):
    for name, text in texts.items():
        data = text if isinstance(text, bytes) else text.encode()
        (t / name).write_bytes(data)


def _deep_header(t):
    _files(t, **{"s.toml": "schema_version = 1\n[" + ".".join(["navigation"] + ["a"] * 50_000) + "]\nx = 1\n"})


def _deep_inline(t):
    _files(t, **{"s.toml": "schema_version = 1\nx = " + "{a = " * 50_000 + "1" + "}" * 50_000 + "\n"})


def _deep_array(t):
    _files(t, **{"s.toml": "schema_version = 1\nx = " + "[" * 50_000 + "]" * 50_000 + "\n"})


def _deep_campaign(t):
    _files(t, **{"c.toml": SMALL + '\n[overrides]\n"sensor.bias_m_s2" = ' + "{x = " * 50_000 + "1" + "}" * 50_000
                 + "\n"})


def _latin1(t):
    _files(t, **{"s.toml": COMPARISON.read_text().replace('name = "thesis-comparison"', 'name = "Übung"')
                 .encode("latin-1")})


def _v2_latin1(t):
    _files(t, **{"s.toml": DELTA.read_text().replace('name = "delta-iii"', 'name = "Übung"').encode("latin-1")})


def _v2_deep(t):
    _files(t, **{"s.toml": _v2() + "\n[navigation]\nx = " + "[" * 40 + "]" * 40 + "\n"})


def _latin1_campaign(t):
    _latin1(t)
    _files(t, **{"c.toml": SMALL.replace(str(NOMINAL), str(t / "s.toml"))})


CASES = [
    # 1. --out / --trajectory under /proc or /sys: refused before anything flies
    ("1-run-proc", None, ["run", "{b}/small.toml", "--out", "/proc/mc-out", "--quiet"], 2,
     ["command line: --out:", "'/proc' accepts no new directory"], None),
    ("1-run-sys", None, ["run", "{b}/small.toml", "--out", "/sys/mc-out", "--quiet"], 2,
     ["command line: --out:", "'/sys' accepts no new directory"], None),
    ("1-budget-proc", None, ["budget", "{b}/small.toml", "--out", "/proc/mc-out", "--quiet"], 2,
     ["command line: --out:", "'/proc' accepts no new directory"], None),
    ("1-reach-proc", None, ["reach", "{b}/grid.toml", "--out", "/proc/mc-out", "--quiet"], 2,
     ["command line: --out:", "'/proc' accepts no new directory"], None),
    ("1-compare-sys", None, ["compare", COMPARISON, "--out", "/sys/mc-out", "--methods", "igm", "--quiet"], 2,
     ["command line: --out:", "'/sys' accepts no new directory"], None),
    ("1-simulate-traj-proc", None, ["simulate", COMPARISON, "--trajectory", "/proc/t.parquet"], 2,
     ["command line: --trajectory:", "'/proc' accepts no new file"], None),
    ("1-rerun-traj-sys", None, ["rerun", "{b}/ds", "--run", "3", "--trajectory", "/sys/t.parquet"], 2,
     ["command line: --trajectory:", "'/sys' accepts no new file"], None),
    ("1-report-proc", None, ["report", "{b}/ds", "--out", "/proc/mc-report"], 2,
     ["command line: --out:", "'/proc' accepts no new directory"], None),
    # 2. --trajectory naming an existing directory
    ("2-simulate-traj-dir", None, ["simulate", COMPARISON, "--trajectory", "{t}"], 2,
     ["command line: --trajectory:", "is a directory; give a file name"], "."),
    ("2-rerun-traj-dir", None, ["rerun", "{b}/ds", "--run", "3", "--trajectory", "{t}"], 2,
     ["command line: --trajectory:", "is a directory; give a file name"], "."),
    # 3. a name over 255 characters
    ("3-run-long", None, ["run", "{b}/small.toml", "--out", "{t}/" + LONG, "--quiet"], 2,
     ["command line: --out:", "a name of 300 bytes", "longer than the 255"], "."),
    ("3-budget-long", None, ["budget", "{b}/small.toml", "--out", "{t}/" + LONG, "--quiet"], 2,
     ["command line: --out:", "a name of 300 bytes"], "."),
    ("3-reach-long", None, ["reach", "{b}/grid.toml", "--out", "{t}/" + LONG, "--quiet"], 2,
     ["command line: --out:", "a name of 300 bytes"], "."),
    ("3-compare-long", None, ["compare", COMPARISON, "--out", "{t}/" + LONG, "--quiet"], 2,
     ["command line: --out:", "a name of 300 bytes"], "."),
    ("3-report-long", None, ["report", "{b}/ds", "--out", "{t}/" + LONG], 2,
     ["command line: --out:", "a name of 300 bytes"], "."),
    ("3-simulate-traj-long", None, ["simulate", COMPARISON, "--trajectory", "{t}/" + LONG + ".parquet"], 2,
     ["command line: --trajectory:", "a name of 308 bytes"], "."),
    # 4. --out below a regular file
    ("4-reach-below-file", None, ["reach", "{b}/grid.toml", "--out", "{b}/afile/sub", "--quiet"], 2,
     ["command line: --out:", "/afile' is not a directory"], None),
    ("4-run-below-file", None, ["run", "{b}/small.toml", "--out", "{b}/afile/sub", "--quiet"], 2,
     ["command line: --out:", "/afile' is not a directory"], None),
    ("4-compare-below-file", None, ["compare", COMPARISON, "--out", "{b}/afile/sub", "--quiet"], 2,
     ["command line: --out:", "/afile' is not a directory"], None),
    # 5. TOML nested 50,000 deep (tables, inline tables, arrays; a scenario and a campaign)
    ("5-deep-tables", _deep_header, ["simulate", "{t}/s.toml"], 2,
     ["s.toml: navigation.a.a.a", "nests tables or arrays more than 32 deep"], "."),
    ("5-deep-inline-tables", _deep_inline, ["simulate", "{t}/s.toml"], 2,
     ["s.toml:", "too deeply to parse"], "."),
    ("5-deep-arrays", _deep_array, ["simulate", "{t}/s.toml"], 2, ["s.toml:", "too deeply to parse"], "."),
    ("5-deep-campaign", _deep_campaign, ["run", "{t}/c.toml", "--out", "{t}/o", "--quiet"], 2,
     ["c.toml:", "too deeply to parse"], "."),
    ("5-v2-deep-arrays", _v2_deep, ["simulate", "{t}/s.toml"], 2,
     ["s.toml: navigation.x", "nests tables or arrays more than 32 deep"], "."),
    # 6. a scenario that is not UTF-8
    ("6-simulate-latin1", _latin1, ["simulate", "{t}/s.toml"], 2,
     ["s.toml: is not UTF-8 text (byte 0xdc at offset", "save it as UTF-8"], "."),
    ("6-campaign-scenario-latin1", _latin1_campaign, ["run", "{t}/c.toml", "--out", "{t}/o", "--quiet"], 2,
     ["s.toml: is not UTF-8 text"], "."),
    ("6-v2-simulate-latin1", _v2_latin1, ["simulate", "{t}/s.toml"], 2,
     ["s.toml: is not UTF-8 text (byte 0xdc at offset", "save it as UTF-8"], "."),
    # 7. not a regular file (a device, a directory) or too large
    ("7-run-dev-zero", None, ["run", "/dev/zero", "--out", "{t}/o", "--quiet"], 2,
     ["/dev/zero: is a character device, not a TOML file"], "."),
    ("7-simulate-dev-zero", None, ["simulate", "/dev/zero"], 2, ["/dev/zero: is a character device"], "."),
    ("7-simulate-directory", None, ["simulate", "{t}"], 2, ["is a directory, not a TOML file"], "."),
    ("7-simulate-huge", lambda t: _files(t, **{"s.toml": "#" * (5 * 2 ** 20)}), ["simulate", "{t}/s.toml"], 2,
     ["s.toml: is 5,242,880 bytes", "at most 4,194,304 bytes"], "."),
    # 8. huge designs: the run count exact (no int64 wrap) and against memory; levels bounded
    ("8-grid-int64", lambda t: _files(t, **{"c.toml": _grid([100_000] * 4)}),
     ["run", "{t}/c.toml", "--out", "{t}/o", "--quiet"], 2,
     ["c.toml: dispersion: gives 1e+20 runs (100,000 x 100,000 x 100,000 x 100,000 levels)", "int64"], "."),
    ("8-grid-1e15-memory", lambda t: _files(t, **{"c.toml": _grid([100_000] * 3)}),
     ["run", "{t}/c.toml", "--out", "{t}/o", "--quiet"], 2,
     ["c.toml: dispersion: gives 1,000,000,000,000,000 runs", "of memory available"], "."),
    ("8-grid-levels", lambda t: _files(t, **{"c.toml": _grid([30_000_000])}),
     ["run", "{t}/c.toml", "--out", "{t}/o", "--quiet"], 2,
     ["c.toml: dispersion[1].num: 30,000,000 levels: a grid dimension has at most 100,000"], "."),
    ("8-sobol-2^40", lambda t: _files(t, **{"c.toml": _design("sobol-indices", f"base_samples = {2 ** 40}")}),
     ["run", "{t}/c.toml", "--out", "{t}/o", "--quiet"], 2,
     ["c.toml: sensitivity.base_samples: gives 4,398,046,511,104 runs", "TiB"], "."),
    ("8-morris-levels-2^40", lambda t: _files(t, **{"c.toml": _design("morris", f"trajectories = 10\nlevels = {2 ** 40}")}),
     ["run", "{t}/c.toml", "--out", "{t}/o", "--quiet"], 2,
     ["c.toml: sensitivity.levels: 1,099,511,627,776 levels: at most 1,000"], "."),
    ("8-morris-1e9-trajectories", lambda t: _files(t, **{"c.toml": _design("morris", "trajectories = 1000000000")}),
     ["run", "{t}/c.toml", "--out", "{t}/o", "--quiet"], 2,
     ["c.toml: sensitivity.trajectories: gives 3,000,000,000 runs", "of memory available"], "."),
    ("8-runs-10^12", None, ["run", "{b}/small.toml", "--out", "{t}/o", "--runs", str(10 ** 12), "--quiet"], 2,
     ["command line: --runs: gives 1,000,000,000,000 runs", "of memory available"], "."),
    ("8-runs-1e12", None, ["run", "{b}/small.toml", "--out", "{t}/o", "--runs", "1e12", "--quiet"], 2,
     ["command line: --runs: must be an integer, got '1e12'"], "."),
    # 9. the step against the flight: a floor (the step budget) and a ceiling; the guidance cycle
    ("9-step-1e-300", lambda t: _files(t, **{"s.toml": _scenario(step_s="1e-300")}), ["simulate", "{t}/s.toml"], 2,
     ["s.toml: simulation.step_s: 1e-300 s gives 6.05e+302 steps", "at most 1,000,000 per run",
      "step_s >= 0.000605 s"], "."),
    ("9-step-ceiling", lambda t: _files(t, **{"s.toml": _scenario(step_s="50.0")}), ["simulate", "{t}/s.toml"], 2,
     ["s.toml: simulation.step_s: 50 s is too long", "step_s <= 6 s"], "."),
    ("9-update-period-1e-300", lambda t: _files(t, **{"s.toml": _scenario(update_period_s="1e-300")}),
     ["simulate", "{t}/s.toml"], 2, ["s.toml: guidance.update_period_s: 1e-300 s gives", "at most 100,000"], "."),
    ("9-step-override", lambda t: _files(t, **{"c.toml": SMALL.replace('chunk_size = 5', 'chunk_size = 5\n\n'
                                                                        '[overrides]\n"simulation.step_s" = 1e-300')}),
     ["run", "{t}/c.toml", "--out", "{t}/o", "--quiet"], 2,
     ['c.toml: overrides."simulation.step_s": 1e-300 s gives'], "."),
    ("9-v2-step-1e-300", lambda t: _files(t, **{"s.toml": _v2(step_s="1e-300")}), ["simulate", "{t}/s.toml"], 2,
     ["s.toml: simulation.step_s: 1e-300 s gives 1e+303 steps", "over the flight (simulation.max_time_s 1000 s): at most",
      "step_s >= 0.001 s"], "."),
    ("9-v2-update-period-1e-300", lambda t: _files(t, **{"s.toml": _v2(update_period_s="1e-300")}),
     ["simulate", "{t}/s.toml"], 2, ["s.toml: guidance.update_period_s: 1e-300 s gives", "at most 100,000"], "."),
    ("9-v2-step-override", lambda t: _files(t, **{"c.toml": V2_CAMPAIGN.format(
        scenario=DELTA, extra='\n[overrides]\n"simulation.step_s" = 1e-300\n')}),
     ["run", "{t}/c.toml", "--out", "{t}/o", "--quiet"], 2, ['c.toml: overrides."simulation.step_s": 1e-300 s gives'],
     "."),
    ("6-v2-campaign-latin1", lambda t: (_v2_latin1(t), _files(t, **{"c.toml": V2_CAMPAIGN.format(
        scenario=t / "s.toml", extra="")})),
     ["run", "{t}/c.toml", "--out", "{t}/o", "--quiet"], 2, ["s.toml: is not UTF-8 text"], "."),
    # 10. option values: one line, not argparse's usage block
    ("10-run-runs-abc", None, ["run", "{b}/small.toml", "--out", "{t}/o", "--runs", "abc"], 2,
     ["command line: --runs: must be an integer, got 'abc'"], "."),
    ("10-rerun-run-abc", None, ["rerun", "{b}/ds", "--run", "abc"], 2,
     ["command line: --run: must be an integer, got 'abc'"], None),
    ("10-reach-jobs-abc", None, ["reach", "{b}/grid.toml", "--out", "{t}/o", "--jobs", "abc"], 2,
     ["command line: --jobs: must be an integer, got 'abc'"], "."),
    ("10-run-jobs-abc", None, ["run", "{b}/small.toml", "--out", "{t}/o", "--jobs", "abc"], 2,
     ["command line: --jobs: must be auto"], "."),
    ("10-missing-option", None, ["run", "{b}/small.toml"], 2,
     ["command line: the following arguments are required: --out"], None),
]

# 11. hand-damaged datasets: which file, what is wrong, whether --resume repairs it
DAMAGE = {
    "manifest-not-json": (lambda d: (d / "manifest.json").write_text("{bad"),
                          ["manifest.json: is not valid JSON", "--resume cannot repair it"]),
    "manifest-a-list": (lambda d: (d / "manifest.json").write_text("[1, 2]"),
                        ["manifest.json: holds a JSON array, not the manifest's object", "--resume cannot repair it"]),
    "manifest-no-n_runs": (lambda d: _manifest(d, lambda m: m.pop("n_runs")),
                           ["manifest.json: n_runs: missing", "--resume cannot repair it"]),
    "part-truncated": (lambda d: (d / "runs" / "part-00001.parquet").write_bytes(
        (d / "runs" / "part-00001.parquet").read_bytes()[:500]),
        ["runs/part-00001.parquet: is not a readable Parquet file", "--resume` flies its runs again"]),
    "part-junk": (lambda d: (d / "runs" / "part-00001.parquet").write_text("junk\n"),
                  ["runs/part-00001.parquet: is not a readable Parquet file", "--resume` flies its runs again"]),
}
for name, (damage, says) in DAMAGE.items():
    for cmd in ("report", "rerun", "resume"):
        if cmd == "resume" and name.startswith("part"):
            continue  # --resume repairs a damaged part: test_resume_repairs_a_damaged_part
        argv = {"report": ["report", "{t}/ds", "--jobs", "1"], "rerun": ["rerun", "{t}/ds", "--run", "7"],
                "resume": ["run", "{b}/small.toml", "--out", "{t}/ds", "--resume", "--quiet"]}[cmd]
        CASES.append((f"11-{name}-{cmd}", (lambda damage: lambda t, b: damage(_copy(b, t)))(damage), argv, 2,
                      says, "ds"))
CASES += [
    # 12. unknown --outputs
    ("12-report-unknown-outputs", lambda t, b: _copy(b, t), ["report", "{t}/ds", "--outputs", "eps_vq,foo"], 2,
     ["command line: --outputs: unknown outputs 'eps_vq', 'foo'", "known: the outputs"], "ds"),
    # 13. a directory holding only an empty runs/
    ("13-report-empty-runs", lambda t: (t / "e" / "runs").mkdir(parents=True), ["report", "{t}/e", "--jobs", "1"], 2,
     ["/e: holds no campaign dataset"], "e"),
]


def _setup(setup, t, b):
    if setup is None:
        return
    try:
        setup(t, b)
    except TypeError:
        setup(t)


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_hostile_input_is_one_line(case, base, tmp_path):
    cid, setup, argv, status, says, watch = case
    _setup(setup, tmp_path, base)
    argv = [str(a).replace("{b}", str(base)).replace("{t}", str(tmp_path)) for a in argv]
    watched = (tmp_path / watch) if watch else None
    before = snapshot(watched) if watched else None
    base_before = snapshot(base)
    code, err, _ = run_cli(argv)
    lines = err.strip().splitlines()
    assert code == status, (cid, code, err)
    assert len(lines) == 1 and lines[0].startswith("error: "), (cid, err)
    assert "Traceback" not in err
    for s in says:
        assert s in lines[0], (cid, s, lines[0])
    if watched is not None:
        assert snapshot(watched) == before, f"{cid}: {watched} changed"
    assert snapshot(base) == base_before, f"{cid}: the module's files changed"
    for p in ("/proc/mc-out", "/sys/mc-out", "/proc/mc-report"):
        assert not os.path.exists(p)


def test_the_table_covers_every_group():
    groups = {c[0].split("-")[0] for c in CASES}
    assert groups == {str(g) for g in range(1, 14)}
    assert len(CASES) >= 41


# ---------------------------------------------------------------------------------------------------
# Limits are stated, and a design that passes them flies as before (a sanity check of the numbers)
def test_the_shipped_files_are_within_every_limit():
    from mc.inputs import limits
    from mc.inputs.campaign import load_campaign
    from mc.inputs.scenario import load_scenario

    for f in sorted(CAMPAIGNS.glob("*.toml")):
        text, data = limits.read_toml(f)
        assert limits.nesting(data)[0] <= 5, f
        if "[[dispersion]]" in text:
            load_campaign(f)
        else:
            sc = load_scenario(f)
            sim = sc.data["simulation"]
            drop = (sc.data.get("release") or {}).get("drop_s", 0.0)  # none for a pad launch (version 2)
            assert limits.run_steps(sim["max_time_s"], drop, sim["step_s"]) \
                <= limits.MAX_STEPS_PER_RUN / 40, f  # far inside the budget (the longest: 20,025 steps, a restart's coast)


def test_a_grid_that_would_not_fit_in_memory_is_refused(base, tmp_path, monkeypatch):
    """The 3e7-point grid of the issue: refused with the memory it needs when the memory is not there."""
    from mc.inputs import limits

    (tmp_path / "c.toml").write_text(_grid([310, 310, 310]))
    monkeypatch.setattr(limits, "available_memory", lambda: 2 * 2 ** 30)
    code, err, _ = run_cli(["run", tmp_path / "c.toml", "--out", tmp_path / "o", "--quiet"])
    assert code == 2 and err.count("\n") == 1, err
    assert "dispersion: gives 29,791,000 runs (310 x 310 x 310 levels)" in err and "2 GiB of memory" in err
    assert not (tmp_path / "o").exists()


def test_a_sampled_drop_beyond_the_step_budget_is_not_flown(tmp_path):
    """release.drop_s is dispersible: a run whose drop exceeds the step budget is an invalid_input row."""
    camp = tmp_path / "c.toml"
    camp.write_text(SMALL.replace('path = "release.velocity_m_s.x"\ndistribution = { dist = "uniform", '
                                  'nominal = 300.0, half_width = 30.0 }',
                                  'path = "release.drop_s"\ndistribution = { dist = "uniform", low = 0.0, '
                                  'high = 400000.0 }'))
    res = mc.run_campaign(camp, tmp_path / "o", jobs=1)
    df = mc.load_dataset(tmp_path / "o")
    long = (df["release.drop_s"] + 600.0) / 0.2 > 1_000_000  # the nominal's max_time_s and step_s
    assert long.any() and (~long).any()
    assert (df.loc[long, "status"] == "invalid_input").all()
    assert df.loc[long, "reason"].str.contains("release.drop_s = .* gives more than 1,000,000 steps").all()
    assert res.status_counts["invalid_input"] == int(long.sum())


# ---------------------------------------------------------------------------------------------------
# 11 (continued): --resume repairs what it can
def test_resume_repairs_a_damaged_part(base, tmp_path):
    d = _copy(base, tmp_path)
    ref = (base / "ds" / "runs" / "part-00001.parquet").read_bytes()
    (d / "runs" / "part-00001.parquet").write_bytes(ref[:400])
    (d / "runs" / "part-00002.parquet").write_text("junk")
    (d / "samples.parquet").write_text("junk")
    code, err, _ = run_cli(["run", base / "small.toml", "--out", d, "--resume", "--quiet"])
    assert code == 0, err
    lines = err.strip().splitlines()
    assert len(lines) == 3 and all(ln.startswith("warning: ") for ln in lines), err
    assert "part-00001.parquet' is not a readable Parquet file" in err and "its 5 runs are flown again" in err
    assert "samples.parquet' cannot be read" in err and "the inputs are drawn again" in err
    for f in ("runs/part-00001.parquet", "runs/part-00002.parquet", "samples.parquet"):
        assert (d / f).read_bytes() == (base / "ds" / f).read_bytes(), f
    assert run_cli(["rerun", d, "--run", "7"])[0] == 0


def test_a_damaged_budget_family_is_rewritten_by_resume(tmp_path):
    camp = tmp_path / "c.toml"
    camp.write_text(SMALL.replace("runs = 20", "runs = 8").replace("chunk_size = 5", "chunk_size = 4"))
    out = tmp_path / "fam"
    assert run_cli(["budget", camp, "--out", out, "--quiet", "--jobs", "1"])[0] == 0
    fam = (out / "budget" / "family.json").read_bytes()
    table = (out / "budget" / "table.parquet").read_bytes()
    (out / "budget" / "family.json").write_text("{not json")
    before = snapshot(out)
    code, err, _ = run_cli(["budget", camp, "--out", out, "--quiet", "--jobs", "1"])
    assert code == 2 and err.count("\n") == 1, err
    assert "budget/family.json: is not valid JSON" in err and "--resume writes it again" in err
    assert snapshot(out) == before
    code, err, _ = run_cli(["budget", camp, "--out", out, "--quiet", "--jobs", "1", "--resume"])
    assert code == 0 and err.strip().splitlines() == [ln for ln in err.strip().splitlines()
                                                       if ln.startswith("warning: ")], err
    assert "family.json' is not valid JSON" in err
    assert (out / "budget" / "family.json").read_bytes() == fam
    assert (out / "budget" / "table.parquet").read_bytes() == table


# ---------------------------------------------------------------------------------------------------
# Faults
def test_budget_run_again_without_resume_points_to_resume(tmp_path):
    """After a kill (a member unfinished, no table), mc budget without --resume says --resume; once complete,
    another directory."""
    camp = tmp_path / "c.toml"
    camp.write_text(SMALL.replace("runs = 20", "runs = 8").replace("chunk_size = 5", "chunk_size = 4"))
    out = tmp_path / "fam"
    assert run_cli(["budget", camp, "--out", out, "--quiet", "--jobs", "1"])[0] == 0
    code, err, _ = run_cli(["budget", camp, "--out", out, "--quiet"])
    assert code == 2 and err.count("\n") == 1
    assert "already holds the complete error budget of this campaign; choose another directory" in err
    # killed inside the last member: its second part and the table missing, its manifest incomplete
    (out / "budget" / "release" / "runs" / "part-00001.parquet").unlink()
    _manifest(out / "budget" / "release", lambda m: m.update(complete=False))
    for f in ("table.csv", "table.parquet"):
        (out / "budget" / f).unlink()
    code, err, _ = run_cli(["budget", camp, "--out", out, "--quiet"])
    assert code == 2 and err.count("\n") == 1, err
    assert "holds an interrupted error budget of this campaign (unfinished: release; no budget table yet)" in err
    assert "run the same command with --resume to finish it" in err
    # killed inside the first group: the others not started
    shutil.rmtree(out / "budget" / "release")
    code, err, _ = run_cli(["budget", camp, "--out", out, "--quiet"])
    assert code == 2 and "not started: release" in err and "--resume" in err
    assert run_cli(["budget", camp, "--out", out, "--quiet", "--resume", "--jobs", "1"])[0] == 0


def test_a_read_only_dataset_at_the_end_of_a_run_is_one_line(base, tmp_path, monkeypatch):
    """The final manifest cannot be written (the directory made read-only, the disk full): one line, exit 1,
    every part kept; --resume finishes once it can write."""
    calls = []
    real = ds.write_manifest

    def failing(d, man):
        calls.append(man.get("complete"))
        if man.get("timing"):  # the final write (the first has no timing yet)
            raise PermissionError(13, "Permission denied", str(Path(d) / "manifest.json"))
        return real(d, man)

    monkeypatch.setattr(ds, "write_manifest", failing)
    out = tmp_path / "o"
    code, err, _ = run_cli(["run", base / "small.toml", "--out", out, "--quiet"])
    assert code == 1 and err.count("\n") == 1 and "Traceback" not in err, err
    assert err.startswith(f"error: stopped: cannot write '{out}/manifest.json' (Permission denied): 4 of 4 chunks")
    assert "--resume" in err
    monkeypatch.setattr(ds, "write_manifest", real)
    assert run_cli(["run", base / "small.toml", "--out", out, "--quiet", "--resume"])[0] == 0
    for f in sorted((base / "ds" / "runs").iterdir()):
        assert (out / "runs" / f.name).read_bytes() == f.read_bytes()


def test_a_failure_before_the_first_run_leaves_nothing(base, tmp_path, monkeypatch):
    """The 3e7-point grid died writing its first manifest and left an empty runs/ that later refused the
    directory: a failure before any run flew now removes what the run created."""
    def full(d, man):
        raise OSError(28, "No space left on device", str(Path(d) / "manifest.json"))

    monkeypatch.setattr(ds, "write_manifest", full)
    out = tmp_path / "o"
    code, err, _ = run_cli(["run", base / "small.toml", "--out", out, "--quiet"])
    assert (code, err.count("\n")) == (1, 1), err
    assert err == f"error: {out}/manifest.json: No space left on device\n"
    assert not out.exists()
    (tmp_path / "empty").mkdir()
    code, err, _ = run_cli(["run", base / "small.toml", "--out", tmp_path / "empty", "--quiet"])
    assert code == 1 and list((tmp_path / "empty").iterdir()) == []


class _Boom(Exception):
    pass


@pytest.mark.parametrize("fault", ["exception", "ctrl-c", "ctrl-c swallowed"])
def test_a_report_stopped_half_way_leaves_the_previous_one(base, tmp_path, monkeypatch, fault):
    """An error or a Ctrl-C inside mc report (here: in a section, half the files written) leaves the old
    report as it was and no partial one (in this process; tests/test_interrupts.py sends real signals)."""
    from mc.report import document

    d = _copy(base, tmp_path)
    out = tmp_path / "rep"
    assert run_cli(["report", d, "--out", out, "--jobs", "1"])[0] == 0
    old = snapshot(out)
    real = document._write

    def half(out_dir, *a):
        (Path(out_dir) / "report.html").write_text("half")
        (Path(out_dir) / "figures").mkdir(exist_ok=True)
        (Path(out_dir) / "figures" / "new.png").write_bytes(b"x")
        if fault == "exception":
            raise _Boom("disk trouble")
        if fault == "ctrl-c":
            raise KeyboardInterrupt
        import signal

        try:  # a Ctrl-C that some library swallows still stops the report
            signal.raise_signal(signal.SIGINT)
        except KeyboardInterrupt:
            pass
        return real(out_dir, *a)

    monkeypatch.setattr(document, "_write", half)
    if fault == "exception":
        with pytest.raises(_Boom):
            main(["report", str(d), "--out", str(out), "--jobs", "1"])
    else:
        code, err, _ = run_cli(["report", d, "--out", out, "--jobs", "1"])
        assert code == 130 and err.count("\n") == 1, err
        assert err == f"error: mc report: interrupted: '{out}' is untouched (the previous report, or none); " \
                      "no partial report is left\n"
    assert snapshot(out) == old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds", "rep"]  # no temporary directory left


def test_a_report_replaces_the_previous_one_whole(base, tmp_path):
    d = _copy(base, tmp_path)
    out = tmp_path / "rep"
    out.mkdir()
    (out / "figures").mkdir()
    (out / "figures" / "stale.png").write_bytes(b"from an older report")
    assert run_cli(["report", d, "--out", out, "--jobs", "1"])[0] == 0
    assert not (out / "figures" / "stale.png").exists() and (out / "report.html").is_file()
    # a directory that holds anything but a report is not replaced
    other = tmp_path / "notes"
    other.mkdir()
    (other / "mine.txt").write_text("keep")
    code, err, _ = run_cli(["report", d, "--out", other])
    assert code == 2 and "holds files that are not a report's (mine.txt)" in err
    code, err, _ = run_cli(["report", d, "--out", d])
    assert code == 2 and "holds files that are not a report's (manifest.json, runs, samples.parquet)" in err
    assert (other / "mine.txt").read_text() == "keep"


def test_compare_output_is_atomic(tmp_path, monkeypatch):
    """mc compare writes its directory whole (a failure while writing leaves none)."""
    from mc.report import trajectory_plots

    def boom(df, out, **kw):
        (Path(out) / "position.png").write_bytes(b"x")
        raise _Boom("plot failed")

    monkeypatch.setattr(trajectory_plots, "compare_figures", boom)  # the figures mc compare draws
    with pytest.raises(_Boom):
        main(["compare", str(COMPARISON), "--out", str(tmp_path / "cmp"), "--methods", "igm", "--quiet"])
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------------------------------------------
# Kernels stay interruptible: bounded work per compiled call, the same rows
def test_kernel_calls_are_bounded_and_give_the_same_rows(monkeypatch):
    from core.flight import simulate_batch
    from mc.engine import worker
    from mc.inputs.scenario import load_scenario

    recs = load_scenario(COMPARISON).records(7)
    recs["st_isp"][:, 0] += np.linspace(-3, 3, 7)
    per = worker.call_runs(recs)
    work = (600.0 + 5.0) / 0.2 + worker.CYCLE_STEPS * 600.0 / 5.0
    assert per == int(worker.KERNEL_CALL_STEPS // work) >= 125  # a shipped part is one call
    one = simulate_batch(recs)
    sizes = []
    monkeypatch.setattr(worker, "_kernel", lambda r: sizes.append(len(r)) or simulate_batch(r))
    monkeypatch.setattr(worker, "KERNEL_CALL_STEPS", 2 * work)
    out, errors = worker._fly(recs)
    assert sizes == [2, 2, 2, 1] and not errors
    assert out.tobytes() == one.tobytes()
    r = recs.copy()
    r["dt"] = 1e-3
    r["tmax"] = 1000.0
    assert worker.call_runs(r) == 1  # a run at the step budget is a call of its own


def test_the_budget_table_pair_is_replaced_as_one(tmp_path, monkeypatch):
    """mc budget's table.csv and table.parquet: a failure (or Ctrl-C) while writing the second leaves both old."""
    import pandas as pd

    from mc.analysis import budget

    (tmp_path / "budget").mkdir()
    old = pd.DataFrame({"output": ["eps_rl"], "row": ["all"], "sigma": [1.0]})
    budget.write_table(old, tmp_path)
    before = snapshot(tmp_path)
    new = old.assign(sigma=[2.0])

    def broken(self, p, **kw):
        Path(p).write_bytes(b"half")
        raise _Boom("disk trouble")

    monkeypatch.setattr(pd.DataFrame, "to_parquet", broken)
    with pytest.raises(_Boom):
        budget.write_table(new, tmp_path)
    assert snapshot(tmp_path) == before  # the old CSV too, and no temporary left
    monkeypatch.undo()
    budget.write_table(new, tmp_path)
    assert pd.read_csv(tmp_path / "budget" / "table.csv")["sigma"].tolist() == [2.0]
    assert pd.read_parquet(tmp_path / "budget" / "table.parquet")["sigma"].tolist() == [2.0]
