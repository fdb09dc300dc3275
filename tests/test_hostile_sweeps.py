"""Hostile sweeps, configs, LLM endpoints and command lines (issue 35, items 10, 12, 13, 15, 16, 17).

Each test is named after what it guards. Every malformed input ends in one clear line and a non-zero
exit, never a traceback; nothing is reused, written or called that the input did not earn.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from fake_openai import FakeOpenAI
from initiative import yamlio
from initiative.cli.common import EXIT_INVALID
from initiative.errors import UsageError
from initiative.experiments.sweep import MAX_CELLS, SweepConfig, cell_count, check_cell_count, run_cell
from initiative.llm import LLMClient, LLMError, schemas
from test_bad_inputs import assert_one_clear_line, cli

SWEEP = {"name": "t", "robots": ["nothing"], "users": ["scripted"], "households": ["A"], "days": 3,
         "loop": {"warmup_days": 1}}


def _write(path: Path, cfg: dict | str) -> Path:
    path.write_text(cfg if isinstance(cfg, str) else yaml.safe_dump(cfg))
    return path


# ----------------------------------------------------------------------------------------------
# item 10: a resumed sweep reuses only cells whose content is the cell its name says, with sane figures


@pytest.fixture(scope="module")
def finished(tmp_path_factory, data_root) -> tuple[Path, bytes]:
    """A finished one-cell sweep (its config next to it) and the bytes of its cell file."""
    from initiative.cli import main

    d = tmp_path_factory.mktemp("sweep")
    _write(d / "s.yaml", SWEEP)
    assert main(["sweep", str(d / "s.yaml"), "--data", str(data_root), "--out", str(d / "out"), "--quiet"]) == 0
    (cell,) = (d / "out" / "cells").glob("*.json")
    return d, cell.read_bytes()


def _resume_with(finished, tmp_path, data_root, capsys, edit) -> tuple[int, str, str, Path, dict]:
    src, good = finished
    out = tmp_path / "out"
    (out / "cells").mkdir(parents=True)
    rec = json.loads(good)
    cell = out / "cells" / f"{rec['cell']['id']}.json"
    edit(rec)
    cell.write_text(json.dumps(rec))  # json writes NaN and Infinity as the crafted cells have them
    capsys.readouterr()
    code, stdout, err = cli(["sweep", str(src / "s.yaml"), "--data", str(data_root), "--out", str(out), "--quiet"],
                            capsys)
    return code, stdout, err, cell, json.loads(good)


def _set(where: str, value):
    def edit(rec: dict) -> None:
        *path, last = where.split(".")
        for k in path:
            rec = rec[k]
        rec[last] = value
    return edit


@pytest.mark.parametrize("where,value,named", [
    ("cell.robot", "oracle", "its content is not cell"),  # relabelled to another robot, id kept
    ("cell.household", "B", "its content is not cell"),
    ("cell.days", 2, "its content is not cell"),
    ("result.f1", math.nan, "result.f1"),
    ("result.net_saved_pct", math.inf, "result.net_saved_pct"),
    ("result.perturbed_pct", 10 ** 400, "result.perturbed_pct"),
    ("result.counts.skipped", -3, "result.counts.skipped"),
    ("result.user.queries", -1, "result.user.queries"),
])
def test_resumed_sweep_recomputes_a_cell_whose_content_or_figures_do_not_hold(finished, tmp_path, data_root, capsys,
                                                                              where, value, named):
    code, stdout, err, cell, good = _resume_with(finished, tmp_path, data_root, capsys, _set(where, value))
    assert code == 0 and "Traceback" not in err, err
    (line,) = [x for x in err.splitlines() if "well-formed" in x]
    assert str(cell) in line and named in line, line
    again = json.loads(cell.read_text())
    assert again["cell"] == good["cell"] and again["result"]["counts"] == good["result"]["counts"]  # recomputed
    assert "nan" not in stdout and "inf" not in stdout and "1/1 cells" in stdout


def test_resumed_sweep_with_a_folder_named_like_a_cell_says_so_and_leaves_it(finished, tmp_path, data_root, capsys):
    src, good = finished
    cid = json.loads(good)["cell"]["id"]
    folder = tmp_path / "out" / "cells" / f"{cid}.json"
    folder.mkdir(parents=True)
    (folder / "mine.txt").write_text("keep")
    code, _, err = cli(["sweep", str(src / "s.yaml"), "--data", str(data_root), "--out", str(tmp_path / "out"),
                        "--quiet"], capsys)
    assert_one_clear_line(code, err, (str(folder), "not a regular file"), 2)
    assert (folder / "mine.txt").read_text() == "keep"


# ----------------------------------------------------------------------------------------------
# item 12: an endpoint that fails every query is not called once the run cannot be valid any more


def test_failing_endpoint_is_not_called_once_the_fallback_share_cannot_come_back(data_root, monkeypatch, capsys,
                                                                                 tmp_path):
    out = tmp_path / "out"
    with FakeOpenAI() as srv:
        srv.every = lambda n, body: {"content": "not json"}  # answers, so the endpoint is not "down"
        monkeypatch.setenv("OPENAI_BASE_URL", srv.base_url)
        monkeypatch.delenv("OPENAI_API_KEY", raising=False)
        monkeypatch.setenv("INITIATIVE_LLM_CACHE", str(tmp_path / "cache"))
        monkeypatch.setenv("INITIATIVE_LLM_BACKOFF", "0")
        code, _, err = cli(["run", "--robot", "plain-llm", "--user", "adaptive", "--households", "A", "--days", "6",
                            "--data", str(data_root), "--quiet", "--out", str(out)], capsys)
        calls = len(srv.chat_requests())
    res = json.loads((out / "results.json").read_text())
    entry = res["llm_fallbacks"]["by_purpose"]["predict_relocations"]
    q = entry["queries"]  # one per acting tick
    assert code == EXIT_INVALID and res["valid"] is False and entry["fallbacks"] == q > 100
    # 1 % of 108 queries is 1.08: the second failed query (5 attempts each) ends the calls, not the 108th
    assert calls == 2 * 5, calls
    assert entry["reasons"] == {"invalid_json": 2, "gave_up": q - 2} and res["llm"]["gave_up"] == {
        "predict_relocations": 2}
    assert "Traceback" not in err and "fell back on" in err


def test_client_stops_calling_exactly_when_the_share_can_no_longer_come_back(tmp_path):
    with FakeOpenAI() as srv:
        srv.every = lambda n, body: {"content": "not json"}
        c = LLMClient(base_url=srv.base_url, cache_dir=tmp_path / "c", max_retries=0, backoff=0, max_fallback=0.05)
        c.bound_queries("human_decision_observe_redirect", 100)  # 5 failures may still come back; 6 cannot
        for i in range(8):
            with pytest.raises(LLMError) as exc:
                c.chat_json([{"role": "user", "content": f"q{i}"}], schemas.HUMAN_DECISION)
            assert exc.value.reason == ("invalid_json" if i < 6 else "gave_up")
        assert len(srv.chat_requests()) == 6
        # an unbounded purpose is called every time, as before
        for i in range(3):
            with pytest.raises(LLMError):
                c.chat_json([{"role": "user", "content": f"c{i}"}], schemas.HUMAN_DECISION, purpose="check")
        assert len(srv.chat_requests()) == 9


def test_llm_roles_are_bounded_only_where_their_queries_are(households):
    from initiative.experiments.runner import acting_ticks, bound_llm_queries
    from initiative.sim.loop import LoopConfig

    class Recorder:
        def __init__(self):
            self.bounds = {}

        def bound_queries(self, purpose, n):
            self.bounds[purpose] = n

    policy = {"predict_relocations": {"role": "robot", "accepted": False, "per_tick": 1},
              "human_decision_observe_redirect": {"role": "user", "accepted": False, "per_move": True},
              "curate_day": {"role": "robot", "accepted": False}}
    h = households["A"]
    for loop, user_bound, per_day in ((LoopConfig(protocol="net", warmup_days=5), 8, len(h.ticks)),
                                      (LoopConfig(warmup_days=5), None, 108)):  # paper: 108 ticks to 14:30
        ticks = acting_ticks(h, loop, 7)
        assert ticks == 2 * per_day  # days 5 and 6 act
        rec = Recorder()
        bound_llm_queries(rec, policy, loop, ticks)
        want = {"predict_relocations": ticks}
        if user_bound:
            want["human_decision_observe_redirect"] = user_bound * ticks  # the net loop's per-tick move cap
        assert rec.bounds == want
    rec = Recorder()  # an asked-for fallback is never cut short
    bound_llm_queries(rec, {"predict_relocations": {"accepted": True, "per_tick": 1}}, LoopConfig(), 10)
    assert rec.bounds == {}


# ----------------------------------------------------------------------------------------------
# item 13: caps before work


# a valid sweep whose robot_options expand to 10**9 values (main took > 30 s and 1.5 GB before any error)
BOMB = ("name: bomb\nrobots: [nothing]\nhouseholds: [A]\ndays: 3\nloop: {warmup_days: 1}\nrobot_options:\n"
        "  a: &a [x,x,x,x,x,x,x,x,x,x]\n"
        + "".join(f"  {n}: &{n} [{','.join(['*' + p] * 10)}]\n" for p, n in zip("abcdefgh", "bcdefghi")))


def test_yaml_alias_bomb_fails_fast(tmp_path, capsys):
    f = _write(tmp_path / "bomb.yaml", BOMB)
    assert f.stat().st_size < 1024
    t0 = time.perf_counter()
    code, _, err = cli(["sweep", str(f), "--out", str(tmp_path / "o")], capsys)
    assert time.perf_counter() - t0 < 5
    assert_one_clear_line(code, err, (str(f), "expands to more than"), 2)
    assert not (tmp_path / "o").exists()


def test_yaml_over_the_size_cap_is_refused_before_it_is_read(tmp_path, capsys):
    f = tmp_path / "big.yaml"
    f.write_text("name: big\n# " + "x" * (yamlio.MAX_BYTES + 10) + "\n")
    code, _, err = cli(["sweep", str(f), "--out", str(tmp_path / "o")], capsys)
    assert_one_clear_line(code, err, (str(f), "bytes, more than"), 2)
    with pytest.raises(yamlio.TooLargeError):
        yamlio.load("a: 1\n" * (yamlio.MAX_BYTES // 5 + 1))


def test_sweep_file_that_is_a_fifo_is_refused_without_reading_it(tmp_path, capsys):
    f = tmp_path / "fifo.yaml"
    os.mkfifo(f)  # reading it would block for ever
    code, _, err = cli(["sweep", str(f), "--out", str(tmp_path / "o")], capsys)
    assert_one_clear_line(code, err, (str(f), "not a regular file"), 2)


def test_grid_larger_than_the_limit_asks_for_yes(tmp_path, capsys, data_root):
    cfg = {**SWEEP, "grid": {"a": list(range(2000)), "b": list(range(1000))}}
    f = _write(tmp_path / "grid.yaml", cfg)
    t0 = time.perf_counter()
    code, _, err = cli(["sweep", str(f), "--data", str(data_root), "--out", str(tmp_path / "o")], capsys)
    assert time.perf_counter() - t0 < 10
    assert_one_clear_line(code, err, (str(f), "2000000 cells", "--yes"), 2)
    assert not (tmp_path / "o").exists()
    sc = SweepConfig.from_dict(cfg)
    assert cell_count(sc) == 2_000_000 and check_cell_count(sc, yes=True, source="x") == 2_000_000
    small = SweepConfig.from_dict({**SWEEP, "grid": {"a": list(range(MAX_CELLS))}})
    assert check_cell_count(small, yes=False, source="x") == MAX_CELLS == len(small.cells("/d"))


# ----------------------------------------------------------------------------------------------
# item 15: no tracebacks


def test_deeply_nested_sweep_yaml_is_one_line(tmp_path, capsys):
    f = _write(tmp_path / "deep.yaml", "robots: " + "[" * 5000 + "]" * 5000 + "\n")
    code, _, err = cli(["sweep", str(f), "--out", str(tmp_path / "o")], capsys)
    assert_one_clear_line(code, err, (str(f), "nested"), 2)


def test_self_referencing_yaml_alias_is_one_line(tmp_path, capsys):
    f = _write(tmp_path / "rec.yaml", "robots: &a [*a]\n")
    code, _, err = cli(["sweep", str(f), "--out", str(tmp_path / "o")], capsys)
    assert_one_clear_line(code, err, (str(f),), 2)


def test_nul_in_the_sweep_name_is_one_line(tmp_path, capsys):
    f = _write(tmp_path / "nul.yaml", 'name: "a\\0b"\nrobots: [nothing]\n')
    code, _, err = cli(["sweep", str(f)], capsys)
    assert_one_clear_line(code, err, (str(f), "name must be"), 2)


@pytest.mark.parametrize("robot", ["os:system", "builtins:len", "builtins:str"])
def test_robot_factory_that_is_not_one_is_one_line(robot, tmp_path, capsys, data_root):
    code, _, err = cli(["run", "--robot", robot, "--households", "A", "--days", "6", "--data", str(data_root),
                        "--quiet", "--out", str(tmp_path / "o")], capsys)
    assert_one_clear_line(code, err, (f"--robot {robot}",), 2)
    assert not (tmp_path / "o" / "results.json").exists()


@pytest.mark.parametrize("url,why", [("http://[::1", "not a URL"), ("file:///etc/passwd", "only http"),
                                     ("http://localhost:99999/v1", "not a URL"), ("http:///v1", "no host"),
                                     ("ftp://example.org/v1", "only http")])
@pytest.mark.parametrize("command", [["run", "--robot", "nothing"], ["llm", "check"]])
def test_bad_llm_base_url_is_refused_when_the_command_line_is_parsed(url, why, command, tmp_path, capsys):
    t0 = time.perf_counter()
    code, _, err = cli([*command, "--llm-base-url", url], capsys)
    assert time.perf_counter() - t0 < 5  # not 61 s of "unreachable"
    assert_one_clear_line(code, err, ("--llm-base-url", why), 2)


def test_bad_llm_base_url_in_a_sweep_file_or_the_environment_is_one_line(tmp_path, capsys, monkeypatch, data_root):
    f = _write(tmp_path / "s.yaml", {**SWEEP, "llm": {"base_url": "file:///etc/passwd"}})
    code, _, err = cli(["sweep", str(f), "--data", str(data_root), "--out", str(tmp_path / "o")], capsys)
    assert_one_clear_line(code, err, (str(f), "llm.base_url", "only http"), 2)
    monkeypatch.setenv("OPENAI_BASE_URL", "http://[::1")
    code, _, err = cli(["llm", "check"], capsys)
    assert_one_clear_line(code, err, ("$OPENAI_BASE_URL", "not a URL"), 2)


# ----------------------------------------------------------------------------------------------
# item 16: silent acceptances


@pytest.mark.parametrize("text", ["", "# only a comment\n", "---\n"])
def test_empty_sweep_file_is_an_error_not_the_default_sweep(text, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    f = _write(tmp_path / "empty.yaml", text)
    code, _, err = cli(["sweep", str(f)], capsys)
    assert_one_clear_line(code, err, (str(f), "empty sweep file"), 2)
    assert not (tmp_path / "sweeps").exists()


@pytest.mark.parametrize("name", ["..", ".", "a/b", "a\\b", "../../x", " "])
def test_sweep_name_that_is_not_one_folder_is_refused(name, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    f = _write(tmp_path / "n.yaml", {**SWEEP, "name": name})
    code, _, err = cli(["sweep", str(f)], capsys)
    assert_one_clear_line(code, err, (str(f), "name must be"), 2)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["n.yaml"]


@pytest.mark.parametrize("keep", [[1000000000], [3], [0, 7]])
def test_keep_days_outside_the_stream_is_an_error(keep, tmp_path, capsys, data_root):
    f = _write(tmp_path / "k.yaml", {**SWEEP, "keep_days": keep})  # days: 3, so day indices 0..2
    code, _, err = cli(["sweep", str(f), "--data", str(data_root), "--out", str(tmp_path / "o")], capsys)
    assert_one_clear_line(code, err, (str(f), "keep_days", "household A has days 0..2"), 2)
    assert not (tmp_path / "o" / "cells").exists()


# ----------------------------------------------------------------------------------------------
# item 17: workers of a killed sweep do not go on writing cells


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_worker_of_a_killed_sweep_writes_no_cell(tmp_path, data_root):
    (cell,) = SweepConfig.from_dict(SWEEP).cells(str(data_root))
    dead = _dead_pid()
    info = run_cell(cell, str(tmp_path), parent=dead)
    assert info["abandoned"] is True and not (tmp_path / "cells").exists()
    info = run_cell(cell, str(tmp_path), parent=os.getpid())  # its sweep alive: written
    assert "abandoned" not in info and (tmp_path / "cells" / f"{cell['id']}.json").is_file()


def test_check_cell_count_is_a_usage_error():
    with pytest.raises(UsageError, match="--yes"):
        check_cell_count(SweepConfig.from_dict({**SWEEP, "seeds": list(range(MAX_CELLS + 1))}), False, "s.yaml")


@pytest.mark.slow
def test_sigkilled_sweep_leaves_no_worker_writing_cells(tmp_path, data_root):
    """The issue's probe: SIGKILL a 2-worker sweep after its first cell; its loky workers write nothing more."""
    import signal

    cfg = {"name": "k", "robots": ["markov"], "users": ["scripted"], "households": ["A", "B", "C"],
           "seeds": [0, 1, 2, 3], "days": 8, "loop": {"warmup_days": 2}}
    f = _write(tmp_path / "k.yaml", cfg)
    cells = tmp_path / "out" / "cells"
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1] / "src"), "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "initiative", "sweep", str(f), "--data", str(data_root), "--out",
                             str(tmp_path / "out"), "--jobs", "2", "--quiet"], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    workers: list[int] = []
    try:
        deadline = time.time() + 120
        while time.time() < deadline and not (cells.is_dir() and any(cells.glob("*.json"))):
            time.sleep(0.2)
        assert any(cells.glob("*.json")), "no cell within 120 s"
        out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(proc.pid)], capture_output=True, text=True).stdout
        workers = [int(x) for x in out.split()]
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        before = {p.name for p in cells.glob("*.json")}
        time.sleep(20)  # the issue saw orphans writing for 13 s
        assert {p.name for p in cells.glob("*.json")} == before
        assert len(before) < 12
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for pid in workers:  # the orphans this test made (they would idle out after loky's timeout)
            try:
                os.kill(pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
