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

from . import compact as _compact
from .errors import DataError
from .model import HOME_ID, Day, Household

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


MAX_FILE_BYTES = _compact.MAX_FILE_BYTES  # the day files' cap (HOMER+'s largest script_lines.json is ~0.5 MB)
# A HOMER+ day has at most 119 TELEPORT lines (A; B 103, C 91) and a generated one about as many; a day with
# this many is not a person's day, and its replay would cost time and memory before any robot runs.
MAX_LINES_PER_DAY = 100_000


def _read_document(path: Path) -> Any:
    """Parse ``path`` as strictly as the day files: size cap first, UTF-8, no duplicate keys, no NaN/Infinity."""
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise DataError(path, None, f"file is {size} bytes, more than the {MAX_FILE_BYTES} a data file may have")
        raw = path.read_bytes()
    except OSError as exc:
        raise DataError(path, None, f"cannot read: {exc.strerror or exc}") from None
    if raw.startswith(_compact.BOM):
        raw = raw[len(_compact.BOM):]
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise DataError(path, None, f"not UTF-8 text (byte {exc.start})") from None
    try:
        return json.loads(text, object_pairs_hook=_compact._no_duplicate_keys, parse_float=_compact._finite,
                          parse_constant=_compact._no_constant)
    except ValueError as exc:  # JSONDecodeError, a duplicate key (a day listed twice), NaN, a 5000-digit integer
        raise DataError(path, None, f"not valid JSON ({exc})") from None
    except RecursionError:
        raise DataError(path, None, "not valid JSON (nested too deeply)") from None


def _meta_day_names(household: Household) -> set[str] | None:
    """Every day meta.json lists (the household may be a subset of them), or None without a meta.json."""
    meta = Path(household.path) / "meta.json"
    if not meta.is_file():
        return None
    try:
        listed = _compact._read_json(meta).get("days", {})
        return {f"{split}/{name}" for split, names in listed.items() for name in names}
    except (DataError, AttributeError, TypeError):
        return None  # load_household read it a moment ago; a file changed since is not this check's business


def load_script_lines(household: Household, require_all_days: bool = True) -> dict[str, tuple[ScriptLine, ...]]:
    """Every day's script lines, checked against the household (its days, its nodes and its day records).

    A missing or corrupt file is a clear error naming the file, the day and the field, before any robot runs:
    the paper protocol cannot run without the person's fine plan, and a wrong plan would score a wrong day.
    ``require_all_days=False`` (an import whose published scripts cover only some days) checks the days the
    file has and returns only those.
    """
    path = script_lines_path(household)
    if not path.exists():
        raise DataError(path, None, "file not found: the paper protocol (the default) replays the person's fine "
                        "script lines; `initiative data fetch` / `data import` write this file for HOMER+ and "
                        "`initiative data generate` for generated households (regenerate a household made before "
                        "0.2), or pass --protocol net to run the net-move loop, which needs no script lines")
    doc = _read_document(path)
    if not isinstance(doc, dict):
        raise DataError(path, None, "expected a JSON object")
    if doc.get("format") != FORMAT:
        raise DataError(path, "format", f"expected {FORMAT!r}, got {doc.get('format')!r}")
    if doc.get("format_version") != FORMAT_VERSION:
        raise DataError(path, "format_version", f"unsupported version {doc.get('format_version')!r}")
    if "household" not in doc:
        raise DataError(path, "household", f"missing field (expected {household.name!r})")
    if doc["household"] != household.name:
        raise DataError(path, "household", f"says {doc['household']!r}, the data is {household.name!r}")
    if doc.get("fields") != FIELDS:
        raise DataError(path, "fields", f"expected {FIELDS}, got {doc.get('fields')!r}")
    days = doc.get("days")
    if not isinstance(days, dict):
        raise DataError(path, "days", "expected an object of day name -> rows")
    known = _meta_day_names(household) or {d.name for d in household.days}
    known |= {d.name for d in household.days}
    for name in days:
        if name not in known:
            raise DataError(path, f"days.{name}", "not a day of the household (meta.json lists no such day)")
    for name in sorted(known):
        if name not in days and require_all_days:
            raise DataError(path, f"days.{name}", "missing: every day of the household needs its script lines")
    classes: dict[int, tuple[str, str]] = {}  # an object that is not a node: its class, and where it was named
    out: dict[str, tuple[ScriptLine, ...]] = {}
    for name in sorted(known & set(days)):
        out[name] = _check_day(path, household, name, days[name], classes)
    for day in household.days:
        if day.name in out:
            _cross_check(path, household, day, out[day.name])
    return {day.name: out[day.name] for day in household.days if day.name in out}


