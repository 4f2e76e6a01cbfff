"""The documentation is self-contained and its links resolve (docs/development.md#documentation).

(a) No file of the package, the tools, the benchmarks, the tests, the configuration, README.md or
    docs/ cites a document outside the repository (research notes, task briefs, issue numbers,
    paths into a sibling ``shared`` directory).
(b) Every ``docs/<file>.md#<anchor>`` citation (in code, tests, tools, bench, config, README and
    docs) and every markdown link with an anchor in README.md and docs/*.md names an existing file
    and an anchor that exists in it: an explicit ``<a id="...">`` or a heading's GitHub slug.
(c) Every relative markdown link (and image) in README.md and docs/*.md points to an existing file.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
THIS = Path(__file__).resolve()

#: Directories and top-level files whose text is checked, relative to the repository root.
SCANNED_DIRS = ("flexgust_ros", "tools", "bench", "tests", "config", "docs", ".ci")
SCANNED_FILES = ("README.md", "Makefile", "setup.py", "setup.cfg", "package.xml", "pytest.ini")
TEXT_SUFFIXES = {".py", ".md", ".yaml", ".yml", ".cfg", ".ini", ".toml", ".xml", ".txt", ".sh", ""}
SKIPPED_PARTS = {".venv", "__pycache__", ".git", "build", "install", "log", ".eggs"}

#: What a citation of a document outside the repository looks like.
EXTERNAL_PATTERNS = {
    "path into shared/": re.compile(r"\.\./shared|\bshared/(?:reference|paper)\b"),
    # (the words are split in this file so that its own patterns do not read as citations)
    "research note": re.compile(r"phys" r"ics note|refer" r"ence note|rese" r"arch note|pit" r"fall P\d", re.IGNORECASE),
    # a bare name of a research note; internal when it names a file next to the citing file (a
    # relative link between docs/*.md)
    "note file": re.compile(r"(?<![\w/-])(?:turbulence|ros|physics|aesthetics|next-steps)\.md\b"),
    "task brief": re.compile(r"\bthe bri" r"ef\b|\bbri" r"ef's\b", re.IGNORECASE),
    "issue number": re.compile(r"\bissues? #?\d+|\bissue's\b|\(issue\)|(?<![\w(/&])#\d+\b", re.IGNORECASE),
}

DOC_CITATION = re.compile(r"\bdocs/([\w./-]+?\.md)#([\w-]+)")
# link text may hold one level of brackets ("[the singular [A]](#singular-a)")
MD_LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
EXPLICIT_ANCHOR = re.compile(r"<a\s+(?:id|name)=\"([^\"]+)\"", re.IGNORECASE)
HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")
FENCE = re.compile(r"^\s*(```|~~~)")


def _scanned_files():
    files = [ROOT / f for f in SCANNED_FILES if (ROOT / f).is_file()]
    for d in SCANNED_DIRS:
        for p in sorted((ROOT / d).rglob("*")):
            if p.is_file() and p.suffix in TEXT_SUFFIXES and not SKIPPED_PARTS & set(p.relative_to(ROOT).parts):
                files.append(p)
    return [p for p in files if p.resolve() != THIS]


def _rel(path):
    return path.resolve().relative_to(ROOT).as_posix()


def _read(path):
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        return None  # not a text file


def _markdown_files():
    return [ROOT / "README.md"] + sorted((ROOT / "docs").glob("*.md"))


def github_slug(heading_text):
    """The anchor GitHub gives a heading: its rendered text lower-cased, every character that is
    not a letter, digit, underscore, hyphen or space removed, spaces turned into hyphens."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading_text)  # a link renders as its text
    text = re.sub(r"<[^>]+>", "", text)  # inline HTML (explicit anchors) renders as nothing
    text = text.replace("`", "").replace("*", "")
    return re.sub(r"[^\w\- ]", "", text.lower()).replace(" ", "-")


def anchors(md_path):
    """Every anchor a markdown file defines: explicit ``<a id>`` and heading slugs (with GitHub's
    -1, -2 suffixes for repeated headings); fenced code blocks hold no headings."""
    found, seen, in_fence = set(), {}, False
    for line in md_path.read_text(encoding="utf-8").splitlines():
        if FENCE.match(line):
            in_fence = not in_fence
            continue
        if in_fence:
            continue
        found.update(EXPLICIT_ANCHOR.findall(line))
        m = HEADING.match(line)
        if m:
            slug = github_slug(m.group(2))
            n = seen.get(slug, 0)
            seen[slug] = n + 1
            found.add(slug if n == 0 else f"{slug}-{n}")
    return found


def _links(md_path):
    """(line number, target) of every markdown link outside fenced code blocks."""
    out, in_fence = [], False
    for i, line in enumerate(md_path.read_text(encoding="utf-8").splitlines(), 1):
        if FENCE.match(line):
            in_fence = not in_fence
            continue
        if in_fence:
            continue
        line = re.sub(r"`[^`]*`", "", line)  # code spans are not links
        out += [(i, t) for t in MD_LINK.findall(line)]
    return out


def _is_relative(target):
    return not re.match(r"^[a-z][a-z0-9+.-]*:", target, re.IGNORECASE) and not target.startswith("//")


# ---------------------------------------------------------------------------------------------
# (a) no external citations
# ---------------------------------------------------------------------------------------------

