"""A1 task graphs: counts, offsets, Laplace-smoothed transitions, recency weights, best paths, γ search."""

from __future__ import annotations

import numpy as np
import pytest
from gap_toys import ev, rev

from initiative.robots.gap.curators import Curation, segment_of
from initiative.robots.gap.observations import ObservedDay
from initiative.robots.gap.taskgraph import TaskGraphs, max_product_closure, select_gamma

BOWL, MILK, CUP = 1, 2, 3
CUPBOARD, TABLE, SINK, FRIDGE = 10, 11, 12, 13


def curated(days_moves, goal="breakfast"):
    """Curation with one segment per day over all its moves."""
    cur = Curation()
    cur.add_goal(goal, "", 0)
    days = {}
    for i, moves in enumerate(days_moves):
        d = ObservedDay.from_events(i, moves)
        days[i] = d
        cur.set_day(d, [segment_of(goal, d, range(len(d)))])
    return cur, days


def two_days():
    return curated([
        [ev(480, BOWL, CUPBOARD, TABLE), ev(490, MILK, FRIDGE, TABLE), ev(520, BOWL, TABLE, SINK)],
        [rev(480, BOWL, CUPBOARD, TABLE), ev(500, BOWL, TABLE, SINK)],
    ])


def test_counts_offsets_and_laplace_smoothed_transitions():
    cur, days = two_days()
    tg = TaskGraphs.fit(cur, days, gamma=1.0, alpha=0.5, hops=4)
    n1, n2, n3 = tg.node(BOWL, TABLE), tg.node(MILK, TABLE), tg.node(BOWL, SINK)
    assert tg.count[0, [n1, n2, n3]].tolist() == [2, 1, 2]
    assert tg.robot[0, [n1, n2, n3]].tolist() == [1, 0, 0]
    assert tg.offset[0, n3] == pytest.approx(30.0) and tg.offset[0, n1] == 0.0
    P, S, E = tg.P[0], tg.START, tg.END
    # START: targets n1, n2, n3, END; counts 2, 0, 0, 0
    assert P[S, n1] == pytest.approx(2.5 / 4) and P[S, n2] == pytest.approx(0.5 / 4) and P[S, E] == pytest.approx(0.125)
    # n1: targets n2, n3, END (not itself); counts 1, 1, 0
    assert P[n1, n2] == pytest.approx(1.5 / 3.5) and P[n1, n3] == pytest.approx(1.5 / 3.5)
    assert P[n1, n1] == 0.0 and P[n1, E] == pytest.approx(0.5 / 3.5)
    assert np.allclose(P[[S, n1, n2, n3]].sum(axis=1), 1.0)
    assert tg.p_node[0, n2] == pytest.approx(0.5) and tg.rate()[0] == pytest.approx(1.0)
    # best paths of at most 4 hops
    assert tg.best[0, S, n3] == pytest.approx(max(P[S, n3], P[S, n1] * P[n1, n3], P[S, n1] * P[n1, n2] * P[n2, n3]))


def test_recency_weight_gamma():
    cur, days = two_days()
    tg = TaskGraphs.fit(cur, days, gamma=0.5, alpha=0.5, hops=4)
    n1, n2 = tg.node(BOWL, TABLE), tg.node(MILK, TABLE)
    assert tg.count[0, n1] == pytest.approx(1.5) and tg.count[0, n2] == pytest.approx(0.5)
    assert tg.robot[0, n1] == pytest.approx(1.0)


def test_max_product_closure_matches_enumeration():
    P = np.array([[0, .5, .5, 0], [0, 0, .9, .1], [0, 0, 0, 1.0], [0, 0, 0, 0]])
    B = max_product_closure(P, 2)
    assert B[0, 2] == pytest.approx(0.5) and B[0, 3] == pytest.approx(0.5) and B[1, 3] == pytest.approx(0.9)
    assert max_product_closure(P, 1)[0, 3] == 0.0


def test_time_prior_peaks_at_the_usual_start():
    cur, days = curated([[ev(480, BOWL, CUPBOARD, TABLE)]] * 6)
    tg = TaskGraphs.fit(cur, days, gamma=1.0)
    ticks = range(360, 1441, 10)
    prior = tg.time_prior(ticks, std_floor=20.0, dt=10)
    assert prior.shape == (1, 109) and int(np.argmax(prior[0])) == (480 - 360) // 10
    assert prior[0].sum() == pytest.approx(1.0, abs=0.01)  # one occurrence a day


def test_gamma_search_prefers_recent_days_after_a_change_and_all_days_otherwise():
    old = [ev(480, BOWL, CUPBOARD, TABLE), ev(490, MILK, FRIDGE, TABLE)]
    new = [ev(480, BOWL, CUPBOARD, TABLE), ev(490, CUP, CUPBOARD, TABLE)]
    cur, days = curated([old] * 8 + [new] * 4)
    g, scores = select_gamma(cur, days, (0.85, 0.9, 0.95, 0.98, 1.0), eval_days=[9, 10, 11], alpha=0.5)
    assert g < 1.0 and scores[g] == max(scores.values())
    cur, days = curated([old] * 12)
    g, _ = select_gamma(cur, days, (0.85, 0.9, 0.95, 0.98, 1.0), eval_days=[9, 10, 11], alpha=0.5)
    assert g == 1.0
