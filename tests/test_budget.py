"""mc budget: the campaign all together and each group alone, as one resumable family; the budget table."""
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mc.cli import main

from fixtures.session import PROCESSES

ROOT = Path(__file__).resolve().parents[1]

#: one worker: the module's budget family is flown once, and one test starts a Dask cluster
pytestmark = pytest.mark.xdist_group(PROCESSES)
NOMINAL = ROOT / "campaigns" / "thesis-mc-nominal.toml"

CAMPAIGN = f"""schema_version = 1
name = "budget-test"
scenario = "{NOMINAL}"
runs = 12
seed = 11
sampling = "{{sampling}}"
chunk_size = 5

[overrides]
"guidance.law" = "igm-flight"
"guidance.update_period_s" = 2.0
"guidance.hold_time_to_go_s" = 1.0
"guidance.cutoff" = "predicted"

[[dispersion]]
name = "m0"
path = "vehicle.liftoff_mass_kg"
distribution = {{{{ dist = "normal", sigma = 10.0 }}}}
group = "mass"

[[dispersion]]
name = "isp"
paths = ["vehicle.stage[1].isp_s", "vehicle.stage[2].isp_s"]
distribution = {{{{ dist = "normal", mean = 405.0, sigma = 5.0 }}}}
group = "propulsion"

[[dispersion]]
name = "mdot"
paths = ["vehicle.stage[1].mass_flow_kg_s", "vehicle.stage[2].mass_flow_kg_s"]
distribution = {{{{ dist = "uniform", half_width = 1.0 }}}}
group = "propulsion"

[[dispersion]]
name = "vx0"
path = "release.velocity_m_s.x"
distribution = {{{{ dist = "uniform", nominal = 300.0, half_width = 30.0 }}}}

[budget]
groups = ["propulsion", "mass", "vx0"]
outputs = ["eps_vk", "eps_rl", "perigee_alt", "final_mass"]
"""


def _write(d, sampling="random", seed=None):
    p = Path(d) / "b.toml"
    text = CAMPAIGN.format(sampling=sampling)
    if seed is not None:
        text = text.replace("seed = 11", f"seed = {seed}")
    p.write_text(text)
    return p


@pytest.fixture(scope="module")
def family(tmp_path_factory):
    d = tmp_path_factory.mktemp("budget")
    camp = _write(d, sampling="sobol")
    out = d / "fam"
    assert main(["budget", str(camp), "--out", str(out), "--quiet"]) == 0
    return camp, out


def _runs(d):
    return pd.read_parquet(Path(d) / "runs").sort_values("run_id").reset_index(drop=True)


def test_members_fly_their_group_with_the_others_at_nominal(family):
    from mc.inputs.scenario import load_scenario

    camp, out = family
    fam = json.loads((out / "budget" / "family.json").read_text())
    assert [m["name"] for m in fam["members"]] == ["all", "propulsion", "mass", "vx0"]
    allr = _runs(out)
    nominal = load_scenario(NOMINAL).parameters()
    for m in fam["members"][1:]:
        man = json.loads((out / m["dir"] / "manifest.json").read_text())
        assert man["budget_group"] == m["name"] and man["seed"] == 11 and man["complete"]
        r = _runs(out / m["dir"])
        assert np.array_equal(r["run_id"], allr["run_id"]) and np.array_equal(r["seed"], allr["seed"])
        for inp in man["inputs"]:
            col = inp["column"]
            if inp["dispersion"] in m["dispersions"]:
                # the all-together draws (Sobol': the same sample table, the other columns replaced)
                assert np.array_equal(r[col].to_numpy(), allr[col].to_numpy()), col
            else:
                assert (r[col] == nominal[inp["path"]]).all(), col
    # the groups' dispersions partition the campaign's
    assert sorted(d for m in fam["members"][1:] for d in m["dispersions"]) == ["isp", "m0", "mdot", "vx0"]


