"""Read and write the project's own data format, ``homer_plus_compact`` version 1.

The format is documented in the data set's README (one ``meta.json`` per household,
one JSON file per day). Reading validates everything a run relies on and raises
:class:`DataError` naming the file and field; nothing is silently dropped or repaired.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any, Mapping

from .errors import DataError
from .model import HOME_ID, NODE_KINDS, Day, Household, Move, Node, ScheduleEntry, frozen_mapping, is_ancestor

FORMAT = "homer_plus_compact"
FORMAT_VERSION = 1
SPLITS = ("train", "test")


def _read_json(path: Path, hasher: "hashlib._Hash | None" = None) -> Any:
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise DataError(path, None, "file not found") from None
    except OSError as exc:
        raise DataError(path, None, f"cannot read: {exc.strerror or exc}") from None
    if hasher is not None:
        hasher.update(path.name.encode())
        hasher.update(raw)
    try:
        return json.loads(raw)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DataError(path, None, f"not valid JSON ({exc})") from None


def _get(obj: Any, key: str, path: Path, where: str, kind: type | tuple[type, ...]) -> Any:
    field = f"{where}.{key}" if where else key
    if not isinstance(obj, dict):
        raise DataError(path, where or "<root>", "expected a JSON object")
    if key not in obj:
        raise DataError(path, field, "missing field")
    value = obj[key]
    # bool is an int in Python; reject it where an int is meant.
    if kind is int and isinstance(value, bool) or not isinstance(value, kind):
        names = kind.__name__ if isinstance(kind, type) else "/".join(k.__name__ for k in kind)
        raise DataError(path, field, f"expected {names}, got {type(value).__name__}")
    return value


def household_dirs(root: Path) -> dict[str, Path]:
    """Household keys ("A", "B", ...) found under a compact data root."""
    found = {}
    if root.is_dir():
        for p in sorted(root.iterdir()):
            if p.is_dir() and p.name.lower().startswith("household") and (p / "meta.json").exists():
                found[p.name[len("household"):]] = p
    return found


def load_household(path: Path | str, key: str | None = None) -> Household:
    """Load and validate one household directory (``.../householdA``)."""
    path = Path(path)
    hasher = hashlib.sha256()
    meta_path = path / "meta.json"
    meta = _read_json(meta_path, hasher)
    fmt = _get(meta, "format", meta_path, "", str)
    if fmt != FORMAT:
        raise DataError(meta_path, "format", f"expected {FORMAT!r}, got {fmt!r}")
    version = _get(meta, "format_version", meta_path, "", int)
    if version != FORMAT_VERSION:
        raise DataError(meta_path, "format_version", f"unsupported version {version} (this code reads {FORMAT_VERSION})")
    dt = _get(meta, "dt", meta_path, "", int)
    day_start = _get(meta, "day_start", meta_path, "", int)
    day_end = _get(meta, "day_end", meta_path, "", int)
    if dt <= 0 or day_end <= day_start or (day_end - day_start) % dt:
        raise DataError(meta_path, "dt", f"inconsistent time grid dt={dt}, day_start={day_start}, day_end={day_end}")
    name = _get(meta, "household", meta_path, "", str)

    nodes: dict[int, Node] = {}
    for i, n in enumerate(_get(meta, "nodes", meta_path, "", list)):
        where = f"nodes[{i}]"
        nid = _get(n, "id", meta_path, where, int)
        kind = _get(n, "kind", meta_path, where, str)
        if kind not in NODE_KINDS:
            raise DataError(meta_path, f"{where}.kind", f"unknown kind {kind!r} (expected one of {NODE_KINDS})")
        if nid in nodes:
            raise DataError(meta_path, f"{where}.id", f"duplicate node id {nid}")
        room = n.get("room")
        nodes[nid] = Node(
            id=nid,
            cls=_get(n, "class", meta_path, where, str),
            category=str(n.get("category", "")),
            kind=kind,
            movable=_get(n, "movable", meta_path, where, bool),
            room=room if isinstance(room, int) and not isinstance(room, bool) else None,
        )
    if HOME_ID not in nodes:
        raise DataError(meta_path, "nodes", f"no home root (id {HOME_ID})")

    static_parent: dict[int, int | None] = {}
    for i, e in enumerate(_get(meta, "static_tree", meta_path, "", list)):
        where = f"static_tree[{i}]"
        node = _get(e, "node", meta_path, where, int)
        parent = e.get("parent") if isinstance(e, dict) else None
        if node not in nodes:
            raise DataError(meta_path, f"{where}.node", f"unknown node id {node}")
        if nodes[node].movable:
            raise DataError(meta_path, f"{where}.node", f"node {node} ({nodes[node].cls}) is movable, not static")
        if parent is not None and parent not in nodes:
            raise DataError(meta_path, f"{where}.parent", f"unknown node id {parent}")
        static_parent[node] = parent
    static_parent.setdefault(HOME_ID, None)
    for nid, n in nodes.items():
        if not n.movable and nid not in static_parent:
            raise DataError(meta_path, "static_tree", f"static node {nid} ({n.cls}) has no parent entry")

    initial: dict[int, int] = {}
    for i, e in enumerate(_get(meta, "initial_arrangement", meta_path, "", list)):
        where = f"initial_arrangement[{i}]"
        obj = _get(e, "obj", meta_path, where, int)
        parent = _get(e, "parent", meta_path, where, int)
        if obj not in nodes:
            raise DataError(meta_path, f"{where}.obj", f"unknown node id {obj}")
        if not nodes[obj].movable:
            raise DataError(meta_path, f"{where}.obj", f"node {obj} ({nodes[obj].cls}) is static")
        if parent not in nodes or parent == HOME_ID:
            raise DataError(meta_path, f"{where}.parent", f"unknown location id {parent}")
        initial[obj] = parent
    for nid, n in nodes.items():
        if n.movable and nid not in initial:
            raise DataError(meta_path, "initial_arrangement", f"movable object {nid} ({n.cls}) has no initial parent")

    parents: dict[int, int | None] = {**static_parent, **initial}
    cycle = find_cycle(parents)
    if cycle:
        names = " -> ".join(f"{nodes[c].cls}({c})" for c in cycle)
        raise DataError(meta_path, "initial_arrangement", f"cycle in the arrangement: {names}")

    activities = tuple(str(a) for a in _get(meta, "activities", meta_path, "", list))
    listed = _get(meta, "days", meta_path, "", dict)
    ticks = range(day_start, day_end + 1, dt)
    days: list[Day] = []
    for split in SPLITS:
        for idx in listed.get(split, []):
            day_path = path / "days" / split / f"{idx}.json"
            days.append(_load_day(day_path, len(days), split, nodes, parents, ticks, hasher))
    if not days:
        raise DataError(meta_path, "days", "no days listed")

    return Household(
        name=name,
        key=key or (name[len("Household"):] if name.startswith("Household") else name),
        nodes=frozen_mapping(nodes),
        static_parent=frozen_mapping(static_parent),
        initial_arrangement=frozen_mapping(initial),
        activities=activities,
        days=tuple(days),
        dt=dt,
        day_start=day_start,
        day_end=day_end,
        data_version=f"{FORMAT}-v{FORMAT_VERSION}+sha256:{hasher.hexdigest()[:16]}",
        path=str(path),
    )


def _load_day(
    path: Path,
    index: int,
    split: str,
    nodes: Mapping[int, Node],
    initial_parents: Mapping[int, int | None],
    ticks: range,
    hasher: "hashlib._Hash",
) -> Day:
    d = _read_json(path, hasher)
    split_index = _get(d, "index", path, "", int)
    events = _get(d, "events", path, "", list)
    state = dict(initial_parents)
    moves: list[Move] = []
    last_t = ticks.start
    seen_at_t: set[tuple[int, int]] = set()
    for i, e in enumerate(events):
        where = f"events[{i}]"
        t = _get(e, "t", path, where, int)
        obj = _get(e, "obj", path, where, int)
        src = _get(e, "from", path, where, int)
        dst = _get(e, "to", path, where, int)
        if t not in ticks or t == ticks.start:
            raise DataError(path, f"{where}.t", f"time {t} is off the tick grid or outside the day "
                            f"(moves happen at {ticks.start + ticks.step}..{ticks.stop - 1} in steps of {ticks.step})")
        if t < last_t:
            raise DataError(path, f"{where}.t", f"events out of time order ({t} after {last_t})")
        last_t = t
        for fld, nid in (("obj", obj), ("from", src), ("to", dst)):
            if nid not in nodes:
                raise DataError(path, f"{where}.{fld}", f"unknown node id {nid}")
        if not nodes[obj].movable:
            raise DataError(path, f"{where}.obj", f"node {obj} ({nodes[obj].cls}) is static and cannot move")
        if dst == HOME_ID or dst == obj:
            raise DataError(path, f"{where}.to", f"invalid destination {dst} for object {obj}")
        if state[obj] != src:
            raise DataError(path, f"{where}.from", f"object {obj} ({nodes[obj].cls}) is at {state[obj]} "
                            f"({nodes[state[obj]].cls}) when replayed, not at {src}")
        if (t, obj) in seen_at_t:
            raise DataError(path, f"{where}", f"object {obj} moves twice at tick {t}")
        seen_at_t.add((t, obj))
        state[obj] = dst
        if is_ancestor(state, obj, dst):
            raise DataError(path, f"{where}.to", f"moving {obj} into {dst} makes a cycle in the arrangement")
        moves.append(Move(t, obj, src, dst))
    if "num_events" in d and d["num_events"] != len(events):
        raise DataError(path, "num_events", f"says {d['num_events']} but {len(events)} events are listed")
    activity = _get(d, "activity", path, "", list)
    if len(activity) != len(ticks):
        raise DataError(path, "activity", f"has {len(activity)} labels, expected one per tick ({len(ticks)})")
    schedule = []
    for i, s in enumerate(d.get("schedule", [])):
        where = f"schedule[{i}]"
        start = _get(s, "start", path, where, (int, float))
        end = _get(s, "end", path, where, (int, float))
        if end < start:
            raise DataError(path, f"{where}.end", f"ends ({end}) before it starts ({start})")
        schedule.append(ScheduleEntry(_get(s, "name", path, where, str), int(start), int(end)))
    return Day(
        index=index,
        split=split,
        split_index=split_index,
        moves=tuple(moves),
        activity=tuple(str(a) for a in activity),
        schedule=tuple(schedule),
        source=str(path),
    )


def find_cycle(parents: Mapping[int, int | None]) -> list[int]:
    """A list of nodes forming a cycle in a parent map, or [] when it is a tree."""
    done: set[int] = set()
    for start in parents:
        path: list[int] = []
        on_path: set[int] = set()
        cur: int | None = start
        while cur is not None and cur not in done:
            if cur in on_path:
                return path[path.index(cur):] + [cur]
            on_path.add(cur)
            path.append(cur)
            cur = parents.get(cur)
        done.update(path)
    return []


# ----------------------------------------------------------------------------------------------
# writing (used by the importer)


def write_household(out: Path, meta: dict, days: Mapping[str, Mapping[str, dict]]) -> None:
    """Write ``meta.json`` and ``days/<split>/<NNN>.json`` in the compact layout."""
    out.mkdir(parents=True, exist_ok=True)
    for split, files in days.items():
        d = out / "days" / split
        d.mkdir(parents=True, exist_ok=True)
        for idx, day in files.items():
            (d / f"{idx}.json").write_text(json.dumps(day) + "\n")
    (out / "meta.json").write_text(json.dumps(meta, indent=1) + "\n")
