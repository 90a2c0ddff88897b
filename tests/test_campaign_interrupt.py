"""Interrupted campaigns (issue 3): a worker killed with SIGKILL, and Ctrl-C (SIGINT), then --resume.

The campaign runs in a subprocess with --jobs 2 on a slow scenario (10 ms steps, small parts) so it
can be hit mid-campaign (exit status 1, a worker died; 130, interrupted: the real process of each kind
of exit).  Each case checks: the command exits non-zero with one line saying to
--resume, every completed part is intact (byte-equal to an uninterrupted run), nothing partial or
temporary is visible to pandas, and --resume completes a dataset equal to the uninterrupted one.
"""
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

import mc
from fixtures.cli import default_sigint
from fixtures.session import PROCESSES

ROOT = Path(__file__).resolve().parents[1]

#: real processes killed and interrupted mid-campaign, each with two workers: one at a time
pytestmark = [pytest.mark.xdist_group(PROCESSES), pytest.mark.slow]
NOMINAL = ROOT / "campaigns" / "thesis-mc-nominal.toml"
RUNS, CHUNK = 400, 8

CAMPAIGN = """schema_version = 1
name = "slow"
scenario = "slow.toml"
runs = {runs}
seed = 11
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


@pytest.fixture(scope="module")
def slow(tmp_path_factory):
    """The slow campaign and its uninterrupted dataset (the reference)."""
    d = tmp_path_factory.mktemp("slow")
    text, n = re.subn(r"(?m)^step_s = [0-9.]+", "step_s = 0.01", NOMINAL.read_text())
    assert n == 1
    (d / "slow.toml").write_text(text)
    camp = d / "campaign.toml"
    camp.write_text(CAMPAIGN.format(runs=RUNS, chunk=CHUNK))
    ref = d / "ref"
    mc.run_campaign(camp, ref, jobs=2)
    return camp, ref


def _parts(d):
    return {f.name: f.read_bytes() for f in sorted((Path(d) / "runs").glob("part-*.parquet"))}


def _children(pid):
    """Pids of the loky worker processes started by ``pid`` (read from /proc)."""
    out = []
    for p in Path("/proc").iterdir():
        if not p.name.isdigit():
            continue
        try:
            stat = (p / "stat").read_text()
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
            cmd = (p / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except (OSError, ValueError, IndexError):
            continue
        if ppid == pid and "loky" in cmd and "resource_tracker" not in cmd:
            out.append(int(p.name))
    return out


def _start(camp, out):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen([sys.executable, "-m", "mc", "run", str(camp), "--out", str(out), "--jobs", "2",
                             "--quiet"], cwd=camp.parent, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=default_sigint)


def _wait_parts(out, n, p, timeout=60):
    t0 = time.time()
    while len(list((out / "runs").glob("part-*.parquet"))) < n and time.time() - t0 < timeout:
        assert p.poll() is None, p.communicate()
        time.sleep(0.003)


def _check_interrupted_then_resume(camp, ref, out, p, code):
    stdout, stderr = p.communicate(timeout=60)
    assert p.returncode == code, (p.returncode, stderr)
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "--resume" in lines[0] and "Traceback" not in stderr, stderr
    assert stdout == ""
    kept = _parts(out)
    n_parts = RUNS // CHUNK
    assert 3 <= len(kept) < n_parts, len(kept)
    reference = _parts(ref)
    assert all(kept[k] == reference[k] for k in kept)  # no completed part lost or damaged
    # what pandas sees is exactly the completed parts: nothing partial, no temporary file
    seen = pd.read_parquet(out / "runs")
    assert len(seen) == CHUNK * len(kept) and seen["run_id"].is_unique
    assert not [f for f in (out / "runs").iterdir() if not re.match(r"^part-\d{5}\.parquet$", f.name)
                and not f.name.startswith(".")]
    man = mc.dataset.read_manifest(out)
    assert man["complete"] is False
    res = mc.run_campaign(camp, out, resume=True, jobs=2)
    assert res.complete and res.chunks_reused == len(kept) and res.chunks_run == n_parts - len(kept)
    a = pd.read_parquet(out / "runs").sort_values("run_id").reset_index(drop=True)
    b = pd.read_parquet(ref / "runs").sort_values("run_id").reset_index(drop=True)
    pd.testing.assert_frame_equal(a, b)
    assert list(a["run_id"]) == list(range(RUNS))
    assert _parts(out) == reference
    assert not [f for f in out.rglob("*") if ".tmp-" in f.name]


def test_killed_worker_stops_the_campaign_and_resume_completes_it(slow, tmp_path):
    camp, ref = slow
    out = tmp_path / "killed-worker"
    p = _start(camp, out)
    _wait_parts(out, 3, p)
    workers = _children(p.pid)
    assert len(workers) == 2, workers
    os.kill(workers[0], signal.SIGKILL)
    _check_interrupted_then_resume(camp, ref, out, p, 1)


def test_ctrl_c_exits_130_and_resume_completes_it(slow, tmp_path):
    camp, ref = slow
    out = tmp_path / "ctrl-c"
    p = _start(camp, out)
    _wait_parts(out, 3, p)
    p.send_signal(signal.SIGINT)
    _check_interrupted_then_resume(camp, ref, out, p, 130)
