"""What a closed-loop cell ran: the code it imported, the libraries and the machine.

A cell is reused only when its *fingerprint* still holds: the sha256 of every ``initiative`` source file that
was imported while it ran (``sys.modules`` after the cell, restricted to the package) and of the package's data
files, is what the installed files hash to now. A change to a file the cell never imported cannot change its
figures, so the cell is kept; a change to one that it imported recomputes it. The list is conservative: a
module imported but not used counts too. A worker process runs many cells, so before each cell the robot
modules an earlier cell imported are dropped from ``sys.modules`` (:func:`fresh_robot_modules`); otherwise a
Markov cell run after a GAP cell in the same worker would list GAP's files and go stale with them. Hidden, not
unloaded: importing one again gives back the same module object. Cells run in the calling process
(``--jobs 1``) keep its modules as they are, so their lists may be supersets: still conservative, only less
selective.
"""

from __future__ import annotations

import hashlib
import os
import platform
import sys
from functools import lru_cache
from pathlib import Path
from typing import Iterable, Mapping

PACKAGE = "initiative"
PACKAGE_DIR = Path(__file__).resolve().parent.parent
# data files every cell may read (not modules, so not in sys.modules)
DATA_FILES = ("data/generator/activities.yaml",)
# robot implementation modules (those the registry names, and their subpackages) are hidden before a cell; the
# shared ones (base, predict, spec, registry, models ...) stay, so they count for every later cell: conservative
ROBOT_IMPLEMENTATIONS = ("gap", "nopa", "nothing", "oracle", "plain_llm", "simple", "slatepro", "streak",
                         "routine_oracle", "graphnet")


def file_sha256(path: str | os.PathLike) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _rel(path: str | os.PathLike) -> str | None:
    """``path`` relative to the package directory (``robots/gap/robot.py``), or None outside it."""
    try:
        return Path(path).resolve().relative_to(PACKAGE_DIR).as_posix()
    except (ValueError, OSError):
        return None


def imported_files(modules: Mapping[str, object] | None = None) -> list[str]:
    """The package's source files among the loaded modules, relative to the package, sorted."""
    modules = dict(sys.modules if modules is None else modules)
    out = set()
    for name, mod in modules.items():
        if name != PACKAGE and not name.startswith(PACKAGE + "."):
            continue
        f = getattr(mod, "__file__", None)
        rel = _rel(f) if f else None
        if rel is not None and rel.endswith(".py"):
            out.add(rel)
    return sorted(out)


def fingerprint(modules: Mapping[str, object] | None = None) -> dict[str, str]:
    """``{package-relative path: sha256}`` of every imported package source file and the package's data files."""
    files = imported_files(modules) + [f for f in DATA_FILES if (PACKAGE_DIR / f).is_file()]
    out = {}
    for rel in sorted(set(files)):
        try:
            out[rel] = file_sha256(PACKAGE_DIR / rel)
        except OSError:  # replaced while the cell ran (a checkout moved): no hash matches it, so it is stale
            out[rel] = "gone"
    return out


def changed_files(recorded: Mapping[str, str], root: str | os.PathLike | None = None) -> list[str]:
    """The recorded files whose content differs now (or that are gone), under ``root`` (default: the package)."""
    base = Path(root) if root is not None else PACKAGE_DIR
    out = []
    for rel, sha in recorded.items():
        p = base / rel
        try:
            if file_sha256(p) != sha:
                out.append(rel)
        except OSError:
            out.append(rel)
    return out


class _Stash:
    """A meta-path finder that gives back a hidden module object when it is imported again: the same object, so its
    caches (GAP's sentence model) and the identity of its classes survive, while ``sys.modules`` after a cell
    lists only what that cell imported."""

    def __init__(self) -> None:
        self.modules: dict[str, object] = {}

    def find_spec(self, name, path=None, target=None):
        mod = self.modules.pop(name, None)
        if mod is None:
            return None
        import importlib.util

        return importlib.util.spec_from_loader(name, _Restore(mod), is_package=hasattr(mod, "__path__"))


class _Restore:
    def __init__(self, mod) -> None:
        self.mod = mod

    def create_module(self, spec):
        return self.mod

    def exec_module(self, module) -> None:  # already executed, once, when first imported
        pass


_STASH = _Stash()


