"""A robot cannot reach the plan, the activity labels or the outcome categories through what the loop hands it.

A spy robot walks everything it is given (its RobotContext, start_day's arrangement, every View and
Event, every DayLog) by plain reflection: attributes, __slots__, properties, mapping and sequence items,
bound methods' __self__, closures and defaults (no gc; module globals and classes are not walked: a robot
can import any module, which is outside what the loop hands it). Each leaking variant of the loop below
must be caught, or the walk proves nothing.
"""

from __future__ import annotations

import dataclasses
import types

import pytest

from initiative.data.model import Household, Move
from initiative.data.toy import toy_household
from initiative.experiments.runner import RunSpec, run_household
from initiative.robots.base import BaseRobot
from initiative.sim import isolation
from initiative.sim import ledger as L
from initiative.sim import loop as loop_mod
from initiative.sim.events import DayLog, View
from initiative.sim.isolation import OUTCOME_STRINGS
from initiative.sim.loop import DaySim, LoopConfig

LOCS = {"kitchen": None, "table": "kitchen", "cupboard": "kitchen", "sink": "kitchen", "fridge": "kitchen"}
OBJS = {"bowl": "cupboard", "cup": "cupboard", "milk": "fridge"}
LABEL = "zq_secret_breakfast"
DAY = [("07:00", "bowl", "table", LABEL), ("07:10", "milk", "table", LABEL), ("07:30", "cup", "table", LABEL),
       ("08:00", "bowl", "sink", LABEL), ("08:10", "milk", "fridge", LABEL)]

SECRET_STRINGS = {LABEL, *OUTCOME_STRINGS}
CALLS = ("ctx", "start_day", "act", "observe", "end_of_day")


def household() -> Household:
    return toy_household(LOCS, OBJS, [DAY, DAY, DAY])


def walk(root, plan_ids: set[int], limit: int = 200_000) -> list[str]:
    """Paths from ``root`` to anything privileged (the package's spy, initiative.sim.isolation)."""
    return isolation.walk(root, plan_ids, {LABEL}, limit)


