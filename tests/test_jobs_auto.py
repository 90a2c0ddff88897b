"""``--jobs auto`` (the default): in this process while the estimated kernel work is below what
starting the workers costs, on every core above it; and only the kernels a campaign's law uses.

The choice is checked against the model written out independently here (T1 = n c, TJ = s + n c / J);
which kernels a process loaded is read from numba's own per-dispatcher cache statistics.
"""
import json
import subprocess
import sys

import numpy as np
import pytest

from conftest import CAMPAIGNS, ROOT, write_campaign
from fixtures.cli import mc_in_process
from fixtures.session import PROCESSES


@pytest.mark.flight_free
@pytest.mark.parametrize("n,c,s,j", [(500, 0.17e-3, 1.0, 2), (20000, 0.17e-3, 1.0, 2), (100000, 0.16e-3, 0.9, 2),
                                     (8000, 0.17e-3, 0.5, 4), (10 ** 6, 0.2e-3, 1.0, 1), (0, 0.2e-3, 1.0, 8)])
def test_choice_follows_the_model(n, c, s, j):
    from mc.engine.jobs import choose

    jobs, f = choose(n, c, s, j)
    t1, tj = n * c, s + n * c / j
    assert jobs == (j if j > 1 and tj < t1 else 1)
    assert f["in_process_s"] == pytest.approx(t1) and (j == 1 or f["on_workers_s"] == pytest.approx(tj))


def test_thesis_campaign_default_is_auto_and_in_process_at_500_runs(tmp_path):
    # 500 runs of ~0.2 ms are 0.1 s of kernel: far below a worker's start (an interpreter, numba, the cache)
    out = tmp_path / "o"
    r = mc_in_process("run", CAMPAIGNS / "thesis-monte-carlo.toml", "--out", out, "--runs", "500", "--quiet",
                      cwd=ROOT)
    assert r.returncode == 0, r.stderr
    t = json.loads((out / "manifest.json").read_text())["timing"]
    a = t["jobs_auto"]
    assert a["runs"] == 500 and a["cores"] >= 1 and a["per_run_s"] > 0 and a["worker_start_s"] > 0
    assert a["in_process_s"] == pytest.approx(500 * a["per_run_s"])
    assert t["jobs"] == a["jobs"] == 1 and t["workers_warmed"] == 0
    assert a["in_process_s"] < a["on_workers_s"]


@pytest.mark.xdist_group(PROCESSES)
def test_auto_goes_to_the_workers_when_the_work_outweighs_their_start(tmp_path, monkeypatch):
    import mc
    import mc.engine.jobs as jobs_mod

    monkeypatch.setattr(jobs_mod, "cores", lambda: 2)
    monkeypatch.setattr(jobs_mod, "logged_start", lambda j, c: 1e-6)  # workers that start for free
    monkeypatch.setattr(jobs_mod, "log_start", lambda j, s, c: None)
    camp = write_campaign(tmp_path, runs=24, chunk=8)
    res = mc.run_campaign(camp, tmp_path / "o")  # jobs defaults to "auto"
    assert res.timing["jobs"] == 2 and res.timing["workers_warmed"] >= 1  # a reused pool: one may warm both
    assert res.timing["jobs_auto"]["worker_start_from"] == "recorded worker starts on this host"
    ref = mc.run_campaign(camp, tmp_path / "ref", jobs=1)
    import pandas as pd

    a = pd.read_parquet(tmp_path / "o" / "runs").sort_values("run_id").reset_index(drop=True)
    b = pd.read_parquet(tmp_path / "ref" / "runs").sort_values("run_id").reset_index(drop=True)
    pd.testing.assert_frame_equal(a, b)
    assert ref.timing["jobs"] == 1 and "jobs_auto" not in ref.timing


