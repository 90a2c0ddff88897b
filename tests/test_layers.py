"""The data flow reads one way: mc/ in layers, checked on every import (function-local ones too).

``cli -> report -> studies -> analysis | engine -> inputs -> dataset -> core``: a module imports
its own layer's package or lower ones; ``analysis`` and ``engine`` do not import each other;
``core`` never imports ``mc``; ``analysis`` draws nothing (no matplotlib); the report starts no
run (no engine, no study, no ``core.flight`` / ``core.reference``); ``core`` in layers of its own
(``reference -> flight -> dynamics -> guidance | nav -> models -> params | _jit``); no layer imports the facade
``mc/__init__.py`` or an old path kept for users (``mc.stats``, ``mc.optimal``).  The contracts
are import-linter's, in ``pyproject.toml``; the check is shown to fail on deliberate violations
in a copy of the tree.  No two modules import each other either (an AST check of its own).
"""
import ast
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT

#: flies nothing and starts no process that does: runs while the session compiles the flight's kernels
pytestmark = pytest.mark.flight_free

LINT = ("import sys; from importlinter.cli import lint_imports_command; "
        "sys.argv[0] = 'lint-imports'; sys.exit(lint_imports_command())")


def lint(root):
    """``lint-imports`` on the tree at ``root`` (its pyproject.toml's contracts); (exit status, report)."""
    p = subprocess.run([sys.executable, "-c", LINT, "pyproject.toml", "--no-cache"], cwd=root,
                       env={"PATH": "/usr/bin:/bin", "PYTHONPATH": str(root), "PYTHONNOUSERSITE": "1"},
                       capture_output=True, text=True, timeout=300)
    return p.returncode, p.stdout + p.stderr


def test_the_layers_hold():
    code, out = lint(ROOT)
    assert code == 0 and "0 broken" in out, out


#: (module file, line appended, the contract it breaks) -- a lower layer importing a higher one, each way
VIOLATIONS = [
    ("mc/dataset.py", "def _v():\n    from mc.report import document  # noqa\n",
     "mc reads one way", "mc.dataset -> mc.report.document"),
    ("mc/inputs/sampling.py", "def _v():\n    import mc.engine.run  # noqa\n",
     "mc reads one way", "mc.inputs.sampling -> mc.engine.run"),
    ("mc/analysis/budget.py", "def _v():\n    from ..engine import planning  # noqa\n",
     "mc reads one way", "mc.analysis.budget -> mc.engine.planning"),
    ("mc/analysis/envelope.py", "def _v():\n    import matplotlib.pyplot  # noqa\n",
     "analysis draws nothing", "mc.analysis.envelope -> matplotlib"),
    ("mc/report/sections/budget.py", "def _v():\n    from ...engine.worker import simulate_chunk  # noqa\n",
     "the report starts no run", "mc.report.sections.budget -> mc.engine.worker"),
    ("core/models/gravity.py", "def _v():\n    import mc.dataset  # noqa\n",
     "core never imports mc", "core.models.gravity -> mc.dataset"),
    ("core/guidance/igm.py", "def _v():\n    from ..flight import loop  # noqa\n",
     "core reads one way", "core.guidance.igm -> core.flight.loop"),
    ("mc/engine/jobs.py", "def _v():\n    from mc import stats  # noqa\n",
     "no layer imports the package facade", "mc.engine.jobs -> mc.stats"),
]


def test_a_lower_layer_importing_a_higher_one_is_reported(tmp_path):
    tree = tmp_path / "tree"
    tree.mkdir()
    shutil.copy(ROOT / "pyproject.toml", tree)
    for pkg in ("core", "mc"):
        shutil.copytree(ROOT / pkg, tree / pkg, ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.json"))
    code, out = lint(tree)
    assert code == 0, "the copy must pass before the violations are injected:\n" + out
    for rel, line, _, _ in VIOLATIONS:
        with open(tree / rel, "a", encoding="utf-8") as f:
            f.write("\n\n" + line)
    code, out = lint(tree)
    assert code != 0, out
    flat = " ".join(out.split())
    assert f"{len(set(c for _, _, c, _ in VIOLATIONS))} broken" in flat, out
    for _, _, contract, chain in VIOLATIONS:
        assert contract in flat, f"{contract!r} not reported broken:\n{out}"
        assert chain in flat, f"{chain} not reported:\n{out}"


def _import_graph():
    """``{module: {modules it imports}}`` over core/ and mc/: every import statement, function-local ones
    too (edges to a package's ``__init__`` left out: importing a package is not importing its modules)."""
    mods = {}
    for pk in ("core", "mc"):
        for p in (ROOT / pk).rglob("*.py"):
            rel = p.relative_to(ROOT)
            mods[".".join(rel.with_suffix("").parts).removesuffix(".__init__")] = rel
    edges = {m: set() for m in mods}
    for m, rel in mods.items():
        base = m if rel.name == "__init__.py" else m.rsplit(".", 1)[0]
        for node in ast.walk(ast.parse((ROOT / rel).read_text())):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    b = base.split(".")[: len(base.split(".")) - node.level + 1]
                    mod = ".".join(b + ([node.module] if node.module else []))
                else:
                    mod = node.module or ""
                targets = [mod] + [f"{mod}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                continue
            for t in targets:
                if t in mods and t != m and mods[t].name != "__init__.py":
                    edges[m].add(t)
    return edges


#: cycles left to their own changes (none since the guidance-law seam broke core.sim <-> core.sim_eguidance)
KNOWN = set()


def test_no_import_cycles():
    # the shared tool is not part of the repository (CI has shared/ beside the clone, not at /work):
    # the same check, in this file
    edges = _import_graph()
    cycles = {" <-> ".join(sorted((a, b))) for a in edges for b in edges[a] if a in edges.get(b, ())}
    assert cycles <= KNOWN, sorted(cycles - KNOWN)
    # the walk sees the subpackages, and their function-local imports
    assert {"mc.engine.worker", "mc.engine.single", "mc.inputs.scenario"} <= edges["mc.engine.worker"] | {"mc.engine.worker"}
