"""G1/G2 grounding: a goal vocabulary and, for every past day, goal segments over its moves.

All curators share this interface and these data structures, so the rest of GAP never
knows which one ran. A curator is *incremental*, like the paper's LLM curator: it takes
the days in order, keeps its vocabulary between days and may create, **merge** and
**rename** goals as it goes; a merge or rename relabels every earlier segment too.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field, replace
from typing import Any, Iterable, Sequence

from ..observations import ObservedDay


def snake(name: str) -> str:
    """A goal name in snake_case (what the LLM is asked for; repairs what it returns)."""
    s = re.sub(r"[^0-9a-zA-Z]+", "_", str(name).strip()).strip("_").lower()
    return re.sub(r"_+", "_", s)


@dataclass
class Goal:
    """One vocabulary entry (paper §6: name, description, first day seen, count)."""

    name: str
    description: str
    first_day: int
    count: int = 0

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "description": self.description, "first_day": self.first_day, "count": self.count}


@dataclass(frozen=True)
class Segment:
    """Moves of one day that serve one goal episode.

    ``moves`` are indices into :attr:`ObservedDay.moves`, increasing; ``start``/``end``
    are the times of the first and last of them.
    """

    goal: str
    start: int
    end: int
    moves: tuple[int, ...]

    @property
    def duration(self) -> int:
        return self.end - self.start


def segment_of(goal: str, day: ObservedDay, indices: Iterable[int]) -> Segment:
    idx = tuple(sorted(set(indices)))
    if not idx:
        raise ValueError("a segment needs at least one move")
    return Segment(goal, day.moves[idx[0]].t, max(day.moves[i].t for i in idx), idx)


class Curation:
    """The vocabulary and the segments of every curated day, with the operation log."""

    def __init__(self) -> None:
        self.goals: dict[str, Goal] = {}
        self.days: dict[int, tuple[Segment, ...]] = {}
        self.sizes: dict[int, int] = {}  # moves per curated day
        self.operations: list[dict[str, Any]] = []

    # -- vocabulary ------------------------------------------------------------------------
    def add_goal(self, name: str, description: str, day: int) -> Goal:
        if name in self.goals:
            return self.goals[name]
        g = Goal(name, description, day, 0)
        self.goals[name] = g
        return g

    def merge(self, keep: str, remove: str, day: int, reason: str = "") -> bool:
        """Fold goal ``remove`` into ``keep``; earlier segments are relabelled. False if not applicable."""
        if keep == remove or keep not in self.goals or remove not in self.goals:
            return False
        k, r = self.goals[keep], self.goals.pop(remove)
        k.count += r.count
        k.first_day = min(k.first_day, r.first_day)
        self._relabel({remove: keep})
        self.operations.append({"op": "merge", "day": day, "keep": keep, "remove": remove, "reason": reason})
        return True

    def rename(self, old: str, new: str, description: str | None, day: int, reason: str = "") -> bool:
        """Rename a goal (a new name that already exists becomes a merge). False if not applicable."""
        if old not in self.goals or not new or old == new:
            return False
        if new in self.goals:
            ok = self.merge(new, old, day, reason or f"rename of {old} onto existing {new}")
            if ok and description:
                self.goals[new].description = description
            return ok
        g = self.goals[old]
        g.name = new
        if description:
            g.description = description
        self.goals = {(new if n == old else n): v for n, v in self.goals.items()}  # keeps the order
        self._relabel({old: new})
        self.operations.append({"op": "rename", "day": day, "old": old, "new": new, "reason": reason})
        return True

    def _relabel(self, mapping: dict[str, str]) -> None:
        for d, segs in self.days.items():
            self.days[d] = tuple(replace(s, goal=mapping.get(s.goal, s.goal)) for s in segs)

    # -- days ------------------------------------------------------------------------------
    def set_day(self, day: ObservedDay, segments: Sequence[Segment]) -> None:
        for s in segments:
            if s.goal not in self.goals:
                raise KeyError(f"segment goal {s.goal!r} is not in the vocabulary")
            self.goals[s.goal].count += 1
        self.days[day.index] = tuple(sorted(segments, key=lambda s: (s.start, s.moves[0])))
        self.sizes[day.index] = len(day)

    def segments(self, day: int) -> tuple[Segment, ...]:
        return self.days.get(day, ())

    @property
    def names(self) -> list[str]:
        return list(self.goals)

    def assigned_share(self) -> float:
        n = sum(self.sizes.values())
        k = sum(len(s.moves) for segs in self.days.values() for s in segs)
        return k / n if n else 0.0

    def summary(self, max_goals: int = 60) -> dict[str, Any]:
        goals = sorted(self.goals.values(), key=lambda g: -g.count)
        return {
            "vocabulary_size": len(self.goals),
            "curated_days": len(self.days),
            "assigned_share": round(self.assigned_share(), 4),
            "merges": sum(1 for o in self.operations if o["op"] == "merge"),
            "renames": sum(1 for o in self.operations if o["op"] == "rename"),
            "goals": [g.to_dict() for g in goals[:max_goals]],
        }


class Curator:
    """Base class: turns observed days into a :class:`Curation`, one day at a time, in order."""

    name = "base"
    description = ""
    upper_bound = False  # True for curators that read privileged information

    def __init__(self) -> None:
        self.curation = Curation()

    def update(self, days: Sequence[ObservedDay]) -> Curation:
        """Curate the days not curated yet, in order of their index."""
        todo = sorted((d for d in days if d.index not in self.curation.days), key=lambda d: d.index)
        self.prepare(todo, days)
        for d in todo:
            self.curation.set_day(d, self.curate_day(d))
        return self.curation

    def prepare(self, todo: Sequence[ObservedDay], all_days: Sequence[ObservedDay]) -> None:
        """Hook before a batch of days (statistics over all days seen so far)."""

    def curate_day(self, day: ObservedDay) -> list[Segment]:  # pragma: no cover - abstract
        raise NotImplementedError

    def report(self) -> dict[str, Any]:
        out = {"name": self.name, "description": self.description, **self.curation.summary()}
        if self.upper_bound:
            out["upper_bound"] = True
        return out


@dataclass
class CuratorStats:
    """Counters a curator may fill (repairs, retries, ...)."""

    counts: dict[str, int] = field(default_factory=dict)

    def add(self, key: str, n: int = 1) -> None:
        self.counts[key] = self.counts.get(key, 0) + n