def test_table_against_an_independent_computation(family):
    _, out = family
    fam = json.loads((out / "budget" / "family.json").read_text())
    t = pd.read_csv(out / "budget" / "table.csv")
    nominal = json.loads((out / "manifest.json").read_text())["nominal"]
    for o in ["eps_vk", "eps_rl", "perigee_alt", "final_mass"]:
        p3, s3 = {}, {}
        for m in fam["members"]:
            r = _runs(out / m["dir"])
            x = r.loc[r["status"] == "ok", o].to_numpy()
            dev = np.sort(np.abs(x - nominal[o]))
            # the 99.865th percentile by linear interpolation between order statistics (numpy's default)
            pos = 0.99865 * (len(dev) - 1)
            lo = int(math.floor(pos))
            p3[m["name"]] = dev[lo] + (pos - lo) * (dev[min(lo + 1, len(dev) - 1)] - dev[lo])
            s3[m["name"]] = 3.0 * math.sqrt(np.sum((x - x.mean()) ** 2) / (len(x) - 1))
        rows = t[t["output"] == o].set_index("name")
        for n in ["propulsion", "mass", "vx0"]:
            assert rows.loc[n, "p99865_abs_dev"] == pytest.approx(p3[n], rel=1e-12)
            assert rows.loc[n, "three_sigma"] == pytest.approx(s3[n], rel=1e-12)
        assert rows.loc["all together", "three_sigma"] == pytest.approx(s3["all"], rel=1e-12)
        rss = math.sqrt(sum(s3[n] ** 2 for n in ["propulsion", "mass", "vx0"]))
        assert rows.loc["RSS of groups", "three_sigma"] == pytest.approx(rss, rel=1e-12)
        assert rows.loc["all together", "ratio_to_rss"] == pytest.approx(s3["all"] / rss, rel=1e-12)
        assert list(rows.index) == ["propulsion", "mass", "vx0", "RSS of groups", "all together"]
    # propulsion dominates the velocity error; the others are smaller
    v = t[t["output"] == "eps_vk"].set_index("name")["three_sigma"]
    assert v["propulsion"] > v["mass"]


def test_member_runs_rerun_and_resume_bit_identically(family, tmp_path, capsys):
    camp, out = family
    assert main(["rerun", str(out / "budget" / "mass"), "--run", "3", "--json"]) == 0
    assert '"reproduced": true' in capsys.readouterr().out
    # a second family, interrupted by hand (a part and a whole member removed), resumed
    out2 = tmp_path / "fam2"
    assert main(["budget", str(camp), "--out", str(out2), "--quiet"]) == 0
    table = (out2 / "budget" / "table.parquet").read_bytes()
    (out2 / "budget" / "propulsion" / "runs" / "part-00001.parquet").unlink()
    import shutil

    shutil.rmtree(out2 / "budget" / "vx0")
    (out2 / "budget" / "table.csv").unlink()
    (out2 / "budget" / "table.parquet").unlink()
    assert main(["budget", str(camp), "--out", str(out2), "--quiet"]) == 2  # not without --resume
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "interrupted error budget" in err[0] and "--resume" in err[0], err
    assert main(["budget", str(camp), "--out", str(out2), "--quiet", "--resume"]) == 0
    for m in ("propulsion", "vx0"):
        assert _runs(out2 / "budget" / m).equals(_runs(out / "budget" / m))
    assert pd.read_parquet(out2 / "budget" / "table.parquet").equals(pd.read_parquet(out / "budget" / "table.parquet"))
    assert len(table) > 0


