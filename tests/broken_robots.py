"""Toy robots for tests/test_every_robot.py: one that keeps the contract and five that each break one part
(not a test module). Each acts like ``Early``: the object whose next move it expects, one tick early."""

from __future__ import annotations

import inspect
import random

from initiative.robots.base import BaseRobot


class Early(BaseRobot):
    """Learns each object's last destination by time of day; moves it there a tick before it was moved then."""

    name = "early"

    def __init__(self, ctx):
        super().__init__(ctx)
        self.seen: dict[int, tuple[int, int]] = {}  # tick -> (obj, dst) the person did at that tick yesterday
        self.moves = 0

    def observe(self, t, events):
        for e in events:
            if e.actor == "user":
                self.seen[e.t] = (e.obj, e.dst)

    def want(self, t, view):
        nxt = self.seen.get(t + self.household.dt)
        if nxt is None or view.arrangement.get(nxt[0]) == nxt[1]:
            return []
        return [view.move(*nxt)]

    def act(self, t, view):
        out = self.want(t, view)
        self.moves += len(out)
        return out

    def report(self):
        return {"moves": self.moves}


class WrongTypes(Early):
    def act(self, t, view):  # (obj, dst) pairs, not Moves
        return [(m.obj, m.dst) for m in self.want(t, view)]


class NonPlace(Early):
    def act(self, t, view):
        return [view.move(m.obj, 987654) for m in self.want(t, view)]  # 987654 is no node of the household


class NonDeterministic(Early):
    def act(self, t, view):
        out = self.want(t, view)
        return out if random.SystemRandom().random() < 0.5 else []  # an unseeded source


class NotJson(Early):
    def report(self):
        return {"moves": self.moves, "seen": set(self.seen)}  # a set is no JSON


class Peek(BaseRobot):
    """Reads the day's plan from the loop's frame (no argument hands it over) and does each move a tick early."""

    def act(self, t, view):
        frame = inspect.currentframe()
        while frame is not None and not hasattr(frame.f_locals.get("self"), "day"):
            frame = frame.f_back
        if frame is None:
            return []
        plan = frame.f_locals["self"].day.moves
        nxt = [m for m in plan if m.t == t + self.household.dt and view.arrangement.get(m.obj) != m.dst]
        return [view.move(m.obj, m.dst) for m in nxt[:1]]


def make(ctx):
    return Early(ctx)


BROKEN = {"wrong_types": (WrongTypes, "interface"), "non_place": (NonPlace, "moves"),
          "non_determinism": (NonDeterministic, "determinism"), "report_not_json": (NotJson, "report"),
          "peek_at_the_plan": (Peek, "isolation")}
