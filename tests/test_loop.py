"""The closed loop on tiny hand-made households where every outcome is known."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import pytest

from initiative.data.model import Move
from initiative.data.toy import minutes, node_id, toy_household
from initiative.errors import InvariantError
from initiative.robots.base import BaseRobot, RobotContext
from initiative.robots.oracle import OracleRobot
from initiative.sim import ledger as L
from initiative.sim.loop import LoopConfig, check_invariants, run_day, run_stream
from initiative.sim.users import ALLOW, REDIRECT, UNDO, Reaction, ScriptedUser

LOCS = {"kitchen": None, "table": "kitchen", "cupboard": "kitchen", "sink": "kitchen", "counter": "kitchen",
        "fridge": "kitchen"}
OBJS = {"bowl": "cupboard", "spoon": "cupboard", "milk": "fridge"}
DAY = [("08:00", "bowl", "table"), ("08:10", "spoon", "bowl"), ("08:10", "milk", "table"),
       ("08:30", "bowl", "sink"), ("08:40", "milk", "fridge")]
NO_WARMUP = LoopConfig(protocol="net", warmup_days=0)


def hh(days=(DAY,)):
    return toy_household(LOCS, OBJS, list(days))


class ScriptRobot(BaseRobot):
    """Makes the given moves: {(day, "HH:MM"): [(object, destination), ...]} (names or ids)."""

    name = "script"

    def __init__(self, household, script):
        super().__init__(RobotContext(household.info))
        self.h = household
        self.script = {(d, minutes(t)): v for (d, t), v in script.items()}
        self.seen = []
        self.logs = []

    def _id(self, x):
        return x if isinstance(x, int) else node_id(self.h, x)

    def act(self, t, view):
        out = []
        for obj, dst in self.script.get((view.day, t), []):
            o, d = self._id(obj), self._id(dst)
            out.append(Move(t, o, view.arrangement.get(o, -5), d, tag="test"))
        return out

    def observe(self, t, events):
        self.seen.extend(events)

    def end_of_day(self, log):
        self.logs.append(log)


def outcomes(led):
    return list(led.outcomes)


def test_do_nothing_day_is_all_as_is():
    h = hh()
    led = run_day(h, h.days[0], BaseRobot(RobotContext(h.info)), ScriptedUser(), NO_WARMUP)
    assert outcomes(led) == [L.AS_IS] * 5
    assert led.counts()["robot_moves"] == 0


def test_skip_as_is_and_correct():
    h = hh()
    # 07:50: bowl -> table (right: the 08:00 move is skipped)
    # 08:20: milk -> counter (wrong: at 08:40 the person fetches it from the counter -> corrected)
    robot = ScriptRobot(h, {(0, "07:50"): [("bowl", "table")], (0, "08:20"): [("milk", "counter")]})
    led = run_day(h, h.days[0], robot, ScriptedUser(), NO_WARMUP)
    assert outcomes(led) == [L.SKIPPED, L.AS_IS, L.AS_IS, L.AS_IS, L.CORRECTED]
    c = led.counts()
    assert (c["skipped"], c["as_is"], c["corrected"], c["undo"], c["robot_moves"]) == (1, 3, 1, 0, 2)
    fates = [r.fate for r in led.robot_moves]
    assert fates == [L.HELPFUL, L.CAUSED_CORRECTION]
    # the corrected move is made from where the robot left the milk
    corr = [e for e in led.entries if e.kind == L.USER_CORRECTED]
    assert corr[0].src == node_id(h, "counter") and corr[0].dst == node_id(h, "fridge")


def test_spoon_carried_with_bowl_keeps_its_parent():
    h = hh()
    robot = ScriptRobot(h, {(0, "08:20"): [("bowl", "sink")]})  # bowl (with the spoon in it) to the sink early
    led = run_day(h, h.days[0], robot, ScriptedUser(), NO_WARMUP)
    assert outcomes(led) == [L.AS_IS, L.AS_IS, L.AS_IS, L.SKIPPED, L.AS_IS]


@pytest.mark.parametrize(
    "obj,dst,reason",
    [
        (9999, "table", "unknown_object"),
        ("table", "sink", "not_movable"),
        ("bowl", 4242, "unknown_destination"),
        ("bowl", -1, "unknown_destination"),
        ("bowl", "bowl", "destination_is_object"),
        ("bowl", "cupboard", "already_there"),
    ],
)
def test_rejection_reasons(obj, dst, reason):
    h = hh()
    robot = ScriptRobot(h, {(0, "06:00"): [(obj, dst)]})
    led = run_day(h, h.days[0], robot, ScriptedUser(), NO_WARMUP)
    assert [r.reason for r in led.rejections] == [reason]
    assert led.counts()["robot_moves"] == 0 and outcomes(led) == [L.AS_IS] * 5


def test_rejects_move_into_own_descendant_and_wrong_source():
    h = hh()
    robot = ScriptRobot(h, {(0, "08:20"): [("bowl", "spoon")]})  # spoon is in the bowl at 08:20
    led = run_day(h, h.days[0], robot, ScriptedUser(), NO_WARMUP)
    assert [r.reason for r in led.rejections] == ["into_own_descendant"]

    class Stale(ScriptRobot):
        def act(self, t, view):
            return [Move(t, node_id(self.h, "bowl"), node_id(self.h, "sink"), node_id(self.h, "table"))] if t == 360 else []

    led = run_day(h, h.days[0], Stale(h, {}), ScriptedUser(), NO_WARMUP)
    assert [r.reason for r in led.rejections] == ["object_not_at_source"]


def test_cap_per_tick_rejects_the_rest():
    objs = {f"cup{i}": "cupboard" for i in range(10)}
    h = toy_household(LOCS, objs, [[("09:00", "cup0", "table")]])
    moves = [(f"cup{i}", "table") for i in range(10)]  # 10 valid moves in one tick
    led = run_day(h, h.days[0], ScriptRobot(h, {(0, "07:00"): moves}), ScriptedUser(),
                  LoopConfig(protocol="net", warmup_days=0, max_moves_per_tick=8))
    assert led.counts()["robot_moves"] == 8
    assert [r.reason for r in led.rejections] == ["over_tick_cap"] * 2
    assert [r.fate for r in led.robot_moves].count(L.UNRESOLVED) == 7


def test_unblock_repair_when_robot_put_the_container_inside_the_object():
    # at 08:10, before the person puts the spoon into the bowl, the robot puts the bowl onto the spoon
    h = hh()
    robot = ScriptRobot(h, {(0, "08:10"): [("bowl", "spoon")]})
    led = run_day(h, h.days[0], robot, ScriptedUser(), NO_WARMUP)
    kinds = [e.kind for e in led.entries if e.actor == "user" and e.kind != L.PLAN_SKIPPED]
    assert L.USER_UNBLOCK in kinds
    check_invariants(led)
    assert led.counts()["undo"] == 1  # the unblocking move is an extra user move


def test_invariant_violation_fails_loudly():
    h = hh()
    led = run_day(h, h.days[0], BaseRobot(RobotContext(h.info)), ScriptedUser(), NO_WARMUP)
    led.outcomes[0] = None
    with pytest.raises(InvariantError):
        check_invariants(led)
    led.outcomes[0] = L.SKIPPED
    led.baseline += 1
    with pytest.raises(InvariantError):
        check_invariants(led)


def _oracle_outcomes(day):
    h = toy_household(LOCS, OBJS, [day])
    oracle = OracleRobot(RobotContext(h.info, loop=NO_WARMUP, privileged_days=h.days))
    return outcomes(run_day(h, h.days[0], oracle, ScriptedUser(), NO_WARMUP))


def test_oracle_acts_one_tick_ahead():
    # 08:50: the oracle puts the milk on the table, so the person's 09:00 move is skipped
    assert _oracle_outcomes([("09:00", "milk", "table")]) == [L.SKIPPED]


def test_oracle_perturbs_an_object_that_moves_at_t_and_t_plus_1():
    # bowl: 08:00 cupboard->table, 08:10 table->sink. At 07:50 the oracle puts it on the table; at 08:00,
    # before the person acts, it already moves it to the sink (the plan for 08:10), so the person's 08:00
    # move fetches it from the sink (corrected) and the 08:10 move is done as-is. This is the paper's ceiling.
    day = [("08:00", "bowl", "table"), ("08:10", "bowl", "sink"), ("09:00", "milk", "table")]
    assert _oracle_outcomes(day) == [L.CORRECTED, L.AS_IS, L.SKIPPED]
    day = [("06:20", "bowl", "table"), ("06:30", "milk", "table"), ("06:30", "bowl", "sink")]
    assert _oracle_outcomes(day) == [L.CORRECTED, L.SKIPPED, L.AS_IS]


def test_warmup_retrain_schedule_and_what_the_robot_sees():
    h = hh([DAY] * 7)
    robot = ScriptRobot(h, {(d, "07:50"): [("bowl", "table")] for d in range(7)})
    leds = run_stream(h, robot, ScriptedUser(), LoopConfig(protocol="net", warmup_days=2, n_retrain=3))
    assert [led.evaluated for led in leds] == [False, False, True, True, True, True, True]
    assert [led.counts()["robot_moves"] for led in leds] == [0, 0, 1, 1, 1, 1, 1]
    assert [log.retrain_due for log in robot.logs] == [False, False, True, False, False, True, False]
    # events carry the actor; skipped moves are invisible (nothing moved)
    day2 = [e for e in robot.logs[2].events]
    assert [e.actor for e in day2].count("robot") == 1
    assert len(day2) == 1 + 4  # 1 robot move + 4 user moves (the bowl move was skipped)
    # the end-of-day log holds what a robot could observe, nothing of the ledger's outcomes
    log = robot.logs[2]
    assert {f.name for f in dataclasses.fields(log)} == {"day", "events", "retrain_due", "final_arrangement"}
    assert {f.name for f in dataclasses.fields(log.events[0])} == {"t", "obj", "src", "dst", "actor"}


class FixedUser:
    name = "fixed"
    adaptive = True

    def __init__(self, decision):
        self.decision = decision
        self.asked = []

    def start_day(self, household, day, rng):
        pass

    def react(self, ctx):
        self.asked.append(ctx)
        return Reaction(self.decision, "test", "rule")

    def report(self):
        return {}


def test_adaptive_user_not_asked_when_move_matches_next_planned():
    h = hh()
    user = FixedUser(UNDO)
    led = run_day(h, h.days[0], ScriptRobot(h, {(0, "07:50"): [("bowl", "table")]}), user, NO_WARMUP)
    assert user.asked == [] and led.unqueried_matches == 1 and outcomes(led)[0] == L.SKIPPED


def test_adaptive_undo_redirect_allow():
    h = hh()
    script = {(0, "08:20"): [("milk", "counter")]}  # next planned milk move: 08:40 -> fridge (in the window)
    led = run_day(h, h.days[0], ScriptRobot(h, script), FixedUser(UNDO), NO_WARMUP)
    assert outcomes(led)[4] == L.AS_IS and led.counts()["undo"] == 1
    assert led.robot_moves[0].fate == L.UNDONE and led.decisions[UNDO] == 1

    user = FixedUser(REDIRECT)
    led = run_day(h, h.days[0], ScriptRobot(h, script), user, NO_WARMUP)
    assert outcomes(led)[4] == L.CORRECTED and led.counts()["undo"] == 0
    redirect = [e for e in led.entries if e.kind == L.USER_REDIRECT][0]
    assert redirect.t == minutes("08:20") and redirect.dst == node_id(h, "fridge")
    ctx = user.asked[0]
    assert ctx.next_planned.move.dst == node_id(h, "fridge")
    assert [p.move.t for p in ctx.upcoming] == [minutes("08:30"), minutes("08:40")]

    led = run_day(h, h.days[0], ScriptRobot(h, script), FixedUser(ALLOW), NO_WARMUP)
    assert outcomes(led)[4] == L.CORRECTED and led.counts()["undo"] == 0


def test_redirect_without_planned_move_in_window_is_counted_and_allowed():
    h = hh()
    script = {(0, "12:00"): [("milk", "counter")]}  # nothing planned for the milk after 08:40
    led = run_day(h, h.days[0], ScriptRobot(h, script), FixedUser(REDIRECT), NO_WARMUP)
    assert led.decisions["redirect_without_plan"] == 1 and led.decisions[ALLOW] == 1
    assert led.robot_moves[0].fate == L.UNRESOLVED and led.counts()["unresolved"] == 1


def test_the_simulation_never_imports_a_robot():
    """The loop's Robot protocol lives beside it (initiative.sim.robot): no import circle with robots.base."""
    code = ("import sys, initiative.sim, initiative.sim.loop; "
            "bad = [m for m in sys.modules if m.startswith('initiative.robots')]; assert not bad, bad; "
            "from initiative.robots.base import Robot, BaseRobot, RobotContext; "
            "from initiative.sim.robot import Robot as R; assert Robot is R")
    subprocess.run([sys.executable, "-c", code], check=True)
