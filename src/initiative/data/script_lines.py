"""The person's fine-grained script (``householdX/script_lines.json``), read for ``--protocol paper``.

HOMER+ days were produced by VirtualHome scripts; the authors' harness replays their
``[TELEPORT] <obj> (id) <dest> (id)`` lines as the person's plan. The file keeps exactly those
lines per day, in script order, with fractional-minute timestamps (format in the data README).
Objects that are not nodes of the compact data (towel, blanket, ...) are kept: the reference
scores their lines too. This module also converts the published ``converted_scripts_*`` files.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

from .errors import DataError
from .model import Household

FORMAT = "homer_plus_script_lines"
FORMAT_VERSION = 1
FILENAME = "script_lines.json"
FIELDS = ["t", "obj", "obj_class", "to", "to_class"]


@dataclass(frozen=True, slots=True)
class ScriptLine:
    """One TELEPORT line: ``obj`` goes to ``dst`` at ``t`` (fractional minutes from midnight)."""

    t: float
    obj: int
    obj_class: str
    dst: int
    dst_class: str


def _teleport(line: str) -> tuple[str, int, str, int] | None:
    """``[TELEPORT] <obj> (id) <dest> (id)`` -> (obj, id, dest, id); None for any other action."""
    line = line.strip()
    if not line.startswith("[TELEPORT]"):
        return None
    parts = []
    rest = line[len("[TELEPORT]"):]
    for _ in range(2):
        a, b = rest.find("<"), rest.find(">")
        c, d = rest.find("(", b), rest.find(")", b)
        if min(a, b, c, d) < 0:
            raise ValueError(f"malformed TELEPORT line {line!r}")
        parts += [rest[a + 1:b].strip(), int(rest[c + 1:d])]
        rest = rest[d + 1:]
    return parts[0], parts[1], parts[2], parts[3]  # type: ignore[return-value]


def lines_from_converted_script(path: Path) -> list[list]:
    """The TELEPORT rows ``[t, obj, obj_class, to, to_class]`` of one published ``converted_scripts_*`` day."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise DataError(path, None, f"cannot read the script ({exc})") from None
    if not isinstance(data, dict) or not isinstance(data.get("lines"), list) or \
            not isinstance(data.get("timestamps"), list):
        raise DataError(path, "lines", "expected 'lines' and 'timestamps' lists")
    if len(data["lines"]) != len(data["timestamps"]):
        raise DataError(path, "timestamps", f"{len(data['timestamps'])} timestamps for {len(data['lines'])} lines")
    rows = []
    for i, (group, ts) in enumerate(zip(data["lines"], data["timestamps"])):
        if isinstance(group, str):
            group = [group]
        if not isinstance(group, list) or not isinstance(ts, (int, float)) or isinstance(ts, bool):
            raise DataError(path, f"lines[{i}]", "expected a list of script lines and a numeric timestamp")
        for s in group:
            try:
                tp = _teleport(str(s))
            except ValueError as exc:
                raise DataError(path, f"lines[{i}]", str(exc)) from None
            if tp is not None:
                rows.append([float(ts), tp[1], tp[0], tp[3], tp[2]])
    return rows


def script_lines_document(household_name: str, days: Mapping[str, Sequence[list]],
                          sources: Mapping[str, Path] | None = None, source_info: Mapping[str, Any] | None = None
                          ) -> dict:
    """The ``script_lines.json`` document for a household (``days``: day name -> rows)."""
    sha = {name: hashlib.sha256(p.read_bytes()).hexdigest() for name, p in (sources or {}).items()}
    return {"format": FORMAT, "format_version": FORMAT_VERSION, "household": household_name,
            "source": {**dict(source_info or {}), "sha256": sha}, "fields": FIELDS,
            "days": {k: [list(r) for r in v] for k, v in days.items()}}


def script_lines_path(household: Household) -> Path:
    return Path(household.path) / FILENAME


def load_script_lines(household: Household) -> dict[str, tuple[ScriptLine, ...]]:
    """Every day's script lines, checked against the household (its days and its nodes).

    A missing file is a clear error: the paper protocol cannot run without the person's fine plan.
    """
    path = script_lines_path(household)
    if not path.exists():
        raise DataError(path, None, "file not found: the paper protocol (the default) replays the person's fine "
                        "script lines; `initiative data fetch` / `data import` write this file for HOMER+ and "
                        "`initiative data generate` for generated households (regenerate a household made before "
                        "0.2), or pass --protocol net to run the net-move loop, which needs no script lines")
    try:
        doc = json.loads(path.read_text(encoding="utf-8-sig"))
    except (OSError, ValueError) as exc:
        raise DataError(path, None, f"not valid JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise DataError(path, None, "expected a JSON object")
    if doc.get("format") != FORMAT:
        raise DataError(path, "format", f"expected {FORMAT!r}, got {doc.get('format')!r}")
    if doc.get("format_version") != FORMAT_VERSION:
        raise DataError(path, "format_version", f"unsupported version {doc.get('format_version')!r}")
    if doc.get("household") not in (None, household.name):
        raise DataError(path, "household", f"says {doc.get('household')!r}, the data is {household.name!r}")
    if doc.get("fields") != FIELDS:
        raise DataError(path, "fields", f"expected {FIELDS}, got {doc.get('fields')!r}")
    days = doc.get("days")
    if not isinstance(days, dict):
        raise DataError(path, "days", "expected an object of day name -> rows")
    nodes = household.nodes
    out: dict[str, tuple[ScriptLine, ...]] = {}
    for day in household.days:
        rows = days.get(day.name)
        if rows is None:
            raise DataError(path, f"days.{day.name}", "missing: every day of the household needs its script lines")
        if not isinstance(rows, list):
            raise DataError(path, f"days.{day.name}", "expected a list of rows")
        lines = []
        for i, r in enumerate(rows):
            where = f"days.{day.name}[{i}]"
            if not (isinstance(r, list) and len(r) == 5 and isinstance(r[0], (int, float))
                    and not isinstance(r[0], bool) and math.isfinite(r[0])
                    and all(isinstance(r[k], int) and not isinstance(r[k], bool) for k in (1, 3))
                    and isinstance(r[2], str) and isinstance(r[4], str)):
                raise DataError(path, where, f"expected [t, obj, obj_class, to, to_class], got {r!r}")
            t, obj, ocls, dst, dcls = r
            if obj in nodes:
                if not nodes[obj].movable:
                    raise DataError(path, where, f"node {obj} ({nodes[obj].cls}) is not movable")
                if dst not in nodes or dst == obj:
                    raise DataError(path, where, f"object {obj} ({ocls}) goes to {dst} ({dcls}), "
                                    "which is not another node of the household")
            lines.append(ScriptLine(float(t), obj, ocls, dst, dcls))
        out[day.name] = tuple(lines)
    return out


def off_graph_initial(household: Household, lines: Mapping[str, Sequence[ScriptLine]]) -> dict[int, int]:
    """Where objects that are not nodes (towel, blanket, ...) start: the destination of their first line.

    The reference's world holds them from the VirtualHome graph; the compact data does not. In HOMER+
    every such object only ever goes to one place, and seeding it there reproduces the reference's
    act+reset Oracle (an unknown start would score each day's first such line as done as-is).
    """
    first: dict[int, int] = {}
    for day in household.days:
        for ln in lines.get(day.name, ()):
            if ln.obj not in household.nodes:
                first.setdefault(ln.obj, ln.dst)
    return first


__all__ = ["FILENAME", "ScriptLine", "load_script_lines", "lines_from_converted_script", "off_graph_initial",
           "script_lines_document", "script_lines_path"]
