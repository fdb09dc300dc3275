"""benchmarks/gap_reference_churn.py: our ledger and the reference's robot memory counted by one definition, on
hand-made days whose counts are known."""

from __future__ import annotations

import importlib.util
import json
from collections import Counter
from pathlib import Path
from types import SimpleNamespace

import pytest

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("gap_reference_churn", ROOT / "benchmarks" / "gap_reference_churn.py")
churn = importlib.util.module_from_spec(spec)
spec.loader.exec_module(churn)


def _e(seq, t, actor, obj, src, dst, kind=None):
    return {"seq": seq, "t": t, "actor": actor, "obj": obj, "src": src, "dst": dst,
            "kind": kind or ("robot" if actor == "robot" else "as_is")}


def test_a_ledger_day_is_seen_as_the_reference_robot_sees_it():
    """Per tick: the robot's moves, then one person's move per object whose place changed over the tick, from its
    place at the tick's start, unless it ends where the robot put it."""
    day = [
        _e(0, 10, "user", 1, 100, 101), _e(1, 10, "user", 1, 101, 102),  # two lines, one move 100 -> 102
        _e(2, 10, "user", 2, 200, 201), _e(3, 10, "user", 2, 201, 200),  # out and back within the tick: no move
        _e(4, 20, "robot", 3, 300, 301), _e(5, 20, "user", 3, 301, 300, "corrected"),  # undone in the robot's tick
        _e(6, 30, "robot", 4, 400, 401), _e(7, 30, "user", 4, 401, 402, "corrected"),  # moved on: from 400
        _e(8, 40, "user", 5, 500, 500, "skipped"),  # a skip moves nothing
        _e(9, 40, "robot", 6, 600, 601),  # the robot's own move is not the person's
    ]
    got = churn.ledger_moves(day)
    assert [(m.actor, m.t, m.obj, m.src, m.dst) for m in got] == [
        ("person", 10, 1, 100, 102), ("robot", 20, 3, 300, 301), ("robot", 30, 4, 400, 401),
        ("person", 30, 4, 400, 402), ("robot", 40, 6, 600, 601)]


def test_counts_of_superseded_straight_back_and_reverted_moves():
    M = churn.Move
    day = [
        M("robot", 10, 1, 100, 101), M("robot", 20, 1, 101, 100),  # superseded, straight back (a ping-pong)
        M("robot", 30, 1, 100, 102),  # superseded by the robot's move on, not back
        M("robot", 40, 1, 102, 103, frozenset({"superseded"})),
        M("robot", 10, 2, 200, 201), M("person", 20, 2, 201, 200),  # reverted by the person
        M("robot", 10, 3, 300, 301), M("person", 20, 3, 301, 302),  # moved on by the person: neither
        M("robot", 50, 4, 400, 401, frozenset({"reverted"})),  # the day's last move of the object: neither
    ]
    c = churn.count_day(day)
    assert {k: c[k] for k in churn.COUNTS} == {"robot moves": 7, "superseded": 3, "straight back": 1, "reverted": 1}
    assert c["flag superseded"] == 1 and c["flag reverted"] == 1
    assert churn.by_window({5: Counter(a=1), 9: Counter(a=2), 10: Counter(a=4)}) == {5: Counter(a=3), 10: Counter(a=4)}


def test_the_reference_files_day_offset_is_found_from_the_persons_ticks(tmp_path):
    M = churn.Move
    ours = {d: [M("person", t, 1, 0, 1) for t in range(10 * d, 10 * d + 50, 10)] for d in range(10)}
    # the reference's files 0..5 are our days 4..9, its person's rows stamped a tick after the move
    for k in range(6):
        rows = [{"actor": "human", "t_min": t + 10, "obj_idx": 1, "prev_idx": 0, "dest_idx": 1}
                for t in range(10 * (k + 4), 10 * (k + 4) + 50, 10)]
        (tmp_path / f"{k:03d}.json").write_text(json.dumps(rows))
    ref = churn.read_reference(tmp_path)
    shift, scores = churn.day_offset(ours, ref)
    assert shift == 4 and scores[0][0] == pytest.approx(1.0)


def test_a_malformed_reference_file_is_named(tmp_path):
    (tmp_path / "001.json").write_text('[{"actor": "human", "t_min": 10}]')
    with pytest.raises(ValueError, match=r"001\.json: row 0"):
        churn.read_reference(tmp_path)
    (tmp_path / "001.json").write_text("{not json")
    with pytest.raises(ValueError, match=r"001\.json: not a JSON list"):
        churn.read_reference(tmp_path)
    (tmp_path / "001.json").unlink()
    with pytest.raises(ValueError, match="no NNN.json"):
        churn.read_reference(tmp_path)


