"""The Dask backend on real dask.distributed clusters on loopback (no mocks).

* a ``LocalCluster`` of worker processes started by the engine: the dataset equals the local
  backend's byte for byte (parts, trajectories, counts); every worker loaded the kernels once;
* a cluster of ``dask scheduler`` / ``dask worker`` subprocesses (one single-threaded worker
  process per nanny): a worker process SIGKILLed while parts are in flight, its parts run again by
  the scheduler, and the dataset is complete and identical to the local backend's; Ctrl-C of a
  campaign on the cluster, then ``--resume`` with the local backend;
* bad options: one line, exit status 2, nothing created.
"""
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

distributed = pytest.importorskip("distributed")

import mc  # noqa: E402
from mc import dataset as ds  # noqa: E402
from mc.cli import main  # noqa: E402
from mc.engine.dask import group_parts, kernel_loads, task_key  # noqa: E402

from conftest import write_campaign as _write_campaign  # noqa: E402
from fixtures.cli import default_sigint  # noqa: E402
from fixtures.session import PROCESSES  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
NOMINAL = ROOT / "campaigns" / "thesis-mc-nominal.toml"
ENV = dict(os.environ, PYTHONPATH=str(ROOT))

#: clusters of worker processes: one test at a time, on one xdist worker (with the module's cluster)
pytestmark = pytest.mark.xdist_group(PROCESSES)

def write_campaign(d, name="c", runs=40, chunk=8, scenario=NOMINAL, extra=""):
    """The engine tests' small campaign (conftest), seed 29, without its requirement."""
    return _write_campaign(d, name=name, runs=runs, seed=29, chunk=chunk, scenario=scenario, extra=extra,
                           requirement=False)


def slow_campaign(d, runs, chunk):
    """A campaign on a slow scenario (10 ms steps: ~20x the work per run) so a cluster can be hit mid-way."""
    text, n = re.subn(r"(?m)^step_s = [0-9.]+", "step_s = 0.01", NOMINAL.read_text())
    assert n == 1
    (Path(d) / "slow.toml").write_text(text)
    return write_campaign(d, "slow-campaign", runs=runs, chunk=chunk, scenario="slow.toml")


@pytest.fixture(scope="module")
def slow_reference(tmp_path_factory):
    """The slow campaign of 320 runs in parts of 8 and its dataset flown by the local backend (jobs=1): the
    reference of the two cluster tests that interrupt it (each wrote and flew this same campaign)."""
    d = tmp_path_factory.mktemp("slow-reference")
    camp = slow_campaign(d, runs=320, chunk=8)
    mc.run_campaign(camp, d / "local", jobs=1)
    return camp, d / "local"


def _slow_campaign_beside(tmp_path, slow_reference):
    """The slow campaign written in ``tmp_path`` (the same text as the reference's) and the reference."""
    camp, ref = slow_reference
    mine = slow_campaign(tmp_path, runs=320, chunk=8)
    assert mine.read_text() == camp.read_text() and (tmp_path / "slow.toml").read_text() == \
        (camp.parent / "slow.toml").read_text()
    return mine, ref


def parts(d):
    return {f.name: f.read_bytes() for f in sorted((Path(d) / "runs").glob("part-*.parquet"))}


def frame(d):
    return pd.read_parquet(Path(d) / "runs").sort_values("run_id").reset_index(drop=True)


def assert_same_dataset(d, ref):
    """Bit for bit: every part file's bytes, and the tables pandas loads from them."""
    a, b = frame(d), frame(ref)
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    assert parts(d) == parts(ref)
    assert list(a["run_id"]) == list(range(len(b)))
    assert ds.read_manifest(d)["status_counts"] == ds.read_manifest(ref)["status_counts"]
    assert not [f for f in Path(d).rglob("*") if ".tmp-" in f.name or f.name.startswith(".mc-probe")]


