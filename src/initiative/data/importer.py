"""Import the data set's own published layout into the compact form.

Published layout (github.com/Maithili/HOMER_PLUS)::

    HouseholdX/processed_seqLM_coarse/common_data.json
    HouseholdX/processed_seqLM_coarse/{train,test}/NNN.pt     # arrangement at every tick
    HouseholdX/converted_scripts_{train,test}/NNN.json        # the day's activity schedule

Each ``.pt`` holds ``edges[T, N, N]`` (``edges[k, child, parent] = 1``), ``times[T]``,
``activity[T]`` and ``node_ids``. A move at tick ``k`` is an object whose parent at ``k``
differs from its parent at ``k - 1``. The result is re-read with the validating loader,
so an import that does not replay exactly fails instead of writing bad data.
"""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path
from typing import Callable, Iterable

from .compact import FORMAT, FORMAT_VERSION, SPLITS, load_household, write_household
from .errors import DataError
from .model import HOME_ID, Household

SOURCE_URL = "https://github.com/Maithili/HOMER_PLUS"
SOURCE_COMMIT = "5c0579224e333d74692e61a786a0bfd0c7ebb959"


def find_household_sources(path: Path) -> dict[str, Path]:
    """``HouseholdX`` directories with a ``processed_seqLM_coarse`` folder, at most two levels down."""
    path = Path(path)
    found: dict[str, Path] = {}
    candidates = [path] + [p for p in sorted(path.glob("*")) if p.is_dir()]
    candidates += [p for p in sorted(path.glob("*/*")) if p.is_dir()]
    for c in candidates:
        if (c / "processed_seqLM_coarse" / "common_data.json").exists() and c.name.startswith("Household"):
            found.setdefault(c.name[len("Household"):], c)
    return found


def _load_pt(path: Path) -> dict:
    import torch  # lazy: only importing needs it

    try:
        data = torch.load(path, weights_only=True, map_location="cpu")
    except Exception as exc:  # torch raises many types for a corrupt file
        first = str(exc).strip().splitlines()[0][:120] if str(exc).strip() else ""
        raise DataError(path, None, f"cannot read as a torch file ({type(exc).__name__}: {first})") from None
    for key in ("edges", "times", "activity", "node_ids"):
        if key not in data:
            raise DataError(path, key, "missing field")
    return data


def _parents(edges_k, node_ids: list[int]) -> list[int | None]:
    """Parent id of every node at one tick (the home root has none)."""
    out: list[int | None] = []
    rows = edges_k.argmax(dim=1).tolist()
    sums = edges_k.sum(dim=1).tolist()
    for i, (j, s) in enumerate(zip(rows, sums)):
        if node_ids[i] == HOME_ID:
            out.append(None)
        elif s != 1:
            out.append(-999999)  # flagged below
        else:
            out.append(node_ids[j])
    return out