class Spy(BaseRobot):
    """Walks every argument at every call, and moves objects so that the person reacts and corrects."""

    name = "spy"
    plan_ids: set[int] = set()
    found: dict[str, list[str]] = {}
    calls: dict[str, int] = {}

    def __init__(self, ctx):
        super().__init__(ctx)
        self._look("ctx", ctx)

    def _look(self, call, *args):
        Spy.calls[call] = Spy.calls.get(call, 0) + 1
        for a in args:
            Spy.found.setdefault(call, []).extend(walk(a, Spy.plan_ids))

    def start_day(self, day, arrangement):
        self._look("start_day", day, arrangement)

    def act(self, t, view):
        self._look("act", t, view)
        info = self.household  # the context's HouseholdInfo (a leaking View may carry something else)
        objs = sorted(info.objects)
        o = objs[(t // 10) % len(objs)]
        dests = [n for n in info.locations if n != o and n != view.arrangement[o] and info.nodes[n].kind != "object"]
        return [view.move(o, dests[(t // 30) % len(dests)])] if t % 20 == 0 else []

    def observe(self, t, events):
        self._look("observe", t, events)

    def end_of_day(self, log):
        self._look("end_of_day", log)


def make_spy(ctx):
    return Spy(ctx)


def spy_run(h: Household, user: str = "adaptive") -> dict:
    Spy.found, Spy.calls = {}, {}
    Spy.plan_ids = isolation.plan_ids(h)
    spec = RunSpec(robot=f"{__name__}:make_spy", user=user, loop=LoopConfig(protocol="net", warmup_days=1, n_retrain=1))
    res = run_household(spec, h)
    assert res["counts"]["robot_moves"] > 0  # the spy acted, so the person reacted to something
    return res


@pytest.mark.parametrize("user", ["scripted", "adaptive"])
def test_nothing_privileged_reaches_the_robot(user):
    h = household()
    res = spy_run(h, user)
    assert set(Spy.calls) == set(CALLS), Spy.calls
    assert {k: v[:3] for k, v in Spy.found.items() if v} == {}
    assert res["counts"]["corrected"] + res["counts"]["skipped"] > 0  # outcomes existed to be leaked


def _leaks():
    """Loop variants that each open one door; the spy must find every one."""
    orig_tick, orig_finish = DaySim.tick, DaySim.finish

    def begin_hands_the_day(self):
        self.robot.start_day(self.day.index, {**self.world.arrangement, -99: self.day})
        self.user.start_day(self.h, self.day, self.rng)

    def view_with_household(self, t):
        view = View(t, self.day.index, self.world.arrangement, self.h, tuple(self.events))  # Household, not info
        self.apply_robot_moves(t, list(self.robot.act(t, view) or ()))

    def events_with_outcomes(self, t, act, moves=None):
        events = orig_tick(self, t, act, moves)
        outcomes = self.ledger.outcomes
        self.robot.observe(t, (lambda: outcomes,))  # a closure over the ledger's outcome list
        return events

    def log_with_labels(self, retrain_due):
        self.robot.end_of_day(DayLog(self.day.index, tuple(self.events), retrain_due,
                                     types.MappingProxyType({"labels": list(self.day.activity)})))
        return orig_finish(self, retrain_due)

    return {"start_day": ("begin", begin_hands_the_day), "act": ("robot_turn", view_with_household),
            "observe": ("tick", events_with_outcomes), "end_of_day": ("finish", log_with_labels)}


@pytest.mark.parametrize("call", ["start_day", "act", "observe", "end_of_day"])
def test_a_leaking_loop_is_caught(monkeypatch, call):
    attr, leaky = _leaks()[call]
    monkeypatch.setattr(DaySim, attr, leaky)
    spy_run(household())
    assert Spy.found.get(call), f"the leak through {call} went unnoticed"


def test_a_context_with_the_days_is_caught(monkeypatch):
    import initiative.experiments.runner as runner

    monkeypatch.setattr(runner, "privileged_days", lambda name, options, days: tuple(days))
    spy_run(household())
    assert Spy.found.get("ctx")


def test_misses_are_explained_after_end_of_day_without_plan_indices():
    order = []

    class Hooked(BaseRobot):
        def end_of_day(self, log):
            order.append("end_of_day")

        def explain_misses(self, misses):
            order.append("explain")
            assert all(not hasattr(m, "plan_index") for m in misses)
            return [None] * len(misses)

    h = household()
    led = loop_mod.run_day(h, h.days[0], Hooked(RobotContextFor(h)), _user("scripted"), LoopConfig(protocol="net", warmup_days=0))
    assert led.misses and order == ["end_of_day", "explain"]


def test_label_curator_gets_labels_only():
    from initiative.robots import privileged_days

    h = household()
    days = privileged_days("gap", {"curator": "label"}, h.days)
    assert [d.activity for d in days] == [d.activity for d in h.days]
    assert all(d.moves == () and d.schedule == () for d in days)
    assert privileged_days("gap", {}, h.days) is None and privileged_days("oracle", {}, h.days) == h.days


def test_env_info_is_empty_until_the_episode_ends():
    from initiative.env import ProactiveHomeEnv

    env = ProactiveHomeEnv(household(), user="adaptive", protocol="net")
    _obs, info = env.reset(seed=0, options={"day": 0})
    assert info == {}
    done, infos = False, []
    while not done:
        _obs, _r, done, _trunc, info = env.step(())
        infos.append(info)
    assert all(i == {} for i in infos[:-1]) and infos[-1]["baseline"] == len(DAY)


def RobotContextFor(h):  # noqa: N802 - reads like the class it builds
    from initiative.robots.base import RobotContext

    return RobotContext(h.info)


def _user(name):
    from initiative.sim.users import make_user

    return make_user(name)


def test_the_walk_sees_through_containers_and_closures():
    h = household()
    day = h.days[0]
    ids = {id(day)}
    assert walk(types.MappingProxyType({1: [(lambda: day,)]}), ids)
    assert walk(dataclasses.replace(Move(1, 2, 3, 4), tag=L.AS_IS), set())
    assert not walk(h.info, {id(d) for d in h.days})
