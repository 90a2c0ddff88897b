"""Faults that need a process of their own (issue 27): real signals sent to ``python -m mc``.

* Ctrl-C sent to the whole process group (as a terminal does) at several moments of ``mc report``
  writing over a previous report: exit 130 with one line (or 0 if it had finished), and the directory
  holds the old report or the new one, never a mix, with no temporary directory left beside it;
* SIGKILL of a ``--jobs 2`` campaign: no process it started (loky workers, resource tracker) is alive
  10 s later;
* Ctrl-C reaches a compiled kernel within a second (``--jobs 1``: the kernel flies in the main thread, in
  calls of bounded work, :data:`mc.engine.worker.KERNEL_CALL_STEPS`).
"""
import hashlib
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import mc
from fixtures.session import PROCESSES

pytestmark = pytest.mark.xdist_group(PROCESSES)  # real processes, signals and timings: one worker, in turn

ROOT = Path(__file__).resolve().parents[1]
NOMINAL = ROOT / "campaigns" / "thesis-mc-nominal.toml"

CAMPAIGN = """schema_version = 1
name = "{name}"
scenario = "{scenario}"
runs = {runs}
seed = 3
sampling = "random"
chunk_size = {chunk}

[[dispersion]]
name = "m0"
path = "vehicle.liftoff_mass_kg"
distribution = {{ dist = "normal", sigma = 10.0 }}

[[dispersion]]
name = "vx0"
path = "release.velocity_m_s.x"
distribution = {{ dist = "uniform", nominal = 300.0, half_width = 30.0 }}
"""


def _env():
    return dict(os.environ, PYTHONPATH=str(ROOT))


def _mc(*argv, **kw):
    return subprocess.Popen([sys.executable, "-m", "mc", *map(str, argv)], env=_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True, **kw)


def _slow_scenario(d, step):
    text, n = re.subn(r"(?m)^step_s = [0-9.]+", f"step_s = {step}", NOMINAL.read_text())
    assert n == 1
    (d / "slow.toml").write_text(text)
    return d / "slow.toml"


def _snapshot(d):
    return {str(f.relative_to(d)): hashlib.sha1(f.read_bytes()).hexdigest()
            for f in sorted(Path(d).rglob("*")) if f.is_file()}


def _same_report(snap, ref):
    """``snap`` is the report ``ref`` (report.html compared without its "report written" stamp)."""
    return set(snap) == set(ref) and all(snap[k] == ref[k] for k in ref if k != "report.html")


def _html(d):
    return re.sub(r"<b>report written</b> [0-9T:+-]+", "", (Path(d) / "report.html").read_text())


# ---------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    d = tmp_path_factory.mktemp("interrupts")
    (d / "c.toml").write_text(CAMPAIGN.format(name="small", scenario=NOMINAL, runs=200, chunk=50))
    mc.run_campaign(d / "c.toml", d / "ds", jobs=1)
    return d / "ds"


#: seconds after the start at which Ctrl-C is sent (the report takes about 12 s here): while the package
#: imports numpy and numba (held until the command starts), while the report imports pandas and matplotlib
#: (Cython modules: Python would exit -2 instead of 130), while the data load, while two processes draw the
#: figures, near the end (the rename)
REPORT_DELAYS = (0.3, 0.6, 2.5, 5.0, 8.0, 9.5)
NEW = ("--outputs", "eps_rl,eps_vk,sma")  # the new report differs from the old one (its correlation figures, tables)


@pytest.fixture(scope="module")
def reports(dataset, tmp_path_factory):
    """The old report (every output) and, for reference, the new one written uninterrupted."""
    d = tmp_path_factory.mktemp("reports")
    for name, extra in (("old", ()), ("new", NEW)):
        p = subprocess.run([sys.executable, "-m", "mc", "report", dataset, "--out", d / name, "--jobs", "2", *extra],
                           env=_env(), capture_output=True, text=True, timeout=300)
        assert p.returncode == 0, p.stderr
    old, new = _snapshot(d / "old"), _snapshot(d / "new")
    differ = [k for k in old if k != "report.html" and old[k] != new.get(k)]
    assert len(differ) >= 10, differ  # figures and tables drawn early and late: a mix would show
    return d, old, new


