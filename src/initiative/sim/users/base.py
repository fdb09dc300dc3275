"""The simulated person: executes the baseline plan; an *adaptive* person also reacts to robot moves.

Resolving the planned moves against the state is the loop's job and the same for every
user (skipped / as-is / corrected). A user class only decides how to *react* to a robot
move that does not match the person's next planned move of that object within the
predictive window: allow it, undo it, or redirect the object to where it is needed next.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Protocol, Sequence, runtime_checkable

import numpy as np

from ...data.model import Day, Household, Move
from ..ledger import LedgerEntry

ALLOW = "allow"
UNDO = "undo"
REDIRECT = "redirect"
DECISIONS = (ALLOW, UNDO, REDIRECT)


@dataclass(frozen=True, slots=True)
class PlannedMove:
    index: int  # position in the day's baseline plan
    move: Move


@dataclass(frozen=True, slots=True)
class Reaction:
    decision: str  # one of DECISIONS
    rationale: str = ""
    source: str = "rule"  # "rule", "llm", "cache", "fallback", "noise"


@dataclass(frozen=True)
class ReactionContext:
    """Everything a user model may use to react (it is part of the environment, so it may see the plan)."""

    t: int
    move: Move  # the robot move as applied (src = where the object was)
    household: Household
    day: Day
    arrangement: Mapping[int, int | None]
    next_planned: PlannedMove | None  # the person's next planned move of this object, within the window
    upcoming: Sequence[PlannedMove]  # every pending planned move within the window, in order
    history: Sequence[LedgerEntry]  # the day so far
    activity: str  # the data set's coarse activity label at ``t``
    window: int  # minutes


@runtime_checkable
class User(Protocol):
    name: str
    adaptive: bool

    def start_day(self, household: Household, day: Day, rng: np.random.Generator) -> None: ...

    def react(self, ctx: ReactionContext) -> Reaction: ...

    def report(self) -> dict: ...


def make_scripted(**options: object) -> "ScriptedUser":
    """The scripted user has no options; any given one is a usage error, not a silent no-op."""
    if options:
        from ...errors import UsageError

        raise UsageError(f"the scripted user takes no options (got --user-opt {', '.join(sorted(options))}); "
                         "the adaptive and llm users do")
    return ScriptedUser()


class ScriptedUser:
    """The paper's scripted user: follows the recorded plan and never reacts to the robot.

    It skips moves the robot already made and fetches an object from wherever the robot
    left it (both handled by the loop).
    """

    name = "scripted"
    adaptive = False

    def start_day(self, household: Household, day: Day, rng: np.random.Generator) -> None:
        pass

    def react(self, ctx: ReactionContext) -> Reaction:  # pragma: no cover - never asked
        return Reaction(ALLOW, "the scripted user does not react", "rule")

    def report(self) -> dict:
        return {"kind": "scripted"}
