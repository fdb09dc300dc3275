"""GAP's ``score=decayed_sum`` and the other scoring options of the reference harness, on a hand-made case.

On half the days the bowl goes cupboard -> table -> ... -> sink -> cupboard, on the other half straight to the sink;
with ``smoothing=successors`` every transition is 1 or 1/2, so each score below is worked out by hand.
"""

from __future__ import annotations

import pytest
from gap_toys import LOCS, OBJS

from initiative.data.toy import node_id, toy_household
from initiative.robots.gap.anticipation import FutureGoal
from initiative.robots.gap.config import GapConfig
from initiative.robots.gap.curators import LabelCurator
from initiative.robots.gap.observations import ObservedDay
from initiative.robots.gap.particle_filter import OpenGoal
from initiative.robots.gap.planner import Acceptance, Candidate, CURRENT, LeadTimes, Planner
from initiative.robots.gap.taskgraph import TaskGraphs

WITH = [("08:00", "bowl", "table", "meal"), ("08:10", "milk", "table", "meal"), ("08:30", "milk", "fridge", "meal"),
        ("08:40", "bowl", "sink", "meal"), ("08:50", "bowl", "cupboard", "meal")]
WITHOUT = [("08:00", "bowl", "sink", "meal"), ("08:10", "milk", "table", "meal"), ("08:30", "milk", "fridge", "meal"),
           ("08:50", "bowl", "cupboard", "meal")]
REF = GapConfig(score="decayed_sum", smoothing="successors")


@pytest.fixture(scope="module")
def env():
    h = toy_household(LOCS, OBJS, [WITH, WITHOUT] * 3)
    days = {d.index: ObservedDay.from_plan(d) for d in h.days}
    cur = LabelCurator(h.days, h.day_start, h.dt).update(list(days.values()))
    return h, cur, days


def nodes(h, tg):
    bowl, milk, table, sink, cup, fridge = (node_id(h, n) for n in ("bowl", "milk", "table", "sink", "cupboard",
                                                                      "fridge"))
    return {"bt": tg.node(bowl, table), "bs": tg.node(bowl, sink), "bc": tg.node(bowl, cup),
            "mt": tg.node(milk, table), "mf": tg.node(milk, fridge)}


def test_successor_smoothing_spreads_alpha_over_what_followed_only(env):
    h, cur, days = env
    tg = TaskGraphs.fit(cur, days, gamma=1.0, smoothing="successors")
    n = nodes(h, tg)
    P = tg.P[0]
    assert P[tg.START, n["bt"]] == pytest.approx(0.5) and P[tg.START, n["bs"]] == pytest.approx(0.5)
    assert P[n["bt"], n["mt"]] == pytest.approx(1.0)  # (3 + 0.5) / (3 + 0.5): the only successor
    assert P[n["bs"], n["bc"]] == pytest.approx(0.5) and P[n["bs"], n["mt"]] == pytest.approx(0.5)
    assert P[n["bc"], tg.END] == pytest.approx(1.0)
    assert P[n["bt"], n["bs"]] == 0.0  # never seen to follow: no mass
    # the default spreads α over every node of the goal (and END): the same row is diluted
    dflt = TaskGraphs.fit(cur, days, gamma=1.0)
    assert dflt.P[0, n["bt"], n["mt"]] == pytest.approx(3.5 / (3 + 0.5 * 5))  # 5 targets: 4 other nodes and END


def test_decayed_sum_scores_the_open_goal_from_its_marker_distribution(env):
    h, cur, days = env
    tg = TaskGraphs.fit(cur, days, gamma=1.0, smoothing="successors")
    n = nodes(h, tg)
    pl = Planner(REF, tg, h.info, 8)
    hyps = [OpenGoal(0, n["mt"], 0.6, last_t=490, open_t=480), OpenGoal(0, n["bs"], 0.2, last_t=480, open_t=480)]
    by = {c.node: c for c in pl.current_candidates(hyps, done={})}
    # P(open) 0.8, markers milk@table 3/4 and bowl@sink 1/4; three steps decayed by 1, 0.9, 0.81 (by hand):
    # milk@fridge 0.75 + 0.9 * 0.125 = 0.8625; bowl@cupboard 0.125 + 0.9 * 0.375 + 0.81 * (0.1875 + 0.0625) = 0.665;
    # bowl@sink 0.9 * 0.375 + 0.81 * 0.0625 = 0.388125; milk@table 0.125 + 0.81 * 0.1875 = 0.276875
    assert by[n["mf"]].conf == pytest.approx(0.8625 * 0.8)
    assert by[n["bc"]].conf == pytest.approx(0.665 * 0.8)
    assert by[n["bs"]].conf == pytest.approx(0.388125 * 0.8)
    assert by[n["mt"]].conf == pytest.approx(0.276875 * 0.8)
    assert n["bt"] not in by  # only START leads there
    # clipped at 1 after P(open): the same goal fully open from milk@table alone
    one = {c.node: c.conf for c in pl.current_candidates([OpenGoal(0, n["mt"], 1.0, 490, 480)], done={})}
    assert one[n["mf"]] == pytest.approx(1.0)  # 1 + 0.9 * 0 + 0.81 * 0 (milk@fridge is reached once)
    # the path score (the default) is the likeliest path's probability times the weight, summed over hypotheses
    path = Planner(GapConfig(smoothing="successors"), tg, h.info, 8)
    assert {c.node: c.conf for c in path.current_candidates(hyps, done={})}[n["mf"]] == pytest.approx(0.6 + 0.2 * 0.5)


