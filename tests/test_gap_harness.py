"""GAP's `harness` preset: the reference harness's knobs (back-off, build-upon credit, graph precedence, AB0)."""

from __future__ import annotations

import pytest
from gap_toys import LOCS, OBJS, ev, rev

from initiative.data.toy import node_id, toy_household
from initiative.robots.gap import observations as O
from initiative.robots.gap.anticipation import FutureGoal
from initiative.robots.gap.config import PRESETS, GapConfig
from initiative.robots.gap.curators import LabelCurator
from initiative.robots.gap.observations import Habits, ObservedDay, Placement, helpful_only, placements
from initiative.robots.gap.particle_filter import OpenGoal
from initiative.robots.gap.planner import (FUTURE, Acceptance, Candidate, LeadTimes, NextTickAcceptance, Planner,
                                           make_acceptance)
from initiative.robots.gap.taskgraph import TaskGraphs

HARNESS = GapConfig.from_options({"preset": "harness"})
HARNESS_PATH = GapConfig.from_options({"preset": "harness", "score": "path"})  # the precedence tests' scores by hand
PAIR = (1, 11)


def test_the_harness_preset_sets_the_reference_knobs_and_leaves_the_others():
    c = HARNESS
    assert (c.lead_gate, c.accept_rule, c.accept_credit, c.precedence, c.train_on) == (
        False, "next_tick", "build_upon", "graph", "helpful")
    assert (c.accept_prior_success, c.accept_prior_reject, c.accept_gamma) == (2.0, 0.0, 0.9)
    assert c.backoff_minutes == (20.0, 40.0, 60.0) and c.epsilon == 0.001 and c.warm_start
    assert (c.score, c.smoothing, c.one_per_object, c.rank_by, c.skip_done) == (
        "decayed_sum", "successors", False, "confidence", False)
    assert (c.upcoming, c.upcoming_open, c.history_prepared) == ("reference", True, False)
    # the new knobs default to the old behaviour: paper and shipped are what they were
    paper = GapConfig.from_options({"preset": "paper"})
    assert (paper.lead_gate, paper.accept_rule, paper.accept_credit, paper.precedence, paper.backoff_minutes) == (
        True, "fates", "kept", "soft", ())
    assert not set(PRESETS["shipped"]) & {"lead_gate", "accept_rule", "accept_credit", "precedence", "backoff_minutes",
                                          "score", "smoothing", "one_per_object", "rank_by", "skip_done",
                                          "upcoming", "upcoming_open", "history_prepared"}
    assert (paper.score, paper.smoothing, paper.one_per_object, paper.rank_by, paper.skip_done) == (
        "path", "goal", True, "utility", True)
    assert (paper.upcoming, paper.upcoming_open, paper.history_prepared) == ("chain", False, True)
    assert isinstance(make_acceptance(HARNESS), NextTickAcceptance)
    assert type(make_acceptance(GapConfig())) is Acceptance


@pytest.mark.parametrize("opts", [{"accept_rule": "sometimes"}, {"accept_credit": "all"}, {"precedence": "hard"},
                                  {"backoff_minutes": [20, -1]}, {"train_on": "skipped"},
                                  {"train_window": 0}])
def test_bad_harness_options_are_usage_errors(opts):
    from initiative.errors import UsageError

    with pytest.raises(UsageError, match=next(iter(opts))):
        GapConfig.from_options(opts)


def test_backoff_is_20_then_40_then_60_minutes_and_ends_with_the_day():
    acc = Acceptance(0.9, 2.0, 0.0, 0.0, backoff_minutes=(20, 40, 60))
    assert acc.factor(PAIR, 480) == 1.0
    acc.rejected_now(PAIR, 500)
    assert acc.factor(PAIR, 510) == 0.0 and acc.factor(PAIR, 519) == 0.0 and acc.factor(PAIR, 520) == 1.0
    acc.rejected_now(PAIR, 530)
    assert acc.factor(PAIR, 569) == 0.0 and acc.factor(PAIR, 570) == 1.0
    acc.rejected_now(PAIR, 600)
    assert acc.factor(PAIR, 659) == 0.0 and acc.factor(PAIR, 660) == 1.0
    acc.rejected_now(PAIR, 700)  # capped at 60
    assert acc.factor(PAIR, 759) == 0.0 and acc.factor(PAIR, 760) == 1.0
    assert acc.factor((1, 12), 710) == 1.0  # per (object, destination)
    acc.rejected_now(PAIR, 800)
    acc.end_day([])
    assert acc.factor(PAIR, 810) == 1.0  # within-day only


