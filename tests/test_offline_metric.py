"""The offline metrics on hand-made predictions with known TP/FP/FN, and the replay protocol end to end."""

from __future__ import annotations

import numpy as np
import pytest

from initiative.data.model import Move
from initiative.data.toy import node_id, periodic_household
from initiative.experiments.offline import (OfflineSpec, evaluate_household, event_counts, prf, window_counts,
                                            window_scores)
from initiative.robots.base import BaseRobot
from initiative.robots.predict import Rollout, TraceBuilder
from initiative.sim.events import Event

C = 10  # every object's current parent in the hand-made case


def hand_made():
    """One anchor, six objects, a 3-tick window. Rows: (predicted parents, real parents) per step."""
    rows = [
        ([20, 20, 20], [C, 20, 20]),  # 0: predicted one tick early, right place
        ([C, 30, 30], [C, 40, 40]),  # 1: right time, wrong place -> FP and FN
        ([C, C, C], [C, C, 50]),  # 2: missed
        ([60, 70, 70], [70, 70, 70]),  # 3: destination frozen at the first change (60) -> wrong
        ([C, 80, C], [C, C, C]),  # 4: false alarm (and back)
        ([90, 90, 90], [90, C, C]),  # 5: moved and back: the first real move counts -> right
    ]
    pred = np.array([[r[0][s] for r in rows] for s in range(3)])[None]  # [1, H, O]
    real = np.array([[r[1][s] for r in rows] for s in range(3)])[None]
    cur = np.full((1, len(rows)), C)
    return cur, pred, real


def test_window_counts_by_hand():
    cur, pred, real = hand_made()
    c = window_counts(cur, pred, real)
    assert c["tp"].tolist() == [1, 2, 2]  # w=1: obj5; w>=2: obj0, obj5
    assert c["fp"].tolist() == [2, 3, 3]  # w=1: obj0 (early), obj3; w>=2: obj1, obj3, obj4
    assert c["fn"].tolist() == [1, 2, 3]  # w=1: obj3; w=2: obj1, obj3; w=3: + obj2


def test_wrong_destination_is_both_fp_and_fn():
    cur = np.array([[C]])
    pred = np.array([[[30]]])
    real = np.array([[[40]]])
    c = window_counts(cur, pred, real)
    assert (c["tp"][0], c["fp"][0], c["fn"][0]) == (0, 1, 1)
    p, r, f = prf(0, 1, 1)
    assert (p, r, f) == (0.0, 0.0, 0.0)


def test_window_counts_pool_over_anchors_and_mask():
    cur, pred, real = hand_made()
    two = window_counts(np.concatenate([cur, cur]), np.concatenate([pred, pred]), np.concatenate([real, real]))
    one = window_counts(cur, pred, real)
    for k in ("tp", "fp", "fn"):
        assert two[k].tolist() == (2 * one[k]).tolist()
    only5 = window_counts(cur, pred, real, mask=np.array([0, 0, 0, 0, 0, 1], bool))
    assert only5["tp"].tolist() == [1, 1, 1] and only5["fp"].sum() == 0 and only5["fn"].sum() == 0
    s = window_scores(one)
    assert s["window_precision"][1] == pytest.approx(2 / 5)
    assert s["window_recall"][2] == pytest.approx(2 / 5)
    assert s["window_f1"][0] == pytest.approx(2 * (1 / 3) * (1 / 2) / (1 / 3 + 1 / 2))


def test_window_counts_rejects_bad_shapes():
    with pytest.raises(ValueError):
        window_counts(np.zeros((2, 3)), np.zeros((2, 4, 3)), np.zeros((2, 5, 3)))


def test_event_counts_by_hand():
    user = [Move(480, 1, 100, 200), Move(510, 1, 200, 300), Move(600, 2, 100, 200)]
    proposals = [
        (470, 1, 200),  # targets the 480 move: TP
        (480, 1, 200),  # same move again (robot acts before the person at 480): counted once
        (490, 1, 400),  # targets the 510 move (to 300): FP
        (500, 1, 300),  # targets the 510 move: TP
        (700, 2, 500),  # nothing left for object 2 today: FP
    ]
    c = event_counts(user, proposals)
    assert (c["tp"], c["fp"], c["fn"]) == (2, 2, 1)
    assert c["proposals"] == 4 and c["user_moves"] == 3


def test_rollout_relocation_rule():
    roll = Rollout(t=480, dt=10, objects=(1, 2, 3), current=np.array([10, 10, 10]),
                   parent=np.array([[10, 20, 20], [30, 20, 10], [30, 20, 20]]),
                   confidence=np.array([[0.9, 0.4, 0.6], [0.6, 0.7, 0.9], [0.8, 0.3, 0.95]]))
    got = {p.obj: p for p in roll.relocations()}
    assert (got[1].dst, got[1].step, got[1].confidence, got[1].best_step) == (30, 1, 0.8, 2)
    assert (got[2].dst, got[2].step, got[2].confidence, got[2].best_step) == (20, 0, 0.7, 1)
    # the run of the destination ends when another parent becomes most likely: later steps do not count
    assert (got[3].dst, got[3].confidence) == (20, 0.6)
    assert {p.obj for p in roll.relocations(horizon=1)} == {2, 3}


