"""Miss reasons: every planned move done as-is gets one reason, from the ledger or the robot's hook."""

from __future__ import annotations

import json

from initiative.cli import main as cli_main
from initiative.data.toy import node_id
from initiative.metrics import summarize
from initiative.sim import misses as M
from initiative.sim.loop import LoopConfig, run_day
from initiative.sim.users import ScriptedUser

from test_loop import DAY, NO_WARMUP, ScriptRobot, hh


def reasons(led):
    return {i: why for i, why, _first in led.misses}


def test_every_as_is_move_has_a_loop_reason_without_a_hook():
    h = hh()
    led = run_day(h, h.days[0], ScriptRobot(h, {}), ScriptedUser(), NO_WARMUP)
    assert sorted(reasons(led)) == list(range(len(DAY)))
    assert set(reasons(led).values()) == {M.NOT_ATTEMPTED}
    # bowl, spoon, milk move first at plan indices 0, 1, 2; bowl and milk again at 3 and 4
    assert [first for _i, _w, first in led.misses] == [True, True, True, False, False]


def test_placed_elsewhere_reason():
    h = hh()
    # the robot moves the spoon and the milk away and back before their planned moves: both are then
    # done as-is, and the robot had placed them elsewhere in their window
    script = {(0, "07:00"): [("spoon", "table")], (0, "07:10"): [("spoon", "cupboard")],
              (0, "08:20"): [("milk", "counter")], (0, "08:30"): [("milk", "table")]}
    led = run_day(h, h.days[0], ScriptRobot(h, script), ScriptedUser(), NO_WARMUP)
    r = reasons(led)
    assert led.outcomes[1] == "as_is" and r[1] == M.PLACED_ELSEWHERE  # spoon: robot moved it, then back
    assert led.outcomes[4] == "as_is" and r[4] == M.PLACED_ELSEWHERE  # milk: on the counter, then the table


def test_over_cap_rejection_of_the_same_placement():
    h = hh()
    led = run_day(h, h.days[0], ScriptRobot(h, {(0, "07:50"): [("spoon", "table")] + [("milk", "counter")]
                                                + [("bowl", "table")]}), ScriptedUser(),
                  LoopConfig(protocol="net", warmup_days=0, max_moves_per_tick=2))
    r = reasons(led)
    assert led.outcomes[0] == "as_is" and r[0] == M.OVER_TICK_CAP  # the bowl's placement was the third move


class Hooked(ScriptRobot):
    def explain_misses(self, misses):
        self.asked = list(misses)
        return ["my_reason" if m.obj == node_id(self.h, "bowl") else None for m in misses]


def test_hook_reasons_and_results_counts(tmp_path):
    h = hh()
    robot = Hooked(h, {})
    led = run_day(h, h.days[0], robot, ScriptedUser(), NO_WARMUP)
    r = reasons(led)
    assert r[0] == r[3] == "my_reason" and r[1] == M.NOT_ATTEMPTED
    assert all(m.since < m.t for m in robot.asked)
    s = summarize([led])
    assert s["missed_by_reason"] == {M.NOT_ATTEMPTED: 3, "my_reason": 2}
    assert s["missed_first_of_day_by_reason"] == {M.NOT_ATTEMPTED: 2, "my_reason": 1}
    assert sum(s["missed_by_reason"].values()) == s["counts"]["as_is"]


def test_warmup_days_have_no_reasons():
    h = hh()
    led = run_day(h, h.days[0], ScriptRobot(h, {}), ScriptedUser(), NO_WARMUP, act=False)
    assert led.misses == []


def test_explain_prints_the_table(tmp_path, capsys):
    # the fields every reader checks (report/store.py validates a results.json before it is read), then the misses
    figures = {"net_saved_pct": 10.0, "perturbed_pct": 1.0, "f1": 0.2, "precision": 0.5, "recall": 0.5}
    res = {"config": {"robot": "x", "user": "scripted"},
           "summary": {k: {"mean": v, "std": 0.0} for k, v in figures.items()},
           "households": {"A": {**figures, "counts": {"as_is": 4},
                                "missed_by_reason": {"never_proposed": 3, "over_tick_cap": 1},
                                "missed_first_of_day_by_reason": {"never_proposed": 2}}}}
    (tmp_path / "results.json").write_text(json.dumps(res))
    assert cli_main(["explain", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "never_proposed" in out and "75.0%" in out


def test_explain_names_the_missing_file(tmp_path, capsys):
    assert cli_main(["explain", str(tmp_path / "nope")]) != 0
    err = capsys.readouterr().err
    assert "nope" in err and "no such file or directory" in err and "initiative run --out" in err
