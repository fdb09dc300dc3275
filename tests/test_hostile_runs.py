"""Hostile and careless input to run folders, checkpoints and the readers of runs (issue 35 items 1, 2, 7, 9, 13,
14, 15, 16 and 17's plotly labels): nothing a user owns is overwritten or deleted, a kill never mixes two runs,
and a crafted file gives one clear line, never a traceback and never exit 0.

Each test is named for what it guards. Tiny hand-made households (data/toy.py) keep them fast.
"""

from __future__ import annotations

import gzip
import json
import os
import platform
import signal
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import pytest
import torch

from initiative.cli import main
from initiative.data import DataError
from initiative.data.toy import PERIODIC_DAY, PERIODIC_LOCATIONS, PERIODIC_OBJECTS, periodic_household, toy_household
from initiative.errors import UsageError
from initiative.experiments.offline import feed_training_days
from initiative.experiments.runner import RESULTS_SCHEMA_VERSION, RunSpec, code_version, run_household
from initiative.metrics import aggregate
from initiative.report import store
from initiative.report.results import read_results
from initiative.robots import make_robot
from initiative.robots.base import RobotContext
from initiative.sim.loop import LoopConfig
from test_bad_inputs import assert_one_clear_line, cli

SRC = Path(__file__).resolve().parents[1] / "src"


def second_household(n_days: int = 7):
    return toy_household(PERIODIC_LOCATIONS, PERIODIC_OBJECTS, [list(PERIODIC_DAY)] * n_days,
                         name="HouseholdSecond", key="Second")


def toy_results(robot: str = "oracle", households=None, n_days: int = 7) -> dict:
    """What runner.run returns, on toy households (one per key)."""
    hhs = households or [periodic_household(n_days)]
    spec = RunSpec(robot=robot, households=[h.key for h in hhs], loop=LoopConfig(protocol="net", warmup_days=5))
    per = {}
    for h in hhs:
        per[h.key] = run_household(spec, h)
        per[h.key]["_household"] = h
    return {"schema_version": RESULTS_SCHEMA_VERSION, "config": spec.config(Path("toy"), list(per)),
            "code_version": code_version(), "data_version": "toy", "households": per, "summary": aggregate(per),
            "environment": {"python": platform.python_version()}, "wall_seconds": 0.0}


def robot_moves(run_dir: Path, key: str) -> list:
    """Every robot move of a household as the run folder's readers see it (None: no timeline)."""
    found = read_results(run_dir).ledger_records(key)
    if found is None:
        return None
    return [r["ledger"]["robot_moves"] for _d, r in sorted(found[1].items())]


def in_memory_moves(results: dict, key: str) -> list:
    _head, days = store.in_memory(results["households"][key])
    return [r["ledger"]["robot_moves"] for _d, r in sorted(days.items())]


@pytest.fixture(scope="module")
def two_runs():
    """Run 1: the oracle on two households; run 2: a robot that does nothing, on one of them."""
    first = toy_results("oracle", [periodic_household(7), second_household(7)])
    second = toy_results("nothing", [periodic_household(7)])
    assert in_memory_moves(first, "Periodic") != in_memory_moves(second, "Periodic")
    return first, second


@pytest.fixture
def toy_run(tmp_path, two_runs) -> Path:
    store.write_results(two_runs[0], tmp_path / "run")
    return tmp_path / "run"


# ----------------------------------------------------------------------------------------------
# 35.2: a run folder is written as one unit


class Killed(BaseException):
    """Stands for SIGKILL at the worst moment (nothing after it runs, no cleanup but what `finally` does)."""


