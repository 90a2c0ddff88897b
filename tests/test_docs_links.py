"""Every relative link of the README and docs/*.md resolves (files and #anchors), the README stays a
front page, and CI runs the README's test command verbatim.

Anchors are computed as GitHub renders Markdown headings: lower case, characters other than
letters, digits, spaces, hyphens and underscores dropped, spaces turned into hyphens, and a
repeated slug suffixed ``-1``, ``-2``, ...
"""
import re
from pathlib import Path
from urllib.parse import unquote

import pytest

#: flies nothing and starts no process that does: runs while the session compiles the flight's kernels
pytestmark = pytest.mark.flight_free

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md"] + sorted((ROOT / "docs").glob("*.md"))

_FENCE = re.compile(r"^(```|~~~)")
# [text](target) and ![alt](target); the target ends at whitespace or ')' (an optional "title" follows)
_LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
_HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")


def _prose_lines(text):
    """The lines outside fenced code blocks, with inline code spans blanked out."""
    fenced = False
    for n, line in enumerate(text.splitlines(), 1):
        if _FENCE.match(line.lstrip()):
            fenced = not fenced
            continue
        if fenced or line.startswith("    "):
            continue
        yield n, re.sub(r"`[^`]*`", lambda m: "`" + "x" * (len(m.group()) - 2) + "`", line)


def slug(heading):
    """GitHub's anchor for a heading's text (inline markup removed first)."""
    h = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)   # links -> their text
    h = h.replace("`", "").replace("*", "")
    h = h.strip().lower()
    h = re.sub(r"[^\w\- ]", "", h)
    return h.replace(" ", "-")


def anchors(path):
    """Every anchor the page defines: its headings' slugs (duplicates numbered) and explicit ids."""
    text = path.read_text(encoding="utf-8")
    seen, out = {}, set()
    fenced = False
    for line in text.splitlines():
        if _FENCE.match(line.lstrip()):
            fenced = not fenced
            continue
        if fenced:
            continue
        m = _HEADING.match(line)
        if m:
            s = slug(m.group(2))
            k = seen.get(s, 0)
            out.add(s if k == 0 else f"{s}-{k}")
            seen[s] = k + 1
    out.update(re.findall(r"""<a\s+(?:name|id)=["']([^"']+)["']""", text))
    return out


def links(path):
    """(line number, target) of every link on a page, code excluded."""
    for n, line in _prose_lines(path.read_text(encoding="utf-8")):
        for m in _LINK.finditer(line):
            yield n, m.group(1)


def broken_links(pages):
    bad = []
    for page in pages:
        for n, target in links(page):
            if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I):      # http:, https:, mailto:, ...
                continue
            file_part, _, frag = target.partition("#")
            dest = (page.parent / unquote(file_part)).resolve() if file_part else page
            where = f"{page.relative_to(ROOT)}:{n}: {target}"
            if not dest.exists():
                bad.append(f"{where}: no file {dest}")
                continue
            if frag:
                if dest.suffix != ".md":
                    bad.append(f"{where}: an anchor into a file that is not Markdown")
                elif unquote(frag) not in anchors(dest):
                    bad.append(f"{where}: no heading with anchor #{frag} in {dest.name}")
    return bad


def test_slug_matches_github():
    # headings of this project's pages, with the anchors GitHub gives them
    assert slug("The thesis's nominal cases") == "the-thesiss-nominal-cases"
    assert slug("E guidance (thesis Sections 3.2, 4.1.2)") == "e-guidance-thesis-sections-32-412"
    assert slug("Comparing guidance methods on one scenario: `mc compare`") == \
        "comparing-guidance-methods-on-one-scenario-mc-compare"
    assert slug("Speed, accuracy and the step-size study") == "speed-accuracy-and-the-step-size-study"


def test_checker_finds_broken_links(tmp_path):
    # the checker itself: a missing file, a missing anchor, a good anchor, a duplicate heading's anchor
    (tmp_path / "b.md").write_text("# Title\n\n## Part\n\n## Part\n", encoding="utf-8")
    a = tmp_path / "a.md"
    a.write_text("[x](b.md#part) [y](b.md#part-1) [z](b.md#nope) [w](missing.md) [v](#here)\n\n"
                 "# Here\n\n`[not](a-link.md)`\n\n```\n[nor](this.md)\n```\n", encoding="utf-8")
    global ROOT
    old, ROOT = ROOT, tmp_path
    try:
        bad = broken_links([a])
    finally:
        ROOT = old
    assert len(bad) == 2, bad
    assert any("#nope" in b for b in bad) and any("missing.md" in b for b in bad)


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(page):
    assert broken_links([page]) == []


def test_pages_link_somewhere():
    # the README links every docs page, so none is orphaned
    readme_targets = {t.partition("#")[0] for _, t in links(ROOT / "README.md")}
    docs_linked = {str((ROOT / t).resolve()) for t in readme_targets if t.startswith("docs/")}
    for page in PAGES[1:]:
        if page.name == "README.md":
            continue
        reached = str(page.resolve()) in docs_linked or any(
            page.name in {Path(t.partition("#")[0]).name for _, t in links(p)} for p in PAGES if p != page)
        assert reached, f"{page.name} is linked from no page"


def test_readme_is_a_front_page():
    assert len((ROOT / "README.md").read_text(encoding="utf-8").splitlines()) <= 300


def test_ci_runs_the_readme_test_command():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    m = re.search(r"\*\*Tests\*\*.*?\n\n    ([^\n]+)\n", readme, re.S)
    assert m, "the README's test command (an indented line after **Tests**) not found"
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").rstrip("\n").splitlines()
    assert ci[-1] == m.group(1)
