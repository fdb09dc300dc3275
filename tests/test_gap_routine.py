"""GAP's routine prior: where an object standing here at this time of day went next on past days."""

from __future__ import annotations

import pytest

from initiative.robots.gap.observations import ObservedDay
from initiative.robots.gap.routine import RoutinePrior
from initiative.sim.events import USER, Event

TICKS = range(360, 1441, 10)
MUG, CUPBOARD, TABLE, SINK = 1, 10, 11, 12


def day(i, moves):
    return ObservedDay(i, tuple(Event(t, MUG, s, d, USER) for t, s, d in moves))


def test_routine_share_time_and_location_conditioning():
    days = [day(i, [(480 + (i % 2) * 10, CUPBOARD, TABLE), (600, TABLE, SINK)]) for i in range(4)]
    days.append(day(4, [(490, CUPBOARD, SINK)]))  # one day the mug went straight to the sink
    prior = RoutinePrior(days, [1.0] * 5, [MUG], {MUG: CUPBOARD}, TICKS)
    (obj, dst, share, t_exp), = prior.candidates(450, {MUG: CUPBOARD}, horizon=60, min_days=3)
    assert (obj, dst) == (MUG, TABLE) and share == pytest.approx(4 / 5)
    assert t_exp == pytest.approx(485.0)  # mean of 480, 490, 480, 490
    # on the table at 09:30 it went to the sink on the four days it stood there
    (_, dst, share, _), = prior.candidates(570, {MUG: TABLE}, horizon=60, min_days=3)
    assert dst == SINK and share == pytest.approx(1.0)
    # nothing within the horizon, or not enough days with the mug where it is now
    assert prior.candidates(450, {MUG: CUPBOARD}, horizon=20, min_days=3) == []
    assert prior.candidates(570, {MUG: CUPBOARD}, horizon=60, min_days=3) == []  # by 09:30 it had always left the cupboard


def test_routine_weights_and_no_days():
    days = [day(0, [(480, CUPBOARD, TABLE)]), day(1, [(480, CUPBOARD, SINK)])]
    prior = RoutinePrior(days, [0.1, 1.0], [MUG], {MUG: CUPBOARD}, TICKS)
    (_, dst, share, _), = prior.candidates(470, {MUG: CUPBOARD}, horizon=30, min_days=1)
    assert dst == SINK and share == pytest.approx(1.0 / 1.1)
    assert RoutinePrior([], [], [MUG], {MUG: CUPBOARD}, TICKS).candidates(470, {MUG: CUPBOARD}, 30, 1) == []
