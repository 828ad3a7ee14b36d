"""docs/method.md and the citations of it in the repository's sources.

The code cites the method description by section ("docs/method.md section 4") and
by equation label ("(M8)", "M11-M12"). These tests parse docs/method.md (its
``## N. Title`` headings and its ``\\tag{MN}`` equation labels) and every source
file under crates/, python/, tests/, scripts/, docs/ and README.md, and fail when
a citation names a section or label the document does not define, when a label
cited together with a section is defined in another section, or when a source
cites the method file by a path other than docs/method.md.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
METHOD = ROOT.joinpath("docs/method.md")

#: Where citations are looked for, relative to the repository root.
SOURCE_DIRS = ("crates", "python", "tests", "scripts", "docs")
SOURCE_FILES = ("README.md",)
#: Text files that can hold a citation (code, comments, docs, robot files, scripts).
SUFFIXES = frozenset({".rs", ".py", ".pyi", ".toml", ".md", ".sh", ".txt", ".yml", ".yaml"})
SKIP_DIRS = frozenset({"target", "__pycache__", "node_modules"})

#: The sections with their fixed meaning: the code cites them by number.
SECTION_TITLES = {
    1: "The robot and the job",
    2: "Conventions",
    3: "Kinematics (GVS)",
    4: "Statics",
    5: "Estimation",
    6: "Sensitivity ellipsoid and strain sensitivity",
    7: "The paper's robot and its numbers",
}
#: The section that defines each equation label (its meaning is fixed by the code's citations).
LABEL_SECTIONS = {1: 3, 2: 3, 3: 3, 4: 3, 5: 4, 6: 4, 7: 4, 8: 4, 9: 4, 10: 5, 11: 6, 12: 6}

_HEADING = re.compile(r"^## (\d+)\. (.+?)\s*$", re.MULTILINE)
_TAG = re.compile(r"\\tag\{M(\d+)\}")
# Between "docs/method.md" and "section" there may be a line break with comment
# markers (#, //, //!, ///, #:, *), or a Markdown link target.
_GAP = r"[\s#/!:*]*"
_NUMBERS = r"(\d+(?:\s*(?:,|and|-|\u2013)\s*\d+)*)"
_SECTION_CITE = re.compile(
    rf"docs/method\.md(?:\]\([^)\s]*\))?(?:'s)?{_GAP}sections?{_GAP}{_NUMBERS}", re.IGNORECASE
)
_LABEL_CITE = re.compile(r"\(?\bM(\d{1,2})\b\)?(?:\s*(?:-|\u2013|to)\s*\(?M(\d{1,2})\b\)?)?")
# "docs/method.md section N, MK" (or "(MK)"): the label K must be defined in section N.
_PAIR_CITE = re.compile(
    rf"docs/method\.md{_GAP}section{_GAP}(\d+)\s*,\s*\(?M(\d{{1,2}})\b\)?(?:\s*-\s*\(?M(\d{{1,2}})\b)?",
    re.IGNORECASE,
)
# The method file named without its docs/ folder, in any letter case. Inside docs/
# a relative Markdown link to it (a link target right after "](") is the right spelling.
_BARE_NAME = re.compile(r"(?<!docs/)\bmethod\.md", re.IGNORECASE)
_RELATIVE_LINK = re.compile(r"\]\(method\.md", re.IGNORECASE)


@dataclass(frozen=True)
class MethodDoc:
    """What docs/method.md defines: section titles and the section of each label."""

    sections: dict[int, str]
    labels: dict[int, list[int]]  # label number -> sections defining it (one expected)
    label_order: list[int]


def parse_method(text: str) -> MethodDoc:
    """Headings ``## N. Title`` and equation labels ``\\tag{MN}`` with their sections."""
    heads = [(m.start(), int(m.group(1)), m.group(2)) for m in _HEADING.finditer(text)]
    sections = {n: title for _, n, title in heads}
    labels: dict[int, list[int]] = {}
    order: list[int] = []
    for m in _TAG.finditer(text):
        inside = [n for start, n, _ in heads if start < m.start()]
        section = inside[-1] if inside else 0
        labels.setdefault(int(m.group(1)), []).append(section)
        order.append(int(m.group(1)))
    return MethodDoc(sections, labels, order)


def _expand(numbers: str) -> list[int]:
    """``"6, 7"`` -> [6, 7]; ``"3-5"`` -> [3, 4, 5]."""
    out: list[int] = []
    for part in re.split(r"\s*(?:,|and)\s*", numbers):
        bounds = [int(v) for v in re.split(r"\s*[-\u2013]\s*", part) if v]
        out.extend(range(bounds[0], bounds[-1] + 1))
    return out


def _line(text: str, pos: int) -> int:
    return text.count("\n", 0, pos) + 1


def section_citations(text: str) -> Iterator[tuple[int, int]]:
    """(line, section number) of every ``docs/method.md section(s) N`` in ``text``."""
    for m in _SECTION_CITE.finditer(text):
        for n in _expand(m.group(1)):
            yield _line(text, m.start()), n


def label_citations(text: str) -> Iterator[tuple[int, int]]:
    """(line, label number) of every ``MN``, ``(MN)`` and range ``(MA)-(MB)`` in ``text``."""
    for m in _LABEL_CITE.finditer(text):
        first = int(m.group(1))
        last = int(m.group(2)) if m.group(2) else first
        for n in range(first, max(first, last) + 1):
            yield _line(text, m.start()), n