@pytest.mark.parametrize("at", ["old ledgers set aside", "new ledgers swapped in", "results.json replaced"])
def test_a_kill_between_ledgers_and_results_json_never_mixes_runs_nor_loses_the_old_one(
        toy_run, two_runs, monkeypatch, at):
    first, second = two_runs
    before = (toy_run / "results.json").read_bytes()
    renames = {"old ledgers set aside": 1, "new ledgers swapped in": 2}
    if at in renames:
        real, calls = os.rename, []

        def rename(a, b):
            calls.append(a)
            if len(calls) == renames[at]:
                raise Killed
            return real(a, b)
        monkeypatch.setattr(store.os, "rename", rename)
    else:
        def atomic_write(path, text):
            raise Killed
        monkeypatch.setattr(store, "atomic_write", atomic_write)
    with pytest.raises(Killed):
        store.write_results(second, toy_run)
    monkeypatch.undo()
    # the old results.json, with the old run's own moves for both households (none of the new run's)
    assert (toy_run / "results.json").read_bytes() == before
    assert robot_moves(toy_run, "Periodic") == in_memory_moves(first, "Periodic")
    assert robot_moves(toy_run, "Second") == in_memory_moves(first, "Second")
    assert main(["view", str(toy_run), "--household", "Second", "--out", str(toy_run / "v.html")]) == 0
    # the next write completes, and leaves nothing of the killed one behind
    store.write_results(second, toy_run)
    assert robot_moves(toy_run, "Periodic") == in_memory_moves(second, "Periodic")
    assert sorted(p.name for p in (toy_run / "ledgers").iterdir()) == ["Periodic.jsonl.gz"]
    assert not [p for p in toy_run.iterdir() if ".tmp" in p.name]


def test_a_sigkill_while_writing_a_run_leaves_the_old_run_readable(tmp_path, two_runs):
    """A real SIGKILL, in a child, right after the new ledgers are swapped in (results.json still the old)."""
    run = tmp_path / "run"
    store.write_results(two_runs[0], run)
    before = (run / "results.json").read_bytes()
    child = textwrap.dedent(f"""
        import os, signal, sys
        sys.path[:0] = [{str(SRC)!r}, {str(Path(__file__).parent)!r}]
        from initiative.report import store
        from test_hostile_runs import toy_results
        res = toy_results("nothing")
        real, n = os.rename, []
        def rename(a, b):
            real(a, b)
            n.append(a)
            if len(n) == 2:
                os.kill(os.getpid(), signal.SIGKILL)
        store.os.rename = rename
        store.write_results(res, {str(run)!r})
    """)
    p = subprocess.run([sys.executable, "-c", child], capture_output=True, text=True, timeout=120,
                       env={**os.environ, "PYTHONPATH": str(SRC)})
    assert p.returncode == -signal.SIGKILL, p.stderr
    assert (run / "results.json").read_bytes() == before
    assert robot_moves(run, "Periodic") == in_memory_moves(two_runs[0], "Periodic")
    assert robot_moves(run, "Second") == in_memory_moves(two_runs[0], "Second")


def test_a_ledger_of_another_run_is_not_drawn_under_this_table(toy_run, two_runs, tmp_path, capsys):
    other = tmp_path / "other"
    store.write_results(two_runs[1], other)
    (toy_run / "ledgers" / "Periodic.jsonl.gz").write_bytes((other / "ledgers" / "Periodic.jsonl.gz").read_bytes())
    code, _, err = cli(["view", str(toy_run), "--out", str(tmp_path / "v.html")], capsys)
    assert_one_clear_line(code, err, ("Periodic.jsonl.gz", "not the ledger results.json names"), 1)
    assert not (tmp_path / "v.html").exists()


# ----------------------------------------------------------------------------------------------
# 35.7: stale temporary files are only this project's


def test_run_out_keeps_a_users_files_that_look_like_temps(toy_run, two_runs):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    users = ["export.tmp4000000", "thesis.tex.tmp77777", f".notes.tmp{dead.pid}", f"data.json.tmp{dead.pid}"]
    for name in users:
        (toy_run / name).write_text("mine")
    store.write_results(two_runs[1], toy_run)
    assert all((toy_run / name).read_text() == "mine" for name in users)


def test_an_absurd_pid_in_a_temp_name_is_no_overflow(toy_run, two_runs):
    names = [".results.json.tmp99999999999999999999999", ".results.json.initiative.tmp99999999999999999999999"]
    for name in names:
        (toy_run / name).write_text("?")
    assert main(["view", str(toy_run), "--out", str(toy_run / "v.html")]) == 0
    store.write_results(two_runs[1], toy_run)  # remove_stale_temps ran: no OverflowError from os.kill
    assert all((toy_run / name).exists() for name in names)


# ----------------------------------------------------------------------------------------------
# 35.1: save= writes only a new file or a checkpoint this project wrote

FAST = {"max_epochs": 2, "patience": 2, "fisher_samples": 16}