@pytest.mark.flight_free
def test_worker_starts_are_recorded_per_host(tmp_path, monkeypatch):
    import mc.engine.jobs as jobs_mod

    monkeypatch.setattr(jobs_mod, "_store", lambda: tmp_path / "worker-start.json")
    assert jobs_mod.logged_start(2, 1e-3) is None
    for s in (1.0, 5.0, 2.0, 3.0, 0.5, 4.0):
        jobs_mod.log_start(2, s, 1e-3)
    # the last five kept (5, 2, 3, 0.5, 4): median ratio 3 s per 1 ms of kernel per run
    assert jobs_mod.logged_start(2, 1e-3) == pytest.approx(3.0) and jobs_mod.logged_start(4, 1e-3) is None
    # measured now on a machine twice as fast (a load gone): the start expected is halved too
    assert jobs_mod.logged_start(2, 0.5e-3) == pytest.approx(1.5)
    # a start recorded under a load that also slowed the kernel 5 times counts as the same ratio
    jobs_mod.log_start(2, 15.0, 5e-3)
    assert jobs_mod.logged_start(2, 1e-3) == pytest.approx(3.0)


_LOADED = """
import sys, json
sys.path.insert(0, {root!r})
import mc
from core import flight
mc.run_campaign({camp!r}, {out!r}, jobs=1)
def hits(d):
    return sum(d.stats.cache_hits.values()) + sum(d.stats.cache_misses.values())
print(json.dumps({{"kernel": hits(flight._batch)}}))
"""


def _loaded(tmp_path, camp):
    code = _LOADED.format(root=str(ROOT), camp=str(camp), out=str(tmp_path / "o"))
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_every_law_flies_the_one_kernel(tmp_path):
    # an IGM campaign and an E-guidance campaign both load (or compile) the one run loop's kernel
    igm = write_campaign(tmp_path, name="igm", runs=8, chunk=4)
    got = _loaded(tmp_path / "a", igm)
    assert got["kernel"] >= 1
    # an E-guidance campaign whose target is given in numbers (no IGM reference flight)
    sc = (CAMPAIGNS / "thesis-comparison-e-guidance.toml").read_text()
    sc = sc.replace('time_of_flight_s = "from IGM"', "time_of_flight_s = 210.327") \
           .replace('insertion_range_angle_deg = "from IGM"', "insertion_range_angle_deg = 2.090")
    assert "from IGM" not in sc.split("[guidance.e_guidance]")[1].split("[")[0]
    (tmp_path / "eg.toml").write_text(sc)
    egc = tmp_path / "egc.toml"
    egc.write_text(f'schema_version = 1\nscenario = "{tmp_path / "eg.toml"}"\nruns = 8\nseed = 1\nsampling = "random"\n'
                   'chunk_size = 4\n\n[[dispersion]]\npath = "vehicle.liftoff_mass_kg"\n'
                   'distribution = { dist = "normal", sigma = 10.0 }\n')
    (tmp_path / "b").mkdir()
    got = _loaded(tmp_path / "b", egc)
    assert got["kernel"] >= 1


def test_e_guidance_workers_do_not_fly_the_igm_reference(monkeypatch):
    # the record builder shipped to workers carries the resolved target: "from IGM" is flown once, here
    import pickle

    import mc.inputs.scenario as scn
    from mc.inputs.campaign import RecordBuilder
    from mc.inputs.scenario import load_scenario

    sc = load_scenario(CAMPAIGNS / "thesis-comparison-e-guidance.toml")
    inputs = [{"column": "vehicle.liftoff_mass_kg", "path": "vehicle.liftoff_mass_kg", "target": "truth"}]
    b = pickle.loads(pickle.dumps(RecordBuilder(sc, inputs)))
    want = sc.records(1)

    def no_flight(_):
        raise AssertionError("the IGM reference was flown again")

    monkeypatch.setattr(scn, "igm_reference", no_flight)
    got = b(np.array([[6500.0]]), np.zeros(1, dtype=np.int64))
    assert got["eg_tf"][0] == want["eg_tf"][0] and got["eg_gamma"][0] == want["eg_gamma"][0]
