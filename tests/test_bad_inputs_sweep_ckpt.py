"""Bad sweep files, tampered sweep cells and tampered checkpoints: one clear line, never a traceback.

A sweep file that cannot be read is a usage error naming it. A cell file of a resumed sweep that
is not a well-formed finished cell is recomputed, with one line naming the file and the field
(``finished_cells``). A checkpoint whose fields are malformed is a data error naming the file and
the field, at load time (not at the first retrain).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
import yaml

from initiative.data import DataError
from initiative.data.toy import periodic_household
from initiative.errors import UsageError
from initiative.experiments.offline import feed_training_days
from initiative.robots import make_robot
from initiative.robots.base import RobotContext
from initiative.sim.loop import LoopConfig
from test_bad_inputs import assert_one_clear_line, cli

# ----------------------------------------------------------------------------------------------
# sweep files (issue 26)


def test_sweep_file_that_is_a_directory_names_it(tmp_path, capsys):
    d = tmp_path / "conf.yaml"
    d.mkdir()
    code, _, err = cli(["sweep", str(d), "--out", str(tmp_path / "o")], capsys)
    assert_one_clear_line(code, err, (str(d), "directory"), 2)


def test_sweep_file_that_is_not_utf8_names_it(tmp_path, capsys):
    f = tmp_path / "conf.yaml"
    f.write_bytes(b"name: t\nrobots: [\xff]\n")
    code, _, err = cli(["sweep", str(f), "--out", str(tmp_path / "o")], capsys)
    assert_one_clear_line(code, err, (str(f), "UTF-8"), 2)


# ----------------------------------------------------------------------------------------------
# tampered cells of a resumed sweep (issue 27)

SWEEP = {"name": "t", "robots": ["nothing"], "users": ["scripted"], "households": ["A"], "days": 3,
         "loop": {"warmup_days": 1}}


@pytest.fixture(scope="module")
def finished_sweep(tmp_path_factory, data_root) -> tuple[Path, bytes]:
    """A finished one-cell sweep (its config next to it) and the bytes of its cell file."""
    d = tmp_path_factory.mktemp("sweep")
    (d / "s.yaml").write_text(yaml.safe_dump(SWEEP))
    from initiative.cli import main

    assert main(["sweep", str(d / "s.yaml"), "--data", str(data_root), "--out", str(d / "out"), "--quiet"]) == 0
    (cell,) = (d / "out" / "cells").glob("*.json")
    return d, cell.read_bytes()


def _tamper(rec: dict, where: str, value) -> None:
    *path, last = where.split(".")
    for k in path:
        rec = rec[k]
    rec[last] = value


@pytest.mark.parametrize("field,value", [("result", {}), ("result.counts", "x"), ("cell.robot_options", [1]),
                                         ("result.counts.skipped", None), ("result.f1", "high")])
def test_tampered_cell_is_recomputed_and_named(finished_sweep, tmp_path, data_root, capsys, field, value):
    src, good = finished_sweep
    out = tmp_path / "out"
    (out / "cells").mkdir(parents=True)
    rec = json.loads(good)
    cell = out / "cells" / f"{rec['cell']['id']}.json"
    _tamper(rec, field, value)  # id, format and versions kept
    cell.write_text(json.dumps(rec))
    capsys.readouterr()
    code, stdout, err = cli(["sweep", str(src / "s.yaml"), "--data", str(data_root), "--out", str(out),
                             "--quiet"], capsys)
    assert code == 0 and "Traceback" not in err, err
    (line,) = [x for x in err.splitlines() if "well-formed" in x]
    # the field is named: the whole result when it is empty, else the field itself
    want = "result.net_saved_pct" if field == "result" else field
    assert str(cell) in line and want in line, line
    again, before = json.loads(cell.read_text())["result"], json.loads(good)["result"]
    assert again["counts"] == before["counts"] and again["f1"] == before["f1"]  # recomputed, same figures
    assert "1/1 cells" in stdout


# ----------------------------------------------------------------------------------------------
# tampered checkpoints (issues 28, 29, and checkpoint=<a directory>)

FAST = {"max_epochs": 2, "patience": 2, "fisher_samples": 16}


def _streak(household, **extra):
    return make_robot("streak", RobotContext(household.info, options={**FAST, **extra}, seed=0, loop=LoopConfig()))


@pytest.fixture(scope="module")
def periodic():
    return periodic_household(6)


@pytest.fixture(scope="module")
def checkpoint(periodic, tmp_path_factory) -> dict:
    """The state of a STREAK checkpoint trained on the toy household (its rehearsal buffer not empty)."""
    path = tmp_path_factory.mktemp("ckpt") / "ck.pt"
    robot = _streak(periodic, save=str(path))
    feed_training_days(robot, periodic, periodic.days[:-1])
    assert robot.train_pending() and path.is_file()
    state = torch.load(path, map_location="cpu", weights_only=True)
    assert len(state["model"]["buffer"][2]) > 0
    _streak(periodic, checkpoint=str(path))  # the untouched checkpoint loads
    return state


def _write(state: dict, path: Path, edit) -> Path:
    state = {**state, "model": {**state["model"]}}
    edit(state)
    torch.save(state, path)
    return path


@pytest.mark.parametrize("field,value", [("architecture", []), ("fitted_on", 3)])
def test_checkpoint_field_of_the_wrong_type(checkpoint, periodic, tmp_path, field, value):
    path = _write(checkpoint, tmp_path / "ck.pt", lambda s: s.update({field: value}))
    with pytest.raises(DataError, match=field) as e:
        _streak(periodic, checkpoint=str(path))
    assert str(path) in str(e.value)


@pytest.mark.parametrize("buffer", [
    [None, None, None],
    "buffer",
    lambda b: [b[0], b[1][:-1], b[2]],  # rows that do not pair up
    lambda b: [b[0], b[1], b[2] + 10_000],  # ticks past the day
    lambda b: [b[0].float(), b[1], b[2]],  # not integers
    lambda b: [b[0] * 0 + 10_000, b[1], b[2]],  # parents outside the scene graph
], ids=["none", "str", "rows", "tick", "float", "parent"])
def test_checkpoint_buffer_is_checked_on_load(checkpoint, periodic, tmp_path, buffer):
    def edit(s):
        s["model"]["buffer"] = buffer(s["model"]["buffer"]) if callable(buffer) else buffer

    path = _write(checkpoint, tmp_path / "ck.pt", edit)
    with pytest.raises(DataError, match="model.buffer") as e:
        _streak(periodic, checkpoint=str(path))
    assert str(e.value).startswith(f"{path}: model.buffer: ")


def test_checkpoint_that_is_a_directory_says_so(periodic, tmp_path):
    with pytest.raises(UsageError, match="is a directory"):
        _streak(periodic, checkpoint=str(tmp_path))
