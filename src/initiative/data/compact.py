"""Read and write the project's own data format, ``homer_plus_compact`` version 1.

The format is documented in the data set's README (one ``meta.json`` per household,
one JSON file per day). Reading validates everything a run relies on and raises
:class:`DataError` naming the file and field; nothing is silently dropped or repaired.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
import re
from typing import Any, Mapping, Sequence

from .errors import DataError
from .model import HOME_ID, NODE_KINDS, Day, Household, Move, Node, ScheduleEntry, frozen_mapping, is_ancestor

FORMAT = "homer_plus_compact"
FORMAT_VERSION = 1
SPLITS = ("train", "test")
DAY_NAME = re.compile(r"[0-9]{1,6}")


BOM = b"\xef\xbb\xbf"
MAX_FILE_BYTES = 64 * 1024 * 1024  # a day file is ~20 kB; anything this large is not one


def _no_duplicate_keys(pairs: list[tuple[str, Any]]) -> dict:
    out: dict = {}
    for k, v in pairs:
        if k in out:
            raise _JSONProblem(f"duplicate key {k!r} in one object")
        out[k] = v
    return out


class _JSONProblem(ValueError):
    pass


def _finite(text: str) -> float:
    value = float(text)
    if value != value or value in (float("inf"), float("-inf")):
        raise _JSONProblem(f"number {text} is out of range")
    return value


def _no_constant(name: str) -> Any:
    raise _JSONProblem(f"{name} is not a JSON number")


def _read_json(path: Path, hasher: "hashlib._Hash | None" = None, notes: list[str] | None = None) -> Any:
    """Parse one data file strictly: UTF-8 (a BOM is accepted and noted), no NaN/Infinity, no duplicate keys."""
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise DataError(path, None, f"file is {size} bytes, more than the {MAX_FILE_BYTES} a data file may have")
        raw = path.read_bytes()
    except FileNotFoundError:
        raise DataError(path, None, "file not found") from None
    except OSError as exc:
        raise DataError(path, None, f"cannot read: {exc.strerror or exc}") from None
    if hasher is not None:
        hasher.update(path.name.encode())
        hasher.update(raw)
    if raw.startswith(BOM):
        raw = raw[len(BOM):]
        if notes is not None:
            notes.append(f"{path}: UTF-8 byte order mark ignored")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise DataError(path, None, f"not UTF-8 text (byte {exc.start})") from None
    try:
        return json.loads(text, object_pairs_hook=_no_duplicate_keys, parse_float=_finite,
                          parse_constant=_no_constant)
    except ValueError as exc:  # JSONDecodeError, _JSONProblem, an integer with thousands of digits
        raise DataError(path, None, f"not valid JSON ({exc})") from None
    except RecursionError:
        raise DataError(path, None, "not valid JSON (nested too deeply)") from None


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
    found: dict[str, Path] = {}
    if root.is_dir():
        for p in sorted(root.iterdir()):
            meta = p / "meta.json"
            if p.is_dir() and p.name.lower().startswith("household") and meta.is_symlink() and not meta.exists():
                raise DataError(meta, None, f"a symbolic link to {os.readlink(meta)}, which does not exist")
            if p.is_dir() and p.name.lower().startswith("household") and meta.exists():
                key = p.name[len("household"):]
                if not key:  # it could be selected by no --households value
                    raise DataError(p, None, "a household folder needs its key in its name, e.g. householdA")
                twin = next((q for k, q in found.items() if k.lower() == key.lower()), None)
                if twin is not None:  # keys are matched ignoring case: which one --households A means is ambiguous
                    raise DataError(p, None, f"the same household key as {twin.name} (keys are matched ignoring case)")
                found[key] = p
    return found


def load_household(path: Path | str, key: str | None = None) -> Household:
    """Load and validate one household directory (``.../householdA``).

    The checks run in the file's order (format, time grid, nodes, trees, activities, days), so the first
    problem in reading order is the one reported; each is a small named function below.
    """
    path = Path(path)
    hasher = hashlib.sha256()
    notes: list[str] = []
    meta_path = path / "meta.json"
    meta = _read_json(meta_path, hasher, notes)
    _check_format(meta, meta_path)
    ticks = _time_grid(meta, meta_path)
    name = _get(meta, "household", meta_path, "", str)
    if "num_ticks" in meta and meta["num_ticks"] != len(ticks):
        raise DataError(meta_path, "num_ticks", f"says {meta['num_ticks']!r} but the time grid has {len(ticks)} ticks")
    nodes = _load_nodes(meta, meta_path)
    static_parent = _load_static_tree(meta, meta_path, nodes)
    initial = _load_initial_arrangement(meta, meta_path, nodes)
    parents: dict[int, int | None] = {**static_parent, **initial}
    _check_no_cycle(parents, nodes, meta_path)
    activities = _load_activities(meta, meta_path)
    days = _load_days(meta, meta_path, path, name, nodes, parents, ticks, activities, hasher, notes)

    return Household(
        name=name,
        key=key or (name[len("Household"):] if name.startswith("Household") else name),
        nodes=frozen_mapping(nodes),
        static_parent=frozen_mapping(static_parent),
        initial_arrangement=frozen_mapping(initial),
        activities=activities,
        days=tuple(days),
        dt=ticks.step,
        day_start=ticks.start,
        day_end=ticks.stop - 1,
        data_version=f"{FORMAT}-v{FORMAT_VERSION}+sha256:{hasher.hexdigest()[:16]}",
        path=str(path),
        notes=tuple(notes),
    )


def _check_format(meta: Any, meta_path: Path) -> None:
    fmt = _get(meta, "format", meta_path, "", str)
    if fmt != FORMAT:
        raise DataError(meta_path, "format", f"expected {FORMAT!r}, got {fmt!r}")
    version = _get(meta, "format_version", meta_path, "", int)
    if version != FORMAT_VERSION:
        raise DataError(meta_path, "format_version", f"unsupported version {version} (this code reads {FORMAT_VERSION})")


def _time_grid(meta: dict, meta_path: Path) -> range:
    """The day's ticks, day_start..day_end inclusive in steps of dt."""
    dt = _get(meta, "dt", meta_path, "", int)
    day_start = _get(meta, "day_start", meta_path, "", int)
    day_end = _get(meta, "day_end", meta_path, "", int)
    if dt <= 0 or day_end <= day_start or (day_end - day_start) % dt:
        raise DataError(meta_path, "dt", f"inconsistent time grid dt={dt}, day_start={day_start}, day_end={day_end}")
    return range(day_start, day_end + 1, dt)


