"""What GAP learns from: the moves it saw (user's and its own), and how the user answered its moves.

Everything here uses only what a robot may see (docs/isolation.md): events with their actor, in
order. In particular the fate of a robot placement is *inferred* from the user's next
move of that object, never read from the ledger:

- ``undone``      within ``reject_window`` minutes the user returned it to where the robot
                  took it from;
- ``built_upon``  otherwise, the user moved it on the way they do themselves (a *habit*: they
                  have moved this object from that place to that destination after putting it
                  there themselves), e.g. the remote control back to the TV stand after the
                  programme;
- ``redirected``  the user moved it on within ``reject_window`` minutes, to somewhere they never
                  move it from there on their own;
- ``corrected``   the same later on;
- ``continued``   the robot itself moved it on along a habit of the user's (it took the next step);
- ``superseded``  the robot moved it again otherwise (it changed its mind);
- ``left``        nobody touched it again that day.

``undone``, ``redirected`` and ``corrected`` are *rejections* (they shrink the lead time and
the acceptance estimate, and ``train_on=accepted`` drops them); ``built_upon`` and ``left``
are successes; ``superseded`` shrinks the lead time (paper); ``continued`` counts as neither,
since the robot cannot see whether the user used the object in between (a skipped move
leaves no event).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Sequence

from ...data.model import Day
from ...sim.events import ROBOT, USER, Event

UNDONE = "undone"
REDIRECTED = "redirected"
CORRECTED = "corrected"
BUILT_UPON = "built_upon"
SUPERSEDED = "superseded"
CONTINUED = "continued"
LEFT = "left"
REJECTIONS = frozenset({UNDONE, REDIRECTED, CORRECTED})
SUCCESSES = frozenset({BUILT_UPON, LEFT})


@dataclass(frozen=True)
class ObservedDay:
    """The moves seen on one day, in time order (same-tick moves keep the order they happened in)."""

    index: int
    moves: tuple[Event, ...]

    @classmethod
    def from_events(cls, index: int, events: Iterable[Event]) -> "ObservedDay":
        evs = [e for e in events if e.src != e.dst]
        order = sorted(range(len(evs)), key=lambda i: (evs[i].t, i))
        return cls(index, tuple(evs[i] for i in order))

    @classmethod
    def from_plan(cls, day: Day) -> "ObservedDay":
        """A recorded day as if no robot had been there (benchmarks and tests)."""
        return cls.from_events(day.index, (Event(m.t, m.obj, m.src, m.dst, USER) for m in day.moves))

    def __len__(self) -> int:
        return len(self.moves)


class Habits:
    """The user's own (object, from, to) moves: moves made from a place the user (or the day's start) left it."""

    def __init__(self) -> None:
        self._seen: set[tuple[int, int, int]] = set()

    def add_day(self, day: ObservedDay) -> None:
        robot_placed: set[int] = set()
        for e in day.moves:
            if e.actor == ROBOT:
                robot_placed.add(e.obj)
                continue
            if e.obj not in robot_placed:
                self._seen.add((e.obj, e.src, e.dst))
            robot_placed.discard(e.obj)

    def add(self, obj: int, src: int, dst: int) -> None:
        self._seen.add((obj, src, dst))

    def has(self, obj: int, src: int, dst: int) -> bool:
        return (obj, src, dst) in self._seen

    def __len__(self) -> int:
        return len(self._seen)


@dataclass
class Placement:
    """One robot move and what became of it (as far as the robot can tell)."""

    t: int
    obj: int
    src: int
    dst: int
    tag: str | None = None
    fate: str | None = None
    answered_at: int | None = None  # time of the user move that settled it
    index: int | None = None  # position in the day's moves, when known
    answer_index: int | None = None


class PlacementTracker:
    """Settles robot placements as the user's moves arrive (online, for the within-day backoff)."""

    def __init__(self, habits: Habits, reject_window: int):
        self.habits = habits
        self.reject_window = reject_window
        self.pending: dict[int, Placement] = {}
        self.settled: list[Placement] = []

    def robot_move(self, e: Event, tag: str | None = None, index: int | None = None) -> list[Placement]:
        out = []
        prev = self.pending.pop(e.obj, None)
        if prev is not None:
            prev.fate = CONTINUED if self.habits.has(e.obj, e.src, e.dst) else SUPERSEDED
            prev.answered_at = e.t
            self.settled.append(prev)
            out.append(prev)
        self.pending[e.obj] = Placement(e.t, e.obj, e.src, e.dst, tag, index=index)
        return out

    def user_move(self, e: Event, index: int | None = None) -> Placement | None:
        p = self.pending.pop(e.obj, None)
        if p is None:
            return None
        quick = e.t - p.t <= self.reject_window
        if e.dst == p.src and quick:
            p.fate = UNDONE
        elif self.habits.has(e.obj, e.src, e.dst):
            p.fate = BUILT_UPON
        elif quick:
            p.fate = REDIRECTED
        else:
            p.fate = CORRECTED
        p.answered_at, p.answer_index = e.t, index
        self.settled.append(p)
        return p

    def end_day(self) -> list[Placement]:
        rest = list(self.pending.values())
        for p in rest:
            p.fate = LEFT
        self.settled.extend(rest)
        self.pending.clear()
        return rest