def test_the_upcoming_confidence_diagnostic_reads_the_robot_it_runs(data_root, capsys, monkeypatch):
    """benchmarks/gap_upcoming_confidence.py patches two GAP methods by name: a rename must fail here, not later."""
    spec2 = importlib.util.spec_from_file_location("gap_upcoming_confidence",
                                                   ROOT / "benchmarks" / "gap_upcoming_confidence.py")
    conf = importlib.util.module_from_spec(spec2)
    spec2.loader.exec_module(conf)
    monkeypatch.setattr("sys.argv", ["gap_upcoming_confidence.py", "--household", "A", "--days", "7",
                                     "--data", str(data_root)])
    assert conf.main() == 0
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| 5-9 |")]
    assert len(rows) == 1 and int(rows[0].split("|")[2]) == 2 * 108  # two acting days of 108 ticks each
    top = float(rows[0].split("|")[3])
    assert 0.0 < top <= 1.0
    import initiative.robots.gap.anticipation as anticipation

    assert anticipation.AnticipationModel.next_goals.__name__ == "next_goals"  # put back after the run


def test_the_reference_policy_log_is_tabled_by_run_day(tmp_path):
    spec2 = importlib.util.spec_from_file_location("gap_upcoming_confidence",
                                                   ROOT / "benchmarks" / "gap_upcoming_confidence.py")
    conf = importlib.util.module_from_spec(spec2)
    spec2.loader.exec_module(conf)
    log = tmp_path / "policy_diag.jsonl"
    log.write_text("\n".join(json.dumps(r) for r in [
        {"day_in_process": 1, "t_min": 390, "pred_next": {"name": "a", "p": 0.2}, "prep_fired": False},
        {"day_in_process": 1, "t_min": 400, "pred_next": {"name": "a", "p": 0.6}, "prep_fired": True},
        {"day_in_process": 6, "t_min": 400, "pred_next": None, "prep_fired": False}]) + "\n")
    rows = conf.table(conf.reference_rows(log))
    assert rows[2:] == ["| 5-9 | 2 | 0.400 | 0.50 | 0.50 |", "| 10-14 | 1 | 0.000 | 0.00 | 0.00 |"]
    log.write_text('{"day_in_process": 1}\n')
    with pytest.raises(ValueError, match=r"policy_diag\.jsonl: line 1"):
        conf.reference_rows(log)


def test_each_robot_move_is_judged_by_the_persons_next_lines_of_the_object():
    day = [
        _e(0, 10, "robot", 1, 100, 101), _e(1, 10, "user", 1, 100, 101, "skipped"),  # final destination, same tick
        _e(2, 10, "robot", 2, 200, 201), _e(3, 20, "user", 2, 200, 201, "skipped"),
        _e(4, 20, "user", 2, 201, 202, "corrected"),  # its destination 201, then 202 in the same tick
        _e(5, 10, "robot", 3, 300, 301), _e(6, 30, "user", 3, 301, 302, "corrected"),  # elsewhere
        _e(7, 10, "robot", 4, 400, 401), _e(8, 20, "robot", 4, 401, 400),  # moved again before the person's
        _e(9, 40, "user", 4, 400, 402),
        _e(10, 50, "robot", 5, 500, 501),  # the person never moves object 5 again that day
    ]
    script = [SimpleNamespace(t=t, obj=o, dst=d) for t, o, d in
              ((4.5, 1, 101), (12.0, 2, 201), (20.0, 2, 202), (21.0, 3, 302), (40.0, 4, 402), (95.0, 9, 900))]
    lines = churn.plan_lines(script, range(0, 60, 10))
    # a line runs at the first tick at or after its time; one past the last tick (50) never runs
    assert lines == {(1, 10): [101], (2, 20): [201, 202], (3, 30): [302], (4, 40): [402]}
    robot = [(e["t"], e["obj"], e["dst"]) for e in day if e["actor"] == "robot"]
    got = churn.placement_counts(robot, lines)
    assert got == Counter({"robot moves": 6, "only its destination": 1, "its destination and others": 1,
                           "elsewhere": 2, "robot moves it again first": 1, "no more lines": 1, "lines elsewhere": 3})
    # the second move of object 4 (back to 400 at tick 20) is judged by the tick-40 lines: elsewhere (402)
    assert [c for c, _ in churn.placements(robot, lines)][3:5] == ["robot moves it again first", "elsewhere"]
    table = churn.placement_table(got, Counter({"robot moves": 2, "only its destination": 2}))
    assert "| only its destination | 1 (17 %) | 2 (100 %) |" in table and table[-2] == "| robot moves | 6 | 2 |"