# ---- a LocalCluster started by the engine ------------------------------------------------------
@pytest.mark.slow
def test_local_cluster_dataset_is_bit_identical_to_the_local_backend(tmp_path, capsys):
    camp = write_campaign(tmp_path, runs=40, chunk=8, extra="""
[[dispersion]]
name = "prop2"
path = "vehicle.stage[2].propellant_kg"
distribution = { dist = "uniform", low = 900.0, high = 1550.0 }

[output]
trajectories = "selected"
runs = [3, 33]
""")
    ref = tmp_path / "local"
    mc.run_campaign(camp, ref, jobs=1)
    d = tmp_path / "dask"
    assert main(["run", str(camp), "--out", str(d), "--backend", "dask", "--jobs", "2"]) == 0  # its summary read
    line = capsys.readouterr().out.strip()
    assert line.startswith("c: 40 runs, ") and line.endswith(f"-> {d}/runs (pandas.read_parquet)"), line
    assert_same_dataset(d, ref)
    assert ds.read_manifest(ref)["status_counts"]["propellant_depleted"] > 0  # failure rows travel too
    pd.testing.assert_frame_equal(ds.load_trajectories(d), ds.load_trajectories(ref), check_exact=True)
    t = ds.read_manifest(d)["timing"]
    assert t["backend"] == "dask" and t["dask_workers"] == 2 and t["workers_warmed"] == 2
    assert t["tasks"] == 5 and sum(w["tasks"] for w in t["workers"].values()) == 5
    assert 1 <= t["max_in_flight"] <= 4  # 2 x (2 single-threaded workers): never the whole campaign at once