def _load_nodes(meta: dict, meta_path: Path) -> dict[int, Node]:
    nodes: dict[int, Node] = {}
    for i, n in enumerate(_get(meta, "nodes", meta_path, "", list)):
        node = _load_node(n, f"nodes[{i}]", meta_path, nodes)
        nodes[node.id] = node
    if HOME_ID not in nodes:
        raise DataError(meta_path, "nodes", f"no home root (id {HOME_ID})")
    _check_node_links(nodes, meta_path)
    return nodes


def _load_node(n: Any, where: str, meta_path: Path, nodes: Mapping[int, Node]) -> Node:
    """One entry of ``nodes``; ``nodes`` holds the entries before it (for the duplicate check)."""
    nid = _get(n, "id", meta_path, where, int)
    kind = _get(n, "kind", meta_path, where, str)
    if kind not in NODE_KINDS:
        raise DataError(meta_path, f"{where}.kind", f"unknown kind {kind!r} (expected one of {NODE_KINDS})")
    if nid in nodes:
        raise DataError(meta_path, f"{where}.id", f"duplicate node id {nid}")
    if not -2**63 <= nid < 2**63:  # ids live in int64 arrays (robots, traces)
        raise DataError(meta_path, f"{where}.id", f"node id {nid} is outside the 64-bit integer range")
    room = n.get("room")
    if room is not None and (not isinstance(room, int) or isinstance(room, bool)):
        raise DataError(meta_path, f"{where}.room", f"expected a node id or null, got {room!r}")
    category = n.get("category", "")
    if not isinstance(category, str):
        raise DataError(meta_path, f"{where}.category", f"expected str, got {type(category).__name__}")
    return Node(
        id=nid,
        cls=_get(n, "class", meta_path, where, str),
        category=category,
        kind=kind,
        movable=_get(n, "movable", meta_path, where, bool),
        room=room if isinstance(room, int) and not isinstance(room, bool) else None,
    )


def _check_node_links(nodes: Mapping[int, Node], meta_path: Path) -> None:
    """Only objects move, and a node's room is a room of this household."""
    for i, n in enumerate(nodes.values()):  # dict order is the file's order
        if n.movable and n.kind != "object":
            raise DataError(meta_path, f"nodes[{i}].movable", f"a {n.kind} ({n.cls}, id {n.id}) cannot be movable; "
                            "only kind object can")
        if n.room is not None and (n.room not in nodes or nodes[n.room].kind != "room"):
            what = "an unknown node id" if n.room not in nodes else f"a {nodes[n.room].kind}, not a room"
            raise DataError(meta_path, f"nodes[{i}].room", f"{n.room} is {what}")