def external_citations(text, base_dir=None):
    """[(pattern name, matched text)] of every external-citation pattern found in ``text``; a note
    file name that exists in ``base_dir`` (the citing file's directory) is a relative link, not
    external."""
    hits = []
    for name, rx in EXTERNAL_PATTERNS.items():
        for m in rx.finditer(text):
            if name == "note file" and base_dir is not None and (base_dir / m.group(0)).is_file():
                continue
            hits.append((name, m.group(0)))
    return hits


def test_no_file_cites_a_document_outside_the_repository():
    offenders = []
    for path in _scanned_files():
        rel = _rel(path)
        text = _read(path)
        if text is None:
            continue
        for i, line in enumerate(text.splitlines(), 1):
            offenders += [f"{rel}:{i}: {name}: {hit!r}" for name, hit in external_citations(line, path.parent)]
    assert not offenders, "citations of documents outside the repository:\n" + "\n".join(offenders)


@pytest.mark.parametrize("text", [
    "see phys" "ics note, pit" "fall P15", "(sha" "red/refer" "ence/turbu" "lence.md §3.1)", "../sha" "red/paper/x.txt",
    "ro" "s.md: the executor", "the bri" "ef's 1 %", "Benchmark (iss" "ue 4)", "as in iss" "ue #12", "fixes " "#7",
    "the issue's 24-hour case", "Requirement (issue):",
])
def test_the_patterns_catch_known_external_citations(text):
    assert external_citations(text)


@pytest.mark.parametrize("text", [
    "docs/physics.md#peters-inflow", "[a](physics.md#gust-projection)", "paper §III.A, eqs. 46-47",
    "[Trim](#1-trim-against-centre-pod-weight)", "docs/ros-interface.md", "M2@16r", "Table 2",
    "issue a warning", "&#8203;",
])
def test_the_patterns_leave_internal_references_alone(text):
    assert not external_citations(text, ROOT / "docs")


def test_a_bare_note_name_outside_docs_is_external():
    assert external_citations("[a](physics.md#gust-projection)", ROOT / "flexgust_ros")


# ---------------------------------------------------------------------------------------------
# (b) docs/<file>.md#<anchor> citations and anchored links resolve
# ---------------------------------------------------------------------------------------------

def test_github_slug_of_headings():
    assert github_slug("4. Gust response in the frequency domain (Table 2, Figs. 2-5)") == \
        "4-gust-response-in-the-frequency-domain-table-2-figs-2-5"
    assert github_slug("`make demo`") == "make-demo"
    assert github_slug("Peters finite-state inflow (eqs. 36–37)") == "peters-finite-state-inflow-eqs-3637"


def test_docs_citations_resolve_to_a_file_and_anchor():
    cache, bad, n = {}, [], 0
    for path in _scanned_files():
        text = _read(path)
        if text is None or _rel(path) == "docs/_citations_todo.md":
            continue
        for i, line in enumerate(text.splitlines(), 1):
            for doc, anchor in DOC_CITATION.findall(line):
                n += 1
                target = ROOT / "docs" / doc
                if not target.is_file():
                    bad.append(f"{_rel(path)}:{i}: docs/{doc} does not exist")
                    continue
                if anchor not in cache.setdefault(target, anchors(target)):
                    bad.append(f"{_rel(path)}:{i}: docs/{doc} has no anchor {anchor!r}")
    assert n > 0, "no docs/<file>.md#<anchor> citation found: the scan is broken"
    assert not bad, "unresolved citations:\n" + "\n".join(bad)


def test_anchored_markdown_links_resolve():
    cache, bad = {}, []
    for md in _markdown_files():
        for i, target in _links(md):
            if not _is_relative(target) or "#" not in target:
                continue
            file_part, anchor = target.split("#", 1)
            dest = (md.parent / file_part).resolve() if file_part else md.resolve()
            if dest.suffix != ".md" or not dest.is_file():
                continue  # a missing file is reported by the relative-link test
            if anchor not in cache.setdefault(dest, anchors(dest)):
                bad.append(f"{_rel(md)}:{i}: {target!r}: no anchor {anchor!r} in {_rel(dest)}")
    assert not bad, "links to missing anchors:\n" + "\n".join(bad)


# ---------------------------------------------------------------------------------------------
# (c) relative links point to existing files
# ---------------------------------------------------------------------------------------------

def test_relative_markdown_links_point_to_existing_files():
    bad, n = [], 0
    for md in _markdown_files():
        for i, target in _links(md):
            if not _is_relative(target):
                continue
            file_part = target.split("#", 1)[0]
            if not file_part:
                continue
            n += 1
            if not (md.parent / file_part).exists():
                bad.append(f"{_rel(md)}:{i}: {target!r} does not exist")
    assert n > 0, "no relative link found: the scan is broken"
    assert not bad, "broken relative links:\n" + "\n".join(bad)


def test_the_link_parser_finds_links_and_skips_code(tmp_path):
    md = tmp_path / "x.md"
    md.write_text('[a](b.md#c) ![i](fig.png "t") `[no](code.md)`\n```\n[no](fence.md)\n```\n[d](#e) [f [g]](#h)\n',
                  encoding="utf-8")
    assert [t for _, t in _links(md)] == ["b.md#c", "fig.png", "#e", "#h"]