class PerfectForecaster(BaseRobot):
    """Knows the record: predicts the true future and proposes each move at its own tick."""

    name = "perfect"

    def __init__(self, ctx, household):
        super().__init__(ctx)
        self.days = {d.index: d for d in household.days}
        self.builder = TraceBuilder(ctx.household)

    def _truth(self, day):
        d = self.days[day]
        return self.builder.from_events(day, [Event(m.t, m.obj, m.src, m.dst, "user") for m in d.moves]).parents

    def predict(self, t, view, horizon):
        truth = self._truth(view.day)
        k = self.builder.tick_index(t)
        cur = self.builder.state_of(view.arrangement)
        steps = [truth[min(k + s, len(truth) - 1)] for s in range(horizon)]
        return Rollout(t, 10, self.builder.objects, cur, np.stack(steps), np.ones((horizon, len(cur))))

    def act(self, t, view):
        return [view.move(m.obj, m.dst) for m in self.days[view.day].moves if m.t == t]


def test_perfect_forecaster_scores_one():
    """Catches off-by-one errors between the anchors, the roll-out steps and the record."""
    h = periodic_household(6, test_days=2)
    res = evaluate_household(OfflineSpec(robot="perfect"), h, factory=lambda ctx: PerfectForecaster(ctx, h))
    o = res["offline"]
    assert o["window_f1"] == [1.0] * 6
    assert o["event_f1"] == 1.0
    assert o["window_counts"]["fp"] == [0] * 6
    assert o["anchors"] == 2 * (len(h.ticks) - 1 - 6)


class LateForecaster(PerfectForecaster):
    """Predicts every move one tick late: nothing is right at a 1-tick window, all is right at 2+ ticks
    except moves that the next move of the same object overtakes."""

    def predict(self, t, view, horizon):
        r = super().predict(t, view, horizon + 1)
        late = np.concatenate([r.current[None], r.parent[:horizon - 1]])
        return Rollout(t, 10, r.objects, r.current, late, r.confidence[:horizon])


def test_late_forecaster_misses_the_one_tick_window():
    h = periodic_household(6, test_days=2)
    res = evaluate_household(OfflineSpec(robot="late"), h, factory=lambda ctx: LateForecaster(ctx, h))
    o = res["offline"]
    assert o["window_f1"][0] == 0.0 and o["window_recall"][0] == 0.0
    assert o["window_precision"][1:] == [1.0] * 5  # every move it names is right...
    assert 0.8 < o["window_recall"][5] < 1.0  # ...but a move at the window's last tick comes too late


def test_no_robot_move_is_applied_offline():
    """The replay keeps the recorded arrangement: a robot that moves everything changes nothing."""
    h = periodic_household(4, test_days=1)
    bowl, sink = node_id(h, "bowl"), node_id(h, "sink")
    seen = []

    class Mover(BaseRobot):
        def act(self, t, view):
            seen.append(view.arrangement[bowl])
            return [view.move(bowl, sink)] if view.arrangement[bowl] != sink else []

    evaluate_household(OfflineSpec(robot="mover"), h, factory=lambda ctx: Mover(ctx))
    day = h.days[-1]
    truth = TraceBuilder(h.info).from_events(day.index, [Event(m.t, m.obj, m.src, m.dst, "user") for m in day.moves])
    col = TraceBuilder(h.info).index[bowl]
    recorded = [h.initial_arrangement[bowl]] + truth.parents[:-1, col].tolist()  # where it is before each tick
    assert seen == recorded


def test_a_malformed_rollout_is_a_clear_error():
    from initiative.errors import InitiativeError

    h = periodic_household(4, test_days=1)

    class Short(PerfectForecaster):
        def predict(self, t, view, horizon):
            r = super().predict(t, view, horizon)
            return Rollout(t, 10, r.objects, r.current, r.parent[:1], r.confidence[:1])

    with pytest.raises(InitiativeError, match="1 steps"):
        evaluate_household(OfflineSpec(robot="short"), h, factory=lambda ctx: Short(ctx, h))

    class Shuffled(PerfectForecaster):
        def predict(self, t, view, horizon):
            r = super().predict(t, view, horizon)
            rev = slice(None, None, -1)
            return Rollout(t, 10, r.objects[rev], r.current[rev], r.parent[:, rev], r.confidence[:, rev])

    res = evaluate_household(OfflineSpec(robot="shuffled"), h, factory=lambda ctx: Shuffled(ctx, h))
    assert res["offline"]["window_f1"] == [1.0] * 6  # reordered to the household's object order
