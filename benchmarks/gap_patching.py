"""Shared by the GAP diagnostics that run GAP once with one of its methods patched: the preset they default to,
a day counter on ``GapRobot.start_day``, and a patch that is always put back (a caller in the same process, e.g. a
test, runs GAP unpatched)."""

from __future__ import annotations

from contextlib import contextmanager
from typing import Any, Iterator


def harness_options(robot_opts: list[str]) -> list[str]:
    """The ``--robot-opt`` values, with ``preset=harness`` first unless a preset is given."""
    opts = list(robot_opts)
    if not any(o.startswith("preset=") for o in opts):
        opts.insert(0, "preset=harness")
    return opts


class DayCounter:
    """The index of the day the robot is on: ``n`` is -1 before the first ``start_day``."""

    def __init__(self) -> None:
        self.n = -1

    def wrap(self, start_day):
        def counting_start_day(robot, *args, **kwargs):
            self.n += 1
            return start_day(robot, *args, **kwargs)

        return counting_start_day


@contextmanager
def patched(owner: Any, name: str, value: Any) -> Iterator[Any]:
    """``owner.name = value`` for the block; yields the original."""
    old = getattr(owner, name)
    setattr(owner, name, value)
    try:
        yield old
    finally:
        setattr(owner, name, old)