def _load(name):
    s = importlib.util.spec_from_file_location(name, ROOT / "benchmarks" / f"{name}.py")
    m = importlib.util.module_from_spec(s)
    s.loader.exec_module(m)
    return m


def test_placements_are_grouped_by_the_candidate_that_proposed_each_move():
    by_goal = _load("gap_placement_by_goal")
    days = {6: [_e(0, 10, "robot", 1, 100, 101), _e(1, 10, "user", 1, 100, 101, "skipped"),
                _e(2, 10, "robot", 2, 200, 201), _e(3, 20, "user", 2, 200, 201, "skipped"),
                _e(4, 20, "user", 2, 201, 202, "corrected")],
            80: [_e(0, 10, "robot", 1, 100, 101)]}  # past day 73: not counted
    proposed = {(6, 10, 1, 101): ("current", "tea", 30.0, 0.7), (6, 10, 2, 201): ("future", "tea", 30.0, 0.2)}
    lines = {6: {(1, 10): [101], (2, 20): [201, 202]}, 80: {}}
    g = by_goal.group_placements(days, lines, proposed)
    both = Counter({"only its destination": 1, "its destination and others": 1})
    assert g["goal tea"] == both and g["goal segments 20-50"] == both
    assert g["source future"] == Counter({"its destination and others": 1})
    assert g["P(node | goal) 0.1-0.3"]["its destination and others"] == 1
    lines = by_goal.table(g, min_goal_moves=1)
    assert any(line.startswith("| goal tea | 1 (50 %) | 1 (50 %) |") for line in lines)


def test_the_placement_diagnostic_runs_gap_and_puts_the_planner_back(data_root, capsys):
    by_goal = _load("gap_placement_by_goal")
    assert by_goal.main(["--household", "A", "--days", "8", "--data", str(data_root), "--min-goal-moves", "1"]) == 0
    out = capsys.readouterr().out
    assert "(unmatched)" not in out and "| source current |" in out
    import initiative.robots.gap.planner as planner_mod

    assert planner_mod.Planner.select.__name__ == "select"


def test_the_ledger_breakdown_reads_a_ticks_lines_in_script_order():
    """A tick's skips are recorded as they are tagged, its executed lines after the whole tick: the ledger's order
    is not the script's, and a skip of the tick's last line is not at an intermediate destination."""
    breakdown = _load("gap_ledger_breakdown").breakdown

    def u(seq, plan, obj, dst, kind):
        return {**_e(seq, 10, "user", obj, 0, dst, kind), "plan_index": plan}

    entries = [u(0, 0, 1, 101, "skipped"), u(1, 2, 2, 241, "skipped"),  # skips first, as they are tagged
               u(2, 1, 2, 271, "corrected"), u(3, 3, 1, 102, "as_is")]  # then the executed lines
    rec = {"evaluated": True, "ledger": {"entries": entries, "robot_moves": [],
                                         "outcomes": ["skipped", "corrected", "skipped", "done_as_is"]}}
    skips = breakdown({6: rec})["skips"]
    # object 1: skipped at 101, then moved on to 102 (intermediate); object 2: corrected to 271, then its last
    # line to 241 skipped (the tick's last line: not intermediate, though the ledger lists it before the correction)
    assert skips["skipped lines"] == 2 and skips["at an intermediate destination"] == 1
    assert skips["  next line of the object: done_as_is"] == 1


def test_the_gap_diagnostics_patch_is_put_back_even_when_the_run_fails():
    patching = _load("gap_patching")
    owner = SimpleNamespace(f=1)
    with pytest.raises(RuntimeError):
        with patching.patched(owner, "f", 2) as old:
            assert owner.f == 2 and old == 1
            raise RuntimeError("the run failed")
    assert owner.f == 1
    assert patching.harness_options(["c_thresh=0.2"]) == ["preset=harness", "c_thresh=0.2"]
    assert patching.harness_options(["preset=paper"]) == ["preset=paper"]
    days = patching.DayCounter()
    start = days.wrap(lambda robot, k: k)
    assert days.n == -1 and start(None, 5) == 5 and start(None, 6) == 6 and days.n == 1
