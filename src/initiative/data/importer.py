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
from ..errors import UsageError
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


def _read_json(path: Path) -> object:
    """The JSON in ``path``; unreadable, non-UTF-8 or malformed text is a :class:`DataError` naming it."""
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DataError(path, None, f"not valid JSON ({exc})") from None


def _is_int(x: object) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def _read_common(path: Path) -> dict:
    """``common_data.json`` with every field the importer uses checked for its type."""
    common = _read_json(path)
    if not isinstance(common, dict):
        raise DataError(path, None, f"expected a JSON object, got {type(common).__name__}")
    for key in ("node_ids", "node_classes", "node_categories", "static_nodes", "activities", "dt", "start_time", "end_time"):
        if key not in common:
            raise DataError(path, key, "missing field")
    for key, ok, what in (("node_ids", _is_int, "integers"), ("static_nodes", _is_int, "integers"),
                          ("node_classes", lambda x: isinstance(x, str), "strings"),
                          ("node_categories", lambda x: isinstance(x, str), "strings"),
                          ("activities", lambda x: isinstance(x, str), "strings")):
        v = common[key]
        if not isinstance(v, list) or not all(ok(x) for x in v):
            raise DataError(path, key, f"expected a list of {what}, got {json.dumps(v)[:60]}")
    n = len(common["node_ids"])
    if len(set(common["node_ids"])) != n:
        raise DataError(path, "node_ids", "repeats an id")
    for key in ("node_classes", "node_categories"):
        if len(common[key]) != n:
            raise DataError(path, key, f"has {len(common[key])} entries for {n} node_ids")
    for key in ("dt", "start_time", "end_time"):
        if not _is_int(common[key]):
            raise DataError(path, key, f"expected whole minutes, got {common[key]!r}")
    if common["dt"] <= 0:
        raise DataError(path, "dt", f"must be > 0 minutes, got {common['dt']}")
    if common["end_time"] < common["start_time"]:
        raise DataError(path, "end_time", f"{common['end_time']} is before start_time {common['start_time']}")
    return common


def _crc_check(path: Path) -> None:
    """A torch file is a zip whose records carry a CRC-32 that ``torch.load`` never checks: a damaged byte in a
    tensor loads as a wrong value. Check every record first (a non-zip legacy file has no CRC to check)."""
    import zipfile

    try:
        if not zipfile.is_zipfile(path):
            return
        with zipfile.ZipFile(path) as z:
            bad = z.testzip()
    except (zipfile.BadZipFile, OSError, EOFError, ValueError) as exc:
        raise DataError(path, None, f"cannot read as a torch (zip) file ({type(exc).__name__}: "
                        f"{str(exc)[:120]})") from None
    if bad is not None:
        raise DataError(path, None, f"damaged: the record {bad!r} fails its CRC-32 check (a corrupt download or "
                        "copy; fetch or copy the file again)")


def _load_pt(path: Path) -> dict:
    import torch  # lazy: only importing needs it

    _crc_check(path)
    try:
        data = torch.load(path, weights_only=True, map_location="cpu")
    except Exception as exc:  # torch raises many types for a corrupt file
        first = str(exc).strip().splitlines()[0][:120] if str(exc).strip() else ""
        raise DataError(path, None, f"cannot read as a torch file ({type(exc).__name__}: {first})") from None
    if not isinstance(data, dict):
        raise DataError(path, None, f"expected a dict of tensors, got {type(data).__name__}")
    for key in ("edges", "times", "activity", "node_ids"):
        if key not in data:
            raise DataError(path, key, "missing field")
    for key in ("edges", "times", "activity"):
        if not torch.is_tensor(data[key]):
            raise DataError(path, key, f"expected a tensor, got {type(data[key]).__name__}")
        t = data[key]
        if t.is_floating_point() and not bool(torch.isfinite(t).all()):
            bad = (~torch.isfinite(t)).nonzero()
            raise DataError(path, key, f"holds {len(bad)} non-finite value(s) (NaN or inf), the first at index "
                            f"{bad[0].tolist()}")
    return data


def _check_shapes(path: Path, data: dict, n: int) -> None:
    """The shapes the conversion indexes by: ``times[T]``, ``edges[T, N, N]``, ``activity[T]``."""
    t = data["times"].numel()
    for key, shape in (("times", (t,)), ("edges", (t, n, n)), ("activity", (t,))):
        if tuple(data[key].shape) != shape:
            raise DataError(path, key, f"expected shape {list(shape)} ({t} ticks, {n} nodes), got {list(data[key].shape)}")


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