def import_household(src: Path, out: Path, progress: Callable[[Iterable], Iterable] | None = None) -> Household:
    """Convert one ``HouseholdX`` directory of the published layout into ``out`` (compact form)."""
    src = Path(src)
    name = src.name
    common_path = src / "processed_seqLM_coarse" / "common_data.json"
    try:
        common = json.loads(common_path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise DataError(common_path, None, f"cannot read ({exc})") from None
    for key in ("node_ids", "node_classes", "node_categories", "static_nodes", "activities", "dt", "start_time", "end_time"):
        if key not in common:
            raise DataError(common_path, key, "missing field")
    node_ids: list[int] = list(common["node_ids"])
    classes: list[str] = list(common["node_classes"])
    categories: list[str] = list(common["node_categories"])
    static = set(common["static_nodes"])
    activities: list[str] = list(common["activities"])
    dt, start, end = int(common["dt"]), int(common["start_time"]), int(common["end_time"])
    idx_of = {nid: i for i, nid in enumerate(node_ids)}
    cls_of = dict(zip(node_ids, classes))

    files: list[tuple[str, Path]] = []
    for split in SPLITS:
        d = src / "processed_seqLM_coarse" / split
        if d.is_dir():
            files += [(split, p) for p in sorted(d.glob("*.pt"))]
    if not files:
        raise DataError(src / "processed_seqLM_coarse", None, "no train/*.pt or test/*.pt files")

    static_parent: dict[int, int | None] | None = None
    initial: dict[int, int] | None = None
    days_out: dict[str, dict[str, dict]] = {s: {} for s in SPLITS}
    it = progress(files) if progress else files
    for split, pt in it:
        rel = f"{name}/processed_seqLM_coarse/{split}/{pt.name}"
        data = _load_pt(pt)
        if list(data["node_ids"]) != node_ids:
            raise DataError(pt, "node_ids", "differ from common_data.json")
        times = [int(round(float(x))) for x in data["times"].tolist()]
        if times != list(range(start, end + 1, dt)):
            raise DataError(pt, "times", f"expected ticks {start}..{end} every {dt} min")
        edges = data["edges"]
        parents = [_parents(edges[k], node_ids) for k in range(len(times))]
        for k, row in enumerate(parents):
            for i, p in enumerate(row):
                if p == -999999:
                    raise DataError(pt, f"edges[{k}, {i}]", f"node {node_ids[i]} has no single parent at {times[k]}")
        sp = {nid: parents[0][i] for i, nid in enumerate(node_ids) if nid in static}
        ia = {nid: parents[0][i] for i, nid in enumerate(node_ids) if nid not in static}
        for k in range(1, len(times)):
            for i, nid in enumerate(node_ids):
                if nid in static and parents[k][i] != sp[nid]:
                    raise DataError(pt, f"edges[{k}]", f"static node {nid} ({cls_of[nid]}) moves at {times[k]}")
        if static_parent is None:
            static_parent, initial = sp, ia
        elif sp != static_parent:
            raise DataError(pt, "edges[0]", "static layout differs from the first day")
        elif ia != initial:
            raise DataError(pt, "edges[0]", "the day does not start from the household's initial arrangement")
        events = []
        for k in range(1, len(times)):
            for i, nid in enumerate(node_ids):
                if nid not in static and parents[k][i] != parents[k - 1][i]:
                    events.append({"t": times[k], "obj": nid, "from": parents[k - 1][i], "to": parents[k][i]})
        events.sort(key=lambda e: (e["t"], cls_of[e["obj"]], e["obj"]))
        act = [int(a) for a in data["activity"].tolist()]
        if any(a < 0 or a >= len(activities) for a in act):
            raise DataError(pt, "activity", "index outside the activity vocabulary")
        sched_rel = f"{name}/converted_scripts_{split}/{pt.stem}.json"
        sched_path = src / f"converted_scripts_{split}" / f"{pt.stem}.json"
        schedule = []
        if sched_path.exists():
            try:
                raw = json.loads(sched_path.read_text())
            except (OSError, json.JSONDecodeError) as exc:
                raise DataError(sched_path, None, f"not valid JSON ({exc})") from None
            for j, s in enumerate(raw.get("schedule", [])):
                try:
                    schedule.append({"name": s["activity"], "start": s["start"], "end": s["end"]})
                except (KeyError, TypeError):
                    raise DataError(sched_path, f"schedule[{j}]", "expected activity, start and end") from None
        days_out[split][pt.stem] = {
            "household": name,
            "split": split,
            "index": int(pt.stem),
            "source": {"ticks": rel, "schedule": sched_rel if sched_path.exists() else None},
            "num_events": len(events),
            "events": events,
            "activity": [activities[a] for a in act],
            "schedule": schedule,
        }

    assert static_parent is not None and initial is not None
    static_parent[HOME_ID] = None

    def room_of(nid: int) -> int | None:
        cur = static_parent.get(nid)
        while cur is not None and categories[idx_of[cur]] != "Rooms":
            cur = static_parent.get(cur)
        return cur

    nodes = []
    for nid, cls, cat in zip(node_ids, classes, categories):
        if nid == HOME_ID:
            kind = "home"
        elif nid not in static:
            kind = "object"
        elif cat == "Rooms":
            kind = "room"
        else:
            kind = "furniture"
        n = {"id": nid, "class": cls, "category": cat, "kind": kind, "movable": nid not in static}
        if nid in static:
            n["room"] = room_of(nid) if kind == "furniture" else None
        nodes.append(n)

    all_events = [e for split in days_out.values() for d in split.values() for e in d["events"]]
    per_day = sorted(d["num_events"] for split in days_out.values() for d in split.values())
    meta = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "household": name,
        "source": {
            "url": SOURCE_URL,
            "read_from": str(src),
            "commit": SOURCE_COMMIT,
            "paths": [f"{name}/processed_seqLM_coarse/{{train,test}}/NNN.pt",
                      f"{name}/converted_scripts_{{train,test}}/NNN.json",
                      f"{name}/processed_seqLM_coarse/common_data.json"],
            "license": "MIT (see LICENSE next to this data)",
        },
        "dt": dt,
        "day_start": start,
        "day_end": end,
        "num_ticks": len(range(start, end + 1, dt)),
        "days": {s: sorted(days_out[s]) for s in SPLITS},
        "home_id": HOME_ID,
        "nodes": nodes,
        "static_tree": [{"node": nid, "parent": static_parent[nid]} for nid in node_ids if nid in static],
        "initial_arrangement": [{"obj": nid, "parent": initial[nid]} for nid in node_ids if nid not in static],
        "activities": activities,
        "stats": {
            "days": {s: len(days_out[s]) for s in SPLITS},
            "events_per_day": {"min": per_day[0], "median": per_day[len(per_day) // 2], "max": per_day[-1],
                               "total": len(all_events)},
            "distinct_moved_objects": len({e["obj"] for e in all_events}),
            "moved_objects": dict(Counter(cls_of[e["obj"]] for e in all_events).most_common()),
            "distinct_object_destination_pairs": len({(e["obj"], e["to"]) for e in all_events}),
        },
    }
    write_household(out, meta, days_out)
    return load_household(out)


def import_tree(src: Path, out: Path, progress: Callable[[Iterable], Iterable] | None = None) -> list[Household]:
    """Import every ``HouseholdX`` found under ``src`` into ``out/householdX``."""
    sources = find_household_sources(Path(src))
    if not sources:
        raise DataError(src, None, "no HouseholdX/processed_seqLM_coarse/common_data.json found here")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    result = []
    for key, hdir in sources.items():
        result.append(import_household(hdir, out / f"household{key}", progress=progress))
    lic = next((p for p in [Path(src) / "LICENSE", *Path(src).glob("*/LICENSE")] if p.exists()), None)
    if lic is not None:
        (out / "LICENSE").write_bytes(lic.read_bytes())
    return result
