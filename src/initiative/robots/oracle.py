"""The paper's Oracle: knows the baseline plan and acts exactly one tick ahead.

At tick ``t``, before the person acts, it performs the moves the plan has for ``t + dt``
(at most ``max_moves_per_tick``), even when the object also has a planned move at ``t``.
That is what one tick ahead gives, and why this ceiling itself perturbs some moves: the
person then fetches the object from the robot's spot for the move at ``t``. Keep it so;
it is the paper's reference ceiling.
"""

from __future__ import annotations

from collections import defaultdict
from typing import Mapping, Sequence

from ..data.model import Move
from ..errors import UsageError
from ..sim.events import View
from .base import BaseRobot, RobotContext, refuse_options


class OracleRobot(BaseRobot):
    name = "oracle"

    def __init__(self, ctx: RobotContext):
        super().__init__(ctx)
        if ctx.privileged_days is None:
            raise UsageError("the oracle needs the baseline plan (privileged_days); the experiment runner provides it")
        self._days = {d.index: d for d in ctx.privileged_days}
        self.cap = ctx.loop.max_moves_per_tick if ctx.loop else 8
        self._by_t: dict[int, list[Move]] = {}

    def start_day(self, day: int, arrangement: Mapping[int, int | None]) -> None:
        by_t: dict[int, list[Move]] = defaultdict(list)
        for m in self._days[day].moves:
            by_t[m.t].append(m)
        self._by_t = by_t

    def act(self, t: int, view: View) -> Sequence[Move]:
        upcoming = self._by_t.get(t + self.household.dt, ())
        return [view.move(m.obj, m.dst) for m in upcoming[: self.cap]]


def make(ctx: RobotContext) -> OracleRobot:
    refuse_options(ctx, OracleRobot.name)
    return OracleRobot(ctx)