def _check_day(path: Path, household: Household, name: str, rows: Any,
               classes: dict[int, tuple[str, str]]) -> tuple[ScriptLine, ...]:
    """One day's rows: well-typed, finite, in time order inside the day, to places, classes as meta.json says."""
    nodes = household.nodes
    if not isinstance(rows, list):
        raise DataError(path, f"days.{name}", "expected a list of rows")
    if len(rows) > MAX_LINES_PER_DAY:
        raise DataError(path, f"days.{name}", f"{len(rows)} lines, more than the {MAX_LINES_PER_DAY} a day may have")
    lines = []
    last = float(household.day_start)
    for i, r in enumerate(rows):
        where = f"days.{name}[{i}]"
        if not (isinstance(r, list) and len(r) == 5 and isinstance(r[0], (int, float))
                and not isinstance(r[0], bool) and math.isfinite(r[0])
                and all(isinstance(r[k], int) and not isinstance(r[k], bool) for k in (1, 3))
                and isinstance(r[2], str) and isinstance(r[4], str)):
            raise DataError(path, where, f"expected [t, obj, obj_class, to, to_class], got {str(r)[:120]}")
        t, obj, ocls, dst, dcls = r
        if not household.day_start <= t <= household.day_end:
            raise DataError(path, f"{where}.t", f"time {t} is outside the day ({household.day_start}.."
                            f"{household.day_end} minutes)")
        if t < last:
            raise DataError(path, f"{where}.t", f"lines out of time order ({t} after {last})")
        last = float(t)
        if dst == HOME_ID:
            raise DataError(path, f"{where}.to", f"destination {dst} ({dcls}) is the home root, not a place")
        if dst in nodes:
            if dcls != nodes[dst].cls:
                raise DataError(path, f"{where}.to_class", f"says {dcls!r}, meta.json names node {dst} "
                                f"{nodes[dst].cls!r}")
        elif obj in nodes:
            raise DataError(path, f"{where}.to", f"object {obj} ({ocls}) goes to {dst} ({dcls}), which is not "
                            "a node of the household")
        else:  # an off-graph object to an off-graph place (B: a shoe to the shoe_rack): one class per id
            _same_class(path, f"{where}.to_class", dst, dcls, where, classes)
        if obj in nodes:
            if ocls != nodes[obj].cls:
                raise DataError(path, f"{where}.obj_class", f"says {ocls!r}, meta.json names node {obj} "
                                f"{nodes[obj].cls!r}")
            if not nodes[obj].movable:
                raise DataError(path, f"{where}.obj", f"node {obj} ({nodes[obj].cls}) is not movable")
            if dst == obj:
                raise DataError(path, f"{where}.to", f"object {obj} ({ocls}) goes into itself")
        else:  # an object the compact data does not hold (towel, ...): one class wherever it appears
            _same_class(path, f"{where}.obj_class", obj, ocls, where, classes)
        lines.append(ScriptLine(float(t), obj, ocls, dst, dcls))
    return tuple(lines)


def _same_class(path: Path, field: str, nid: int, cls: str, where: str, classes: dict[int, tuple[str, str]]) -> None:
    """An id that is not a node keeps one class name throughout the file (as a node keeps meta.json's)."""
    seen = classes.setdefault(nid, (cls, where))
    if seen[0] != cls:
        raise DataError(path, field, f"says {cls!r} for id {nid}, which {seen[1]} calls {seen[0]!r}")


def _cross_check(path: Path, household: Household, day: Day, lines: Sequence[ScriptLine]) -> None:
    """The lines must be the plan of this day record: they move every object the record moves, and replayed
    they end the day with every object where the record does, or inside it (docs/protocols.md, "Checks").

    Not the arrangement at every tick: HOMER+'s own lines and ticks disagree within the day at 5 % (A),
    13 % (B) and 54 % (C) of ticks, and a generated day's lines straddle tick boundaries; the day's end
    agrees everywhere, up to containment (C: food_apple goes into the trashbag in the lines, and the
    ticks put it where the trashbag went).
    """
    nodes = household.nodes
    moved = {ln.obj for ln in lines}
    for k, m in enumerate(day.moves):
        if m.obj not in moved:
            raise DataError(path, f"days.{day.name}", f"disagrees with the day record {day.source or day.name}: "
                            f"its events[{k}] moves {nodes[m.obj].cls} ({m.obj}) at {m.t}, and no line of the "
                            "day moves it")
    record = dict(household.initial_arrangement)
    for m in day.moves:
        record[m.obj] = m.dst
    replay = dict(household.initial_arrangement)
    for ln in lines:
        if ln.obj in nodes:
            replay[ln.obj] = ln.dst
    parents = {**household.static_parent, **replay}
    for obj, want in record.items():
        cur, steps = replay[obj], 0
        while cur is not None and cur != want and steps <= len(parents):
            cur, steps = parents.get(cur), steps + 1
        if cur != want:
            raise DataError(path, f"days.{day.name}", f"disagrees with the day record {day.source or day.name}: "
                            f"replayed, the lines leave {nodes[obj].cls} ({obj}) at {nodes[replay[obj]].cls} "
                            f"({replay[obj]}) at the day's end, the record at {nodes[want].cls} ({want})")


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


__all__ = ["FILENAME", "MAX_FILE_BYTES", "MAX_LINES_PER_DAY", "ScriptLine", "load_script_lines", "lines_from_converted_script", "off_graph_initial",
           "script_lines_document", "script_lines_path"]
