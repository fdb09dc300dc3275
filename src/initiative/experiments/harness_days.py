"""The days the reference harness trains GAP on, rebuilt from a closed-loop day (issue 32's "AB0" step).

The reference does not train its GAP cell on what the robot observed. ``scripts/closed_loop_eval.py`` in
``Maithili/GAP`` writes every closed-loop day as a rebuilt trajectory: each move of the person, plus only the robot
moves the person *skipped* because the robot had already made that planned move (``ADDED_BAD_PERC`` = 0, "AB0");
every other robot move is left out, and a move of the person that answered one starts where the object is in the
rebuilt trajectory. Its curator and everything fitted from the curation learn from those days. Which robot moves
the person skipped is the simulated person's decision (``sim.ledger.HELPFUL``), which no robot observes, so this
is a measurement (``benchmarks/gap_harness_trajectory.py``), not an option of the shipped robot; ``preset=harness``
approximates the skip from what the robot sees (``train_on=helpful``).
"""

from __future__ import annotations

from collections import Counter
from typing import Collection, Mapping, Sequence

from ..robots.gap.observations import ObservedDay, Placement
from ..sim.events import ROBOT, Event
from ..sim.ledger import HELPFUL


def skipped_moves(day: ObservedDay, fates: Mapping[tuple[int, int, int], str]) -> set[int]:
    """Indices (into ``day.moves``) of the robot moves whose loop fate (by (tick, object, destination)) is a skip."""
    return {i for i, e in enumerate(day.moves) if e.actor == ROBOT and fates.get((e.t, e.obj, e.dst)) == HELPFUL}


def rebuilt_day(day: ObservedDay, keep_robot: Collection[int]) -> ObservedDay:
    """``day`` with only the robot moves at ``keep_robot`` (indices into ``day.moves``) among the robot's.

    Every kept move starts where the object is in the rebuilt day, so a move of the person answering a dropped
    robot move starts where the robot took the object from, and an undo of one is no move at all."""
    where: dict[int, int] = {}
    out = []
    for i, e in enumerate(day.moves):
        if e.actor == ROBOT and i not in keep_robot:
            where.setdefault(e.obj, e.src)
            continue
        src = where.get(e.obj, e.src)
        where[e.obj] = e.dst
        if src != e.dst:
            out.append(e if src == e.src else Event(e.t, e.obj, src, e.dst, e.actor))
    return ObservedDay(day.index, tuple(out))


def fate_agreement(placements: Sequence[Placement], skipped: Collection[int], has_habit) -> Counter:
    """(robot's fate, "habit" or "no habit", skipped by the person) -> robot moves: how the robot's own view of its
    moves (``observations.placements``) lines up with the person's skips. ``has_habit(obj, src, dst)``."""
    out: Counter = Counter()
    for p in placements:
        if p.index is not None:
            habit = "habit" if has_habit(p.obj, p.src, p.dst) else "no habit"
            out[(p.fate, habit, p.index in skipped)] += 1
    return out


__all__ = ["fate_agreement", "rebuilt_day", "skipped_moves"]