def _load_static_tree(meta: dict, meta_path: Path, nodes: Mapping[int, Node]) -> dict[int, int | None]:
    static_parent: dict[int, int | None] = {}
    for i, e in enumerate(_get(meta, "static_tree", meta_path, "", list)):
        node, parent = _static_entry(e, f"static_tree[{i}]", meta_path, nodes, static_parent)
        static_parent[node] = parent
    static_parent.setdefault(HOME_ID, None)
    for nid, n in nodes.items():
        if not n.movable and nid not in static_parent:
            raise DataError(meta_path, "static_tree", f"static node {nid} ({n.cls}) has no parent entry")
    return static_parent


def _static_entry(e: Any, where: str, meta_path: Path, nodes: Mapping[int, Node],
                  static_parent: Mapping[int, int | None]) -> tuple[int, int | None]:
    node = _get(e, "node", meta_path, where, int)
    parent = e.get("parent") if isinstance(e, dict) else None
    if parent is not None and (not isinstance(parent, int) or isinstance(parent, bool)):
        raise DataError(meta_path, f"{where}.parent", f"expected a node id or null, got {parent!r}")
    if node in static_parent:
        raise DataError(meta_path, f"{where}.node", f"node {node} has a second parent entry")
    if node not in nodes:
        raise DataError(meta_path, f"{where}.node", f"unknown node id {node}")
    if nodes[node].movable:
        raise DataError(meta_path, f"{where}.node", f"node {node} ({nodes[node].cls}) is movable, not static")
    if parent is not None and parent not in nodes:
        raise DataError(meta_path, f"{where}.parent", f"unknown node id {parent}")
    if parent is None and node != HOME_ID:  # only home is a root: every other chain must reach it
        raise DataError(meta_path, f"{where}.parent", f"node {node} ({nodes[node].cls}) has no parent; only "
                        f"home ({HOME_ID}) is a root")
    return node, parent


def _load_initial_arrangement(meta: dict, meta_path: Path, nodes: Mapping[int, Node]) -> dict[int, int]:
    initial: dict[int, int] = {}
    for i, e in enumerate(_get(meta, "initial_arrangement", meta_path, "", list)):
        where = f"initial_arrangement[{i}]"
        obj = _get(e, "obj", meta_path, where, int)
        parent = _get(e, "parent", meta_path, where, int)
        if obj not in nodes:
            raise DataError(meta_path, f"{where}.obj", f"unknown node id {obj}")
        if not nodes[obj].movable:
            raise DataError(meta_path, f"{where}.obj", f"node {obj} ({nodes[obj].cls}) is static")
        if obj in initial:
            raise DataError(meta_path, f"{where}.obj", f"object {obj} has a second initial parent")
        if parent not in nodes or parent == HOME_ID:
            raise DataError(meta_path, f"{where}.parent", f"unknown location id {parent}")
        initial[obj] = parent
    for nid, n in nodes.items():
        if n.movable and nid not in initial:
            raise DataError(meta_path, "initial_arrangement", f"movable object {nid} ({n.cls}) has no initial parent")
    return initial


def _check_no_cycle(parents: Mapping[int, int | None], nodes: Mapping[int, Node], meta_path: Path) -> None:
    cycle = find_cycle(parents)
    if cycle:
        names = " -> ".join(f"{nodes[c].cls}({c})" for c in cycle)
        raise DataError(meta_path, "initial_arrangement", f"cycle in the arrangement: {names}")


def _load_activities(meta: dict, meta_path: Path) -> tuple[str, ...]:
    activities = _get(meta, "activities", meta_path, "", list)
    for i, a in enumerate(activities):
        if not isinstance(a, str):
            raise DataError(meta_path, f"activities[{i}]", f"expected str, got {type(a).__name__}")
        if a in activities[:i]:
            raise DataError(meta_path, f"activities[{i}]",
                            f"{a!r} is listed twice (also activities[{activities.index(a)}])")
    return tuple(activities)


