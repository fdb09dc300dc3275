"""Why the robot missed each planned move the person did as-is (the false negatives of F1).

Recall is what limits a learned robot, and an F1 alone does not say where it goes. At the
end of every evaluated day the loop gives each as-is move one reason:

- from the ledger, for every robot (``LOOP_REASONS``): the robot tried this very placement
  earlier in the object's window and the world rejected it (``over_tick_cap`` for the
  8-move cap, ``world_rejected`` otherwise); it made it and it was undone, redirected or
  moved on before the person came (``undone_earlier``); it placed the object somewhere
  else first (``placed_elsewhere``);
- otherwise the robot's own account, when it has the optional hook::

      def explain_misses(self, misses: Sequence[Miss]) -> Sequence[str | None]

  called **after** ``end_of_day`` with the day's remaining misses (so they never shape the day's
  learning; a miss carries no plan index, only what the robot saw happen: the person's move and
  its window); it returns one short reason per miss (GAP: ``never_proposed``, ``conf_below_threshold``, ``expected_later``, ...;
  docs/gap.md) or None where it has none;
- and ``not_attempted`` where there is no hook or it gave no reason.

Under the paper protocol the misses are the script lines done as-is; a line on an object that is not a
node of the household (towel, blanket, ...) is ``not_a_node``: no robot can move it.

A move's *window* is the time since the object's previous planned move of the day (or
the start of the day): what the robot did before that belongs to an earlier use.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

from . import ledger as L
from .world import OVER_CAP

OVER_TICK_CAP = "over_tick_cap"
WORLD_REJECTED = "world_rejected"
UNDONE_EARLIER = "undone_earlier"
PLACED_ELSEWHERE = "placed_elsewhere"
NOT_ATTEMPTED = "not_attempted"
NOT_A_NODE = "not_a_node"  # paper protocol: a script line on an object the household's graph does not have
LOOP_REASONS = (OVER_TICK_CAP, WORLD_REJECTED, UNDONE_EARLIER, PLACED_ELSEWHERE, NOT_ATTEMPTED, NOT_A_NODE)
FIRST_OF_DAY = "first_of_day"  # prefix of the counts restricted to an object's first move of the day


@dataclass(frozen=True, slots=True)
class Miss:
    """A planned move done as-is: the robot could have made ``obj`` -> ``dst`` in ``(since, t]``."""

    t: int
    obj: int
    src: int
    dst: int
    since: int  # tick of the object's previous planned move today, or the day's start - 1
    first_of_day: bool  # the object's first planned move of the day


def day_misses(plan: Sequence[Any], outcomes: Sequence[str | None], day_start: int,
               as_is: str = L.AS_IS) -> list[tuple[int, Miss]]:
    """(plan index, miss) of every as-is move (outcome ``as_is``: the paper protocol's is ``done_as_is``);
    the index stays with the loop, the miss may go to the robot."""
    prev: dict[int, int] = {}
    out = []
    for i, m in enumerate(plan):
        since = prev.get(m.obj)
        prev[m.obj] = m.t
        if outcomes[i] == as_is:
            out.append((i, Miss(m.t, m.obj, m.src, m.dst, day_start - 1 if since is None else since, since is None)))
    return out


def loop_reason(miss: Miss, led: L.DayLedger) -> str | None:
    """The reason the ledger alone gives, or None (then the robot's hook is asked)."""
    in_window = lambda t: miss.since < t <= miss.t  # noqa: E731
    for r in led.rejections:
        if r.obj == miss.obj and r.dst == miss.dst and in_window(r.t):
            return OVER_TICK_CAP if r.reason == OVER_CAP else WORLD_REJECTED
    mine = [rm for rm in led.robot_moves if rm.obj == miss.obj and in_window(rm.t)]
    if any(rm.dst == miss.dst for rm in mine):
        return UNDONE_EARLIER
    if mine:
        return PLACED_ELSEWHERE
    return None


def explain_day(led: L.DayLedger, plan: Sequence[Any], day_start: int, robot: Any, as_is: str = L.AS_IS,
                outcomes: Sequence[str | None] | None = None) -> dict[int, str]:
    """plan index -> reason for every as-is move of the day (``outcomes``: the ledger's unless given)."""
    misses = day_misses(plan, led.outcomes if outcomes is None else outcomes, day_start, as_is)
    reasons: dict[int, str] = {}
    ask: list[tuple[int, Miss]] = []
    for i, m in misses:
        r = loop_reason(m, led)
        if r is None:
            ask.append((i, m))
        else:
            reasons[i] = r
    hook = getattr(robot, "explain_misses", None)
    answers: Sequence[str | None] = hook([m for _i, m in ask]) if (callable(hook) and ask) else ()
    for k, (i, _m) in enumerate(ask):
        a = answers[k] if k < len(answers) else None
        reasons[i] = str(a) if a else NOT_ATTEMPTED
    return reasons


def first_of_day_indices(plan: Sequence[Any]) -> set[int]:
    seen: set[int] = set()
    out = set()
    for i, m in enumerate(plan):
        if m.obj not in seen:
            out.add(i)
            seen.add(m.obj)
    return out


__all__ = ["Miss", "explain_day", "day_misses", "loop_reason", "first_of_day_indices", "LOOP_REASONS",
           "FIRST_OF_DAY", "OVER_TICK_CAP", "WORLD_REJECTED", "UNDONE_EARLIER", "PLACED_ELSEWHERE", "NOT_ATTEMPTED",
           "NOT_A_NODE"]