@pytest.mark.parametrize("delay", REPORT_DELAYS)
def test_ctrl_c_during_a_report_leaves_the_old_one_or_the_new_one(dataset, reports, tmp_path, delay):
    import shutil

    d, old, new = reports
    out = tmp_path / "rep"
    shutil.copytree(d / "old", out)
    p = _mc("report", dataset, "--out", out, "--jobs", "2", *NEW)
    time.sleep(delay)
    if p.poll() is None:
        os.killpg(p.pid, signal.SIGINT)  # the whole group, as a terminal's Ctrl-C: the figure process too
    _, err = p.communicate(timeout=120)
    lines = err.strip().splitlines()
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    snap = _snapshot(out)
    if p.returncode == 130:
        assert len(lines) == 1 and lines[0].startswith("error: mc"), err
        assert "interrupted" in lines[0]
        if "renamed into place" in lines[0]:
            assert _same_report(snap, new)
        else:
            assert snap == old, f"Ctrl-C at {delay} s: the old report changed"
    else:
        assert p.returncode == 0 and lines == [], (p.returncode, err)  # it had finished
        assert _same_report(snap, new) and _html(out) == _html(d / "new")
    assert sorted(f.name for f in tmp_path.iterdir()) == ["rep"], "a temporary directory was left"


# ---------------------------------------------------------------------------------------------------
def _descendants(pid):
    """Pids of every process below ``pid`` (from /proc)."""
    parent = {}
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                parent[int(p.name)] = int((p / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                pass
    out, todo = [], [pid]
    while todo:
        q = todo.pop()
        kids = [c for c, pp in parent.items() if pp == q]
        out += kids
        todo += kids
    return out


def _alive(pid):
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_no_orphan_10_s_after_sigkill_of_the_parent(tmp_path):
    scen = _slow_scenario(tmp_path, 0.01)
    (tmp_path / "c.toml").write_text(CAMPAIGN.format(name="slow", scenario=scen, runs=400, chunk=8))
    out = tmp_path / "o"
    p = _mc("run", tmp_path / "c.toml", "--out", out, "--jobs", "2", "--quiet")
    t0 = time.time()
    while len(list((out / "runs").glob("part-*.parquet"))) < 2:  # the workers are flying
        assert p.poll() is None, p.communicate()
        assert time.time() - t0 < 120
        time.sleep(0.01)
    kids = _descendants(p.pid)
    assert len(kids) >= 2, kids  # two loky workers (and loky's resource tracker)
    p.kill()
    p.wait()
    t_kill = time.time()
    while any(_alive(k) for k in kids) and time.time() - t_kill < 10:
        time.sleep(0.1)
    left = [k for k in kids if _alive(k)]
    for k in left:  # do not leave them to the next test
        os.kill(k, signal.SIGKILL)
    assert not left, f"{len(left)} of {len(kids)} processes alive 10 s after SIGKILL of the parent"
    p.stdout.close()
    p.stderr.close()


def test_ctrl_c_reaches_a_running_kernel_within_a_second(tmp_path):
    """--jobs 1, runs at the step budget (1e6 steps) in parts of 100 runs (about 10 s of kernel each): Ctrl-C
    stops the campaign within a second of kernel, in one line."""
    scen = _slow_scenario(tmp_path, 0.000605)
    (tmp_path / "c.toml").write_text(CAMPAIGN.format(name="budget", scenario=scen, runs=200, chunk=100))
    out = tmp_path / "o"
    p = _mc("run", tmp_path / "c.toml", "--out", out, "--jobs", "1", "--quiet")
    t0 = time.time()
    while not (out / "manifest.json").is_file():
        assert p.poll() is None, p.communicate()
        assert time.time() - t0 < 120
        time.sleep(0.01)
    time.sleep(1.5)  # inside the first part's kernel
    assert p.poll() is None and not list((out / "runs").glob("part-*.parquet"))
    ts = time.time()
    os.killpg(p.pid, signal.SIGINT)
    _, err = p.communicate(timeout=60)
    latency = time.time() - ts
    assert p.returncode == 130, err
    assert len(err.strip().splitlines()) == 1 and "--resume" in err and "Traceback" not in err, err
    assert latency < 2.0, f"Ctrl-C took {latency:.2f} s to stop the campaign"