def test_next_tick_rule_a_placement_gone_one_tick_later_is_rejected_and_backs_off():
    acc = NextTickAcceptance(0.9, 2.0, 0.0, 0.0, backoff_minutes=(20, 40, 60), credit="build_upon")
    acc.robot_move(500, 1, 10, 11)
    acc.resolve(500, {1: 11})  # the same tick: not judged yet
    acc.user_move(1, 11, 10)  # the person takes it straight back at once: left for the next tick
    acc.resolve(510, {1: 10})
    assert acc.placed[1][0]["status"] == "rejected"
    assert acc.factor(PAIR, 520) == 0.0 and acc.factor(PAIR, 530) == 1.0  # 20 min from the tick that saw it
    acc.robot_move(530, 1, 10, 11)
    acc.resolve(540, {1: 12})  # moved elsewhere within the tick: rejected too, the 2nd time today
    assert acc.factor(PAIR, 579) == 0.0 and acc.factor(PAIR, 580) == 1.0
    acc.end_day()
    assert acc.p(PAIR) == pytest.approx(2 / 4)  # (a + 2) / (a + r + 2), a = 0, r = 2


def test_build_upon_credit_counts_only_placements_the_person_moved_on_from():
    def day(acc):
        acc.robot_move(480, 1, 10, 11)
        acc.resolve(490, {1: 11})  # survived its first tick
        acc.user_move(1, 11, 12)  # and the person moved it on: continued
        acc.robot_move(600, 2, 20, 21)
        acc.resolve(610, {2: 21})  # survived, never touched again: active
        acc.robot_move(700, 3, 30, 31)
        acc.resolve(710, {3: 31})
        acc.user_move(3, 31, 30)  # later moved straight back: reverted
        acc.robot_move(800, 4, 40, 41)
        acc.robot_move(810, 4, 41, 42)  # the robot moved it again: superseded (neutral)
        acc.end_day()

    buildon = NextTickAcceptance(0.9, 2.0, 0.0, 0.0, credit="build_upon")
    kept = NextTickAcceptance(0.9, 2.0, 0.0, 0.0, credit="kept")
    day(buildon)
    day(kept)
    assert dict(buildon.success) == {(1, 11): 1.0}
    assert buildon.p((2, 21)) == 1.0 and (2, 21) not in buildon.success  # left in place: neutral
    assert kept.success[(2, 21)] == 1.0  # ... but accepted without BUILDON
    assert buildon.p((3, 31)) == kept.p((3, 31)) == pytest.approx(2 / 3)
    assert buildon.p((4, 41)) == 1.0 and buildon.reject.get((4, 41), 0.0) == 0.0
    assert buildon.statuses == {"continued": 1, "active": 2, "reverted": 1, "superseded": 1}
    # the next day the counts decay by γ first
    buildon.end_day()
    assert buildon.p((3, 31)) == pytest.approx(2 / (0.9 + 2))
    # under our fates rule, build_upon credit leaves a placement that was left in place neutral too
    acc = Acceptance(0.9, 2.0, 0.0, 0.0, credit="build_upon")
    acc.end_day([Placement(480, 1, 10, 11, fate=O.LEFT), Placement(500, 2, 20, 21, fate=O.BUILT_UPON),
                 Placement(500, 3, 30, 31, fate=O.UNDONE)])
    assert dict(acc.success) == {(2, 21): 1.0} and dict(acc.reject) == {(3, 31): 1.0}


# -- graph precedence ---------------------------------------------------------------------
# On half the days the bowl goes to the table before the sink, on the other half straight to the sink.
WITH = [("08:00", "bowl", "table", "meal"), ("08:10", "milk", "table", "meal"), ("08:30", "milk", "fridge", "meal"),
        ("08:40", "bowl", "sink", "meal"), ("08:50", "bowl", "cupboard", "meal")]
WITHOUT = [("08:00", "bowl", "sink", "meal"), ("08:10", "milk", "table", "meal"), ("08:30", "milk", "fridge", "meal"),
           ("08:50", "bowl", "cupboard", "meal")]


@pytest.fixture(scope="module")
def env():
    h = toy_household(LOCS, OBJS, [WITH, WITHOUT] * 3)
    days = {d.index: ObservedDay.from_plan(d) for d in h.days}
    cur = LabelCurator(h.days, h.day_start, h.dt).update(list(days.values()))
    return h, TaskGraphs.fit(cur, days, gamma=1.0)


def test_graph_precedence_is_the_product_over_earlier_same_object_ancestors(env):
    h, tg = env
    bowl, milk, table, sink, cupboard, fridge = (node_id(h, n) for n in ("bowl", "milk", "table", "sink", "cupboard",
                                                                          "fridge"))
    pl = Planner(HARNESS, tg, h.info, 8)
    n_table, n_sink, n_cup = tg.node(bowl, table), tg.node(bowl, sink), tg.node(bowl, cupboard)
    # sink (mean offset 20 min) comes after table (0 min, on half the paths); cupboard (50) after both
    assert pl.graph_prereqs(0, n_sink) == [(n_table, pytest.approx(0.5))]
    assert sorted(pl.graph_prereqs(0, n_cup)) == sorted([(n_table, pytest.approx(0.5)), (n_sink, pytest.approx(1.0))])
    assert pl.graph_prereqs(0, n_table) == []  # nothing of the bowl comes earlier
    assert pl.graph_prereqs(0, tg.node(milk, fridge)) == [(tg.node(milk, table), pytest.approx(1.0))]
    assert pl.graph_precedence(0, n_sink) == pytest.approx(0.5)  # 1 - 0.5 (1 - 0)
    assert pl.graph_precedence(0, n_cup) == 0.0  # the sink step is on every path and not done
    done = {(bowl, table): 480, (bowl, sink): 520}
    assert pl.graph_precedence(0, n_sink, done, since=480) == 1.0
    assert pl.graph_precedence(0, n_cup, done, since=480) == 1.0
    assert pl.graph_precedence(0, n_cup, done, since=500) == pytest.approx(0.5)  # the table step was before