def test_decayed_sum_takes_the_largest_goal_and_graph_precedence_uses_the_done_share(env):
    h, cur, days = env
    tg = TaskGraphs.fit(cur, days, gamma=1.0, smoothing="successors")
    n = nodes(h, tg)
    table, sink = node_id(h, "table"), node_id(h, "sink")
    bowl = node_id(h, "bowl")
    pl = Planner(GapConfig(score="decayed_sum", smoothing="successors", precedence="graph"), tg, h.info, 8)
    # bowl@sink's prerequisite bowl@table (on half the paths) was done after one hypothesis opened, not the other
    hyps = [OpenGoal(0, n["mf"], 0.5, last_t=510, open_t=480), OpenGoal(0, n["mt"], 0.5, last_t=490, open_t=500)]
    by = {c.node: c for c in pl.current_candidates(hyps, done={(bowl, table): 490})}
    # from milk@fridge (1/2): bowl@sink 0.5; from milk@table (1/2): 0.9 * 0.5 * 0.5; + 0.81 * 0.25 * 0.5 * 0.5 ... by hand:
    # step 0: sink 0.25, cupboard 0.25, fridge 0.5; step 1: from fridge 0.5 -> sink, cupboard 0.25 each (x 0.9);
    # step 2: from sink 0.25 -> cupboard, milk@table 0.125 each (x 0.81) ...
    s_sink = 0.25 + 0.9 * 0.25
    factor = 1.0 - 0.5 * (1.0 - 0.5)  # P(on path) 0.5, done in half the weight
    assert by[n["bs"]].conf == pytest.approx(s_sink * factor * 1.0)
    assert by[n["bs"]].node == n["bs"] and by[n["bs"]].dst == sink


def test_upcoming_goals_score_two_steps_from_start_times_their_probability(env):
    h, cur, days = env
    tg = TaskGraphs.fit(cur, days, gamma=1.0, smoothing="successors")
    n = nodes(h, tg)
    pl = Planner(REF, tg, h.info, 8)
    by = {c.node: c.conf for c in pl.future_candidates([FutureGoal(0, 0.8, 600.0, 0)])}
    # step 0: bowl@table 0.5, bowl@sink 0.5; step 1 (x 0.9): milk@table 0.5 + 0.25, bowl@cupboard 0.25
    assert by == pytest.approx({n["bt"]: 0.4, n["bs"]: 0.4, n["mt"]: 0.9 * 0.75 * 0.8, n["bc"]: 0.9 * 0.25 * 0.8})
    # with the graph precedence and nothing done, bowl@sink is halved and bowl@cupboard (after the sink) dropped
    gp = Planner(GapConfig(score="decayed_sum", smoothing="successors", precedence="graph"), tg, h.info, 8)
    by = {c.node: c.conf for c in gp.future_candidates([FutureGoal(0, 0.8, 600.0, 0)])}
    assert by == pytest.approx({n["bt"]: 0.4, n["bs"]: 0.2, n["mt"]: 0.54})


def test_several_destinations_per_object_ranked_by_confidence(env):
    h, cur, days = env
    tg = TaskGraphs.fit(cur, days, gamma=1.0)
    bowl, table, sink = (node_id(h, n) for n in ("bowl", "table", "sink"))
    cfg = GapConfig(one_per_object=False, rank_by="confidence", lead_gate=False, precedence="graph")
    pl = Planner(cfg, tg, h.info, 8)
    leads = LeadTimes(30, 1 / 3, 5, 0, 120)
    acc = Acceptance(0.9, 1.0, 0.0, 0.0)
    acc.reject[(bowl, table)] = 1.0  # P_accept 1/2: utility 0.45 under the other's 0.5, confidence above it
    cs = [Candidate(bowl, sink, 500.0, 0.5, CURRENT, 0), Candidate(bowl, table, 490.0, 0.9, CURRENT, 0),
          Candidate(bowl, table, 490.0, 0.3, CURRENT, 0)]
    arr = dict(h.initial_arrangement)
    chosen = pl.select(cs, 480, arr, leads, acc)
    assert [(c.dst, c.conf) for c in chosen] == [(table, 0.9), (sink, 0.5)]  # one per pair, by confidence
    one = Planner(GapConfig(lead_gate=False, precedence="graph"), tg, h.info, 8).select(cs, 480, arr, leads, acc)
    assert [c.dst for c in one] == [sink]  # the default: one per object, the best utility
