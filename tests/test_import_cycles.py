"""The data flow reads one way: no two modules of core/ or mc/ import each other."""

from conftest import ROOT

#: cycles left to their own changes (none since the guidance-law seam broke core.sim <-> core.sim_eguidance)
KNOWN = set()


def test_no_import_cycles():
    # the shared tool is not part of the repository (CI has shared/ beside the clone, not at /work):
    # the same check, in this file
    import ast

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
    cycles = {" <-> ".join(sorted((a, b))) for a in edges for b in edges[a] if a in edges.get(b, ())}
    assert cycles <= KNOWN, sorted(cycles - KNOWN)