def pair_citations(text: str) -> Iterator[tuple[int, int, int]]:
    """(line, section, label) of every ``docs/method.md section N, MK[-ML]``."""
    for m in _PAIR_CITE.finditer(text):
        first = int(m.group(2))
        last = int(m.group(3)) if m.group(3) else first
        for k in range(first, max(first, last) + 1):
            yield _line(text, m.start()), int(m.group(1)), k


def bare_names(text: str, in_docs: bool) -> Iterator[int]:
    """Lines naming the method file without its docs/ folder."""
    for m in _BARE_NAME.finditer(text):
        if in_docs and _RELATIVE_LINK.match(text, m.start() - 2):
            continue
        yield _line(text, m.start())


def source_files() -> list[Path]:
    """Every text source under the cited folders, and README.md."""
    files = [ROOT / f for f in SOURCE_FILES if (ROOT / f).is_file()]
    for d in SOURCE_DIRS:
        for dirpath, dirnames, filenames in os.walk(ROOT / d):
            dirnames[:] = sorted(
                n for n in dirnames if n not in SKIP_DIRS and not n.startswith(".")
            )
            files.extend(Path(dirpath) / f for f in sorted(filenames) if Path(f).suffix in SUFFIXES)
    return files


def check(doc: MethodDoc, sources: dict[str, str]) -> list[str]:
    """Every citation problem in ``sources`` (name -> text) against ``doc``."""
    problems: list[str] = []
    for name, text in sources.items():
        for line, n in section_citations(text):
            if n not in doc.sections:
                problems.append(f"{name}:{line}: cites docs/method.md section {n}, not defined")
        for line, n in label_citations(text):
            if n not in doc.labels:
                problems.append(f"{name}:{line}: cites label M{n}, not defined in docs/method.md")
        for line, s, k in pair_citations(text):
            defined = doc.labels.get(k, [])
            if defined and s not in defined:
                problems.append(
                    f"{name}:{line}: cites section {s} with M{k}, but M{k} is defined in "
                    f"section {defined[0]}"
                )
        in_docs = name.startswith("docs/")
        for line in bare_names(text, in_docs):
            problems.append(f"{name}:{line}: names the method file without docs/ (docs/method.md)")
    return problems


@pytest.fixture(scope="module")
def doc() -> MethodDoc:
    return parse_method(METHOD.read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def sources() -> dict[str, str]:
    return {
        p.relative_to(ROOT).as_posix(): p.read_text(encoding="utf-8", errors="replace")
        for p in source_files()
    }


def test_sections_keep_their_numbers_and_meaning(doc: MethodDoc) -> None:
    assert doc.sections == SECTION_TITLES


def test_labels_m1_to_m12_are_each_defined_once_in_their_section(doc: MethodDoc) -> None:
    assert doc.label_order == sorted(LABEL_SECTIONS), "labels out of order or repeated"
    assert doc.labels == {k: [s] for k, s in LABEL_SECTIONS.items()}


def test_every_citation_in_the_sources_resolves(doc: MethodDoc, sources: dict[str, str]) -> None:
    assert check(doc, sources) == []


def test_the_scan_sees_the_citations(sources: dict[str, str]) -> None:
    # The repository cites the document about a hundred times; a scan that finds
    # few citations has lost its files or its patterns, and would pass vacuously.
    sections = sum(1 for t in sources.values() for _ in section_citations(t))
    labels = sum(1 for t in sources.values() for _ in label_citations(t))
    assert sections >= 60, sections
    assert labels >= 50, labels
    assert "crates/gvs-core/src/statics.rs" in sources
    assert "python/rdsr/robots/rdsr_2module.toml" in sources


def test_the_check_reports_undefined_sections_labels_and_names(doc: MethodDoc) -> None:
    # Built at run time so that this file itself cites nothing undefined.
    bad = {
        "a.rs": f"//! Estimation (docs/method.md section {9}, M{10}).\n",
        "b.py": f"# see docs/method.md\n# sections 6, {8}\n",
        "c.rs": f"/// the step (M{2})-(M{14}) and (M{13})\n",
        "d.py": f"# docs/method.md section {4}, M{11}\n",
        "e.md": f"as {'METHOD'}.md says; see [x]({'method'}.md)\n",
        "docs/f.md": f"[docs/method.md]({'method'}.md) section {6}\n",
    }
    problems = check(doc, bad)
    assert problems == [
        f"a.rs:1: cites docs/method.md section {9}, not defined",
        "a.rs:1: cites section 9 with M10, but M10 is defined in section 5",
        f"b.py:1: cites docs/method.md section {8}, not defined",
        f"c.rs:1: cites label M{13}, not defined in docs/method.md",
        f"c.rs:1: cites label M{14}, not defined in docs/method.md",
        f"c.rs:1: cites label M{13}, not defined in docs/method.md",
        "d.py:1: cites section 4 with M11, but M11 is defined in section 6",
        "e.md:1: names the method file without docs/ (docs/method.md)",
        "e.md:1: names the method file without docs/ (docs/method.md)",
    ]
