"""Tests find the data the way users do: a relative $INITIATIVE_DATA means the folder the process started in,
whatever folder the code is in later; the skip summary says how to run what was skipped."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

from initiative.data import paths
from initiative.data.paths import resolve_data_root

ROOT = Path(__file__).resolve().parent.parent


def _tiny_root(where: Path) -> Path:
    (where / "householdA").mkdir(parents=True)
    (where / "householdA" / "meta.json").write_text("{}")
    return where


def test_a_relative_data_variable_is_resolved_against_the_start_folder(tmp_path, monkeypatch):
    start, elsewhere = tmp_path / "start", tmp_path / "elsewhere"
    _tiny_root(start / "data")
    elsewhere.mkdir()
    monkeypatch.setattr(paths, "START_DIR", start)
    monkeypatch.setenv("INITIATIVE_DATA", "data")
    monkeypatch.chdir(elsewhere)  # no data here: a lookup against the current folder would fail
    assert resolve_data_root() == start / "data"
    monkeypatch.delenv("INITIATIVE_DATA")  # the folder-change guard (tests/conftest.py) checks after the test


def test_the_conftest_makes_the_data_variable_absolute_before_any_test(data_root):
    value = os.environ["INITIATIVE_DATA"]
    assert Path(value).is_absolute(), value


INNER = '''
import os
from pathlib import Path

def test_absolute():
    assert Path(os.environ["INITIATIVE_DATA"]).is_absolute()
    assert Path(os.environ["INITIATIVE_DATA"], "householdA", "meta.json").exists()

def test_changes_folder_with_a_relative_path(monkeypatch, tmp_path):
    monkeypatch.setenv("INITIATIVE_DATA", "relative/data")
    monkeypatch.chdir(tmp_path)

def test_needs_data(data_root):
    pass
'''


def _inner_pytest(tmp_path: Path, env_data: str | None) -> subprocess.CompletedProcess:
    shutil.copy(ROOT / "tests" / "conftest.py", tmp_path / "conftest.py")
    (tmp_path / "test_inner.py").write_text(INNER)
    env = {k: v for k, v in os.environ.items() if k not in ("INITIATIVE_DATA", "INITIATIVE_REQUIRE_DATA")}
    env["PYTHONPATH"] = str(ROOT / "src")
    if env_data is not None:
        env["INITIATIVE_DATA"] = env_data
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-m", "not slow",
                           "test_inner.py"],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)


def test_a_relative_path_works_and_a_folder_change_with_a_relative_path_fails(tmp_path):
    _tiny_root(tmp_path / "d")
    r = _inner_pytest(tmp_path, "d")
    out = r.stdout + r.stderr
    assert "test_inner.py::test_absolute" not in out.split("short test summary")[-1], out
    assert "FAILED test_inner.py::test_changes_folder_with_a_relative_path" in out, out
    assert "is relative: make it absolute first" in out, out
    assert "1 failed, 2 passed" in out, out


def test_the_skip_summary_prints_the_command_that_runs_the_skipped_tests(tmp_path):
    r = _inner_pytest(tmp_path, None)
    out = r.stdout + r.stderr
    line = next((x for x in out.splitlines() if "skipped for want of the HOMER+ data" in x), None)
    assert line is not None, out
    assert "run them with: INITIATIVE_DATA=/" in line, line
    assert line.endswith("python -m pytest -q -p no:cacheprovider -m 'not slow' test_inner.py"), line
