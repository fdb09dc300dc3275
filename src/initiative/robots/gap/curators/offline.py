"""The offline curator: goal episodes and a recurring goal vocabulary from the moves alone.

No LLM, and never the data set's activity labels. Three ideas, each a property of how
people use objects:

1. **Excursions.** Every object starts the day at home (its place in the initial
   arrangement). An *excursion* is an object's run of moves from leaving home until it is
   back (or until it rests ``excursion_gap`` minutes): the bowl's cupboard → table → sink →
   cupboard is one excursion, one use of the bowl. Its moves belong to one episode.
2. **Objects used together start together.** Two excursions that start within
   ``link_gap`` minutes belong to one episode when their objects start together on at
   least ``link_affinity`` of the occasions seen over all days so far (the bowl, spoon and
   milk of breakfast do; a remote control that happens to go back to the TV stand as the
   bowl comes out does not). Linked excursions form the day's episodes (single linkage).
3. **Recurring episodes are one goal.** An episode reuses the goal whose object profile
   (how often each object takes part) it matches best, by weighted Jaccard similarity,
   softened by time of day; below ``goal_match`` it founds a new goal. After each day,
   goals whose profiles have grown alike are merged, and a goal is renamed when what its
   name says (time of day, main objects, main destination) is no longer roughly true of it
   (with some hysteresis, so that names do not flicker).

Goal names are self-describing snake_case built from the content, e.g.
``morning_bowl_milk_spoon_to_table``: time of day (when the goal's start times agree),
its most regular objects and its main destination, so that the name embedder has
meaning to work with.
"""

from __future__ import annotations

import math
from collections import Counter, defaultdict
from dataclasses import dataclass
from typing import Callable, Mapping, Sequence

from ....data.model import HouseholdInfo
from ..observations import ObservedDay
from .base import Curator, Segment, segment_of, snake

TIME_WORDS = ((420, "early_morning"), (600, "morning"), (840, "midday"), (1020, "afternoon"), (1260, "evening"),
              (24 * 60 + 1, "night"))
TIME_SIGMA = 90.0  # minutes: how fast the time-of-day affinity falls off


@dataclass
class Excursion:
    obj: int
    moves: list[int]
    start: int
    end: int
    rooms: frozenset = frozenset()  # rooms of the first move's source and destination


def excursions(day: ObservedDay, home: Mapping[int, int], max_gap: int,
               room_of: Callable[[int], int | None] | None = None) -> list[Excursion]:
    """Each object's runs of moves from leaving home until back home (or resting ``max_gap``)."""
    out: list[Excursion] = []
    current: dict[int, Excursion] = {}
    for i, m in enumerate(day.moves):
        ex = current.get(m.obj)
        if ex is None or m.t - ex.end > max_gap:
            rooms = frozenset(r for r in (room_of(m.src), room_of(m.dst)) if r is not None) if room_of else frozenset()
            ex = Excursion(m.obj, [], m.t, m.t, rooms)
            out.append(ex)
            current[m.obj] = ex
        ex.moves.append(i)
        ex.end = m.t
        if m.dst == home.get(m.obj):
            del current[m.obj]
    return out


class _Profile:
    """What a goal looks like: how often each object takes part, and when it starts."""

    def __init__(self) -> None:
        self.episodes = 0
        self.objects: Counter = Counter()
        self.dests: Counter = Counter()
        self.starts: list[int] = []

    def add(self, objects: set[int], dests: Counter, start: int) -> None:
        self.episodes += 1
        self.objects.update(objects)
        self.dests.update(dests)
        self.starts.append(start)

    def absorb(self, other: "_Profile") -> None:
        self.episodes += other.episodes
        self.objects.update(other.objects)
        self.dests.update(other.dests)
        self.starts.extend(other.starts)

    def freq(self) -> dict[int, float]:
        return {o: c / self.episodes for o, c in self.objects.items()}


