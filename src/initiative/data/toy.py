"""Tiny hand-made households, for tests and examples where every outcome is known.

    hh = toy_household(
        locations={"kitchen": None, "table": "kitchen", "cupboard": "kitchen", "sink": "kitchen"},
        objects={"bowl": "cupboard", "spoon": "cupboard"},
        days=[[("08:00", "bowl", "table"), ("08:10", "spoon", "bowl"), ("08:30", "bowl", "sink")]],
    )

Locations with parent ``None`` are rooms (children of the home root); other locations are
furniture. A move's destination may be a location or another object. Sources are filled
in by replaying each day from the initial arrangement.
"""

from __future__ import annotations

from typing import Iterable, Mapping, Sequence

from .compact import find_cycle
from .model import HOME_ID, Day, Household, Move, Node, ScheduleEntry, frozen_mapping

ToyMove = tuple  # (time "HH:MM" or minutes, object name, destination name[, activity label])


def minutes(t: str | int) -> int:
    if isinstance(t, int):
        return t
    hh, mm = t.split(":")
    return int(hh) * 60 + int(mm)


def toy_household(
    locations: Mapping[str, str | None],
    objects: Mapping[str, str],
    days: Sequence[Iterable[ToyMove]],
    name: str = "HouseholdToy",
    key: str = "Toy",
    dt: int = 10,
    day_start: int = 360,
    day_end: int = 1440,
) -> Household:
    ids: dict[str, int] = {}
    nodes: dict[int, Node] = {HOME_ID: Node(HOME_ID, "home", "Home", "home", False, None)}
    static_parent: dict[int, int | None] = {HOME_ID: None}
    for i, (loc, parent) in enumerate(locations.items()):
        ids[loc] = 100 + i
    for loc, parent in locations.items():
        if parent is None:
            nodes[ids[loc]] = Node(ids[loc], loc, "Rooms", "room", False, None)
            static_parent[ids[loc]] = HOME_ID
        else:
            room = parent
            while locations.get(room) is not None:
                room = locations[room]  # type: ignore[assignment]
            nodes[ids[loc]] = Node(ids[loc], loc, "Furniture", "furniture", False, ids[room])
            static_parent[ids[loc]] = ids[parent]
    for i, obj in enumerate(objects):
        ids[obj] = 1000 + i
        nodes[ids[obj]] = Node(ids[obj], obj, "placable_objects", "object", True, None)
    initial = {ids[o]: ids[loc] for o, loc in objects.items()}
    assert not find_cycle({**static_parent, **initial}), "toy arrangement has a cycle"
    ticks = range(day_start, day_end + 1, dt)
    out_days = []
    for di, spec in enumerate(days):
        state = dict(initial)
        moves = []
        labels = ["idle"] * len(ticks)
        for item in sorted(spec, key=lambda m: minutes(m[0])):
            t, obj, dst = minutes(item[0]), ids[item[1]], ids[item[2]]
            assert t in ticks and t > day_start, f"toy move time {item[0]} is off the grid"
            moves.append(Move(t, obj, state[obj], dst))
            state[obj] = dst
            if len(item) > 3:
                labels[(t - day_start) // dt] = item[3]
        out_days.append(Day(index=di, split="train", split_index=di, moves=tuple(moves), activity=tuple(labels),
                            schedule=tuple(ScheduleEntry(*s) for s in ()), source=f"toy/{di:03d}"))
    return Household(
        name=name,
        key=key,
        nodes=frozen_mapping(nodes),
        static_parent=frozen_mapping(static_parent),
        initial_arrangement=frozen_mapping(initial),
        activities=("idle",),
        days=tuple(out_days),
        dt=dt,
        day_start=day_start,
        day_end=day_end,
        data_version="toy",
    )


def node_id(household: Household, cls: str) -> int:
    """Id of the (first) node with this class name."""
    for n in household.nodes.values():
        if n.cls == cls:
            return n.id
    raise KeyError(cls)


PERIODIC_LOCATIONS = {"kitchen": None, "table": "kitchen", "cupboard": "kitchen", "sink": "kitchen",
                      "study": None, "shelf": "study", "desk": "study"}
PERIODIC_OBJECTS = {"bowl": "cupboard", "mug": "cupboard", "book": "shelf"}
PERIODIC_DAY = (("08:00", "bowl", "table"), ("08:30", "bowl", "sink"), ("11:00", "bowl", "cupboard"),
                ("13:00", "book", "desk"), ("15:00", "mug", "table"), ("16:00", "mug", "sink"),
                ("17:00", "mug", "cupboard"), ("20:00", "book", "shelf"))


def periodic_household(n_days: int = 12, test_days: int = 0) -> Household:
    """The same day repeated ``n_days`` times: every model that learns routines must predict it.

    Breakfast (bowl: cupboard -> table -> sink -> cupboard), an afternoon mug, and a book that
    spends the afternoon on the desk (a long stay, so that even a low-order periodic model can
    represent it). The last ``test_days`` days get split "test" (for offline evaluation).
    """
    hh = toy_household(PERIODIC_LOCATIONS, PERIODIC_OBJECTS, [list(PERIODIC_DAY)] * n_days,
                       name="HouseholdPeriodic", key="Periodic")
    if test_days:
        days = tuple(Day(d.index, "test" if d.index >= n_days - test_days else "train", d.split_index, d.moves,
                         d.activity, d.schedule, d.source) for d in hh.days)
        hh = Household(**{**hh.__dict__, "days": days})
    return hh
