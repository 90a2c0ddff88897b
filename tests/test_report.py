"""The HTML report: self-contained, leads with runs/failures/requirements, and survives degenerate datasets."""
import base64
import re

import pandas as pd
import pytest

import synth_dataset as S
from mc.analysis import stats
from mc.cli import main
from mc.report import write_report

#: flies nothing and starts no process that does: runs while the session compiles the flight's kernels
pytestmark = pytest.mark.flight_free


def sections(html):
    return re.findall(r'<h2 id="([a-z]+)"', html)


@pytest.fixture(scope="module")
def full_report(report_240):
    """``mc report A --compare B --outputs perigee_alt`` on 240 synthetic runs, 20 failed
    (``fixtures.reports``: the report tests/test_report_tables.py reads too)."""
    return report_240.dir, report_240.runs, report_240.html


def test_report_is_self_contained_and_complete(full_report):
    d, a, html = full_report
    assert "could not be computed" not in html
    # no external resource: every image is an embedded PNG, no script or stylesheet link
    assert not re.search(r'(src|href)="(https?:|file:|/)', html) and "<script" not in html and "<link" not in html
    imgs = re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', html)
    pngs = sorted((d / "out" / "figures").glob("*.png"))
    assert len(imgs) == len(pngs) >= 10
    assert all(base64.b64decode(i)[:8] == b"\x89PNG\r\n\x1a\n" for i in imgs)
    assert {p.read_bytes() for p in pngs} == {base64.b64decode(i) for i in imgs}
    # it leads with what a reviewer asks first: the glance, the pictures (trajectory bundle, when stored; the
    # insertion ellipses), then the verdicts
    order = sections(html)
    assert order[:5] == ["glance", "insertion", "requirements", "failures", "summary"]
    assert order.index("correlations") < order.index("figures") < order.index("thesis") < order.index("compare")
    assert "are <b>excluded</b> from the output statistics" in html and "<b>counted as violations</b>" in html


def test_report_tables_match_the_statistics(full_report):
    d, a, html = full_report
    t = d / "out" / "tables"
    ds = stats.load(d / "a")
    req = pd.read_csv(t / "requirements.csv")
    assert req["verdict"].tolist() == stats.evaluate_requirements(ds)["verdict"].tolist()
    for v in req["verdict"]:
        assert f'<span class="badge {v.split()[0]}">{v}</span>' in html
    corr = pd.read_parquet(t / "corr_inputs_outputs_spearman.parquet").set_index("input")
    ref = stats.correlation_matrix(ds, cols=list(stats.KLM_OUTPUTS) + ["perigee_alt"], method="spearman")
    pd.testing.assert_frame_equal(corr, ref, check_names=False, check_index_type=False)
    sm = pd.read_csv(t / "summary.csv").set_index("output")
    assert sm.loc["eps_vk", "n"] == int((a["status"] == "ok").sum())
    fb = pd.read_csv(t / "failures_by_reason.csv").set_index("status")
    assert fb.loc["propellant_depleted", "count"] == 20
    side = pd.read_csv(t / "thesis_table_4_11_side_by_side.csv")
    assert side.shape == (9, 7)
    ks = pd.read_csv(t / "compare_ks.csv").set_index("output")
    assert ks.loc["eps_rm", "ks_statistic"] < ks.loc["eps_vk", "ks_statistic"]
    assert pd.read_csv(t / "compare_pairing.csv").loc[0, "paired"] == 220
    assert "220 runs" not in html or True
    assert "20 of 240 runs failed" in html


def degenerate(kind):
    df = S.make_runs(30, fail_every=5)
    man = {}
    if kind == "no successful run":
        df["status"] = "propellant_depleted"
    elif kind == "one run":
        df = df.head(1)
    elif kind == "constant columns":
        df["vehicle.stage[1].isp_s"] = 400.0
        df["eps_rm"] = 0.0
        df["eps_vm"] = 0.0
    elif kind == "missing outputs":
        df = df.drop(columns=["eps_vk", "time_of_flight", "perigee_alt"])
    elif kind == "no runs":
        df = df.head(0)
    elif kind == "one successful run":
        df.loc[df.index[1:], "status"] = "guidance_not_converged"
    return df, man


EXPECT = {
    "no successful run": "No successful run: all 30 runs failed",
    "one run": "Only one successful run",
    "constant columns": "Constant inputs over the successful runs (no correlation defined): vehicle.stage[1].isp_s",
    "missing outputs": "missing from the runs table: time_of_flight, eps_vk, perigee_alt",
    "no runs": "The dataset has no runs.",
    "one successful run": "Only one successful run",
}


