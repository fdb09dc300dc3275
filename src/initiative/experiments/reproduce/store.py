"""The cells a published report was built from, kept beside it (``docs/results/cells``), so that a fresh clone's
``initiative reproduce --reuse docs/results/cells`` recomputes only the cells whose code changed.

A reproduce is resumable from its own ``OUT/cells``, but that folder stays on the machine that ran it: without
the store, a change to one robot on another checkout means every cell again (hours on 2 cores). The store holds
each finished cell file byte for byte, gzip-compressed (``ID.json.gz`` at its top, no timestamp in the gzip header, so the
same cell is the same bytes), and Table I's offline evaluations under ``offline/``. Unpacking only fills
``OUT``; whether a cell is reused is decided as for any cell there, by its fingerprint (every package file it
imported unchanged), its data version and its format, so a stored cell is never trusted more than one computed
on this machine.
"""

from __future__ import annotations

import gzip
import json
import zlib
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from ...atomic import atomic_write
from ...errors import UsageError

SUFFIX = ".json.gz"
# (folder under OUT, folder under the store): the cells at the store's top, Table I's offline results below it
KINDS = (("cells", "."), ("offline", "offline"))


@dataclass
class Packed:
    written: int = 0
    unchanged: int = 0
    removed: int = 0
    unplanned: int = 0  # OUT cells that are not the report's (another plan's leftovers): left out of the store
    skipped: list[str] = field(default_factory=list)  # OUT files that are not JSON: left out, named


@dataclass
class Unpacked:
    copied: int = 0
    present: int = 0  # already in OUT (OUT's own file wins: it may be newer)
    bad: list[str] = field(default_factory=list)  # stored files that do not decompress to JSON: named, not copied


def _compress(raw: bytes) -> bytes:
    return gzip.compress(raw, compresslevel=9, mtime=0)


def pack(out: str | Path, store: str | Path, prune: bool = True, cell_ids: Iterable[str] | None = None) -> Packed:
    """Copy ``OUT/cells/*.json`` and ``OUT/offline/*.json`` into ``store``; with ``prune``, drop stored files that
    ``OUT`` no longer has, so that the store is exactly the cells of the report written from ``OUT``.

    ``cell_ids``: the report's own cells (its results.json's ``cell_ids``). An output folder also keeps cells of
    earlier plans (a chain step whose options changed leaves its old cell behind); given the ids, those are left
    out (and pruned from the store)."""
    wanted = None if cell_ids is None else set(cell_ids)
    out, store = Path(out), Path(store)
    if not (out / "cells").is_dir():
        raise UsageError(f"{out}: not a reproduce output folder (no cells/ in it)")
    res = Packed()
    for src_name, dst_name in KINDS:
        src, dst = out / src_name, store / dst_name
        keep: set[str] = set()
        for p in sorted(src.glob("*.json")) if src.is_dir() else []:
            if wanted is not None and src_name == "cells" and p.stem not in wanted:
                res.unplanned += 1
                continue
            raw = p.read_bytes()
            try:
                json.loads(raw)
            except ValueError:
                res.skipped.append(f"{p}: not a JSON file (an unfinished write?), left out of the store")
                continue
            target = dst / (p.stem + SUFFIX)
            keep.add(target.name)
            if target.is_file() and _read(target) == raw:
                res.unchanged += 1
                continue
            dst.mkdir(parents=True, exist_ok=True)
            atomic_write(target, _compress(raw))
            res.written += 1
        if prune and dst.is_dir():
            for q in sorted(dst.glob("*" + SUFFIX)):
                if q.name not in keep:
                    q.unlink()
                    res.removed += 1
    return res


def _read(path: Path) -> bytes | None:
    try:
        return gzip.decompress(path.read_bytes())
    except (OSError, EOFError, zlib.error):
        return None


def unpack(store: str | Path, out: str | Path) -> Unpacked:
    """Fill ``OUT/cells`` and ``OUT/offline`` from ``store`` with the files ``OUT`` lacks."""
    store, out = Path(store), Path(out)
    if not store.is_dir():
        raise UsageError(f"--reuse {store}: no such folder (the published cells are docs/results/cells in a "
                         "source checkout)")
    if not any(any((store / d).glob("*" + SUFFIX)) for _, d in KINDS):
        raise UsageError(f"--reuse {store}: holds no stored cells (expected {store}/*{SUFFIX})")
    res = Unpacked()
    for out_name, store_name in KINDS:
        for q in sorted((store / store_name).glob("*" + SUFFIX)):
            target = out / out_name / (q.name[: -len(SUFFIX)] + ".json")
            if target.exists():
                res.present += 1
                continue
            raw = _read(q)
            try:
                if raw is None:
                    raise ValueError
                json.loads(raw)
            except ValueError:
                res.bad.append(f"{q}: not a gzip-compressed JSON cell file; not reused, the cell is recomputed")
                continue
            target.parent.mkdir(parents=True, exist_ok=True)
            atomic_write(target, raw)
            res.copied += 1
    return res