def test_refuses_the_family_of_another_campaign(family, tmp_path, capsys):
    _, out = family
    other = _write(tmp_path, sampling="sobol", seed=12)
    before = sorted(p.name for p in (out / "budget").iterdir())
    assert main(["budget", str(other), "--out", str(out), "--resume"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "holds the error budget of another campaign" in err[0]
    assert sorted(p.name for p in (out / "budget").iterdir()) == before
    # a member's directory is refused by mc run of the plain campaign (another member of the family)
    camp, _ = family
    assert main(["run", str(camp), "--out", str(out / "budget" / "mass"), "--resume"]) == 2
    assert "error-budget group 'mass'" in capsys.readouterr().err


def test_report_shows_the_budget(family, tmp_path):
    _, out = family
    rep = tmp_path / "rep"
    assert main(["report", str(out), "--out", str(rep)]) == 0
    page = (rep / "report.html").read_text()
    assert 'id="budget"' in page and "Error budget" in page and "RSS of groups" in page
    assert (rep / "figures" / "budget.png").is_file() and (rep / "tables" / "budget.csv").is_file()


def test_budget_on_a_dask_local_cluster_is_bit_identical(family, tmp_path):
    pytest.importorskip("distributed")
    from mc.studies.budget import run_budget

    camp, out = family
    res = run_budget(camp, tmp_path / "dask", backend="dask", jobs=1)
    assert res.complete
    for m in ("", "budget/propulsion", "budget/mass", "budget/vx0"):
        assert _runs(tmp_path / "dask" / m).equals(_runs(out / m))
    assert res.table.equals(pd.read_parquet(out / "budget" / "table.parquet"))


INS_CAMPAIGN = f"""schema_version = 1
name = "budget-ins"
scenario = "{NOMINAL}"
runs = 6
seed = 3
sampling = "random"
chunk_size = 6

[overrides]
"guidance.law" = "igm-flight"
"guidance.update_period_s" = 2.0
"guidance.hold_time_to_go_s" = 1.0
"guidance.cutoff" = "predicted"
"navigation.model" = "ins"
"navigation.grade" = "navigation"
"navigation.alignment_heading_mrad" = 2.0
"navigation.handover_velocity_m_s" = 0.075
"navigation.group" = {{ alignment_heading_mrad = "heading", gyro_bias_deg_h = "gyro", default = "ins-rest" }}

[[dispersion]]
name = "isp"
paths = ["vehicle.stage[1].isp_s", "vehicle.stage[2].isp_s"]
distribution = {{ dist = "normal", mean = 400.0, sigma = 2.0 }}
group = "propulsion"
"""


def test_the_ins_sources_split_among_groups(tmp_path, capsys):
    p = tmp_path / "ins.toml"
    p.write_text(INS_CAMPAIGN)
    out = tmp_path / "fam"
    assert main(["budget", str(p), "--out", str(out), "--quiet"]) == 0
    fam = json.loads((out / "budget" / "family.json").read_text())
    assert [m["name"] for m in fam["members"]] == ["all", "propulsion", "heading", "gyro", "ins-rest"]
    nav_err = ["nav_err_rk", "nav_err_rl", "nav_err_rm", "nav_err_vk", "nav_err_vl", "nav_err_vm"]
    allr = _runs(out)
    # the INS drew nothing for the propulsion group: the navigated state is the truth
    r = _runs(out / "budget" / "propulsion")
    assert (r[nav_err] == 0.0).all().all() and (allr[nav_err] != 0.0).any().any()
    man = json.loads((out / "budget" / "gyro" / "manifest.json").read_text())
    assert man["overrides"]["navigation.draw"] == ["gyro_bias_deg_h"] and man["budget_ins_draws"] == ["gyro_bias_deg_h"]
    rest = json.loads((out / "budget" / "ins-rest" / "manifest.json").read_text())["budget_ins_draws"]
    assert "alignment_heading_mrad" not in rest and "gyro_bias_deg_h" not in rest and "accel_bias_micro_g" in rest
    # heading alone: a rotation about the vertical tilts the burn out of the plane, ~ psi x dV (docs)
    h = _runs(out / "budget" / "heading")
    assert (h["nav_err_vm"].abs() > 1.0).any() and (h["eps_rl"].abs() < 1e4).all()
    assert main(["rerun", str(out / "budget" / "gyro"), "--run", "2", "--json"]) == 0
    assert '"reproduced": true' in capsys.readouterr().out
    t = pd.read_csv(out / "budget" / "table.csv")
    v = t[t["output"] == "eps_vm"].set_index("name")["three_sigma"]
    assert v["heading"] > v["propulsion"]


def test_the_budget_tables_headers_give_the_unit_of_their_cells():
    """The report's generic tables (the budget's) print 27,789 m as 27.79 under [km], not under [m]."""
    from mc.report import tables as T

    df = pd.DataFrame({"perigee_alt [m]": [27789.0, 34.4], "eps_rl [m]": [1770.0, 1.2]}, index=["gyro", "mass"])
    page = T.render(T.generic(df))
    assert "perigee_alt<br><span class=\"u\">[km]" in page and ">27.79<" in page
    assert "eps_rl<br><span class=\"u\">[m]" in page and ">1,770<" in page
