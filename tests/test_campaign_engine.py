"""Campaign engine end to end: datasets, bit-identity across jobs, rerun, failures, resume after SIGKILL.

The tests that start worker processes (``jobs=2``) or kill a real ``python -m mc`` are in the xdist group
``processes``; the other commands run in this process (``fixtures.cli``).
"""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import mc
from mc import dataset as ds
from mc.cli import main
from mc.errors import InputError

from conftest import write_campaign
from fixtures.cli import mc_in_process
from fixtures.session import PROCESSES

ROOT = Path(__file__).resolve().parents[1]
NOMINAL = ROOT / "campaigns" / "thesis-mc-nominal.toml"


def part_bytes(d):
    return {f.name: f.read_bytes() for f in sorted((Path(d) / "runs").glob("part-*.parquet"))}


def test_dataset_layout_schema_and_manifest(tmp_path):
    camp = write_campaign(tmp_path)
    res = mc.run_campaign(camp, tmp_path / "out")
    assert res.complete and res.n_runs == 24
    d = tmp_path / "out"
    assert sorted(part_bytes(d)) == ["part-00000.parquet", "part-00001.parquet", "part-00002.parquet"]
    df = pd.read_parquet(d / "runs")
    assert list(df["run_id"]) == list(range(24))
    cols = list(df.columns)
    assert cols[:4] == ["run_id", "status", "reason", "status_code"]
    assert cols[4:9] == ["vehicle.liftoff_mass_kg", "vehicle.stage[1].mass_flow_kg_s",
                         "vehicle.stage[2].mass_flow_kg_s", "release.velocity_m_s.x", "seed"]
    from core.params import OUTPUTS, STATUS
    assert cols[9:] == [n for n, _, _ in OUTPUTS if n != "status"]
    assert df["status_code"].dtype == np.int32 and df["seed"].dtype == np.int64
    assert set(df["status"]) <= set(STATUS.values())
    # one shared draw on both stages
    assert np.array_equal(df["vehicle.stage[1].mass_flow_kg_s"], df["vehicle.stage[2].mass_flow_kg_s"])
    assert df["vehicle.stage[1].mass_flow_kg_s"].between(28, 32).all()
    # schema declared in code, with units
    import pyarrow.parquet as pq
    sch = pq.read_schema(d / "runs" / "part-00000.parquet")
    assert sch.field("vehicle.stage[1].mass_flow_kg_s").metadata[b"unit"] == b"kg/s"
    assert sch.field("eps_vk").metadata[b"unit"] == b"m/s"
    man = json.loads((d / "manifest.json").read_text())
    for k in ("dataset_version", "campaign_name", "campaign_file", "campaign_text", "campaign_sha256",
              "scenario_file", "scenario_text", "seed", "sampling", "n_runs", "chunk_size", "guidance_law",
              "inputs", "outputs", "requirements", "nominal", "versions", "started", "finished",
              "status_counts", "complete"):
        assert k in man, k
    assert man["dataset_version"] == 1 and man["complete"] and man["finished"]
    assert man["campaign_text"] == camp.read_text() and man["scenario_text"] == NOMINAL.read_text()
    assert sum(man["status_counts"].values()) == 24
    assert man["status_counts"] == df["status"].value_counts().reindex(
        list(man["status_counts"]), fill_value=0).to_dict()
    assert [i["column"] for i in man["inputs"]] == cols[4:8]
    assert man["inputs"][1] == {"column": "vehicle.stage[1].mass_flow_kg_s",
                                "path": "vehicle.stage[1].mass_flow_kg_s", "applies_to": "truth",
                                "target": "truth", "dispersion": "mdot",
                                "distribution": {"dist": "uniform", "half_width": 2.0}, "unit": "kg/s"}
    assert man["requirements"] == [{"name": "vk", "output": "eps_vk", "abs": True, "min": None, "max": 5.0,
                                    "coverage": 0.9973, "confidence": 0.95}]
    assert man["nominal"]["status"] == "ok" and abs(man["nominal"]["eps_vk"]) < 0.01
    assert set(man["versions"]) >= {"python", "numpy", "scipy", "numba", "pandas", "pyarrow", "project"}
    # the stored sample table equals the inputs in the runs table
    s = pd.read_parquet(d / "samples.parquet")
    assert s.equals(df[["run_id"] + cols[4:9]])
    assert mc.load_dataset(d).equals(df)