def _streak(household, **extra):
    return make_robot("streak", RobotContext(household.info, options={**FAST, **extra}, seed=0, loop=LoopConfig()))


@pytest.fixture(scope="module")
def periodic():
    return periodic_household(6)


@pytest.fixture(scope="module")
def checkpoint(periodic, tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("ckpt") / "ck.pt"
    robot = _streak(periodic, save=str(path))
    feed_training_days(robot, periodic, periodic.days[:-1])
    assert robot.train_pending() and path.is_file()
    return path


def test_save_refuses_a_users_text_file(periodic, tmp_path):
    notes = tmp_path / "notes.txt"
    notes.write_text("my thesis\n")
    with pytest.raises(UsageError, match="not a checkpoint this project wrote"):
        _streak(periodic, save=str(notes))
    assert notes.read_text() == "my thesis\n"


def test_save_refuses_a_users_file_that_appears_during_the_run(periodic, tmp_path):
    target = tmp_path / "later.pt"
    robot = _streak(periodic, save=str(target))
    target.write_text("someone else's")
    feed_training_days(robot, periodic, periodic.days[:-1])
    with pytest.raises(UsageError, match="not a checkpoint this project wrote"):
        robot.train_pending()
    assert target.read_text() == "someone else's"


def test_save_refuses_a_non_regular_file(periodic, tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(UsageError, match="not a regular file"):
        _streak(periodic, save=str(fifo))
    assert fifo.is_fifo()


def test_save_refuses_a_symlink(periodic, tmp_path, checkpoint):
    link = tmp_path / "link.pt"
    link.symlink_to(checkpoint)
    with pytest.raises(UsageError, match="symbolic link"):
        _streak(periodic, save=str(link))
    assert link.is_symlink()


def test_save_from_the_command_line_refuses_a_users_file_in_one_line(tmp_path, capsys, data_root):
    notes = tmp_path / "notes.txt"
    notes.write_text("keep me")
    code, _, err = cli(["run", "--robot", "streak", "--robot-opt", f"save={notes}", "--households", "A",
                        "--data", str(data_root), "--days", "6", "--quiet", "--out", str(tmp_path / "run")], capsys)
    assert_one_clear_line(code, err, (str(notes), "not a checkpoint this project wrote"), 2)
    assert notes.read_text() == "keep me"


def test_save_replaces_its_own_checkpoint(periodic, checkpoint, tmp_path):
    path = tmp_path / "ck.pt"
    path.write_bytes(checkpoint.read_bytes())
    robot = _streak(periodic, save=str(path))  # accepted: a file this project wrote
    feed_training_days(robot, periodic, periodic.days[:-2])
    assert robot.train_pending()
    assert path.read_bytes() != checkpoint.read_bytes() and _streak(periodic, checkpoint=str(path)).trained


# ----------------------------------------------------------------------------------------------
# 35.14: bad checkpoints are one clear line


def _tampered(checkpoint: Path, path: Path, edit) -> Path:
    state = torch.load(checkpoint, map_location="cpu", weights_only=True)
    state = {**state, "model": {**state["model"], "net": dict(state["model"]["net"])}}
    edit(state)
    torch.save(state, path)
    return path


def _first_weight(state) -> str:
    return next(k for k, v in state["model"]["net"].items() if v.is_floating_point())


@pytest.mark.parametrize("case", ["nan", "inf"])
def test_checkpoint_with_non_finite_weights_is_refused(periodic, checkpoint, tmp_path, case):
    def edit(s):
        k = _first_weight(s)
        t = s["model"]["net"][k].clone()
        t.view(-1)[0] = float(case)
        s["model"]["net"][k] = t
    path = _tampered(checkpoint, tmp_path / "bad.pt", edit)
    with pytest.raises(DataError, match="NaN or infinite") as e:
        _streak(periodic, checkpoint=str(path))
    assert str(e.value).startswith(f"{path}: model.net.")


def test_checkpoint_with_integer_weights_is_refused(periodic, checkpoint, tmp_path):
    def edit(s):
        k = _first_weight(s)
        s["model"]["net"][k] = s["model"]["net"][k].to(torch.int64)
    path = _tampered(checkpoint, tmp_path / "int.pt", edit)
    with pytest.raises(DataError, match="int64") as e:
        _streak(periodic, checkpoint=str(path))
    assert str(e.value).startswith(f"{path}: model.net.")


def test_bit_flipped_checkpoint_fails_its_crc(periodic, checkpoint, tmp_path):
    data = bytearray(checkpoint.read_bytes())
    with zipfile.ZipFile(checkpoint) as z:
        # a byte of the pickle (torch stores members uncompressed): on main this one loaded without a word
        big = next(i for i in z.infolist() if i.filename.endswith("data.pkl"))
        offset = big.header_offset + 30 + len(big.filename.encode()) + len(big.extra) + big.file_size // 2
    data[offset] ^= 0x10
    path = tmp_path / "flipped.pt"
    path.write_bytes(bytes(data))
    with pytest.raises(DataError, match="CRC"):
        _streak(periodic, checkpoint=str(path))


@pytest.mark.parametrize("lr", [float("nan"), -0.01, float("inf")], ids=["nan", "negative", "inf"])
def test_checkpoint_with_an_insane_learning_rate_is_refused(periodic, checkpoint, tmp_path, lr):
    path = _tampered(checkpoint, tmp_path / "lr.pt", lambda s: s["model"].update({"lr": lr}))
    with pytest.raises(DataError, match="model.lr"):
        _streak(periodic, checkpoint=str(path))


@pytest.mark.parametrize("lr", ["nan", "inf", "-1"])
def test_learning_rate_option_must_be_finite_and_positive(periodic, lr):
    with pytest.raises(UsageError, match="lr="):
        _streak(periodic, lr=float(lr))


# ----------------------------------------------------------------------------------------------
# 35.9, 35.13, 35.15, 35.16: crafted run folders read by view, explain and compare


def _craft(toy_run: Path, edit) -> Path:
    doc = json.loads((toy_run / "results.json").read_text())
    edit(doc)
    (toy_run / "results.json").write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return toy_run


def _rekey(new: str):
    def edit(doc):
        doc["households"] = {new: doc["households"]["Periodic"]}
        doc["ledgers"] = {new: doc["ledgers"]["Periodic"]}
    return edit


@pytest.mark.results_schema_exempt
@pytest.mark.parametrize("key", ["../../outside", "x/../../ESCAPED_VIEW", "/abs", ".."])
def test_view_refuses_a_household_key_that_is_a_path(toy_run, tmp_path, key, capsys):
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "ledgers").mkdir()
    (outside / "ledgers" / "outside.jsonl.gz").write_bytes((toy_run / "ledgers" / "Periodic.jsonl.gz").read_bytes())
    _craft(toy_run, _rekey(key))
    before = sorted(p.name for p in tmp_path.rglob("*"))
    code, _, err = cli(["view", str(toy_run)], capsys)
    assert_one_clear_line(code, err, ("results.json", "is not a name"), 1)
    assert sorted(p.name for p in tmp_path.rglob("*")) == before


def _bomb(path: Path, mib: int) -> None:
    """A gzip file of ``mib`` MiB of zeros after a valid ledger header: a few hundred KB on disk."""
    chunk = b"0" * 2**20
    with gzip.open(path, "wb", compresslevel=1) as gz:
        gz.write(b'{"format":1,"household":"Periodic","nodes":{}}\n[')
        for _ in range(mib):
            gz.write(chunk)


@pytest.mark.results_schema_exempt
def test_view_stops_a_gzip_bomb_ledger_at_its_cap(toy_run, tmp_path, capsys):
    import time

    ledger = toy_run / "ledgers" / "Periodic.jsonl.gz"
    _bomb(ledger, 48)
    assert ledger.stat().st_size < 2**20
    _craft(toy_run, lambda d: d.pop("ledgers"))  # as a run written before results.json named its ledgers
    t0 = time.perf_counter()
    code, _, err = cli(["view", str(toy_run), "--out", str(tmp_path / "v.html")], capsys)
    assert_one_clear_line(code, err, ("Periodic.jsonl.gz", "decompresses to more than"), 1)
    assert time.perf_counter() - t0 < 20


CRAFTED = {
    "deep_nesting": None,  # written as text below (json.dumps cannot write it)
    "400_digit_figure": lambda d: d["households"]["Periodic"].update({"net_saved_pct": 10 ** 400}),
    "summary_f1_empty": lambda d: d["summary"].update({"f1": {}}),
    "string_mean": lambda d: d["summary"]["net_saved_pct"].update({"mean": "57"}),
    "day_without_net_saved": lambda d: d["households"]["Periodic"]["days"][5].pop("net_saved_pct"),
    "string_day_counts": lambda d: d["households"]["Periodic"]["days"][5]["counts"].update({"skipped": "8"}),
    "string_counts": lambda d: d["households"]["Periodic"]["counts"].update({"skipped": "8"}),
    "nan_figure": lambda d: d["households"]["Periodic"].update({"f1": float("nan")}),
    "inf_std": lambda d: d["summary"]["f1"].update({"std": float("inf")}),
    "day_index_text": lambda d: d["households"]["Periodic"]["days"][5].update({"day": "5"}),
}
FIELD = {"400_digit_figure": "households.Periodic.net_saved_pct", "summary_f1_empty": "summary.f1.mean",
         "string_mean": "summary.net_saved_pct.mean", "day_without_net_saved": "days[5].net_saved_pct",
         "string_day_counts": "days[5].counts.skipped", "string_counts": "households.Periodic.counts.skipped",
         "nan_figure": "results.json", "inf_std": "results.json", "deep_nesting": "nested",
         "day_index_text": "days[5].day"}


@pytest.mark.results_schema_exempt
@pytest.mark.parametrize("command", ["view", "explain", "compare"])
@pytest.mark.parametrize("case", CRAFTED)
def test_a_crafted_results_json_is_one_clear_line(toy_run, tmp_path, command, case, capsys):
    if case == "deep_nesting":
        text = (toy_run / "results.json").read_text()
        (toy_run / "results.json").write_text(text.replace('"config": {', '"config": {"x": ' + "[" * 100000
                                                           + "]" * 100000 + ",", 1))
    else:
        _craft(toy_run, CRAFTED[case])
    argv = {"view": ["view", str(toy_run), "--out", str(tmp_path / "v.html")],
            "explain": ["explain", str(toy_run)],
            "compare": ["compare", str(toy_run), "--resamples", "10", "--out", str(tmp_path / "c.png")]}[command]
    code, out, err = cli(argv, capsys)
    assert_one_clear_line(code, err, (FIELD[case],), 1)
    assert not (tmp_path / "v.html").exists() and not (tmp_path / "c.png").exists()


# ----------------------------------------------------------------------------------------------
# 35.17: node class names are text in the view's plotly labels


def test_node_class_names_render_as_text_in_tick_labels():
    from initiative.report.view import timeline_figure

    head = {"nodes": {"1": ['<a href="http://x">mug</a>', "object"], "2": ["<span>table</span>", "place"]},
            "day_start": 360, "day_end": 1440}
    rec = {"plan": [[400, 1, 2, 2]], "ledger": {"outcomes": ["as_is"], "entries": [], "robot_moves": [],
                                                 "rejections": []}}
    fig = timeline_figure(head, rec, "t")
    labels = list(fig.layout.yaxis.ticktext)
    assert labels == ['&lt;a href=&quot;http://x&quot;&gt;mug&lt;/a&gt;'], labels
    assert all("<" not in x for x in labels)


# ----------------------------------------------------------------------------------------------
# issue 33.4: the results file has one owner and the import circles through it are gone


def test_the_results_file_has_one_owner_and_no_import_circle_through_it():
    from test_layering import SRC as ROOT, imports, module_name

    graph = {}
    for path in ROOT.rglob("*.py"):
        graph[module_name(path, ROOT)] = {t for t, _ in imports(path, ROOT)}
    mods = ["initiative", "initiative.api", "initiative.experiments.runner", "initiative.report.results",
            "initiative.report.view", "initiative.report.store", "initiative.report.ledgers"]

    def reaches(a, b, seen=None):
        seen = seen or set()
        for t in graph.get(a, ()):
            if t == b or (t in mods and t not in seen and (seen.add(t) or reaches(t, b, seen))):
                return True
        return False
    assert not [m for m in mods if reaches(m, m)], "an import circle through the results file"
    import initiative.metrics as M
    import initiative.report.results as R
    assert R.HEADLINE is M.HEADLINE is store.HEADLINE
    assert "HEADLINE =" not in (ROOT / "report" / "results.py").read_text()
