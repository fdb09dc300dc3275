"""The code cites only documents in the repository.

A docstring or comment that says "see X" must name something a reader of the checkout (or of the wheel's
sources) can open. The project's design notes live outside the repository, so a bare ``DESIGN.md`` (or
``DESIGN "section"``) citation, or a path such as ``shared/notes/...``, points at nothing; the contracts they
hold are on the docs pages (docs/loop.md, docs/protocols.md, docs/metrics.md, docs/isolation.md, ...).
A citation of the reference harness's own design document is an external citation, like a paper's, and says
whose it is ("its DESIGN", "the reference's DESIGN", "Maithili/GAP DESIGN.md").

ruff itself runs in CI (.ci/run); it is not repeated here.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SOURCE_DIRS = ("src", "tests", "benchmarks", "scripts")

# A path with at least one folder that ends in .md, or anything under docs/ ("docs/reference/results.schema.json").
_PATH = re.compile(r"(?<![\w/.*{}-])((?:\.\./)*[\w.*{}-]+(?:/[\w.*{}-]+)*/[\w.*{}-]+\.md|docs/[\w./*{}-]*[\w*}])"
                   r"(?![\w/*{}-])")
# The project's design document, named bare.
_DESIGN = re.compile(r"\bDESIGN\b(?:\.md)?")
# Words before DESIGN that make it the reference harness's document, not ours.
_THEIRS = re.compile(r"(?:\bits|reference's|reference harness's|Maithili/GAP(?:'s)?)\s*$")
# Output names in usage text (OUT/beyond.md: the file a run writes under --out), not citations.
_PLACEHOLDER = re.compile(r"^[A-Z][A-Z_]*/")

# Files other branches are rewriting as this check lands; their citations are fixed at the merge. An entry
# here that no longer has a bad citation fails the test below, so the list can only shrink.
PENDING = {
    "src/initiative/experiments/paper.py",  # shared/notes/reference-harness.md; "(DESIGN 13 A)" is the reference's
    "src/initiative/robots/nopa.py",  # "(DESIGN §10a.5)" is the reference's: say "its DESIGN"
    "src/initiative/robots/slatepro.py",  # notes/slatepro.md: docs/baselines.md holds the account
}


def bad_citations(text: str, here: Path, root: Path = ROOT) -> list[str]:
    """``line: citation`` for each cited document that is not in the repository under ``root``."""
    found = []
    for n, line in enumerate(text.splitlines(), 1):
        for m in _PATH.finditer(line):
            cited = m.group(1).rstrip(".")
            if "{" in cited or "*" in cited or _PLACEHOLDER.match(cited):
                continue
            if cited.startswith("../") or not any((base / cited).exists() for base in (root, root / "docs", here.parent)):
                found.append(f"{n}: {cited}")
        for m in _DESIGN.finditer(line):
            if _THEIRS.search(line[:m.start()]):
                continue
            if not (root / "DESIGN.md").exists():
                found.append(f"{n}: {m.group(0)} (the design notes are not in the repository; cite the docs page)")
    return found


def _sources() -> list[Path]:
    return sorted(p for d in SOURCE_DIRS for p in (ROOT / d).rglob("*.py") if "__pycache__" not in p.parts)


def test_sources_cite_only_documents_in_the_repository():
    problems = []
    for p in _sources():
        rel = p.relative_to(ROOT).as_posix()
        if rel in PENDING or p == Path(__file__).resolve():  # this file quotes bad citations as examples
            continue
        problems += [f"{rel}:{c}" for c in bad_citations(p.read_text(encoding="utf-8"), p)]
    assert not problems, "cites a document that is not in the repository:\n" + "\n".join(problems)


@pytest.mark.parametrize("rel", sorted(PENDING))
def test_pending_entries_still_need_fixing(rel):
    p = ROOT / rel
    assert p.exists() and bad_citations(p.read_text(encoding="utf-8"), p), \
        f"{rel} cites only documents in the repository now: remove it from PENDING in tests/test_static.py"


def test_the_check_catches_what_it_should(tmp_path):
    """A checker that passes everything would pass the tree too: it must flag these and pass the others."""
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "loop.md").write_text("# loop\n")
    here = tmp_path / "src" / "m.py"
    bad = ["the rules (DESIGN.md)", 'as DESIGN "Two protocols" says', "see shared/notes/reference-harness.md",
           "docs/gone.md has it", "(../shared/notes/deps.md)", "docs/reference/missing.json"]
    good = ["see docs/loop.md.", "its DESIGN §13", "the reference's DESIGN", "Maithili/GAP DESIGN.md section 13",
            "writes OUT/beyond.md", "docs/{page}", "docs/tuning/x*.md", "a DESIGNER", "loop.md#one-day"]
    for line in bad:
        assert bad_citations(line, here, tmp_path), line
    for line in good:
        assert not bad_citations(line, here, tmp_path), line