# ---- a cluster of dask scheduler / dask worker subprocesses --------------------------------------
@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """``dask scheduler`` and two ``dask worker --nworkers 1 --nthreads 1`` processes on loopback."""
    d = tmp_path_factory.mktemp("cluster")
    sf = d / "scheduler.json"
    common = dict(cwd=d, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    procs = [subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port", "0",
                               "--no-dashboard", "--scheduler-file", str(sf)], **common)]
    try:
        t0 = time.time()
        while not sf.is_file() and time.time() - t0 < 60:
            time.sleep(0.05)
        for i in range(2):
            procs.append(subprocess.Popen(
                [sys.executable, "-m", "dask", "worker", "--scheduler-file", str(sf), "--nworkers", "1",
                 "--nthreads", "1", "--no-dashboard", "--name", f"w{i}", "--local-directory", str(d / f"w{i}")],
                **common))
        from distributed import Client

        with Client(scheduler_file=str(sf), timeout=60) as c:
            c.wait_for_workers(2, timeout=60)
        yield str(sf), json.loads(sf.read_text())["address"]
    finally:
        for p in procs[::-1]:
            try:
                os.killpg(p.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()


@pytest.mark.slow
def test_ctrl_c_in_a_terminal_stops_a_local_cluster_campaign_with_one_line(tmp_path):
    # a terminal sends SIGINT to the whole process group: the command and its cluster's worker processes
    camp = slow_campaign(tmp_path, runs=320, chunk=8)
    d = tmp_path / "dask"
    p = subprocess.Popen([sys.executable, "-m", "mc", "run", str(camp), "--out", str(d), "--backend", "dask",
                          "--jobs", "2", "--quiet"], cwd=tmp_path, env=ENV, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, start_new_session=True, preexec_fn=default_sigint)
    t0 = time.time()
    while len(list((d / "runs").glob("part-*.parquet"))) < 3 and time.time() - t0 < 60:
        assert p.poll() is None, p.communicate()
        time.sleep(0.002)
    os.killpg(p.pid, signal.SIGINT)
    stdout, stderr = p.communicate(timeout=60)
    assert p.returncode == 130, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: interrupted") and "Traceback" not in stderr, stderr
    n = int(re.search(r"interrupted: (\d+) of 40 chunks", lines[0]).group(1))
    assert n == len(parts(d)) and 3 <= n < 40  # counted once the cluster had stopped
    t0 = time.time()
    while time.time() - t0 < 10 and [q for q in Path("/proc").iterdir() if q.name.isdigit() and _pgid(q) == p.pid]:
        time.sleep(0.05)
    left = [(q.name, (q / "cmdline").read_bytes()[:80]) for q in Path("/proc").iterdir()
            if q.name.isdigit() and _pgid(q) == p.pid]
    assert not left, left  # the cluster's processes have exited


def _pgid(proc_dir):
    """Process group of a live process (None for a zombie: it has exited, its parent has not reaped it)."""
    try:
        st = (proc_dir / "stat").read_text().rsplit(")", 1)[1].split()
        return None if st[0] == "Z" else int(st[2])
    except (OSError, ValueError, IndexError):
        return None


@pytest.mark.slow
def test_python_api_on_a_running_cluster_and_kernels_loaded_once_per_worker(cluster, tmp_path):
    from distributed import Client

    sf, address = cluster
    camp = write_campaign(tmp_path, runs=24, chunk=8)
    ref = tmp_path / "local"
    mc.run_campaign(camp, ref, jobs=2)
    with Client(address) as client:
        res = mc.run_campaign(camp, tmp_path / "dask", backend="dask", scheduler=client)  # a client
        again = mc.run_campaign(camp, tmp_path / "dask2", backend="dask", scheduler=address)  # an address
        assert client.status == "running"  # a client handed in is not closed by the engine
        rec = client.run(kernel_loads)
    assert res.complete and again.complete
    assert_same_dataset(tmp_path / "dask", ref)
    assert_same_dataset(tmp_path / "dask2", ref)
    # the plugin loaded the kernels once in each worker process, though each campaign registered it
    assert len(rec) == 2 and all(r[1] == 1 and r[2] > 0 for r in rec.values()), rec


@pytest.mark.slow
def test_worker_killed_mid_campaign_its_parts_rerun_dataset_complete_and_identical(cluster, slow_reference,
                                                                                     tmp_path):
    from distributed import Client

    sf, address = cluster
    camp, ref = _slow_campaign_beside(tmp_path, slow_reference)  # 40 parts of ~30 ms each
    d = tmp_path / "dask"
    with Client(address) as client:
        pids = client.run(os.getpid)  # worker address -> pid of its worker process
        assert len(pids) == 2
        victim_addr, victim = sorted(pids.items())[0]
        p = subprocess.Popen([sys.executable, "-m", "mc", "run", str(camp), "--out", str(d), "--backend", "dask",
                              "--scheduler", address], cwd=tmp_path, env=ENV,  # its summary line read
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        t0 = time.time()
        while len(list((d / "runs").glob("part-*.parquet"))) < 3 and time.time() - t0 < 60:
            assert p.poll() is None, p.communicate()
            time.sleep(0.002)
        # the victim has a part running (every worker holds one running and one queued part until the end)
        processing = client.processing()
        os.kill(victim, signal.SIGKILL)
        n_at_kill = len(list((d / "runs").glob("part-*.parquet")))
        stdout, stderr = p.communicate(timeout=120)
        assert p.returncode == 0, stderr
        assert 3 <= n_at_kill < 40 and processing.get(victim_addr), (n_at_kill, processing)
        # the scheduler flew again the parts that were on the dead worker
        t = ds.read_manifest(d)["timing"]
        keys = [task_key(t["dask_key_prefix"], g) for g in group_parts(list(range(40)), t["dask_threads"])]
        story = client.story(*keys)
        runs_of = {}
        for ev in story:
            if ev[2] == "processing":
                runs_of[ev[0]] = runs_of.get(ev[0], 0) + 1
        assert any(n >= 2 for n in runs_of.values()), runs_of
        client.wait_for_workers(2, timeout=60)  # the nanny started a replacement ...
        rec = client.run(kernel_loads)  # ... which loaded the kernels when it joined
        assert victim not in {r[0] for r in rec.values()} and all(r[1] == 1 for r in rec.values()), rec
    assert "40 runs" not in stdout and "320 runs" in stdout
    assert_same_dataset(d, ref)
    workers = ds.read_manifest(d)["timing"]["workers"]
    assert sum(w["tasks"] for w in workers.values()) == 40


@pytest.mark.slow
def test_ctrl_c_on_the_cluster_then_resume_with_the_local_backend(cluster, slow_reference, tmp_path):
    sf, address = cluster
    camp, ref = _slow_campaign_beside(tmp_path, slow_reference)
    d = tmp_path / "dask"
    p = subprocess.Popen([sys.executable, "-m", "mc", "run", str(camp), "--out", str(d), "--backend", "dask",
                          "--scheduler", sf, "--quiet"], cwd=tmp_path, env=ENV,  # a scheduler file works too
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=default_sigint)
    t0 = time.time()
    while len(list((d / "runs").glob("part-*.parquet"))) < 3 and time.time() - t0 < 60:
        assert p.poll() is None, p.communicate()
        time.sleep(0.002)
    p.send_signal(signal.SIGINT)
    stdout, stderr = p.communicate(timeout=60)
    assert p.returncode == 130, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: interrupted") and "--resume" in lines[0], stderr
    man = ds.read_manifest(d)
    assert man["complete"] is False
    reference = parts(ref)
    kept = parts(d)
    assert 3 <= len(kept) < 40 and all(kept[k] == reference[k] for k in kept)
    res = mc.run_campaign(camp, d, resume=True, jobs=1)
    assert res.complete and res.chunks_reused >= len(kept)
    assert_same_dataset(d, ref)


# ---- bad options -------------------------------------------------------------------------------
def _one_error_line(capsys):
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


def test_bad_backend_options_exit_2_and_create_nothing(tmp_path, capsys):
    import dask

    camp = write_campaign(tmp_path)
    out = tmp_path / "out"
    run = ["run", str(camp), "--out", str(out), "--quiet"]
    assert main(run + ["--backend", "spark"]) == 2
    assert "--backend: must be one of 'local', 'dask' (got 'spark')" in _one_error_line(capsys)
    assert main(run + ["--scheduler", "tcp://127.0.0.1:8786"]) == 2
    assert "--scheduler: is for --backend dask only" in _one_error_line(capsys)
    assert main(run + ["--backend", "dask", "--scheduler", "tcp://127.0.0.1:8786", "--jobs", "2"]) == 2
    assert "--jobs: not used with --scheduler" in _one_error_line(capsys)
    # nobody listens on this port: refused until the connect timeout
    import socket
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        assert main(run + ["--backend", "dask", "--scheduler", f"tcp://127.0.0.1:{port}"]) == 2
    err = _one_error_line(capsys)
    assert f"--scheduler: cannot connect to the Dask scheduler at 'tcp://127.0.0.1:{port}'" in err, err
    assert not out.exists()


def test_dask_not_installed_is_one_clear_line(tmp_path):
    camp = write_campaign(tmp_path)
    out = tmp_path / "out"
    code = ("import sys; sys.modules['distributed'] = None; from mc.cli import main; "
            f"sys.exit(main(['run', {str(camp)!r}, '--out', {str(out)!r}, '--backend', 'dask']))")
    p = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=ENV, capture_output=True, text=True)
    assert p.returncode == 2, p.stderr
    assert p.stderr.strip().splitlines() == [
        p.stderr.strip()] and "'dask' needs the dask.distributed package" in p.stderr, p.stderr
    assert "pip install 'airlaunch-mc[dask]'" in p.stderr and "Traceback" not in p.stderr
    assert not out.exists()


@pytest.mark.slow
def test_workers_of_another_version_are_refused_before_anything_is_written(tmp_path, capsys):
    import shutil

    alt = tmp_path / "alt"  # the project's sources with one comment more: another version
    for pkg in ("core", "mc"):
        shutil.copytree(ROOT / pkg, alt / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    with open(alt / "mc" / "stats.py", "a") as f:
        f.write("# an edit on the workers only\n")
    sf = tmp_path / "scheduler.json"
    common = dict(cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    procs = [subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port", "0",
                               "--no-dashboard", "--scheduler-file", str(sf)], env=ENV, **common)]
    try:
        t0 = time.time()
        while not sf.is_file() and time.time() - t0 < 60:
            time.sleep(0.05)
        procs.append(subprocess.Popen([sys.executable, "-m", "dask", "worker", "--scheduler-file", str(sf),
                                       "--nworkers", "1", "--nthreads", "1", "--no-dashboard"],
                                      env=dict(ENV, PYTHONPATH=str(alt)), **common))
        camp = write_campaign(tmp_path)
        out = tmp_path / "out"
        assert main(["run", str(camp), "--out", str(out), "--backend", "dask", "--scheduler", str(sf)]) == 2
        err = _one_error_line(capsys)
        assert "--scheduler: worker tcp://127.0.0.1:" in err and "runs other versions: source '" in err, err
        assert "Install the same version of airlaunch-mc" in err
        assert not out.exists()
    finally:
        for p in procs:
            os.killpg(p.pid, signal.SIGTERM)
        for p in procs:
            p.wait(timeout=20)


def _can_unshare():
    try:
        return subprocess.run(["unshare", "-m", "--propagation", "private", "true"], capture_output=True,
                              timeout=10).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        return False


@pytest.mark.skipif(not _can_unshare(), reason="needs unshare -m (a private mount namespace) for the worker")
@pytest.mark.slow
def test_a_worker_that_cannot_see_the_dataset_directory_is_refused_and_nothing_is_left(tmp_path, capsys):
    # the worker runs in its own mount namespace, where an empty tmpfs hides the client's directory:
    # the same path, another filesystem (as a node that does not mount the shared filesystem)
    shared = tmp_path / "shared"
    shared.mkdir()
    sf = tmp_path / "scheduler.json"
    common = dict(cwd=tmp_path, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                  start_new_session=True)
    procs = [subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port", "0",
                               "--no-dashboard", "--scheduler-file", str(sf)], **common)]
    try:
        t0 = time.time()
        while not sf.is_file() and time.time() - t0 < 60:
            time.sleep(0.05)
        worker = (f"mount -t tmpfs none {shared} && exec {sys.executable} -m dask worker --scheduler-file {sf} "
                  "--nworkers 1 --nthreads 1 --no-dashboard")
        procs.append(subprocess.Popen(["unshare", "-m", "--propagation", "private", "sh", "-c", worker], **common))
        camp = write_campaign(tmp_path)
        out = shared / "out"
        assert main(["run", str(camp), "--out", str(out), "--backend", "dask", "--scheduler", str(sf)]) == 2
        err = _one_error_line(capsys)
        assert "--out: the Dask worker tcp://127.0.0.1:" in err and f"cannot see {str(out)!r}" in err, err
        assert "FileNotFoundError" in err and "shared by this process and every worker" in err
        assert "object storage is not supported" in err
        assert not out.exists() and list(shared.iterdir()) == []  # what the refused run created is gone
    finally:
        for p in procs:
            os.killpg(p.pid, signal.SIGTERM)
        for p in procs:
            p.wait(timeout=20)


