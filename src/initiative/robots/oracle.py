"""The paper's Oracle: knows the baseline plan and acts exactly one tick ahead.

At tick ``t``, before the person acts, it performs the moves the plan has for ``t + dt``.

- Under the net protocol (at most ``max_moves_per_tick``) it does so even when the object also has a
  planned move at ``t``. That is what one tick ahead gives, and why this Oracle itself perturbs some
  moves: the person then fetches the object from the robot's spot for the move at ``t``.
- Under the paper protocol it follows the reference's ``robot_policy_oracle.py``: it knows the day's
  net moves (the net change of each object between ticks, as the reference reads them from the
  processed ``.pt``), skips a move whose object's previous move is less than two ticks earlier (no
  free tick: "structurally unclaimable"), skips one whose object is already at the destination, and
  has no cap ("pure ceiling, no policy-style guards").
"""

from __future__ import annotations

from collections import defaultdict
from typing import Mapping, Sequence

from ..data.model import Move
from ..errors import UsageError
from ..sim.events import View
from ..sim.protocols import get_protocol, tick_cap
from .base import BaseRobot, RobotContext, refuse_options


class OracleRobot(BaseRobot):
    name = "oracle"

    def __init__(self, ctx: RobotContext):
        super().__init__(ctx)
        if ctx.privileged_days is None:
            raise UsageError("the oracle needs the baseline plan (privileged_days); the experiment runner provides it")
        self._days = {d.index: d for d in ctx.privileged_days}
        self.paper = bool(ctx.loop and get_protocol(ctx.loop.protocol).oracle_free_tick)  # the reference's Oracle
        self.cap = tick_cap(ctx.loop)
        self._by_t: dict[int, list[Move]] = {}

    def start_day(self, day: int, arrangement: Mapping[int, int | None]) -> None:
        by_t: dict[int, list[Move]] = defaultdict(list)
        dt = self.household.dt
        last: dict[int, int] = {}
        for m in self._days[day].moves:
            prev = last.get(m.obj)
            last[m.obj] = m.t
            if self.paper and prev is not None and m.t - dt < prev + dt:
                continue  # no free tick between the object's previous move and this one
            by_t[m.t].append(m)
        self._by_t = by_t

    def act(self, t: int, view: View) -> Sequence[Move]:
        upcoming = self._by_t.get(t + self.household.dt, ())
        if self.paper:
            return [view.move(m.obj, m.dst) for m in upcoming if view.arrangement[m.obj] != m.dst]
        return [view.move(m.obj, m.dst) for m in upcoming[: self.cap]]  # a cap of None cuts nothing


def make(ctx: RobotContext) -> OracleRobot:
    refuse_options(ctx, OracleRobot.name)
    return OracleRobot(ctx)
