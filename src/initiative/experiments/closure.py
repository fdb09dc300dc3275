"""A cell's files as its imports say it ran them: the recorded fingerprint, completed.

Why: a worker hides the robot modules of its previous cell (``fingerprint.fresh_robot_modules``) and gives the
same module object back when it is imported again, *without running it again*, so the modules that one imports at
its top level never re-enter ``sys.modules``. A GAP cell that was not a worker's first therefore records
``robots/gap/robot.py`` but not ``robots/gap/planner.py``, which it ran (and a SLaTe-PRO cell misses
``robots/graphnet.py``): an edit to either would leave those cells "current". Until the recording itself is
complete (a change to ``fingerprint.py``, which every cell imports, so one that recomputes every cell), reuse is
decided here on the recorded files plus their *top-level* import closure within the package: the imports a module
runs when it is first executed (class bodies and ``if``/``try`` blocks included, function bodies not). A
function-local import runs again whenever its function does, so what a cell ran that way is in its record already.

A file in that closure but not in the record has no recorded hash, so its content when the cell ran is read from
git at the commit in the cell's code version (``0.2.0+gHASH``: the last commit that changed ``src/``). A cell that
ran on uncommitted code, or whose commit git cannot show, is stale unless its code version is the installed one
(an installed package without git changes its files only with its version).
"""

from __future__ import annotations

import ast
import hashlib
import re
import subprocess
from contextlib import contextmanager
from functools import lru_cache
from pathlib import Path
from typing import Collection, Iterable, Iterator, Mapping

from . import fingerprint as F

_SHA = re.compile(r"\+g([0-9a-f]{7,40})(\.dirty)?")


def _module_file(name: str, root: Path) -> str | None:
    """``initiative.robots.gap.planner`` -> ``robots/gap/planner.py`` (or the package's ``__init__.py``)."""
    if name != F.PACKAGE and not name.startswith(F.PACKAGE + "."):
        return None
    parts = name.split(".")[1:]
    for rel in ("/".join(parts) + ".py", "/".join([*parts, "__init__.py"])):
        if (root / rel).is_file():
            return rel
    return None


def _module_name(rel: str) -> tuple[str, bool]:
    """``robots/gap/planner.py`` -> (``initiative.robots.gap.planner``, is a package)."""
    parts = rel[:-3].split("/")
    pkg = parts[-1] == "__init__"
    if pkg:
        parts = parts[:-1]
    return ".".join([F.PACKAGE, *parts]), pkg


def _top_level_imports(body: list[ast.stmt]) -> Iterable[ast.Import | ast.ImportFrom]:
    """The import statements a module runs when it is executed: not those inside a function."""
    for node in body:
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        elif isinstance(node, ast.If) and _type_checking(node.test):  # never runs
            yield from _top_level_imports(node.orelse)
        else:
            for field in ("body", "orelse", "finalbody", "handlers", "cases"):
                inner = getattr(node, field, None)
                if isinstance(inner, list):
                    yield from _top_level_imports([n for n in inner if isinstance(n, ast.AST)])