@pytest.mark.flight_free
def test_inputs_independent_of_runs_chunking_and_other_dispersions(tmp_path):
    a = write_campaign(tmp_path, "a", runs=24, chunk=8)
    b = write_campaign(tmp_path, "b", runs=40, chunk=5, extra="""
[[dispersion]]
name = "x0"
path = "release.x_m"
distribution = { dist = "uniform", half_width = 200.0 }
""")
    from mc.inputs.campaign import load_campaign
    va, sa = load_campaign(a).sample()
    vb, sb = load_campaign(b).sample()
    for c in va:
        assert np.array_equal(va[c], vb[c][:24])
    assert np.array_equal(sa, sb[:24])
    vc, _ = load_campaign(a, seed=4).sample()
    assert not np.array_equal(vc["vehicle.liftoff_mass_kg"], va["vehicle.liftoff_mass_kg"])


@pytest.mark.xdist_group(PROCESSES)
def test_bit_identical_with_one_and_two_jobs(tmp_path):
    camp = write_campaign(tmp_path, runs=40, chunk=5)
    mc.run_campaign(camp, tmp_path / "j1", jobs=1)
    r2 = mc.run_campaign(camp, tmp_path / "j2", jobs=2)
    assert r2.timing["workers_warmed"] == 2
    b1, b2 = part_bytes(tmp_path / "j1"), part_bytes(tmp_path / "j2")
    assert len(b1) == 8 and b1 == b2
    assert (tmp_path / "j1" / "samples.parquet").read_bytes() == (tmp_path / "j2" / "samples.parquet").read_bytes()


def test_rerun_reproduces_stored_rows(tmp_path, capsys):
    camp = write_campaign(tmp_path, runs=16, chunk=8, extra="""
[[dispersion]]
name = "prop2"
path = "vehicle.stage[2].propellant_kg"
distribution = { dist = "uniform", low = 600.0, high = 1550.0 }
""")
    d = tmp_path / "out"
    mc.run_campaign(camp, d)
    df = mc.load_dataset(d)
    assert (df["status"] != "ok").any()  # a failed row is re-run too
    for rid in [0, 9, int(df.index[df["status"] != "ok"][0])]:
        assert main(["rerun", str(d), "--run", str(rid), "--json"]) == 0
        got = json.loads(capsys.readouterr().out)
        row = df.iloc[rid]
        assert got["run_id"] == rid and got["reproduced"] is True
        assert got["status"] == row["status"] and got["reason"] == row["reason"]
        for name in ("time_of_flight", "eps_vk", "eps_rl", "perigee_alt", "final_mass", "max_q"):
            v = row[name]
            assert (got[name] is None and not np.isfinite(v)) or got[name] == v
    traj = tmp_path / "t.parquet"
    assert main(["rerun", str(d), "--run", "3", "--trajectory", str(traj)]) == 0
    t = pd.read_parquet(traj)
    # the full history: every integrator step up to the run's end
    step = mc.inputs.campaign.scenario_from_manifest(ds.read_manifest(d)).data["simulation"]["step_s"]
    assert (t["run_id"] == 3).all() and len(t) >= df.loc[3, "t_event"] / step
    assert "reproduces the stored row exactly" in capsys.readouterr().out
    assert main(["rerun", str(d), "--run", "16"]) == 2
    assert "--run: run id 16 is not in [0, 16)" in capsys.readouterr().err


def test_failed_runs_are_rows_with_status_and_reason(tmp_path):
    # a true stage-2 propellant load far below nominal drains before the guidance's cut-off
    camp = write_campaign(tmp_path, runs=24, chunk=8, extra="""
[[dispersion]]
name = "prop2"
path = "vehicle.stage[2].propellant_kg"
distribution = { dist = "uniform", low = 300.0, high = 1550.0 }
""")
    res = mc.run_campaign(camp, tmp_path / "out")
    df = mc.load_dataset(tmp_path / "out")
    bad = df[df["status"] != "ok"]
    assert len(df) == 24 and res.complete
    assert res.status_counts["propellant_depleted"] > 0
    assert (bad["reason"].str.len() > 0).all() and (df.loc[df["status"] == "ok", "reason"] == "").all()
    dep = df[df["status"] == "propellant_depleted"]
    assert dep["reason"].str.contains("ran out of propellant").all()
    assert (dep["vehicle.stage[2].propellant_kg"] < 1550).all()
    assert f"{res.status_counts['propellant_depleted']} propellant_depleted" in res.summary()


