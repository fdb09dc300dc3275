"""The days the reference harness trains GAP on ("AB0"): the person's moves and only the robot moves they skipped."""

from __future__ import annotations

from initiative.experiments.harness_days import fate_agreement, rebuilt_day, skipped_moves
from initiative.robots.gap.observations import BUILT_UPON, LEFT, UNDONE, ObservedDay, Placement
from initiative.sim import ledger as L
from initiative.sim.events import ROBOT, USER, Event

CUP, PLATE, BOWL, SPOON = 1, 2, 3, 4
SHELF, TABLE, SINK, COUNTER = 10, 20, 30, 40

DAY = ObservedDay(7, (
    Event(100, CUP, SHELF, TABLE, ROBOT),  # the person skipped their line: kept
    Event(100, PLATE, SHELF, SINK, ROBOT),  # wrong place: the person takes it on to the counter
    Event(100, BOWL, SHELF, TABLE, ROBOT),  # not wanted: the person puts it back
    Event(110, SPOON, SHELF, TABLE, USER),
    Event(110, PLATE, SINK, COUNTER, USER),
    Event(110, BOWL, TABLE, SHELF, USER),
    Event(120, CUP, TABLE, SINK, USER),
))
FATES = {(100, CUP, TABLE): L.HELPFUL, (100, PLATE, SINK): L.CAUSED_CORRECTION, (100, BOWL, TABLE): L.UNDONE}


def test_only_the_robot_moves_the_person_skipped_are_kept():
    assert skipped_moves(DAY, FATES) == {0}
    assert skipped_moves(DAY, {}) == set()


def test_a_rebuilt_day_chains_every_object_from_where_the_rebuilt_day_left_it():
    day = rebuilt_day(DAY, skipped_moves(DAY, FATES))
    assert day.index == 7
    assert day.moves == (
        Event(100, CUP, SHELF, TABLE, ROBOT),
        Event(110, SPOON, SHELF, TABLE, USER),
        Event(110, PLATE, SHELF, COUNTER, USER),  # the correction starts where the robot took the plate from
        Event(120, CUP, TABLE, SINK, USER),  # the undone bowl leaves no move at all
    )
    assert rebuilt_day(DAY, {0, 1, 2}).moves == DAY.moves  # keeping every robot move changes nothing
    person_only = rebuilt_day(DAY, set())
    assert Event(120, CUP, SHELF, SINK, USER) in person_only.moves and len(person_only.moves) == 3


def test_the_robots_fates_are_set_beside_the_persons_skips():
    placements = [Placement(100, CUP, SHELF, TABLE, fate=BUILT_UPON, index=0),
                  Placement(100, PLATE, SHELF, SINK, fate=LEFT, index=1),
                  Placement(100, BOWL, SHELF, TABLE, fate=UNDONE, index=2),
                  Placement(90, SPOON, SHELF, SINK, fate=LEFT)]  # no index: not counted
    got = fate_agreement(placements, {0}, lambda o, s, d: o == CUP)
    assert got == {(BUILT_UPON, "habit", True): 1, (LEFT, "no habit", False): 1, (UNDONE, "no habit", False): 1}
