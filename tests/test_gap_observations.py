"""What GAP learns from: observed days, the user's habits, and the fate of robot placements as seen."""

from __future__ import annotations

from gap_toys import ev, rev

from initiative.robots.gap import observations as O
from initiative.robots.gap.observations import Habits, ObservedDay, PlacementTracker, accepted_only, placements

# ids: objects 1 (bowl), 2 (remote); places 10 (cupboard), 11 (table), 12 (sink), 20 (tvstand), 21 (sofa)


def test_observed_day_orders_by_time_and_keeps_same_tick_order():
    d = ObservedDay.from_events(3, [ev(500, 1, 10, 11), ev(480, 2, 20, 21), ev(500, 2, 21, 20), ev(490, 1, 11, 11)])
    assert [(m.t, m.obj) for m in d.moves] == [(480, 2), (500, 1), (500, 2)]  # the no-op move is dropped
    assert d.index == 3 and len(d) == 3


def test_habits_are_the_users_own_moves_only():
    h = Habits()
    h.add_day(ObservedDay.from_events(0, [ev(480, 1, 10, 11), rev(490, 2, 20, 21), ev(500, 2, 21, 20),
                                          ev(510, 1, 11, 12)]))
    assert h.has(1, 10, 11) and h.has(1, 11, 12)
    assert not h.has(2, 21, 20)  # the robot had put the remote on the sofa


def _track(events, habits=None, window=10):
    tr = PlacementTracker(habits or Habits(), window)
    for e in events:
        (tr.robot_move if e.actor == "robot" else tr.user_move)(e)
    tr.end_day()
    return {(p.t, p.obj): p.fate for p in tr.settled}


def test_fates_as_the_robot_sees_them():
    habits = Habits()
    habits.add(1, 11, 12)  # the user takes the bowl from the table to the sink
    habits.add(2, 21, 20)  # and the remote from the sofa back to the TV stand
    fates = _track([
        rev(480, 1, 10, 11), ev(520, 1, 11, 12),       # built upon: table -> sink is a habit
        rev(600, 2, 20, 21), ev(600, 2, 21, 20),       # undone at once
        rev(700, 2, 20, 21), ev(760, 2, 21, 20),       # returned later along a habit: built upon
        rev(800, 1, 10, 12), ev(810, 1, 12, 11),       # moved on at once, not a habit: redirected
        rev(900, 1, 10, 12), ev(990, 1, 12, 11),       # the same later: corrected
        rev(1000, 1, 10, 11), rev(1010, 1, 11, 12),    # robot took the next step of a habit: continued
        rev(1020, 1, 12, 10), rev(1030, 1, 10, 11),    # robot changed its mind: superseded
    ], habits)
    assert fates == {(480, 1): O.BUILT_UPON, (600, 2): O.UNDONE, (700, 2): O.BUILT_UPON, (800, 1): O.REDIRECTED,
                     (900, 1): O.CORRECTED, (1000, 1): O.CONTINUED, (1010, 1): O.SUPERSEDED,
                     (1020, 1): O.SUPERSEDED, (1030, 1): O.LEFT}
    assert O.REJECTIONS == {O.UNDONE, O.REDIRECTED, O.CORRECTED} and O.SUCCESSES == {O.BUILT_UPON, O.LEFT}


def test_accepted_only_drops_rejected_robot_moves_and_keeps_chains():
    day = ObservedDay.from_events(0, [
        rev(480, 2, 20, 21), ev(480, 2, 21, 20),   # undone: both go
        rev(500, 1, 10, 12), ev(590, 1, 12, 11),   # corrected: the user's move now starts at the cupboard
        rev(700, 2, 20, 21), ev(760, 2, 21, 20),   # built upon (a habit): kept
    ])
    habits = Habits()
    habits.add(2, 21, 20)
    fates = placements(day, habits, 10)
    assert [p.fate for p in fates] == [O.UNDONE, O.CORRECTED, O.BUILT_UPON]
    kept = accepted_only(day, fates)
    assert [(m.t, m.obj, m.src, m.dst, m.actor) for m in kept.moves] == [
        (590, 1, 10, 11, "user"), (700, 2, 20, 21, "robot"), (760, 2, 21, 20, "user")]