def fresh_robot_modules() -> None:
    """Hide the robot implementation modules an earlier cell of this process imported, so that the next cell's
    fingerprint lists only those it imports itself; an import gives back the same module object (``_Stash``)."""
    if _STASH not in sys.meta_path:
        sys.meta_path.insert(0, _STASH)
    prefixes = tuple(f"initiative.robots.{m}" for m in ROBOT_IMPLEMENTATIONS)
    for name in [n for n in sys.modules if n in prefixes or n.startswith(tuple(p + "." for p in prefixes))]:
        _STASH.modules[name] = sys.modules.pop(name)


def factory_source_sha256(robot: str) -> dict | None:
    """For a ``module:factory`` robot outside the registry: its module's file and sha256 (None for a named one)."""
    from .. import robots as R

    if R.canonical(robot) in R.ROBOTS or ":" not in robot:
        return None
    mod = sys.modules.get(robot.partition(":")[0])
    f = getattr(mod, "__file__", None)
    if not f or not Path(f).is_file():
        return {"module": robot.partition(":")[0], "file": None, "sha256": None}
    return {"module": robot.partition(":")[0], "file": str(Path(f).resolve()), "sha256": file_sha256(f)}


# ---------------------------------------------------------------------------------------------------------
# the libraries and the machine


@lru_cache(maxsize=1)
def environment() -> dict:
    """Library versions and CPU facts that move a learned robot's floating point (issue 36): python, platform,
    numpy, torch (if loaded), the BLAS/OpenMP libraries in use (threadpoolctl), the CPU model and flags."""
    import numpy as np

    env: dict = {"python": platform.python_version(), "platform": platform.platform(),
                 "machine": platform.machine(), "cpus": os.cpu_count(), "numpy": np.__version__}
    torch = sys.modules.get("torch")
    if torch is not None:
        env["torch"] = torch.__version__
        try:
            env["torch_threads"] = torch.get_num_threads()
            env["torch_deterministic"] = bool(torch.are_deterministic_algorithms_enabled())
        except Exception:  # pragma: no cover - a torch without these
            pass
    env["blas"] = _blas()
    env.update(_cpu())
    return env


def _blas() -> list[dict]:
    try:
        from threadpoolctl import threadpool_info
    except ImportError:  # pragma: no cover - threadpoolctl ships with scikit-learn/joblib installs
        return []
    keep = ("user_api", "internal_api", "version", "num_threads", "architecture")
    return [{k: i.get(k) for k in keep if i.get(k) is not None} for i in threadpool_info()]


# the flags that decide which SIMD kernels BLAS and torch pick (and so their rounding)
_FLAGS = ("sse4_2", "avx", "avx2", "fma", "avx512f", "avx512_bf16", "avx512_vnni", "amx_tile", "neon", "asimd", "sve")


def _cpu(path: str = "/proc/cpuinfo") -> dict:
    try:
        text = Path(path).read_text(encoding="utf-8", errors="replace")
    except OSError:
        return {"cpu_model": platform.processor() or None}
    model, flags = None, set()
    for line in text.splitlines():
        key, _, value = line.partition(":")
        key = key.strip().lower()
        if key in ("model name", "hardware", "cpu model") and model is None:
            model = value.strip()
        elif key in ("flags", "features") and not flags:
            flags = set(value.split())
    return {"cpu_model": model or platform.processor() or None, "cpu_flags": [f for f in _FLAGS if f in flags]}


def deterministic_torch(load: bool = False) -> None:
    """Ask torch for its deterministic kernels (on CPU the same kernels: docs/howto/reproduce-a-figure.md;
    warn_only so that an op without a deterministic version still runs). Without ``load`` only where torch is
    loaded already, so that a run of the Oracle never imports it."""
    torch = sys.modules.get("torch")
    if torch is None and load:
        try:
            import torch
        except ImportError:  # pragma: no cover - torch is a dependency
            return
    if torch is None:
        return
    try:
        torch.use_deterministic_algorithms(True, warn_only=True)
    except Exception:  # pragma: no cover - an old torch
        pass


def group_sets(cells: Mapping[str, Iterable[str]]) -> dict:
    """``{label: files}`` -> ``{"sets": [[files]], "cells": {label: index}}`` (cells share a few file sets)."""
    sets: list[list[str]] = []
    index: dict[tuple, int] = {}
    out: dict[str, int] = {}
    for label, files in sorted(cells.items()):
        key = tuple(sorted(files))
        if key not in index:
            index[key] = len(sets)
            sets.append(list(key))
        out[label] = index[key]
    return {"sets": sets, "cells": out}