def placements(day: ObservedDay, habits: Habits, reject_window: int) -> list[Placement]:
    """The fate of every robot move of a finished day."""
    tr = PlacementTracker(habits, reject_window)
    for i, e in enumerate(day.moves):
        if e.actor == ROBOT:
            tr.robot_move(e, index=i)
        else:
            tr.user_move(e, index=i)
    tr.end_day()
    return sorted(tr.settled, key=lambda p: (p.t, p.index or 0))


def accepted_only(day: ObservedDay, fates: Sequence[Placement]) -> ObservedDay:
    """The day without the robot moves the user rejected (``train_on=accepted``).

    An undone placement and the user's undo both go; after a redirected or corrected
    placement the user's move is kept but starts where the robot took the object from, so
    that every object's moves still chain.
    """
    drop: set[int] = set()
    new_src: dict[int, int] = {}
    for p in fates:
        if p.fate not in REJECTIONS or p.index is None:
            continue
        drop.add(p.index)
        if p.answer_index is not None:
            if p.fate == UNDONE:
                drop.add(p.answer_index)
            else:
                new_src[p.answer_index] = p.src
    moves = []
    for i, e in enumerate(day.moves):
        if i in drop:
            continue
        if i in new_src:
            e = Event(e.t, e.obj, new_src[i], e.dst, e.actor)
            if e.src == e.dst:
                continue
        moves.append(e)
    return ObservedDay(day.index, tuple(moves))


def helpful(p: Placement, habits: Habits) -> bool:
    """Whether a robot placement ended helpful, as far as the robot can tell (``train_on=helpful``).

    The reference harness trains GAP on its own moves only where the ledger says the person *skipped*
    the step because the robot had done it ("AB0", baked from ground truth). A robot sees no skip (a skipped
    move leaves no event), so it judges from what follows: the person moved the object on from there the way
    they do themselves (``built_upon``: they used it where we put it), or nobody moved it again that day, or the
    robot itself took the next step (``left``, ``continued``) and the move was one the person makes themselves
    (a habit: it stood in for their step, e.g. a put-back). Undone, redirected, corrected and superseded moves,
    and moves the person never makes, are not helpful."""
    if p.fate == BUILT_UPON:
        return True
    return p.fate in (LEFT, CONTINUED) and habits.has(p.obj, p.src, p.dst)


def helpful_only(day: ObservedDay, fates: Sequence[Placement], habits: Habits) -> ObservedDay:
    """The day with only the robot moves that ended helpful (``helpful``) among the robot's.

    Every kept move starts where the object was in the kept stream (a move answering a dropped placement
    starts where the robot took the object from; an undo of one becomes no move at all), so every object's
    moves still chain."""
    drop = {p.index for p in fates if p.index is not None and not helpful(p, habits)}
    loc: dict[int, int] = {}
    moves = []
    for i, e in enumerate(day.moves):
        if i in drop:
            loc.setdefault(e.obj, e.src)
            continue
        src = loc.get(e.obj, e.src)
        loc[e.obj] = e.dst
        if src == e.dst:
            continue
        moves.append(e if src == e.src else Event(e.t, e.obj, src, e.dst, e.actor))
    return ObservedDay(day.index, tuple(moves))


__all__ = ["ObservedDay", "Habits", "Placement", "PlacementTracker", "placements", "accepted_only", "helpful",
           "helpful_only",
           "UNDONE", "REDIRECTED", "CORRECTED", "BUILT_UPON", "SUPERSEDED", "CONTINUED", "LEFT", "REJECTIONS", "SUCCESSES",
           "USER", "ROBOT"]
