"""Every ``mc`` and ``core`` name the README, docs/*.md and the notebook cite resolves: ``mc.x.y``
and ``core.x.y`` dotted names, ``from mc.x import a, b`` lines, ``module:function`` hooks and
``mc/...py``, ``core/...py`` paths.

The pages teach the current paths: an old path kept for users' own code (``mc.stats``,
``mc.optimal``: the same modules as ``mc.analysis.stats``, ``mc.studies.optimal_reference``;
``core.sim``: the entry points of ``core.flight``) is reported too.  The checker is shown to fail
on stale names.
"""
import importlib
import json
import re
from pathlib import Path

import pytest

#: flies nothing and starts no process that does: runs while the session compiles the flight's kernels
pytestmark = pytest.mark.flight_free

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md"] + sorted((ROOT / "docs").glob("*.md")) + sorted((ROOT / "notebooks").glob("*.ipynb"))
#: old module paths kept as the same module for users' code, and the path the pages cite instead
OLD_PATHS = {"mc.stats": "mc.analysis.stats", "mc.optimal": "mc.studies.optimal_reference", "core.sim": "core.flight"}

_NAME = re.compile(r"(?<![\w./-])(?:mc|core)(?:\.[A-Za-z_]\w*)+(?::[A-Za-z_]\w*)?")
_FROM = re.compile(r"\bfrom ((?:mc|core)(?:\.[\w.]+)?) import \(?([\w ,]+)")
_PATH = re.compile(r"(?<![\w./-])(?:mc|core)/[\w/]*\w(?:\.py)?")
_FILES = (".toml", ".py", ".md", ".json", ".parquet", ".csv", ".png", ".txt", ".html", ".ipynb")


def page_text(path):
    """A page's text; a notebook's cells (code and markdown) joined."""
    if path.suffix == ".ipynb":
        return "\n".join("".join(c["source"]) for c in json.loads(path.read_text(encoding="utf-8"))["cells"])
    return path.read_text(encoding="utf-8")


def cited(text):
    """``(names, paths)`` a text cites: dotted ``mc`` and ``core`` names (``mc.x.y``, ``mc.x:f``) and
    ``mc/...``, ``core/...`` paths."""
    names = {m.group(0).rstrip(".") for m in _NAME.finditer(text)}
    names = {n for n in names if not n.endswith(_FILES)}
    for line in text.splitlines():
        m = _FROM.search(line)
        if m:
            names |= {f"{m.group(1)}.{a.split(' as ')[0].strip()}" for a in m.group(2).split(",") if a.strip()}
    return names, {m.group(0) for m in _PATH.finditer(text)}


def resolves(name):
    """True if ``name`` (``mc.x.y.z`` or ``mc.x.y:z``) is a module, or an attribute reached from one."""
    dotted, _, attr = name.partition(":")
    parts = dotted.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for p in parts[i:] + ([attr] if attr else []):
            if not hasattr(obj, p):
                try:
                    obj = importlib.import_module(f"{obj.__name__}.{p}")
                    continue
                except (ImportError, AttributeError):
                    return False
            obj = getattr(obj, p)
        return True
    return False


def stale(text):
    """What a text cites that is not there (or is an old path), one line each.

    An old path is fine in a paragraph that cites its new path too (one that says it is kept).
    """
    names, paths = cited(text)
    explained = set()
    for para in re.split(r"\n\s*\n", text):
        explained |= {o for o, n in OLD_PATHS.items() if o in para and n in para}
    bad = []
    for n in sorted(names):
        old = next((o for o in OLD_PATHS if n == o or n.startswith(o + ".") or n.startswith(o + ":")), None)
        if old in explained:
            continue
        if old is not None:
            bad.append(f"{n}: an old path, cite {OLD_PATHS[old]}{n[len(old):]}")
        elif not resolves(n):
            bad.append(f"{n}: no such module or attribute")
    old_files = {o.replace(".", "/") + ".py": n.replace(".", "/") + ".py" for o, n in OLD_PATHS.items()}
    for p in sorted(paths):
        if p in old_files:
            bad.append(f"{p}: an old path, cite {old_files[p]}")
        elif not (ROOT / p).exists():
            bad.append(f"{p}: no such file or directory")
    return bad


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_cited_name_resolves(page):
    assert stale(page_text(page)) == []


def test_the_pages_cite_names_at_all():
    names = set()
    for p in PAGES:
        names |= cited(page_text(p))[0]
    assert {"mc.load_dataset", "mc.run_campaign", "mc.analysis.stats", "mc.report.register"} <= names


def test_checker_reports_stale_names():
    text = ("`mc.analysis.stats.summary` and `mc.analysis.stats.no_such_function`; mc.nope.x\n\nmc.stats.load\n\n"
            "```python\nfrom mc.analysis.stats import load, missing_one\nfrom mc import run_campaign, nothing\n```\n"
            "`Section.from_module(..., \"mc.report.sections.budget\")`, `mc.report.document:_sec_files`, "
            "`mc.report.document:nope`; `mc/dataset.py`, `mc/engine/`, `mc/nope.py`\n\n`mc/stats.py`; "
            "runs/thesis-mc.toml")
    bad = stale(text)
    assert [b.split(":")[0] for b in bad] == [
        "mc.analysis.stats.missing_one", "mc.analysis.stats.no_such_function", "mc.nope.x", "mc.nothing",
        "mc.report.document", "mc.stats.load", "mc/nope.py", "mc/stats.py"], bad
    assert "mc.report.document:nope: no such module or attribute" in bad
    assert "mc.stats.load: an old path, cite mc.analysis.stats.load" in bad
    assert stale("`mc.stats` is kept as the old path of `mc.analysis.stats`.") == []
    # core's names and paths likewise
    bad = stale("`core.flight.loop.fly`, `core.dynamics.rk4_step`, `core/flight/loop.py`, `core.flight.step`, "
                "`core/sim_eguidance.py`\n\n`core.sim.simulate_batch`")
    assert [b.split(":")[0] for b in bad] == ["core.flight.step", "core.sim.simulate_batch", "core/sim_eguidance.py"], bad


def test_old_paths_are_the_new_modules_and_the_facade_holds():
    import mc
    import mc.analysis.stats
    import mc.optimal
    import mc.stats
    import mc.studies.optimal_reference
    from mc import stats

    assert mc.stats is stats is mc.analysis.stats and mc.optimal is mc.studies.optimal_reference
    assert mc.stats.Dataset is mc.analysis.stats.Dataset
    from mc.dataset import load_dataset
    from mc.engine.run import run_campaign
    from mc.errors import InputError
    from mc.inputs.scenario import load_scenario

    assert (mc.load_dataset, mc.run_campaign, mc.load_scenario, mc.InputError) == (
        load_dataset, run_campaign, load_scenario, InputError)