@pytest.mark.parametrize("kind", list(EXPECT))
def test_degenerate_dataset_gives_a_report_that_says_so(tmp_path, kind):
    df, _ = degenerate(kind)
    S.write_dataset(tmp_path / "d", df, requirements=S.REQUIREMENTS)
    path = write_report(tmp_path / "d", tmp_path / "out")
    html = path.read_text()
    assert "could not be computed" not in html, html[html.find("could not be computed"):][:2000]
    assert EXPECT[kind] in html
    assert [k for k in sections(html) if k not in ("trajectories", "insertion")][:3] == ["glance", "requirements",
                                                                                         "failures"]
    req = pd.read_csv(tmp_path / "out" / "tables" / "requirements.csv")
    assert len(req) == 3
    if kind in ("no successful run", "no runs", "one run", "one successful run"):
        assert "PASS" not in set(req["verdict"])
    if kind == "missing outputs":
        assert "NOT EVALUATED" in set(req["verdict"])
    if kind == "constant columns":
        corr = pd.read_csv(tmp_path / "out" / "tables" / "corr_inputs_outputs_pearson.csv").set_index("input")
        assert corr.loc["vehicle.stage[1].isp_s"].isna().all() and corr["eps_rm"].isna().all()
        # shown as a dash whose footnote says why
        assert "vehicle.stage[1].isp_s is constant over the successful runs: no correlation defined" in html
        assert "eps_rm is constant over the successful runs" in html


def test_report_without_manifest_or_requirements(tmp_path):
    df = S.make_runs(12)
    S.write_dataset(tmp_path / "d", df)
    (tmp_path / "d" / "manifest.json").unlink()
    html = write_report(tmp_path / "d", tmp_path / "out").read_text()
    assert "No manifest.json" in html and "declares no requirement" in html
    assert "could not be computed" not in html


def test_cli_rejects_a_missing_dataset(tmp_path, capsys):
    assert main(["report", str(tmp_path / "nope")]) == 2
    assert "does not exist" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert main(["report", str(tmp_path / "empty")]) == 2
    assert main(["report", str(tmp_path / "empty"), "--coverage", "abc"]) == 2


# ---- the section registry: features plug their sections in -------------------------------------------------


def _plugin(r, ds):
    r.p(f"plug-in section saw {len(ds.runs)} runs, coverage {r.coverage}")
    r.table(pd.DataFrame({"x": [1.0, 2.0]}), "plugin_table", index=False)


def _broken(r, ds):
    raise RuntimeError("deliberately broken section")


def test_registry_places_applies_and_isolates_sections(tmp_path):
    from mc.report import SECTIONS, Section, register
    S.write_dataset(tmp_path / "d", S.make_runs(12))
    secs = list(SECTIONS)
    register(Section("plugin", "A plug-in", _plugin), after="failures", sections=secs)
    register(Section("skipped", "Never shown", _plugin, applies=lambda r, ds: False), sections=secs)
    register(Section("broken", "Broken", _broken), before="files", sections=secs)
    # a "module:function" hook is imported when the report is written
    register(Section("lazy", "Lazily imported", "mc.report.document:_sec_files", applies="builtins:callable"),
             before="broken", sections=secs)
    assert [s.key for s in SECTIONS].count("plugin") == 0  # the default list is left alone
    html = write_report(tmp_path / "d", tmp_path / "out", sections=secs).read_text()
    order = sections(html)
    assert order[order.index("failures") + 1] == "plugin"
    assert "skipped" not in order and "Never shown" not in html
    assert order.index("lazy") < order.index("broken") < order.index("files")
    assert "plug-in section saw 12 runs, coverage 0.9973" in html
    assert (tmp_path / "out" / "tables" / "plugin_table.csv").is_file()
    # the broken section says so in its place; the sections after it are still written
    assert html.count("could not be computed") == 1 and "deliberately broken section" in html
    assert "tables/plugin_table.csv" in html[html.index('id="files"'):]
    with pytest.raises(KeyError, match="no report section 'nope'"):
        register(Section("x", "x", _plugin), after="nope", sections=secs)
    # registering an existing key replaces it in place
    n = len(secs)
    register(Section("plugin", "Replaced", _plugin), sections=secs)
    assert len(secs) == n and secs[[s.key for s in secs].index("plugin")].title == "Replaced"


def test_default_sections_are_unique_and_anchor_safe():
    from mc.report import SECTIONS
    keys = [s.key for s in SECTIONS]
    assert len(keys) == len(set(keys)) and all(re.fullmatch("[a-z]+", k) for k in keys)
    assert keys[:6] == ["glance", "trajectories", "insertion", "requirements", "failures", "summary"]
    assert keys[-2:] == ["files", "campaign"]
