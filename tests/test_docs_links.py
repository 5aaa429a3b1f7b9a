"""The documentation stands alone: every link in README.md and docs/*.md resolves inside the repository, no
document points at a file outside it, and every "physics.md <section>" citation, in the docs and in the code,
names a section that docs/physics.md has; every test the docs name exists.

Reference: the files themselves (no tolerance: a link resolves or it does not). Anchors are checked with
GitHub's heading-slug rule (lower case; characters other than letters, digits, spaces, hyphens and underscores
dropped; spaces become hyphens; repeated headings get -1, -2 ...).
"""
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = sorted([ROOT / "README.md", *(ROOT / "docs").glob("*.md")])
CODE = sorted(p for d in ("rotor_model", "tests", "scenarios", "fmu_src", "bench") for p in (ROOT / d).rglob("*.py"))
CODE += [p for p in (ROOT / "build_fmu.py", ROOT / "rotor_model" / "data" / "default_rig.toml") if p.exists()]

FENCE = re.compile(r"^(```|~~~).*?^\1", re.DOTALL | re.MULTILINE)
INLINE_CODE = re.compile(r"`[^`\n]*`")
LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
REF_DEF = re.compile(r"^[ ]{0,3}\[[^\]\n]+\]:\s*<?(\S+?)>?(?:\s|$)", re.MULTILINE)
HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$", re.MULTILINE)
# text that points outside the repository: the design folder, absolute work paths, parent-directory paths
OUTSIDE = re.compile(r"(?<![\w.])(?:\.\./)+(?:shared|reference|design)\b|\bshared/(?:design|reference|tools)\b|"
                     r"/work/|https?://|ftp://")
CITATION = re.compile(r"physics\.md[ \t]*(?:§|sections?[ \t]+|section[ \t]+)?[ \t]*(\d+(?:\.\d+)?)")


def rel(p: Path) -> str:
    return p.relative_to(ROOT).as_posix()


def slug(heading: str) -> str:
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading)     # a link in a heading keeps its text
    text = text.replace("`", "").strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(md: Path) -> set:
    seen, out = {}, set()
    for m in HEADING.finditer(FENCE.sub("", md.read_text(encoding="utf-8"))):
        s = slug(m.group(2))
        n = seen.get(s, 0)
        out.add(s if n == 0 else f"{s}-{n}")
        seen[s] = n + 1
    return out


def links(md: Path):
    text = INLINE_CODE.sub("", FENCE.sub("", md.read_text(encoding="utf-8")))
    for m in LINK.finditer(text):
        yield m.group(1)
    for m in REF_DEF.finditer(text):
        yield m.group(1)


def physics_sections() -> set:
    text = (ROOT / "docs" / "physics.md").read_text(encoding="utf-8")
    return {m.group(1) for m in re.finditer(r"^#{2,3}\s+(\d+(?:\.\d+)?)[.\s]", text, re.MULTILINE)}


def test_the_documents_are_found():
    """Guard against a vacuous pass: the README, the index and the physics page exist and hold links."""
    names = {rel(p) for p in DOCS}
    assert {"README.md", "docs/index.md", "docs/physics.md", "docs/measurement-format.md"} <= names
    assert sum(1 for p in DOCS for _ in links(p)) > 20


@pytest.mark.parametrize("md", DOCS, ids=rel)
def test_every_link_resolves_inside_the_repository(md):
    """Relative links must name an existing file (or folder) inside the repository, anchors an existing
    heading; absolute paths and URLs are refused."""
    problems = []
    for target in links(md):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.IGNORECASE):
            problems.append(f"{target}: leaves the repository (URL)")
            continue
        path, _, frag = target.partition("#")
        if path.startswith("/"):
            problems.append(f"{target}: absolute path")
            continue
        dest = (md.parent / path).resolve() if path else md
        if ROOT not in dest.parents and dest != ROOT:
            problems.append(f"{target}: resolves outside the repository ({dest})")
        elif not dest.exists():
            problems.append(f"{target}: no such file")
        elif frag and dest.suffix == ".md" and frag not in anchors(dest):
            problems.append(f"{target}: no heading '#{frag}' in {rel(dest)}")
    assert not problems, f"{rel(md)}:\n" + "\n".join(problems)


@pytest.mark.parametrize("md", DOCS, ids=rel)
def test_no_document_names_a_file_outside_the_repository(md):
    """Plain-text mentions count too (e.g. a path in backticks): the docs must stand alone."""
    hits = [f"line {md.read_text(encoding='utf-8').count(chr(10), 0, m.start()) + 1}: {m.group(0)}"
            for m in OUTSIDE.finditer(md.read_text(encoding="utf-8"))]
    assert not hits, f"{rel(md)}:\n" + "\n".join(hits)


def test_physics_citations_name_existing_sections():
    """Docstrings, comments and docs cite 'physics.md 6.3', 'physics.md §2.4', 'physics.md section 9': each
    number must be a numbered heading of docs/physics.md."""
    have = physics_sections()
    assert {"1", "2.2", "6.3", "8.7", "9"} <= have          # the page is the numbered one
    missing = []
    for p in DOCS + CODE:
        text = p.read_text(encoding="utf-8")
        for m in CITATION.finditer(text):
            if m.group(1) not in have:
                missing.append(f"{rel(p)} line {text.count(chr(10), 0, m.start()) + 1}: {m.group(0)}")
    assert not missing, "\n".join(missing)


def test_cited_tests_exist():
    """The docs say which test checks what: every `tests/<file>.py` they name exists, and every test function they
    name in backticks (`test_...`, also as tests/<file>.py::test_...) is defined in tests/."""
    defined = {m.group(1) for p in (ROOT / "tests").rglob("*.py")
               for m in re.finditer(r"^\s*def (test_\w+)", p.read_text(encoding="utf-8"), re.MULTILINE)}
    missing = []
    for md in DOCS:
        text = md.read_text(encoding="utf-8")
        for m in re.finditer(r"\btests/[\w/]+\.py", text):
            if not (ROOT / m.group(0)).exists():
                missing.append(f"{rel(md)}: {m.group(0)}")
        for m in re.finditer(r"(?:`|::\s*)(test_\w+)`", text):
            if m.group(1) not in defined:
                missing.append(f"{rel(md)}: {m.group(1)}")
    assert len(defined) > 100 and not missing, "\n".join(missing)
