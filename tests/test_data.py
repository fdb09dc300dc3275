"""The compact-format loader on the real data, and one clear error per kind of bad input."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from initiative.data import DataError, load_household, parse_households, resolve_data_root
from initiative.data.compact import find_cycle
from initiative.errors import UsageError


def test_real_data_round_trip(households):
    assert sorted(households) == ["A", "B", "C"]
    expected_moves = {"A": 4914, "B": 3979, "C": 4014}  # the data set README's totals
    for key, h in households.items():
        assert len(h.days) == 75
        assert [d.split for d in h.days] == ["train"] * 65 + ["test"] * 10
        assert h.num_moves == expected_moves[key]
        assert len(h.nodes) == 93 and sum(n.movable for n in h.nodes.values()) == 61
        assert h.data_version.startswith("homer_plus_compact-v1+sha256:")
        # replaying every day from the initial arrangement reproduces each move's source
        for d in h.days:
            state = dict(h.initial_arrangement)
            for m in d.moves:
                assert state[m.obj] == m.src
                state[m.obj] = m.dst
            assert len(d.activity) == 109


def test_data_version_changes_with_content(tmp_path, data_root):
    a = load_household(data_root / "householdA")
    dst = _mini_copy(data_root, tmp_path)
    p = dst / "days" / "train" / "000.json"
    d = json.loads(p.read_text())
    d["activity"][0] = "sleep" if d["activity"][0] != "sleep" else "idle"  # another listed activity
    p.write_text(json.dumps(d))
    b = load_household(dst)
    assert a.data_version != b.data_version


def test_resolution_order(monkeypatch, tmp_path, data_root):
    monkeypatch.setenv("INITIATIVE_DATA", str(data_root))
    assert resolve_data_root(None) == data_root
    assert resolve_data_root(data_root.parent) == data_root  # the folder holding homer_plus/ is accepted
    monkeypatch.delenv("INITIATIVE_DATA")
    monkeypatch.setenv("INITIATIVE_CACHE", str(tmp_path / "cache"))
    with pytest.raises(DataError, match="initiative data fetch"):
        resolve_data_root(None)
    with pytest.raises(DataError, match="no HOMER"):
        resolve_data_root(tmp_path)
    with pytest.raises(UsageError, match="unknown household 'Z'"):
        parse_households("A,Z", data_root)


def _mini_copy(data_root: Path, tmp_path: Path, days=("000", "001")) -> Path:
    """householdA with only a few training days, to corrupt in tests."""
    src = data_root / "householdA"
    dst = tmp_path / "householdA"
    (dst / "days" / "train").mkdir(parents=True)
    meta = json.loads((src / "meta.json").read_text())
    meta["days"] = {"train": list(days), "test": []}
    (dst / "meta.json").write_text(json.dumps(meta))
    for d in days:
        shutil.copy(src / "days" / "train" / f"{d}.json", dst / "days" / "train" / f"{d}.json")
    return dst


def _edit(path: Path, fn):
    obj = json.loads(path.read_text())
    fn(obj)
    path.write_text(json.dumps(obj))


def _expect(dst: Path, file: str, field: str | None, msg: str):
    with pytest.raises(DataError) as info:
        load_household(dst)
    err = info.value
    assert err.path.endswith(file), err
    if field is not None:
        assert err.field == field, err
    assert msg in err.message, err


def test_mini_copy_loads(tmp_path, data_root):
    h = load_household(_mini_copy(data_root, tmp_path))
    assert len(h.days) == 2


def test_not_json(tmp_path, data_root):
    dst = _mini_copy(data_root, tmp_path)
    (dst / "days" / "train" / "001.json").write_text('{"events": [')
    _expect(dst, "001.json", None, "not valid JSON")


def test_missing_field(tmp_path, data_root):
    dst = _mini_copy(data_root, tmp_path)
    _edit(dst / "days" / "train" / "000.json", lambda d: d["events"][3].pop("to"))
    _expect(dst, "000.json", "events[3].to", "missing field")
    dst2 = _mini_copy(data_root, tmp_path / "b")
    _edit(dst2 / "meta.json", lambda m: m.pop("initial_arrangement"))
    _expect(dst2, "meta.json", "initial_arrangement", "missing field")


def test_wrong_type(tmp_path, data_root):
    dst = _mini_copy(data_root, tmp_path)
    _edit(dst / "days" / "train" / "000.json", lambda d: d["events"][0].update(t="06:20"))
    _expect(dst, "000.json", "events[0].t", "expected int")


def test_unknown_node_id(tmp_path, data_root):
    dst = _mini_copy(data_root, tmp_path)
    _edit(dst / "days" / "train" / "000.json", lambda d: d["events"][2].update(to=424242))
    _expect(dst, "000.json", "events[2].to", "unknown node id 424242")


def test_move_of_a_static_node(tmp_path, data_root):
    dst = _mini_copy(data_root, tmp_path)
    # 114 is a table: static
    _edit(dst / "days" / "train" / "000.json", lambda d: d["events"][0].update(obj=114, **{"from": 41}))
    _expect(dst, "000.json", "events[0].obj", "is static and cannot move")


def test_from_does_not_match_replay(tmp_path, data_root):
    dst = _mini_copy(data_root, tmp_path)
    _edit(dst / "days" / "train" / "000.json", lambda d: d["events"][0].update(**{"from": 17}))
    _expect(dst, "000.json", "events[0].from", "when replayed")


@pytest.mark.parametrize("t,why", [(385, "off the tick grid"), (1450, "outside the day"), (360, "outside the day")])
def test_times_off_grid_or_outside_the_day(tmp_path, data_root, t, why):
    dst = _mini_copy(data_root, tmp_path)
    _edit(dst / "days" / "train" / "000.json", lambda d: d["events"][0].update(t=t))
    _expect(dst, "000.json", "events[0].t", "off the tick grid or outside the day")


def test_events_out_of_order(tmp_path, data_root):
    dst = _mini_copy(data_root, tmp_path)
    _edit(dst / "days" / "train" / "000.json", lambda d: d["events"][5].update(t=370))
    _expect(dst, "000.json", "events[5].t", "out of time order")


def test_cycle_in_initial_arrangement(tmp_path, data_root):
    dst = _mini_copy(data_root, tmp_path)

    def make_cycle(m):
        cls = {n["class"]: n["id"] for n in m["nodes"]}
        ia = {e["obj"]: e for e in m["initial_arrangement"]}
        ia[cls["bowl"]]["parent"] = cls["spoon"]  # the bowl on the spoon ...
        ia[cls["spoon"]]["parent"] = cls["bowl"]  # ... and the spoon in the bowl

    _edit(dst / "meta.json", make_cycle)
    _expect(dst, "meta.json", "initial_arrangement", "cycle in the arrangement")


def test_cycle_made_by_a_move(tmp_path, data_root):
    dst = _mini_copy(data_root, tmp_path)
    meta = json.loads((dst / "meta.json").read_text())
    knife = next(n["id"] for n in meta["nodes"] if n["class"] == "knife")
    knifeblock = next(n["id"] for n in meta["nodes"] if n["class"] == "knifeblock")

    def into_child(d):  # the knife sits in the knifeblock; putting the knifeblock onto the knife is a cycle
        d["events"].insert(0, {"t": 370, "obj": knifeblock, "from": 41, "to": knife})
        d["num_events"] = len(d["events"])

    _edit(dst / "days" / "train" / "000.json", into_child)
    _expect(dst, "000.json", "events[0].to", "cycle")


def test_num_events_mismatch(tmp_path, data_root):
    dst = _mini_copy(data_root, tmp_path)
    _edit(dst / "days" / "train" / "000.json", lambda d: d.update(num_events=3))
    _expect(dst, "000.json", "num_events", "events are listed")


def test_schedule_with_impossible_times(tmp_path, data_root):
    dst = _mini_copy(data_root, tmp_path)
    _edit(dst / "days" / "train" / "000.json", lambda d: d["schedule"][0].update(start=500, end=400))
    _expect(dst, "000.json", "schedule[0].end", "before it starts")


def test_missing_day_file(tmp_path, data_root):
    dst = _mini_copy(data_root, tmp_path)
    (dst / "days" / "train" / "001.json").unlink()
    _expect(dst, "001.json", None, "file not found")


def test_find_cycle():
    assert find_cycle({1: 2, 2: None, 3: 1}) == []
    assert set(find_cycle({1: 2, 2: 3, 3: 1, 4: None})) == {1, 2, 3}