def test_workers_must_see_the_dataset_directory(tmp_path):
    from mc.engine.dask import check_probe, probe_name

    d = tmp_path / "shared"
    d.mkdir()
    assert "FileNotFoundError" in check_probe(str(d), "abc")
    (d / probe_name("abc")).write_text("abc")
    assert check_probe(str(d), "abc") == ""
    (d / probe_name("abd")).write_text("stale")
    assert "holds another token" in check_probe(str(d), "abd")


def test_tasks_cover_every_part_once_and_a_written_part_is_not_flown_again(tmp_path):
    import numpy as np

    from mc.inputs.campaign import RecordBuilder, load_campaign
    from mc.engine.dask import PartSpec, check_probe, fly_parts, probe_name

    for todo, threads in ((list(range(800)), 2), (list(range(40)), 2), ([0, 1, 2, 5, 6, 9], 1), ([], 4)):
        groups = group_parts(todo, threads)
        assert [k for g in groups for k in g] == todo  # every part once, in order
        assert all(b == a + 1 for g in groups for a, b in zip(g, g[1:]))  # consecutive parts only
        sizes = [len(g) for g in groups]
        if todo == list(range(len(todo))):
            assert sizes == sorted(sizes, reverse=True)  # no gap: tasks shrink towards the end
    assert len(group_parts(list(range(800)), 2)) < 100 and group_parts(list(range(800)), 2)[-1] == [799]
    # a part already on disk (an earlier attempt of the task wrote it, then its worker died) is read back
    camp = write_campaign(tmp_path, runs=16, chunk=8)
    ref = tmp_path / "ref"
    mc.run_campaign(camp, ref)
    c = load_campaign(camp)
    values, seeds = c.sample()
    X = np.column_stack([values[i["column"]] for i in c.inputs()])
    (ref / probe_name("t")).write_text("t")
    assert check_probe(str(ref), "t") == ""
    spec = PartSpec(str(ref), c.inputs(), RecordBuilder(c.scenario, c.inputs()), "t")
    before = parts(ref)
    (res,) = fly_parts(spec, [(1, 8, X[8:16], seeds[8:16], [])], 1)
    k, counts, n, n_failed, kernel_s = res[:5]
    assert (k, n, kernel_s) == (1, 8, 0.0) and parts(ref) == before
    assert sum(counts.values()) == 8 and n_failed == 8 - counts.get(0, 0)
    assert counts == {int(s): int((frame(ref)["status_code"][8:16] == s).sum()) for s in counts}