def _type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _imported_names(rel: str, root: Path) -> set[str]:
    """Every module name a package file imports at its top level (parents included: ``a.b.c`` runs ``a.b``)."""
    try:
        tree = ast.parse((root / rel).read_text(encoding="utf-8"))
    except (OSError, SyntaxError, ValueError):
        return set()
    name, is_pkg = _module_name(rel)
    package = name if is_pkg else name.rpartition(".")[0]
    out: set[str] = set()
    for node in _top_level_imports(tree.body):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        else:
            if node.level:
                base_parts = package.split(".")
                base_parts = base_parts[:len(base_parts) - (node.level - 1)]
                base = ".".join(base_parts + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            out.add(base)
            out.update(f"{base}.{a.name}" for a in node.names)  # ``from . import planner``: a submodule
    parents = {".".join(n.split(".")[:i]) for n in out for i in range(1, n.count(".") + 1)}
    return out | parents


@lru_cache(maxsize=4)
def _graph(root: str) -> dict[str, frozenset[str]]:
    base = Path(root)
    graph = {}
    for p in sorted(base.rglob("*.py")):
        rel = p.relative_to(base).as_posix()
        deps = {_module_file(n, base) for n in _imported_names(rel, base)}
        graph[rel] = frozenset(d for d in deps if d is not None and d != rel)
    return graph


def needed_files(recorded: Iterable[str], root: str | Path | None = None) -> set[str]:
    """The recorded files and their top-level import closure within the package (see the module docstring)."""
    base = Path(root) if root is not None else F.PACKAGE_DIR
    graph = _graph(str(base))
    seen = set(recorded)
    todo = [r for r in seen if r.endswith(".py")]
    while todo:
        todo += [d for d in graph.get(todo.pop(), ()) if d not in seen]
        seen.update(todo)
    return seen


def _git(*args: str) -> str | None:
    try:
        r = subprocess.run(["git", "-C", str(F.PACKAGE_DIR), *args], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        return None
    return r.stdout if r.returncode == 0 else None


@lru_cache(maxsize=64)
def _blobs_at(sha: str) -> dict[str, str] | None:
    """``{package-relative path: git blob id}`` of the package at commit ``sha``; None when git cannot tell. Run
    from the package directory, ``ls-tree`` names each path relative to it."""
    listing = _git("ls-tree", "-r", sha, "--", ".")
    if listing is None:
        return None
    out = {}
    for line in listing.splitlines():
        meta, _, path = line.partition("\t")
        fields = meta.split()
        if len(fields) == 3 and fields[1] == "blob":
            out[path] = fields[2]
    return out


def _blob_id(path: Path) -> str | None:
    try:
        data = path.read_bytes()
    except OSError:
        return None
    return hashlib.sha1(b"blob %d\0" % len(data) + data).hexdigest()


def unrecorded_changes(rec: Mapping, installed_code: str | None = None) -> list[str] | None:
    """The files a cell needs (:func:`needed_files`) but did not record that differ now from the code it ran
    (``[]``: none); None when that code cannot be told (then the caller treats the cell as stale)."""
    fp = rec.get("fingerprint")
    if not isinstance(fp, dict) or not fp:
        return []  # no fingerprint: the code version alone decides (experiments/sweep.stale_code)
    extra = sorted(needed_files(fp) - set(fp))
    if not extra:
        return []
    code = str(rec.get("code_version") or "")
    m = _SHA.search(code)
    blobs = _blobs_at(m.group(1)) if m and not m.group(2) else None
    if blobs is None:
        return [] if installed_code is not None and code == installed_code else None
    return [rel for rel in extra if blobs.get(rel) is None or blobs[rel] != _blob_id(F.PACKAGE_DIR / rel)]


def closure_stale(rec: Mapping, installed_code: str | None = None) -> str | None:
    """Why a finished cell's unrecorded files make it stale (None when they do not)."""
    changed = unrecorded_changes(rec, installed_code)
    if changed is None:
        return (f"needs files it did not record and its code {rec.get('code_version')} cannot be read back "
                "(uncommitted, or no git)")
    if changed:
        return f"changed since it ran (not recorded, imported by what it ran): {', '.join(changed[:3])}"
    return None


def set_aside_stale(out_dir: str | Path, installed_code: str | None = None, log=None,
                    only: Collection[str] | None = None) -> list[str]:
    """Move the finished cells of ``out_dir/cells`` that :func:`closure_stale` finds stale to
    ``out_dir/cells/stale/`` (kept, not deleted), so that the next run recomputes them; return their ids.
    ``only``: the ids of the cells this run will compute; any other cell stays where it is (a run over other
    households or options leaves a shared store's other cells alone)."""
    import json

    cells = Path(out_dir) / "cells"
    moved = []
    for p in sorted(cells.glob("*.json")) if cells.is_dir() else []:
        if only is not None and p.stem not in only:
            continue
        try:
            rec = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue  # sweep.finished_cells names a malformed file
        why = closure_stale(rec, installed_code) if isinstance(rec, dict) else None
        if why:
            (cells / "stale").mkdir(exist_ok=True)
            p.replace(cells / "stale" / p.name)
            moved.append(p.stem)
            if log is not None:
                log(f"{p.stem}: {why}; recomputed (the old file is in {cells / 'stale'})")
    return moved


def widened(fp: Mapping[str, str]) -> dict[str, str]:
    """A recorded fingerprint with its unrecorded needed files added at their current hashes (for
    ``fingerprints.json``, so that ``scripts/release_check.py`` sees every file a cell depends on)."""
    out = dict(fp)
    for rel in sorted(needed_files(fp) - set(fp)):
        try:
            out[rel] = F.file_sha256(F.PACKAGE_DIR / rel)
        except OSError:
            out[rel] = "gone"
    return out


def run_current_cells(cells: list[dict], out: str | Path, log=None, **kw) -> dict[str, dict]:
    """``sweep.run_cells`` that reuses only current cells: the code version and fingerprint checked
    (``code=``), the data version of each cell's household checked (``data_versions=``, read from the cells'
    data unless given: a cell id leaves its data out, so a set regenerated into an old folder must not reuse
    the old set's cells), and the cells this module finds stale set aside first."""
    from .runner import code_version
    from .sweep import run_cells

    code = code_version()
    if "data_versions" not in kw:
        kw["data_versions"] = cell_data_versions(cells)
    set_aside_stale(out, code, log, only={c["id"] for c in cells})
    recs = run_cells(cells, out, code=code, log=log, **kw)
    if _collected is not None:
        # by folder too: two experiments' folders may hold cells of one id (households named alike in other sets)
        _collected.update({(str(out), c["id"]): recs[c["id"]] for c in cells if c["id"] in recs})
    return recs


def cell_data_versions(cells: list[dict]) -> dict[str, str]:
    """Household key -> data version of the households the cells run on (one data root per pool: the
    generated experiments each keep their own folder)."""
    from ..data.paths import load_households

    roots: dict[str, set[str]] = {}
    for c in cells:
        roots.setdefault(str(c["data"]), set()).add(str(c["household"]))
    if len(roots) > 1:
        raise ValueError(f"cells of one pool read {len(roots)} data roots: {sorted(roots)}")
    return {h.key: h.data_version for root, keys in roots.items() for h in load_households(sorted(keys), Path(root))}


_collected: dict[tuple[str, str], dict] | None = None


@contextmanager
def collected_cells() -> Iterator[dict[tuple[str, str], dict]]:
    """Every cell record :func:`run_current_cells` returns inside the block, by (folder, id): what a part of the reproduce
    that runs its cells through several experiments (``--generated``) cost, for the report's header."""
    global _collected
    outer, _collected = _collected, {}
    try:
        yield _collected
    finally:
        if outer is not None:
            outer.update(_collected)
        _collected = outer