def _load_days(meta: dict, meta_path: Path, path: Path, name: str, nodes: Mapping[int, Node],
               parents: Mapping[int, int | None], ticks: range, activities: Sequence[str],
               hasher: "hashlib._Hash", notes: list[str]) -> list[Day]:
    """Every day ``meta.json`` lists, train then test; a day file it does not list is noted, not read.

    Each name is checked just before its file is read, so a bad file is reported before a bad later name.
    """
    listed = _get(meta, "days", meta_path, "", dict)
    for split in listed:
        if split not in SPLITS:
            raise DataError(meta_path, f"days.{split}", f"unknown split (expected {' or '.join(SPLITS)})")
    days: list[Day] = []
    for split in SPLITS:
        names = listed.get(split, [])
        if not isinstance(names, list):
            raise DataError(meta_path, f"days.{split}", f"expected a list of day names, got {type(names).__name__}")
        seen: set[str] = set()
        for i, idx in enumerate(names):
            _check_day_name(idx, f"days.{split}[{i}]", split, seen, meta_path)
            seen.add(idx)
            day_path = path / "days" / split / f"{idx}.json"
            days.append(_load_day(day_path, len(days), split, int(idx), name, nodes, parents, ticks, activities,
                                  hasher, notes))
        _note_unlisted(path / "days" / split, seen, notes)
    if not days:
        raise DataError(meta_path, "days", "no days listed")
    return days


def _check_day_name(idx: Any, where: str, split: str, seen: set[str], meta_path: Path) -> None:
    if not isinstance(idx, str) or not DAY_NAME.fullmatch(idx):
        raise DataError(meta_path, where, f"day name {idx!r} is not a number such as '000' "
                        f"(the file days/{split}/NNN.json)")
    if idx in seen:
        raise DataError(meta_path, where, f"day {idx!r} is listed twice")


def _note_unlisted(split_dir: Path, seen: set[str], notes: list[str]) -> None:
    """A day file meta.json does not list is ignored, and said so."""
    if split_dir.is_dir():
        extra = sorted(p.name for p in split_dir.glob("*.json") if p.stem not in seen)
        if extra:
            notes.append(f"{split_dir}: {len(extra)} file(s) not listed in meta.json, ignored: "
                         f"{', '.join(extra[:5])}{' ...' if len(extra) > 5 else ''}")


def _load_day(
    path: Path,
    index: int,
    split: str,
    split_index: int,
    household: str,
    nodes: Mapping[int, Node],
    initial_parents: Mapping[int, int | None],
    ticks: range,
    activities: Sequence[str],
    hasher: "hashlib._Hash",
    notes: list[str],
) -> Day:
    d = _read_json(path, hasher, notes)
    _check_day_header(d, path, split, split_index, household)
    events = _get(d, "events", path, "", list)
    moves = _replay_events(events, path, nodes, initial_parents, ticks)
    if "num_events" in d and (d["num_events"] != len(events) or isinstance(d["num_events"], bool)):
        raise DataError(path, "num_events", f"says {d['num_events']!r} but {len(events)} events are listed")
    known = set(activities)
    activity = _load_activity_labels(d, path, ticks, known)
    schedule = _load_schedule(d, path, ticks, known)
    return Day(
        index=index,
        split=split,
        split_index=split_index,
        moves=tuple(moves),
        activity=tuple(activity),
        schedule=tuple(schedule),
        source=str(path),
    )


def _check_day_header(d: Any, path: Path, split: str, split_index: int, household: str) -> None:
    """The day file says it is the day meta.json lists it as."""
    stated = _get(d, "index", path, "", int)
    if stated != split_index:
        raise DataError(path, "index", f"says {stated} but the file is day {split_index:03d} of its split")
    for key, want in (("split", split), ("household", household)):
        if key in d and d[key] != want:
            raise DataError(path, key, f"says {d[key]!r} but meta.json lists this file under {want!r}")


def _replay_events(events: list, path: Path, nodes: Mapping[int, Node], initial_parents: Mapping[int, int | None],
                   ticks: range) -> list[Move]:
    """The day's moves, each checked against the arrangement replayed up to it."""
    state = dict(initial_parents)
    moves: list[Move] = []
    last_t = ticks.start
    seen_at_t: set[tuple[int, int]] = set()
    for i, e in enumerate(events):
        move = _replay_event(e, f"events[{i}]", path, nodes, state, ticks, last_t, seen_at_t)
        last_t = move.t
        moves.append(move)
    return moves


