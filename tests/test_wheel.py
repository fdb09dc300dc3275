"""The wheel holds every file the package reads at run time (the generator's activity library behind the
embedded household, py.typed): a file under src/initiative that is not Python must be listed in
pyproject's package-data, or an installed package would miss it. (.ci/run installs the wheel into a fresh venv
and runs the quick start from it.)"""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _data_files() -> set[str]:
    src = ROOT / "src"
    return {str(p.relative_to(src)) for p in (src / "initiative").rglob("*")
            if p.is_file() and p.suffix not in (".py", ".pyc") and "__pycache__" not in p.parts}


@pytest.mark.slow
def test_the_wheel_holds_every_data_file_of_the_package(tmp_path):
    pytest.importorskip("build")
    tree = tmp_path / "tree"  # a copy: setuptools writes build/ and *.egg-info beside the sources
    shutil.copytree(ROOT / "src", tree / "src", ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy(ROOT / name, tree / name)
    r = subprocess.run([sys.executable, "-m", "build", "--wheel", "--no-isolation", "--skip-dependency-check",
                        "--outdir", str(tmp_path), str(tree)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    (wheel,) = tmp_path.glob("initiative-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    assert _data_files(), "no data files found: the test looks in the wrong place"
    missing = sorted(_data_files() - names)
    assert not missing, f"not in the wheel (add them to [tool.setuptools.package-data]): {missing}"
    assert "initiative/data/generator/activities.yaml" in names and "initiative/cli/__init__.py" in names
