"""The protocol the closed loop calls: it lives beside the loop, so the simulation never imports a robot.

Implementations (and the do-nothing ``BaseRobot``, ``RobotContext``) are in :mod:`initiative.robots.base`,
which re-exports this protocol under its old name.
"""

from __future__ import annotations

from typing import Mapping, Protocol, Sequence, runtime_checkable

from ..data.model import Move
from .events import DayLog, Event, View


@runtime_checkable
class Robot(Protocol):
    """A proactive robot policy.

    The loop calls, for every day: ``start_day``; then for every tick ``act`` (except on
    warm-up days) and ``observe``; then ``end_of_day`` (retrain there when
    ``log.retrain_due``).
    """

    name: str

    def start_day(self, day: int, arrangement: Mapping[int, int | None]) -> None: ...

    def act(self, t: int, view: View) -> Sequence[Move]: ...

    def observe(self, t: int, events: Sequence[Event]) -> None: ...

    def end_of_day(self, log: DayLog) -> None: ...


__all__ = ["Robot"]
