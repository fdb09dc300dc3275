"""scripts/release_check.py: fails when src/ changed after the reproduce that docs/results/report.md records."""

from __future__ import annotations

import importlib.util
import subprocess
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parent.parent / "scripts" / "release_check.py"
spec = importlib.util.spec_from_file_location("release_check", SCRIPT)
release_check = importlib.util.module_from_spec(spec)
spec.loader.exec_module(release_check)


def git(repo: Path, *args: str) -> str:
    return subprocess.run(["git", "-C", str(repo), "-c", "user.name=t", "-c", "user.email=t@t", *args],
                          check=True, capture_output=True, text=True).stdout.strip()


@pytest.fixture
def repo(tmp_path: Path) -> Path:
    git(tmp_path, "init", "-q")
    (tmp_path / "src").mkdir()
    (tmp_path / "src" / "a.py").write_text("x = 1\n")
    git(tmp_path, "add", ".")
    git(tmp_path, "commit", "-qm", "code")
    return tmp_path


def write_report(repo: Path, code: str) -> None:
    d = repo / "docs" / "results"
    d.mkdir(parents=True, exist_ok=True)
    (d / "report.md").write_text(f"# report\n\n- code version: {code}; data version: x-v1+sha256:ab\n")
    git(repo, "add", ".")
    git(repo, "commit", "-qm", "report")


def test_current_when_only_docs_changed_since(repo):
    sha = git(repo, "log", "-1", "--format=%h", "--abbrev=12", "--", "src")
    write_report(repo, f"0.1.0+g{sha}")
    assert release_check.check(repo)[0] == 0


def test_fails_when_src_changed_after_the_reproduce(repo):
    sha = git(repo, "log", "-1", "--format=%h", "--abbrev=12", "--", "src")
    write_report(repo, f"0.1.0+g{sha}")
    (repo / "src" / "a.py").write_text("x = 2\n")
    status, line = release_check.check(repo)
    assert status == 1 and "uncommitted" in line
    git(repo, "commit", "-qam", "change the code")
    status, line = release_check.check(repo)
    assert status == 1 and "1 commit(s) changed src/" in line and "change the code" in line


@pytest.mark.parametrize("code, status", [("0.1.0+g0123456789ab.dirty.abcd", 1), ("0.1.0", 2),
                                          ("0.1.0+gdeadbeefdead", 2)])
def test_a_version_that_names_no_usable_commit(repo, code, status):
    write_report(repo, code)
    assert release_check.check(repo)[0] == status


def test_a_report_without_the_version_line(repo):
    (repo / "docs" / "results").mkdir(parents=True)
    (repo / "docs" / "results" / "report.md").write_text("# report\n")
    assert release_check.check(repo)[0] == 2


def write_fingerprints(repo: Path, cells: dict[str, list[str]]) -> None:
    import hashlib
    import json

    pkg = repo / "src" / "initiative"
    files = {rel: hashlib.sha256((pkg / rel).read_bytes()).hexdigest() for fs in cells.values() for rel in fs}
    sets, index, names = [], {}, {}
    for name, fs in cells.items():
        key = tuple(sorted(fs))
        index.setdefault(key, len(sets))
        if len(sets) == index[key]:
            sets.append(list(key))
        names[name] = index[key]
    d = repo / "docs" / "results"
    d.mkdir(parents=True, exist_ok=True)
    (d / "fingerprints.json").write_text(json.dumps({"format": 1, "package": "src/initiative", "files": files,
                                                     "sets": sets, "cells": names}))


@pytest.fixture
def fp_repo(repo):
    pkg = repo / "src" / "initiative" / "robots"
    pkg.mkdir(parents=True)
    for name in ("loop.py", "robots/oracle.py", "robots/gap.py", "robots/unused.py"):
        (repo / "src" / "initiative" / name).write_text(f"# {name}\n")
    git(repo, "add", ".")
    git(repo, "commit", "-qm", "package")
    write_report(repo, "0.1.0+g0123456789ab")  # a commit this repository lacks: the fingerprints decide
    write_fingerprints(repo, {"paper_table2/oracle/scripted/A/seed0": ["loop.py", "robots/oracle.py"],
                              "paper_table2/gap/scripted/A/seed0": ["loop.py", "robots/gap.py"],
                              "paper_table2/gap/scripted/A/seed1": ["loop.py", "robots/gap.py"]})
    return repo


def test_fingerprints_name_the_stale_cells(fp_repo):
    pkg = fp_repo / "src" / "initiative"
    assert release_check.check(fp_repo)[0] == 0
    (pkg / "robots" / "unused.py").write_text("# changed, imported by no cell\n")
    git(fp_repo, "commit", "-qam", "unused")
    status, line = release_check.check(fp_repo)
    assert status == 0 and "results current" in line
    (pkg / "robots" / "gap.py").write_text("# changed\n")
    status, line = release_check.check(fp_repo)
    assert status == 1 and "2 of 3 cell(s) stale" in line and "robots/gap.py" in line
    assert "paper_table2/gap/scripted (A seed0, A seed1)" in line and "oracle" not in line


def test_a_broken_fingerprints_file_cannot_tell(fp_repo):
    (fp_repo / "docs" / "results" / "fingerprints.json").write_text("{")
    assert release_check.check(fp_repo)[0] == 2
