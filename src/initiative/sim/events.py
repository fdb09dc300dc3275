"""What a robot sees: events with their actor, the current arrangement, the time.

A robot never sees the baseline plan, the data set's activity labels or the outcome
categories; an undo is visible only as a user move that returns the object.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

from ..data.model import HouseholdInfo, Move

USER = "user"
ROBOT = "robot"


@dataclass(frozen=True, slots=True)
class Event:
    """Someone moved ``obj`` from ``src`` to ``dst`` at tick ``t``."""

    t: int
    obj: int
    src: int
    dst: int
    actor: str  # USER or ROBOT

    @property
    def move(self) -> Move:
        return Move(self.t, self.obj, self.src, self.dst)


@dataclass(frozen=True)
class View:
    """The robot's view when it acts at tick ``t`` (before the person acts at ``t``)."""

    t: int
    day: int
    arrangement: Mapping[int, int | None]  # read-only, live: parent of every node now
    household: HouseholdInfo
    events_today: Sequence[Event]  # everything that happened today before this tick

    def move(self, obj: int, dst: int, tag: str | None = None) -> Move:
        """A robot move of ``obj`` from where it is now to ``dst``."""
        return Move(self.t, obj, self.arrangement[obj], dst, tag)


@dataclass(frozen=True)
class DayLog:
    """End-of-day summary handed to a robot: every event of the day, in order.

    ``retrain_due`` is set by the loop on every ``n_retrain``-th day so that all
    learned methods retrain on the same schedule.
    """

    day: int
    events: tuple[Event, ...]
    retrain_due: bool
    final_arrangement: Mapping[int, int | None]