def _read_schedule(path: Path, activities: list[str]) -> list[dict]:
    """The day's schedule from its ``converted_scripts_*`` file, each entry checked here so errors name the script."""
    raw = _read_json(path)
    if not isinstance(raw, dict):
        raise DataError(path, None, f"expected a JSON object, got {type(raw).__name__}")
    entries = raw.get("schedule", [])
    if not isinstance(entries, list):
        raise DataError(path, "schedule", f"expected a list, got {type(entries).__name__}")
    schedule = []
    for j, s in enumerate(entries):
        if not isinstance(s, dict) or not all(k in s for k in ("activity", "start", "end")):
            raise DataError(path, f"schedule[{j}]", "expected activity, start and end")
        if s["activity"] not in activities:
            raise DataError(path, f"schedule[{j}].activity", f"{s['activity']!r} is not in common_data.json's activities")
        for key in ("start", "end"):
            v = s[key]
            if not isinstance(v, (int, float)) or isinstance(v, bool) or v != int(v):
                raise DataError(path, f"schedule[{j}].{key}", f"expected whole minutes, got {v!r}")
        schedule.append({"name": s["activity"], "start": int(s["start"]), "end": int(s["end"])})
    return schedule


def _convert_day(src: Path, split: str, pt: Path, common: dict) -> tuple[dict, dict, dict]:
    """One ``.pt`` (and its script) as a compact day; also its static layout and initial arrangement."""
    name = src.name
    node_ids, static, activities = common["node_ids"], set(common["static_nodes"]), common["activities"]
    dt, start, end = common["dt"], common["start_time"], common["end_time"]
    cls_of = dict(zip(node_ids, common["node_classes"]))
    rel = f"{name}/processed_seqLM_coarse/{split}/{pt.name}"
    data = _load_pt(pt)
    if list(data["node_ids"]) != node_ids:
        raise DataError(pt, "node_ids", "differ from common_data.json")
    if data["times"].dim() != 1:
        raise DataError(pt, "times", f"expected one dimension, got shape {list(data['times'].shape)}")
    times = [int(round(float(x))) for x in data["times"].tolist()]
    if times != list(range(start, end + 1, dt)):
        raise DataError(pt, "times", f"expected ticks {start}..{end} every {dt} min")
    _check_shapes(pt, data, len(node_ids))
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
    events = []
    for k in range(1, len(times)):
        for i, nid in enumerate(node_ids):
            if nid not in static and parents[k][i] != parents[k - 1][i]:
                events.append({"t": times[k], "obj": nid, "from": parents[k - 1][i], "to": parents[k][i]})
    events.sort(key=lambda e: (e["t"], cls_of[e["obj"]], e["obj"]))
    act = data["activity"].tolist()
    for k, a in enumerate(act):
        if a != int(a) or not 0 <= a < len(activities):
            raise DataError(pt, f"activity[{k}]", f"{a!r} is not an index into the {len(activities)} activities")
    sched_rel = f"{name}/converted_scripts_{split}/{pt.stem}.json"
    sched_path = src / f"converted_scripts_{split}" / f"{pt.stem}.json"
    schedule = _read_schedule(sched_path, activities) if sched_path.exists() else []
    day = {
        "household": name,
        "split": split,
        "index": int(pt.stem),
        "source": {"ticks": rel, "schedule": sched_rel if sched_path.exists() else None},
        "num_events": len(events),
        "events": events,
        "activity": [activities[int(a)] for a in act],
        "schedule": schedule,
    }
    return sp, ia, day


def import_household(src: Path, out: Path, progress: Callable[[Iterable], Iterable] | None = None) -> Household:
    """Convert one ``HouseholdX`` directory of the published layout into ``out`` (compact form)."""
    src = Path(src)
    name = src.name
    common_path = src / "processed_seqLM_coarse" / "common_data.json"
    common = _read_common(common_path)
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
        if not (pt.stem.isascii() and pt.stem.isdigit()):
            raise DataError(pt, None, "the file name must be the day's number, e.g. 000.pt")
        try:
            sp, ia, day = _convert_day(src, split, pt, common)
        except DataError:
            raise
        except (TypeError, ValueError, KeyError, IndexError, AttributeError, RuntimeError) as exc:
            # a safety net: any content the checks above did not foresee still names the file
            raise DataError(pt, None, f"unexpected content ({type(exc).__name__}: {exc})") from None
        if static_parent is None:
            static_parent, initial = sp, ia
        elif sp != static_parent:
            raise DataError(pt, "edges[0]", "static layout differs from the first day")
        elif ia != initial:
            raise DataError(pt, "edges[0]", "the day does not start from the household's initial arrangement")
        days_out[split][pt.stem] = day

    assert static_parent is not None and initial is not None
    static_parent[HOME_ID] = None

    def room_of(nid: int) -> int | None:
        cur, seen = static_parent.get(nid), {nid}
        while cur is not None and categories[idx_of[cur]] != "Rooms":
            if cur in seen:  # a cycle would loop forever
                raise DataError(files[0][1], "edges[0]", f"static node {nid} has a cycle above it")
            seen.add(cur)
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
    _write_script_lines(src, Path(out), name, files)
    return load_household(out)


