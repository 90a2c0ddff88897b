"""The statistical-review notebook, executed end to end against a small real campaign."""
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK = ROOT / "notebooks" / "statistical_review.ipynb"

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")


@pytest.fixture(scope="module")
def small_campaign(tmp_path_factory):
    """40 runs of the thesis campaign flown by the engine (failures included: mass-flow dispersion)."""
    from mc import run_campaign

    out = tmp_path_factory.mktemp("nb") / "thesis-mc-40"
    run_campaign(ROOT / "campaigns" / "thesis-monte-carlo.toml", out, runs=40, jobs=1, quiet=True)
    return out


def _text(nb):
    parts = []
    for c in nb.cells:
        for o in c.get("outputs", []):
            if o.get("output_type") == "stream":
                parts.append(o["text"])
            elif "text/plain" in o.get("data", {}):
                parts.append(o["data"]["text/plain"])
    return "\n".join(parts)


@pytest.mark.slow
def test_notebook_executes_against_a_small_campaign(small_campaign, monkeypatch, tmp_path):
    from mc.analysis import stats
    from mc.cli import main

    nb = nbformat.read(NOTEBOOK, as_version=4)
    assert "MC_DATASET" in nb.cells[0].source  # the first cell sets the dataset path
    for c in nb.cells:  # stored without outputs
        assert not c.get("outputs")
    monkeypatch.setenv("MC_DATASET", str(small_campaign))
    client = nbclient.NotebookClient(nb, timeout=180, kernel_name="python3",
                                     resources={"metadata": {"path": str(NOTEBOOK.parent)}})
    client.execute()  # raises CellExecutionError if any cell errors
    errors = [o for c in nb.cells for o in c.get("outputs", []) if o.get("output_type") == "error"]
    assert not errors
    text = _text(nb)
    ds = stats.load(small_campaign)
    fr = stats.failure_rate(ds)
    assert f"{fr['n_failed']} of 40 runs failed" in text
    assert "this campaign (Pearson) / thesis Table 4.11" in text and "/ +0.76" in text
    images = [o for c in nb.cells for o in c.get("outputs", []) if "image/png" in o.get("data", {})]
    assert len(images) >= 4  # failures, heatmap, histograms, scatter
    # the outlier table's rerun lines reproduce the stored runs
    reruns = re.findall(r"python -m mc rerun (\S+) --run (\d+)", text)
    assert reruns and all(Path(d) == small_campaign for d, _ in reruns)
    assert main(["rerun", str(small_campaign), "--run", reruns[0][1]]) == 0
    assert "fraction_in_thesis_range" in text
