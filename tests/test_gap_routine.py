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


def test_chain_prior_predicts_the_usual_next_move_within_the_horizon():
    from types import SimpleNamespace

    from initiative.robots.gap.routine import ChainPrior

    info = SimpleNamespace(objects=(MUG,), initial_arrangement={MUG: CUPBOARD}, ticks=TICKS, day_start=360, dt=10)
    days = [day(i, [(480, CUPBOARD, TABLE), (600, TABLE, SINK)]) for i in range(5)]
    prior = ChainPrior(days, info, bandwidth=1.0, prior_weight=1.0)
    (obj, dst, conf, t_exp), = prior.candidates(450, {MUG: CUPBOARD}, 60, 0)
    assert (obj, dst) == (MUG, TABLE) and conf > 0.75 and 450 <= t_exp <= 490
    (_, dst, _, _), = prior.candidates(570, {MUG: TABLE}, 60, 0)
    assert dst == SINK  # conditioned on where the mug is now
    (_, _, soon, _), = prior.candidates(450, {MUG: CUPBOARD}, 20, 0)
    assert soon < 0.2  # rarely within 20 minutes (only through the smoothing over neighbouring ticks)
    # the next move, not the most likely place: from the table it goes to the sink, not on to the cupboard
    days = [day(i, [(480 + 10 * (i % 3), TABLE, SINK), (490 + 10 * (i % 3), SINK, CUPBOARD)]) for i in range(6)]
    prior = ChainPrior(days, SimpleNamespace(**{**info.__dict__, "initial_arrangement": {MUG: TABLE}}), 1.0, 1.0)
    (_, dst, conf, _), = prior.candidates(450, {MUG: TABLE}, 60, 0)
    assert dst == SINK and conf > 0.75


def test_chain_prior_next_elsewhere_vetoes_a_destination_the_object_rarely_takes_next():
    from types import SimpleNamespace

    from initiative.robots.gap.routine import ChainPrior

    info = SimpleNamespace(objects=(MUG,), initial_arrangement={MUG: CUPBOARD}, ticks=TICKS, day_start=360, dt=10)
    # from the cupboard the mug goes to the table (4 days of 5), once to the sink; later in the day it
    # goes from the table to the sink
    days = [day(i, [(480, CUPBOARD, TABLE), (600, TABLE, SINK)]) for i in range(4)] + [day(4, [(480, CUPBOARD, SINK)])]
    prior = ChainPrior(days, info, bandwidth=1.0, prior_weight=1.0)
    assert not prior.next_elsewhere(MUG, CUPBOARD, TABLE, 450)  # the usual next move
    assert prior.next_elsewhere(MUG, CUPBOARD, SINK, 450)  # possible, but it goes to the table far more often
    assert prior.next_elsewhere(MUG, TABLE, CUPBOARD, 500)  # never: from the table it goes to the sink
    assert not prior.next_elsewhere(MUG, CUPBOARD, SINK, 450, ratio=10.0)  # 4:1 against, not 10:1
    assert prior.next_elsewhere(MUG, CUPBOARD, TABLE, 450, ratio=0.1)  # a strict ratio vetoes even the usual one
    assert not prior.next_elsewhere(MUG, 99, TABLE, 450)  # never seen there: no opinion, no veto
    assert not prior.next_elsewhere(7, CUPBOARD, TABLE, 450)  # an object it does not know
    assert not prior.next_elsewhere(MUG, CUPBOARD, TABLE, 2000)  # after the day's last tick


def test_routine_model_option_is_checked():
    from initiative.errors import UsageError
    from initiative.robots.gap.config import GapConfig

    assert GapConfig(routine_model="chain").routine_model == "chain"
    with pytest.raises(UsageError, match="routine_model"):
        GapConfig(routine_model="lstm")