def test_graph_precedence_gates_the_candidates_not_the_selection(env):
    h, tg = env
    bowl, sink, cupboard = (node_id(h, n) for n in ("bowl", "sink", "cupboard"))
    soon = [FutureGoal(0, 0.8, 480.0, 0)]
    fut = {(c.obj, c.dst): c for c in Planner(HARNESS_PATH, tg, h.info, 8).future_candidates(soon)}
    soft = {(c.obj, c.dst): c for c in Planner(GapConfig(), tg, h.info, 8).future_candidates(soon)}
    assert fut[(bowl, sink)].conf == pytest.approx(0.8 * 1.0 * 0.5) and soft[(bowl, sink)].conf == pytest.approx(0.8)
    assert (bowl, cupboard) not in fut and (bowl, cupboard) in soft
    # in the current goal: the bowl went to the table at 08:00 in this episode, so the sink is not held back
    pl = Planner(HARNESS_PATH, tg, h.info, 8)
    marker = tg.node(node_id(h, "milk"), node_id(h, "fridge"))
    og = OpenGoal(0, marker, 1.0, last_t=510, open_t=480)
    on = {(c.obj, c.dst): c.conf for c in pl.current_candidates([og], {(bowl, node_id(h, "table")): 480})}
    off = {(c.obj, c.dst): c.conf for c in pl.current_candidates([og], {})}
    assert on[(bowl, sink)] == pytest.approx(2 * off[(bowl, sink)])
    # selection applies no second precedence factor, and without the lead gate acts hours ahead
    leads = LeadTimes(30, 1 / 3, 5, 0, 120)
    acc = make_acceptance(HARNESS)
    far = Candidate(bowl, sink, 900.0, 0.5, FUTURE, 0, prereqs=(node_id(h, "table"),), node=tg.node(bowl, sink))
    arr = dict(h.initial_arrangement)
    assert [c.dst for c in pl.select([far], 480, arr, leads, acc)] == [sink]
    assert Planner(GapConfig(), tg, h.info, 8).select([far], 480, arr, leads, acc) == []


# -- AB0: training on the robot's helpful moves only ----------------------------------------------
def test_helpful_only_keeps_the_robot_moves_that_ended_helpful_and_chains_the_rest():
    habits = Habits()
    habits.add(1, 11, 12)  # the person takes the bowl from the table to the sink
    habits.add(4, 40, 41)  # and puts the book back on the shelf themselves
    day = ObservedDay.from_events(0, [
        rev(480, 1, 10, 11), ev(520, 1, 11, 12),   # built upon: kept
        rev(480, 2, 20, 21), ev(480, 2, 21, 20),   # undone at once: both go
        rev(600, 3, 30, 31), ev(700, 3, 31, 32),   # corrected: the person's move now starts where it was
        rev(900, 4, 40, 41),                       # left, one of the person's own moves: kept (a put-back)
        rev(900, 5, 50, 51),                       # left, a move the person never makes: dropped
        rev(1000, 6, 60, 61), rev(1010, 6, 61, 62), ev(1100, 6, 62, 60),  # superseded, then corrected
    ])
    fates = placements(day, habits, 10)
    assert [p.fate for p in fates] == [O.BUILT_UPON, O.UNDONE, O.CORRECTED, O.LEFT, O.LEFT, O.SUPERSEDED,
                                       O.CORRECTED]
    kept = helpful_only(day, fates, habits)
    assert [(m.t, m.obj, m.src, m.dst, m.actor) for m in kept.moves] == [
        (480, 1, 10, 11, "robot"), (520, 1, 11, 12, "user"), (700, 3, 30, 32, "user"), (900, 4, 40, 41, "robot")]
    # the person's last move of object 6 now starts where it ends (60): no move at all


def test_a_gap_run_with_the_harness_preset_on_a_toy_household():
    from gap_toys import routine_household
    from test_gap_robot import run

    robot, ledgers, res = run(routine_household(12), preset="harness")
    rep = robot.report()
    assert rep["train_on"] == "helpful" and rep["acceptance"]["rule"] == "next_tick"
    assert rep["options_changed"]["lead_gate"] is False and rep["options_changed"]["precedence"] == "graph"
    assert res["net_saved_pct"] > 20 and sum(rep["acceptance"]["placements"].values()) == res["counts"]["robot_moves"]