def test_python_exception_becomes_exception_rows(tmp_path, monkeypatch):
    import mc.engine.worker as wk

    real = wk._kernel

    def flaky(recs):
        if np.any(recs["m0"] > 6505.0):
            raise ValueError("injected fault for a heavy vehicle")
        return real(recs)

    monkeypatch.setattr(wk, "_kernel", flaky)
    camp = write_campaign(tmp_path, runs=24, chunk=8)
    res = mc.run_campaign(camp, tmp_path / "out")
    df = mc.load_dataset(tmp_path / "out")
    heavy = df["vehicle.liftoff_mass_kg"] > 6505.0
    assert heavy.any() and (~heavy).any()
    assert (df.loc[heavy, "status"] == "exception").all()
    assert df.loc[heavy, "reason"].str.contains("ValueError: injected fault").all()
    assert df.loc[heavy, "reason"].str.contains("Traceback").all()
    assert df.loc[heavy, "eps_vk"].isna().all()
    assert (df.loc[~heavy, "status"] != "exception").all()  # the others in the same chunk flew
    assert res.status_counts["exception"] == int(heavy.sum()) and res.complete


def test_refuses_directory_of_another_campaign(tmp_path):
    camp = write_campaign(tmp_path)
    d = tmp_path / "out"
    mc.run_campaign(camp, d)
    before = part_bytes(d)
    with pytest.raises(InputError, match="another campaign: seed 3"):
        mc.run_campaign(camp, d, seed=4)
    other = write_campaign(tmp_path, "other")
    with pytest.raises(InputError, match="another campaign"):
        mc.run_campaign(other, d)
    with pytest.raises(InputError, match="already holds a complete dataset"):
        mc.run_campaign(camp, d)
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match="holds no campaign dataset"):
        mc.run_campaign(camp, tmp_path / "junk")
    assert part_bytes(d) == before
    # resume of a complete dataset runs nothing and changes nothing
    r = mc.run_campaign(camp, d, resume=True)
    assert r.chunks_run == 0 and r.complete and part_bytes(d) == before