def _weighted_jaccard(a: Mapping[int, float], b: Mapping[int, float]) -> float:
    keys = set(a) | set(b)
    num = sum(min(a.get(k, 0.0), b.get(k, 0.0)) for k in keys)
    den = sum(max(a.get(k, 0.0), b.get(k, 0.0)) for k in keys)
    return num / den if den else 0.0


def _time_word(t: float) -> str:
    return next(w for lim, w in TIME_WORDS if t < lim)


def _clock(t: float) -> str:
    t = int(round(t))
    return f"{t // 60:02d}:{t % 60:02d}"


class OfflineCurator(Curator):
    name = "offline"
    description = "offline curator: excursions linked by co-use, recurring episodes clustered (no LLM, no labels)"

    def __init__(self, info: HouseholdInfo, link_gap: int = 20, link_affinity: float = 0.5,
                 excursion_gap: int = 120, goal_match: float = 0.4, goal_merge: float = 0.75,
                 same_room: bool = True):
        super().__init__()
        self.info = info
        self.home = dict(info.initial_arrangement)
        self.same_room = same_room
        self._rooms: dict[int, int | None] = {}
        self.link_gap, self.link_affinity = link_gap, link_affinity
        self.excursion_gap = excursion_gap
        self.goal_match, self.goal_merge = goal_match, goal_merge
        self.profiles: dict[str, _Profile] = {}
        self._said: dict[str, tuple] = {}  # goal name -> the parts it was named from
        self._co: Counter = Counter()  # (obj_a, obj_b) -> excursion pairs that started together
        self._n_exc: Counter = Counter()  # obj -> excursions
        self._stat_days: set[int] = set()
        self._serial = 0

    @classmethod
    def from_config(cls, info: HouseholdInfo, cfg) -> "OfflineCurator":
        """From a :class:`GapConfig` (its ``link_*``, ``excursion_gap`` and ``goal_*`` fields)."""
        return cls(info, cfg.link_gap, cfg.link_affinity, cfg.excursion_gap, cfg.goal_match, cfg.goal_merge,
                   cfg.link_same_room)

    # -- co-use statistics ---------------------------------------------------------------
    def prepare(self, todo: Sequence[ObservedDay], all_days: Sequence[ObservedDay]) -> None:
        for d in all_days:
            if d.index in self._stat_days:
                continue
            self._stat_days.add(d.index)
            exs = self._excursions(d)
            for ex in exs:
                self._n_exc[ex.obj] += 1
            for a in range(len(exs)):
                for b in range(a + 1, len(exs)):
                    ea, eb = exs[a], exs[b]
                    if ea.obj != eb.obj and abs(ea.start - eb.start) <= self.link_gap and (
                            not self.same_room or not ea.rooms or not eb.rooms or ea.rooms & eb.rooms):
                        self._co[(min(ea.obj, eb.obj), max(ea.obj, eb.obj))] += 1

    def room_of(self, node: int) -> int | None:
        """The room a location is in (objects: the room of their place at the start of the day)."""
        if node in self._rooms:
            return self._rooms[node]
        cur, seen = node, set()
        room = None
        while cur is not None and cur not in seen:
            seen.add(cur)
            n = self.info.nodes.get(cur)
            if n is None:
                break
            if n.kind == "room":
                room = cur
                break
            if n.kind == "furniture":
                room = n.room
                break
            cur = self.home.get(cur, self.info.static_parent.get(cur))
        self._rooms[node] = room
        return room

    def _excursions(self, day: ObservedDay) -> list[Excursion]:
        return excursions(day, self.home, self.excursion_gap, self.room_of if self.same_room else None)

    def _linkable(self, a: Excursion, b: Excursion) -> bool:
        if a.obj == b.obj or (self.same_room and a.rooms and b.rooms and not (a.rooms & b.rooms)):
            return False
        return self.affinity(a.obj, b.obj) >= self.link_affinity

    def affinity(self, a: int, b: int) -> float:
        """How regularly the two objects' excursions start together (Ochiai: co-starts / sqrt(n_a n_b))."""
        n = math.sqrt(self._n_exc[a] * self._n_exc[b])
        return min(1.0, self._co[(min(a, b), max(a, b))] / n) if n else 0.0

    # -- one day ---------------------------------------------------------------------------
    def episodes(self, day: ObservedDay) -> list[list[int]]:
        """The day's episodes as lists of move indices (time order)."""
        exs = self._excursions(day)
        parent = list(range(len(exs)))

        def find(i: int) -> int:
            while parent[i] != i:
                parent[i] = parent[parent[i]]
                i = parent[i]
            return i

        order = sorted(range(len(exs)), key=lambda i: exs[i].start)
        for pos, i in enumerate(order):
            for j in order[pos + 1:]:
                if exs[j].start - exs[i].start > self.link_gap:
                    break
                if self._linkable(exs[i], exs[j]):
                    parent[find(j)] = find(i)
        groups: dict[int, list[int]] = defaultdict(list)
        for i in range(len(exs)):
            groups[find(i)].extend(exs[i].moves)
        return sorted((sorted(g) for g in groups.values()), key=lambda g: g[0])

    def curate_day(self, day: ObservedDay) -> list[Segment]:
        segments = []
        for idx in self.episodes(day):
            objects = {day.moves[i].obj for i in idx}
            dests = Counter(day.moves[i].dst for i in idx if day.moves[i].dst != self.home.get(day.moves[i].obj))
            start = day.moves[idx[0]].t
            goal = self._match(objects, start)
            if goal is None:
                goal = self._new_goal(objects, dests, start, day.index)
            self.profiles[goal].add(objects, dests, start)
            segments.append(segment_of(goal, day, idx))
        self._maintain(day.index, segments)
        return segments

    def _match(self, objects: set[int], start: int) -> str | None:
        ind = {o: 1.0 for o in objects}
        best, best_score = None, self.goal_match
        for name, prof in self.profiles.items():
            sim = _weighted_jaccard(ind, prof.freq())
            if sim <= 0:
                continue
            near = min(abs(start - s) for s in prof.starts)
            score = sim * (0.5 + 0.5 * math.exp(-0.5 * (near / TIME_SIGMA) ** 2))
            if score >= best_score:
                best, best_score = name, score
        return best

    def _new_goal(self, objects: set[int], dests: Counter, start: int, day: int) -> str:
        prof = _Profile()
        prof.add(objects, dests, start)
        name = self._unique(self._derive_name(prof), None)
        self.curation.add_goal(name, self._describe(prof), day)
        self.profiles[name] = _Profile()
        self._said[name] = self._name_parts(prof)
        return name

    # -- vocabulary upkeep: merges and renames ---------------------------------------------
    def _maintain(self, day: int, today: list[Segment]) -> list[Segment]:
        merged = True
        while merged:
            merged = False
            names = list(self.profiles)
            for i, a in enumerate(names):
                for b in names[i + 1:]:
                    pa, pb = self.profiles[a], self.profiles[b]
                    if _weighted_jaccard(pa.freq(), pb.freq()) >= self.goal_merge:
                        keep, rem = (a, b) if pa.episodes >= pb.episodes else (b, a)
                        self.profiles[keep].absorb(self.profiles.pop(rem))
                        self._pending_merge(keep, rem, day)
                        merged = True
                        break
                if merged:
                    break
        for name in list(self.profiles):
            prof = self.profiles[name]
            if self._still_fits(name, prof):
                continue
            want = self._derive_name(prof)
            if want != name and want not in self.profiles:
                self._pending_rename(name, want, day)
                self._said[want] = self._name_parts(prof)
        return today

    # The day being curated is recorded by the base class only after curate_day returns, so
    # merges/renames that touch today's goals are applied to today's segments there too.
    def _pending_merge(self, keep: str, rem: str, day: int) -> None:
        self._today_map[rem] = keep
        self.curation.merge(keep, rem, day, "object profiles alike")

    def _pending_rename(self, old: str, new: str, day: int) -> None:
        prof = self.profiles.pop(old)
        self.profiles[new] = prof
        for k, v in list(self._today_map.items()):
            if v == old:
                self._today_map[k] = new
        self._today_map[old] = new
        self.curation.rename(old, new, self._describe(prof), day, "content changed")

    def update(self, days):  # noqa: D102 - see Curator.update
        todo = sorted((d for d in days if d.index not in self.curation.days), key=lambda d: d.index)
        self.prepare(todo, days)
        for d in todo:
            self._today_map: dict[str, str] = {}
            segs = self.curate_day(d)
            segs = [Segment(self._resolve(s.goal), s.start, s.end, s.moves) for s in segs]
            self.curation.set_day(d, segs)
        for name, prof in self.profiles.items():  # descriptions follow the content
            self.curation.goals[name].description = self._describe(prof)
        return self.curation

    def _resolve(self, name: str) -> str:
        seen = set()
        while name in self._today_map and name not in seen:
            seen.add(name)
            name = self._today_map[name]
        return name

    # -- names -----------------------------------------------------------------------------
    def _label(self, node: int) -> str:
        return snake(self.info.label(node))

    def _name_parts(self, prof: _Profile) -> tuple[str | None, tuple[int, ...], int | None]:
        """(time of day, top objects, main destination): what a goal's name says."""
        freq = prof.freq()
        objs = sorted(freq, key=lambda o: (-freq[o], self._label(o)))
        top = tuple([o for o in objs if freq[o] >= 0.5][:3] or objs[:1])
        word = None
        starts = sorted(prof.starts)
        if starts:
            q1, q3 = starts[len(starts) // 4], starts[(3 * len(starts)) // 4]
            if q3 - q1 <= 180:
                word = _time_word(starts[len(starts) // 2])
        dst = max(prof.dests, key=lambda d: (prof.dests[d], -d)) if prof.dests else None
        return word, top, dst

    def _derive_name(self, prof: _Profile) -> str:
        word, top, dst = self._name_parts(prof)
        parts = ([word] if word else []) + sorted(self._label(o) for o in top)
        if dst is not None:
            parts += ["to", self._label(dst)]
        return snake("_".join(parts)) or "activity"

    def _still_fits(self, name: str, prof: _Profile) -> bool:
        """Hysteresis for renames: a name stays while what it says is still roughly true."""
        said = self._said.get(name)
        if said is None or not prof.episodes:
            return False
        word, objs, dst = said
        freq = prof.freq()
        if any(freq.get(o, 0.0) < 0.3 for o in objs):
            return False
        starts = sorted(prof.starts)
        q1, q3 = starts[len(starts) // 4], starts[(3 * len(starts)) // 4]
        if word is not None and (q3 - q1 > 240 or _time_word(starts[len(starts) // 2]) != word):
            return False
        if word is None and q3 - q1 <= 120:
            return False
        top_dests = [d for d, _ in prof.dests.most_common(2)]
        return dst is None and not top_dests or dst in top_dests

    def _unique(self, name: str, own: str | None) -> str:
        taken = set(self.curation.goals) - ({own} if own else set())
        if name not in taken:
            return name
        k = 2
        while f"{name}_{k}" in taken:
            k += 1
        return f"{name}_{k}"

    def _describe(self, prof: _Profile) -> str:
        if not prof.episodes:
            return ""
        freq = prof.freq()
        objs = sorted(freq, key=lambda o: (-freq[o], self._label(o)))[:6]
        dests = [self._label(d) for d, _ in prof.dests.most_common(3)]
        starts = sorted(prof.starts)
        return (f"moving {', '.join(self._label(o).replace('_', ' ') for o in objs)}"
                + (f" to {', '.join(d.replace('_', ' ') for d in dests)}" if dests else "")
                + f"; seen {prof.episodes} times, usually starting around {_clock(starts[len(starts) // 2])}")
