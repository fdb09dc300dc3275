"""Typed data model of a household and its days.

A *location* is always a node id: several nodes share a class name (three
``kitchen_counter`` nodes), so class names are only for display and prompts.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping, Sequence

HOME_ID = -1

NODE_KINDS = ("home", "room", "furniture", "object")


@dataclass(frozen=True, slots=True)
class Node:
    """A room, a piece of furniture or appliance, or a movable object."""

    id: int
    cls: str
    category: str
    kind: str  # one of NODE_KINDS
    movable: bool
    room: int | None = None  # for static non-room nodes: the room they are in


@dataclass(frozen=True, slots=True)
class Move:
    """Object ``obj`` goes from ``src`` to ``dst`` at tick ``t``: the unit of action and cost.

    ``tag`` is a free label a robot may attach to its own moves (for example the
    GAP planner's candidate source); it is kept in the ledger and broken down in the
    results but never changes what the move does, and is not part of equality.
    """

    t: int
    obj: int
    src: int
    dst: int
    tag: str | None = field(default=None, compare=False)


@dataclass(frozen=True, slots=True)
class ScheduleEntry:
    """One interval of the data set's activity schedule (for ablations and the user model only)."""

    name: str
    start: int
    end: int


@dataclass(frozen=True, slots=True)
class Day:
    """One recorded day: the person's moves (the baseline plan) plus the data set's labels.

    ``activity`` and ``schedule`` are data-set annotations: the closed loop never
    shows them to a robot; they exist for the user model and for ablations.
    """

    index: int  # position in the household's day stream (0..74 for HOMER+)
    split: str  # "train" or "test"
    split_index: int  # the source file number inside its split
    moves: tuple[Move, ...]
    activity: tuple[str, ...]  # coarse label at each tick
    schedule: tuple[ScheduleEntry, ...]
    source: str = ""  # file it was read from

    @property
    def name(self) -> str:
        return f"{self.split}/{self.split_index:03d}"


@dataclass(frozen=True)
class Household:
    """Static description of a household plus its ordered day stream.

    Robots are given a :class:`HouseholdInfo` (the same without the days), never this.
    """

    name: str  # source name, e.g. "HouseholdA"
    key: str  # short key used on the command line, e.g. "A"
    nodes: Mapping[int, Node]
    static_parent: Mapping[int, int | None]  # parent of every static node (home -> None)
    initial_arrangement: Mapping[int, int]  # parent of every movable object at 06:00
    activities: tuple[str, ...]
    days: tuple[Day, ...]
    dt: int = 10
    day_start: int = 360
    day_end: int = 1440
    data_version: str = ""
    path: str = ""
    notes: tuple[str, ...] = ()  # valid-but-unusual input the loader accepted (a BOM, unlisted files, ...)

    @property
    def ticks(self) -> range:
        return range(self.day_start, self.day_end + 1, self.dt)

    @property
    def info(self) -> "HouseholdInfo":
        return HouseholdInfo(
            name=self.name,
            key=self.key,
            nodes=self.nodes,
            static_parent=self.static_parent,
            initial_arrangement=self.initial_arrangement,
            dt=self.dt,
            day_start=self.day_start,
            day_end=self.day_end,
        )

    @property
    def num_moves(self) -> int:
        return sum(len(d.moves) for d in self.days)

    def subset(self, days: Sequence[int]) -> "Household":
        """The same household with only the given day indices (for quick runs)."""
        chosen = tuple(self.days[i] for i in days)
        return Household(**{**self.__dict__, "days": chosen})


@dataclass(frozen=True)
class HouseholdInfo:
    """What a robot may know about a household before watching it: its nodes and layout."""

    name: str
    key: str
    nodes: Mapping[int, Node]
    static_parent: Mapping[int, int | None]
    initial_arrangement: Mapping[int, int]
    dt: int = 10
    day_start: int = 360
    day_end: int = 1440

    @property
    def ticks(self) -> range:
        return range(self.day_start, self.day_end + 1, self.dt)

    @property
    def objects(self) -> tuple[int, ...]:
        """Movable node ids, in source order."""
        return tuple(n.id for n in self.nodes.values() if n.movable)

    @property
    def locations(self) -> tuple[int, ...]:
        """Every node a movable object may be placed on or in (all nodes but the home root)."""
        return tuple(n.id for n in self.nodes.values() if n.kind != "home")

    def label(self, node: int) -> str:
        """Class name of a node, for prompts and display."""
        n = self.nodes.get(node)
        return n.cls if n is not None else f"<unknown {node}>"


def is_ancestor(parents: Mapping[int, int | None], node: int, start: int) -> bool:
    """True when ``node`` is ``start`` or lies on its parent chain (a cycle counts as True)."""
    cur: int | None = start
    for _ in range(len(parents) + 1):
        if cur is None:
            return False
        if cur == node:
            return True
        cur = parents.get(cur)
    return True


def frozen_mapping(d: Mapping) -> Mapping:
    return MappingProxyType(dict(d))