@pytest.mark.xdist_group(PROCESSES)
@pytest.mark.slow
def test_resume_after_sigkill_equals_uninterrupted(tmp_path):
    # a slow inline scenario (10 ms steps) so the process can be killed mid-campaign
    import re
    text, n = re.subn(r"(?m)^step_s = [0-9.]+", "step_s = 0.01", NOMINAL.read_text())
    assert n == 1
    (tmp_path / "slow.toml").write_text(text)
    camp = write_campaign(tmp_path, runs=120, chunk=6, scenario="slow.toml")
    ref = tmp_path / "ref"
    mc.run_campaign(camp, ref)
    d = tmp_path / "killed"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    p = subprocess.Popen([sys.executable, "-m", "mc", "run", str(camp), "--out", str(d), "--quiet"],
                         cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    t0 = time.time()
    while len(list((d / "runs").glob("part-*.parquet"))) < 3 and time.time() - t0 < 60:
        time.sleep(0.005)
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert p.returncode == -signal.SIGKILL
    n_parts = len(part_bytes(d))
    assert 3 <= n_parts < 20, n_parts
    man = json.loads((d / "manifest.json").read_text())
    assert man["complete"] is False and man["finished"] is None
    # what was completed is intact and equal to the reference
    kept = part_bytes(d)
    assert all(kept[k] == part_bytes(ref)[k] for k in kept)
    with pytest.raises(InputError, match="--resume"):
        mc.run_campaign(camp, d)
    res = mc.run_campaign(camp, d, resume=True, jobs=2)
    assert res.complete and res.chunks_reused == n_parts and res.chunks_run == 20 - n_parts
    assert part_bytes(d) == part_bytes(ref)
    assert not [f for f in d.rglob("*") if ".tmp-" in f.name]
    df = mc.load_dataset(d)
    assert list(df["run_id"]) == list(range(120))
    man = json.loads((d / "manifest.json").read_text())
    assert man["complete"] and len(man["resumed"]) == 1
    assert man["status_counts"] == json.loads((ref / "manifest.json").read_text())["status_counts"]


def test_trajectories_selected_and_decimated(tmp_path):
    camp = write_campaign(tmp_path, runs=8, chunk=4, extra="""
[output]
trajectories = "selected"
runs = [1, 6]
""")
    mc.run_campaign(camp, tmp_path / "sel")
    t = ds.load_trajectories(tmp_path / "sel")
    assert sorted(t["run_id"].unique()) == [1, 6]
    full = t[t["run_id"] == 1]
    camp2 = write_campaign(tmp_path, "dec", runs=4, chunk=4, extra="""
[output]
trajectories = "decimated"
every = 20
""")
    mc.run_campaign(camp2, tmp_path / "dec")
    t2 = ds.load_trajectories(tmp_path / "dec")
    assert sorted(t2["run_id"].unique()) == [0, 1, 2, 3]
    assert len(t2[t2["run_id"] == 1]) < len(full) / 5
    # partitioned by run id: pyarrow reads one run by filter
    one = pd.read_parquet(tmp_path / "dec" / "trajectories", filters=[("run_id", "=", 2)])
    assert len(one) == len(t2[t2["run_id"] == 2])


def test_correlated_lhs_knowledge_example_campaign(tmp_path):
    res = mc.run_campaign(ROOT / "campaigns" / "example-correlated.toml", tmp_path / "ex", runs=64)
    df = mc.load_dataset(tmp_path / "ex")
    man = ds.read_manifest(tmp_path / "ex")
    assert man["sampling"] == "lhs" and res.n_runs == 64
    kn = [c for c in df.columns if c.startswith("knowledge.")]
    assert kn, "the example disperses the guidance's knowledge"
    from scipy import stats
    rho = stats.spearmanr(df["vehicle.stage[1].isp_s"], df["vehicle.stage[1].mass_flow_kg_s"])[0]
    assert rho > 0.4


@pytest.mark.xdist_group(PROCESSES)
def test_task_split_never_changes_the_dataset(tmp_path):
    # parts flown as several tasks (any size, one or two jobs) are byte-identical to one task per part
    from mc.inputs.campaign import load_campaign
    from mc.engine.planning import plan_tasks
    camp = write_campaign(tmp_path, runs=40, chunk=10)
    c = load_campaign(camp)
    tasks = plan_tasks(c, range(c.n_chunks), 2, task_runs=3)
    assert all(lo // 10 == k and (hi - 1) // 10 == k for k, lo, hi in tasks)  # a task never spans two parts
    assert sorted(r for _, lo, hi in tasks for r in range(lo, hi)) == list(range(40))
    mc.run_campaign(camp, tmp_path / "whole", jobs=1, task_runs=10)
    mc.run_campaign(camp, tmp_path / "split1", jobs=1, task_runs=3)
    r2 = mc.run_campaign(camp, tmp_path / "split2", jobs=2, task_runs=4)
    assert r2.timing["tasks"] == 12 and sum(w["tasks"] for w in r2.timing["workers"].values()) == 12
    ref = part_bytes(tmp_path / "whole")
    assert part_bytes(tmp_path / "split1") == ref and part_bytes(tmp_path / "split2") == ref


@pytest.mark.xdist_group(PROCESSES)
def test_resume_of_a_complete_dataset_starts_no_workers_and_keeps_stderr_clean(tmp_path):
    # nothing to run: no worker pool, no task started then cancelled (joblib's "tasks ... have been
    # cancelled" UserWarning), the same summary; a refused directory prints its one error line only
    camp = write_campaign(tmp_path, runs=16, chunk=8)
    d = tmp_path / "out"
    mc.run_campaign(camp, d, jobs=2)
    before = part_bytes(d)
    # in this process: its stderr holds every Python warning shown (a fresh interpreter's filters)
    cmd = ["run", str(camp), "--out", str(d), "--jobs", "2"]  # its summary line read
    p = mc_in_process(*cmd, "--resume", cwd=tmp_path)
    assert p.returncode == 0 and p.stderr == "", p.stderr
    assert "resumed: 2 chunks kept, 0 run" in p.stdout
    assert part_bytes(d) == before
    p = mc_in_process(*cmd, cwd=tmp_path)
    assert p.returncode == 2 and p.stderr.strip().splitlines() == [p.stderr.strip()], p.stderr
    assert "already holds a complete dataset" in p.stderr and "Warning" not in p.stderr
    r = mc.run_campaign(camp, d, resume=True, jobs=2)
    assert r.chunks_run == 0 and r.complete and r.timing["workers_warmed"] == 0


def test_resume_refuses_a_dataset_with_other_outputs(tmp_path):
    """A dataset written by a version of the code with other per-run outputs is not resumed into."""
    import json

    camp = write_campaign(tmp_path, runs=16, chunk=8)
    d = tmp_path / "out"
    mc.run_campaign(camp, d, jobs=1)
    (d / "runs" / "part-00001.parquet").unlink()  # an unfinished dataset
    man = json.loads((d / "manifest.json").read_text())
    man["complete"] = False
    man["outputs"] = [o for o in man["outputs"] if o["name"] != "thrust_dv"]  # as an older version wrote it
    (d / "manifest.json").write_text(json.dumps(man))
    before = part_bytes(d)
    p = mc_in_process("run", camp, "--out", d, "--resume", "--quiet", cwd=tmp_path)
    assert p.returncode == 2, p.stderr
    assert "another version of the code" in p.stderr and "thrust_dv" in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1
    assert part_bytes(d) == before