def _replay_event(e: Any, where: str, path: Path, nodes: Mapping[int, Node], state: dict[int, int | None],
                  ticks: range, last_t: int, seen_at_t: set[tuple[int, int]]) -> Move:
    """Check one event and apply it to ``state`` (and ``seen_at_t``)."""
    t = _get(e, "t", path, where, int)
    obj = _get(e, "obj", path, where, int)
    src = _get(e, "from", path, where, int)
    dst = _get(e, "to", path, where, int)
    if t not in ticks or t == ticks.start:
        raise DataError(path, f"{where}.t", f"time {t} is off the tick grid or outside the day "
                        f"(moves happen at {ticks.start + ticks.step}..{ticks.stop - 1} in steps of {ticks.step})")
    if t < last_t:
        raise DataError(path, f"{where}.t", f"events out of time order ({t} after {last_t})")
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
    if dst == src:
        # Not a move at all: counting it as planned would credit any robot with a skipped move.
        raise DataError(path, f"{where}.to", f"equals from ({src}): a move of object {obj} to where it already is")
    if (t, obj) in seen_at_t:
        raise DataError(path, f"{where}", f"object {obj} moves twice at tick {t}")
    seen_at_t.add((t, obj))
    state[obj] = dst
    if is_ancestor(state, obj, dst):
        raise DataError(path, f"{where}.to", f"moving {obj} into {dst} makes a cycle in the arrangement")
    return Move(t, obj, src, dst)


def _load_activity_labels(d: dict, path: Path, ticks: range, known: set[str]) -> list:
    """One activity label per tick, each listed in meta.json (when it lists any)."""
    activity = _get(d, "activity", path, "", list)
    if len(activity) != len(ticks):
        raise DataError(path, "activity", f"has {len(activity)} labels, expected one per tick ({len(ticks)})")
    for i, a in enumerate(activity):
        if not isinstance(a, str) or (known and a not in known):
            raise DataError(path, f"activity[{i}]", f"{a!r} is not one of the activities listed in meta.json")
    return activity


def _load_schedule(d: dict, path: Path, ticks: range, known: set[str]) -> list[ScheduleEntry]:
    entries = d.get("schedule", [])
    if not isinstance(entries, list):
        raise DataError(path, "schedule", f"expected list, got {type(entries).__name__}")
    schedule: list[ScheduleEntry] = []
    persons: list[int] = []
    for i, s in enumerate(entries):
        entry, person = _schedule_entry(s, f"schedule[{i}]", path, ticks, known)
        schedule.append(entry)
        persons.append(person)
    _check_no_overlap(schedule, persons, path)
    return schedule


def _schedule_entry(s: Any, where: str, path: Path, ticks: range, known: set[str]) -> tuple[ScheduleEntry, int]:
    """One schedule entry and whose it is (person 0 unless it says)."""
    latest = ticks.start + 24 * 60  # an activity may run past midnight, never into the next day's morning
    sname = _get(s, "name", path, where, str)
    if known and sname not in known:
        raise DataError(path, f"{where}.name", f"{sname!r} is not one of the activities listed in meta.json")
    times = {}
    for key in ("start", "end"):
        v = _get(s, key, path, where, (int, float))
        if isinstance(v, bool) or v != int(v):
            raise DataError(path, f"{where}.{key}", f"expected whole minutes, got {v!r}")
        if not ticks.start <= v <= latest:
            raise DataError(path, f"{where}.{key}", f"time {v} is outside the day ({ticks.start}..{latest} minutes)")
        times[key] = int(v)
    if times["end"] < times["start"]:
        raise DataError(path, f"{where}.end", f"ends ({times['end']}) before it starts ({times['start']})")
    if times["end"] == times["start"]:
        raise DataError(path, f"{where}.end", f"ends when it starts ({times['start']}): a zero-length entry")
    person = s.get("person", 0)  # generated households with a second person say whose entry it is
    if isinstance(person, bool) or not isinstance(person, int) or person < 0:
        raise DataError(path, f"{where}.person", f"expected a person number >= 0, got {person!r}")
    return ScheduleEntry(sname, times["start"], times["end"]), person


def _check_no_overlap(schedule: Sequence[ScheduleEntry], persons: Sequence[int], path: Path) -> None:
    """One person does one activity at a time: a person's entries may touch (end == next start), never overlap."""
    order = sorted(range(len(schedule)), key=lambda k: (persons[k], schedule[k].start, schedule[k].end))
    for a, b in zip(order, order[1:]):
        if persons[a] == persons[b] and schedule[b].start < schedule[a].end:
            raise DataError(path, f"schedule[{b}].start",
                            f"{schedule[b].name!r} starts at {schedule[b].start}, before schedule[{a}] "
                            f"({schedule[a].name!r}) ends at {schedule[a].end}: schedule entries overlap")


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