def _check_replaceable(target: Path) -> None:
    """An existing non-empty ``householdX`` may be written over only when it is compact data (an earlier import)."""
    if not target.exists() or (target.is_dir() and not any(target.iterdir())):
        return
    try:
        ours = target.is_dir() and json.loads((target / "meta.json").read_text()).get("format") == FORMAT
    except (OSError, ValueError, AttributeError):
        ours = False
    if not ours:
        raise DataError(target, None, "exists and is not compact household data (no meta.json with format "
                        f"{FORMAT!r}); nothing was written: move it away or choose another OUT")


def _write_script_lines(src: Path, out: Path, name: str, files: list[tuple[str, Path]]) -> None:
    """``script_lines.json`` (the person's fine plan, for ``--protocol paper``) from the published
    ``converted_scripts_*``, when they are there; days without a script are left out (and named by the
    loader if the paper protocol needs them)."""
    from .script_lines import FILENAME, lines_from_converted_script, script_lines_document

    days, sources = {}, {}
    for split, pt in files:
        script = src / f"converted_scripts_{split}" / f"{pt.stem}.json"
        if script.exists():
            days[f"{split}/{pt.stem}"] = lines_from_converted_script(script)
            sources[f"{split}/{pt.stem}"] = script
    if not days:
        return
    doc = script_lines_document(name, days, sources, {"url": SOURCE_URL, "commit": SOURCE_COMMIT,
                                                      "path": f"{name}/converted_scripts_{{train,test}}/NNN.json"})
    (out / FILENAME).write_text(json.dumps(doc, separators=(",", ":")) + "\n", encoding="utf-8")


def import_tree(src: Path, out: Path, progress: Callable[[Iterable], Iterable] | None = None) -> list[Household]:
    """Import every ``HouseholdX`` found under ``src`` into ``out/householdX``.

    All households are converted into a temporary folder inside ``out`` first, verified there (keys non-empty
    and distinct ignoring case, also from the root's other households; every day file and the script lines
    re-read as a run reads them) and renamed into place only when every one of them passed: a bad input leaves
    ``out`` as it was. The command holds the root's lock (``data.root``) and first cleans what a killed import
    left there (an earlier household moved aside is put back).
    """
    import dataclasses
    import os
    import shutil
    import sys

    from .compact import household_dirs
    from .root import check_keys, clean_leftovers, lock_data_root, verify_root

    sources = find_household_sources(Path(src))
    if not sources:
        raise DataError(src, None, "no HouseholdX/processed_seqLM_coarse/common_data.json found here")
    out = Path(out)
    check_keys(out, list(sources), [k for k in _existing_keys(out) if k not in sources], where=Path(src))
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # a file there, or a place nobody can write
        raise UsageError(f"output directory {out}: cannot create it ({exc.strerror or exc})") from None
    with lock_data_root(out, "data import"):
        for line in clean_leftovers(out):
            print(f"initiative: {line} in {out} (left by a killed `initiative data` command)", file=sys.stderr)
        existing = [k for k in _existing_keys(out) if k not in sources]  # again, now that no other writer can add
        check_keys(out, list(sources), existing, where=Path(src))  # before any work: "Household", "A" and "a"
        for key in sources:  # before any work: never write over a folder that is not compact data of ours
            _check_replaceable(out / f"household{key}")
        stage = out / f".import.tmp{os.getpid()}"
        shutil.rmtree(stage, ignore_errors=True)
        try:
            staged = [import_household(hdir, stage / f"household{key}", progress=progress)
                      for key, hdir in sources.items()]
            verify_root(stage, require_all_days=False)
            lic = next((p for p in [Path(src) / "LICENSE", *Path(src).glob("*/LICENSE")] if p.exists()), None)
            if lic is not None:
                (stage / "LICENSE").write_bytes(lic.read_bytes())
            result = []
            for h in staged:  # every household converted and verified: now swap them in
                final = out / Path(h.path).name
                old = out / f".{final.name}.old{os.getpid()}"
                if final.exists():
                    os.replace(final, old)
                os.replace(h.path, final)
                shutil.rmtree(old, ignore_errors=True)
                result.append(dataclasses.replace(h, path=str(final)))
            if (stage / "LICENSE").exists():
                os.replace(stage / "LICENSE", out / "LICENSE")
        finally:
            shutil.rmtree(stage, ignore_errors=True)
        household_dirs(out)  # the root as a run will see it (a twin appearing meanwhile is named now)
    return result


def _existing_keys(out: Path) -> list[str]:
    """Keys of the households already in ``out`` (by folder name, whatever their content)."""
    if not out.is_dir():
        return []
    return [p.name[len("household"):] for p in out.iterdir()
            if p.is_dir() and p.name.lower().startswith("household") and (p / "meta.json").exists()]
