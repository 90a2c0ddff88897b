"""mc reach: the free optimum at every point of a grid campaign, as a dataset (status, margins, resume)."""
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

import mc
from mc import dataset as ds
from mc.cli import main
from mc.studies.reach import _output_row

from fixtures.session import PROCESSES

ROOT = Path(__file__).resolve().parents[1]
COMPARISON = ROOT / "campaigns" / "thesis-comparison.toml"

GRID = f"""schema_version = 1
name = "reach"
scenario = "{COMPARISON}"
seed = 1
sampling = "grid"

[[dispersion]]
name = "x0"
path = "release.x_m"
levels = [0.0, 100.0]    # the Table 4.1 case and the same release 100 m downrange
"""


def _rec():
    from mc.inputs.scenario import load_scenario

    return load_scenario(COMPARISON).records(1)[0]


def fake(converged=True, last_burn=40.0, status="Solve_Succeeded"):
    return SimpleNamespace(converged=converged, status=status, iterations=9, last_burn=last_burn,
                           final_mass=500.0, time_of_flight=210.0, propellant_used=6000.0, total_impulse=2.4e7,
                           residuals={"eps_rl": 0.1})


def test_status_and_margins_of_an_optimal_solution():
    rec = _rec()
    loaded, mdot = rec["st_prop"][1], rec["st_mdot"][1]  # 1550 kg at 30 kg/s: 51.67 s of burn
    out, reason = _output_row(rec, fake(last_burn=40.0))
    assert out["status"][0] == 0 and reason == ""
    assert out["propellant_margin"][0] == pytest.approx(loaded - 40.0 * mdot)
    m = loaded - 40.0 * mdot
    vex = rec["g0"] * rec["st_isp"][1]
    assert out["dv_margin"][0] == pytest.approx(vex * math.log(500.0 / (500.0 - m)))
    # a solution that needs more than loaded: out of reach, with the shortfall
    out, reason = _output_row(rec, fake(last_burn=loaded / mdot + 1.0))
    assert out["status"][0] == 2 and "needs 30.0 kg more than the 1550 kg loaded" in reason
    # a failed solve says nothing about reach, even with the last burn at its propellant bound
    for lb in (30.0, loaded / mdot):
        out, reason = _output_row(rec, fake(False, lb, "Infeasible_Problem_Detected"))
        assert out["status"][0] == 1 and "did not converge (Ipopt: Infeasible_Problem_Detected" in reason


@pytest.mark.xdist_group(PROCESSES)
@pytest.mark.slow
def test_reach_dataset_against_the_guidance_and_resume(tmp_path, capsys):
    f = tmp_path / "reach.toml"
    f.write_text(GRID)
    d = tmp_path / "opt"
    assert main(["reach", str(f), "--out", str(d), "--jobs", "2"]) == 0
    assert "the optimum at 2 grid points, 2 within reach" in capsys.readouterr().out
    opt = mc.load_dataset(d)
    assert list(opt["status"]) == ["ok", "ok"] and list(opt["release.x_m"]) == [0.0, 100.0]
    man = ds.read_manifest(d)
    assert man["kind"] == "optimal-reach" and man["complete"] and man["grid"]["shape"] == [2]
    # the same grid flown by the guidance: the optimum never uses more propellant (thesis Table 4.5)
    igm = mc.load_dataset(mc.run_campaign(f, tmp_path / "igm").out)
    assert (igm["status"] == "ok").all()
    assert (opt["propellant_used"] <= igm["propellant_used"] + 0.05).all()
    # margin: what the last stage holds minus what the optimum burned in it (stage 1 burns its 4800 kg)
    rec = _rec()
    assert np.allclose(opt["propellant_margin"], rec["st_prop"][1] - (opt["propellant_used"] - 4800.0), atol=1e-6)
    assert (np.abs(opt[["eps_rl", "eps_vk", "eps_vl"]]) < 1e-3).all().all()
    info = pd.read_parquet(d / "optimal.parquet")
    assert list(info["run_id"]) == [0, 1] and info["converged"].all()
    # resume: a point lost is solved again, the other kept; the dataset is the same
    before = (d / "runs" / "part-00001.parquet").read_bytes()
    (d / "runs" / "part-00001.parquet").unlink()
    man["complete"] = False  # as a study interrupted before its last point
    ds.write_manifest(d, man)
    assert main(["reach", str(f), "--out", str(d), "--quiet"]) == 2
    assert "pass --resume to finish it" in capsys.readouterr().err
    assert main(["reach", str(f), "--out", str(d), "--resume", "--quiet"]) == 0
    assert (d / "runs" / "part-00001.parquet").read_bytes() == before
    # the Envelope section maps it (one axis: a line plot)
    from mc.report import write_report
    page = write_report(d, tmp_path / "rep").read_text()
    assert 'id="envelope"' in page and (tmp_path / "rep" / "figures" / "envelope.png").is_file()


def test_reach_refuses_a_campaign_that_is_no_grid_and_a_foreign_directory(tmp_path, capsys):
    from conftest import write_campaign

    c = write_campaign(tmp_path, runs=4, chunk=4)
    assert main(["reach", str(c), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"error: {c}: sampling: mc reach needs a grid campaign")
    assert not (tmp_path / "o").exists()
    f = tmp_path / "reach.toml"
    f.write_text(GRID)
    mc.run_campaign(c, tmp_path / "camp")
    assert main(["reach", str(f), "--out", str(tmp_path / "camp")]) == 2
    assert "holds another dataset" in capsys.readouterr().err
