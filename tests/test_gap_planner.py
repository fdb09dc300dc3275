"""P1/P2 planner: preconditions, lead times, acceptance and the within-day backoff, caps and tags."""

from __future__ import annotations

import pytest
from gap_toys import LOCS, OBJS

from initiative.data.toy import node_id, toy_household
from initiative.robots.gap.anticipation import FutureGoal
from initiative.robots.gap.config import GapConfig
from initiative.robots.gap.curators import LabelCurator
from initiative.robots.gap.observations import CORRECTED, LEFT, SUPERSEDED, UNDONE, BUILT_UPON, ObservedDay, Placement
from initiative.robots.gap.particle_filter import OpenGoal
from initiative.robots.gap.planner import CURRENT, FUTURE, Acceptance, Candidate, LeadTimes, Planner
from initiative.robots.gap.taskgraph import TaskGraphs

DAY = [("08:00", "bowl", "table", "meal"), ("08:10", "milk", "table", "meal"), ("08:30", "milk", "fridge", "meal"),
       ("08:40", "bowl", "sink", "meal"), ("08:50", "bowl", "cupboard", "meal")]


@pytest.fixture(scope="module")
def env():
    h = toy_household(LOCS, OBJS, [DAY] * 6)
    days = {d.index: ObservedDay.from_plan(d) for d in h.days}
    cur = LabelCurator(h.days, h.day_start, h.dt).update(list(days.values()))
    tg = TaskGraphs.fit(cur, days, gamma=1.0)
    return h, tg


def ids(h, *names):
    return [node_id(h, n) for n in names]


def fresh(cfg=None):
    cfg = cfg or GapConfig()
    return (LeadTimes(cfg.lead_init, cfg.lead_alpha, cfg.lead_step, cfg.lead_min, cfg.lead_max),
            Acceptance(cfg.accept_gamma, cfg.accept_prior_success, cfg.accept_prior_reject, cfg.reject_backoff))


def arrangement(h, **where):
    a = dict(h.initial_arrangement)
    a.update({node_id(h, o): node_id(h, d) for o, d in where.items()})
    return a


def test_current_goal_candidates_follow_the_graph_from_the_marker(env):
    h, tg = env
    bowl, milk, table = ids(h, "bowl", "milk", "table")
    marker = tg.node(bowl, table)
    planner = Planner(GapConfig(), tg, h.info, 8)
    cands = planner.current_candidates([OpenGoal(0, marker, 1.0, last_t=480, open_t=480)], done={(bowl, table): 480})
    by = {(c.obj, c.dst): c for c in cands}
    nxt = by[(milk, table)]
    assert nxt.source == CURRENT and nxt.conf > 0.5 and nxt.time == pytest.approx(490.0)  # anchored at 08:00 + 10 min
    assert (bowl, table) not in by  # done already in this episode
    sink = by[(bowl, node_id(h, "sink"))]
    assert sink.prereqs == (table,)  # the bowl must be on the table first


def test_a_move_whose_precondition_is_unmet_is_not_proposed(env):
    h, tg = env
    bowl, table, sink = ids(h, "bowl", "table", "sink")
    planner = Planner(GapConfig(), tg, h.info, 8)
    leads, acc = fresh()
    c = Candidate(bowl, sink, 520.0, 0.9, CURRENT, 0, prereqs=(table,), node=tg.node(bowl, sink))
    # the bowl is still in the cupboard: moving it to the sink now would only be corrected
    assert planner.select([c], 500, arrangement(h), leads, acc) == []
    assert planner.precedence(c, node_id(h, "cupboard")) == pytest.approx(0.05)
    # once it is on the table the prerequisite is satisfied
    assert [x.dst for x in planner.select([c], 500, arrangement(h, bowl="table"), leads, acc)] == [sink]


def test_a_move_never_made_from_where_the_object_is_counts_as_unsatisfied(env):
    h, tg = env
    bowl, table = ids(h, "bowl", "table")
    planner = Planner(GapConfig(), tg, h.info, 8)
    c = Candidate(bowl, table, 480.0, 0.9, FUTURE, 0, prereqs=(), node=tg.node(bowl, table))
    assert planner.precedence(c, node_id(h, "cupboard")) == 1.0
    assert planner.precedence(c, node_id(h, "sink")) == pytest.approx(0.05)  # the user always takes it from the cupboard


def test_lead_time_gates_and_adapts(env):
    h, tg = env
    bowl, table = ids(h, "bowl", "table")
    planner = Planner(GapConfig(), tg, h.info, 8)
    leads, acc = fresh()
    c = Candidate(bowl, table, 520.0, 0.9, FUTURE, 0, node=tg.node(bowl, table))
    assert planner.select([c], 480, arrangement(h), leads, acc) == []  # 40 min ahead > 30
    assert len(planner.select([c], 490, arrangement(h), leads, acc)) == 1
    # reverts shrink the lead time, successes grow it: pinball toward a 1/3 revert rate, clamped
    leads.update_day([Placement(490, bowl, 0, table, fate=UNDONE), Placement(600, bowl, 0, table, fate=CORRECTED)])
    assert leads.get((bowl, table)) == pytest.approx(30 - 2 * 5 * 2 / 3)
    leads.update_day([Placement(490, bowl, 0, table, fate=BUILT_UPON), Placement(600, bowl, 0, table, fate=LEFT)])
    assert leads.get((bowl, table)) == pytest.approx(30 - 20 / 3 + 10 / 3)
    leads.update_day([Placement(490, bowl, 0, table, fate=SUPERSEDED)] * 40)
    assert leads.get((bowl, table)) == 0.0
    assert planner.select([c], 510, arrangement(h), leads, acc) == []  # 10 min ahead > 0
    assert len(planner.select([c], 520, arrangement(h), leads, acc)) == 1


def test_a_rejected_placement_is_not_repeated_within_the_day(env):
    h, tg = env
    bowl, table = ids(h, "bowl", "table")
    planner = Planner(GapConfig(), tg, h.info, 8)
    leads, acc = fresh()
    c = Candidate(bowl, table, 480.0, 0.9, CURRENT, 0, node=tg.node(bowl, table))
    assert len(planner.select([c], 480, arrangement(h), leads, acc)) == 1
    acc.rejected_now((bowl, table))
    assert planner.select([c], 490, arrangement(h), leads, acc) == []
    # the next day it may be tried again, with a lower acceptance estimate
    acc.end_day([Placement(480, bowl, 0, table, fate=UNDONE)])
    assert acc.p((bowl, table)) == pytest.approx(0.5)
    assert len(planner.select([c], 480, arrangement(h), leads, acc)) == 1
    acc.end_day([])
    assert acc.p((bowl, table)) == pytest.approx(1 / (1 + 0.9))  # counts decay by 0.9 a day


def test_selection_is_one_move_per_object_best_first_and_capped(env):
    h, tg = env
    objs = [node_id(h, o) for o in OBJS]
    table, sofa = ids(h, "table", "sofa")
    planner = Planner(GapConfig(), tg, h.info, max_moves=3)
    leads, acc = fresh()
    cands = [Candidate(o, table, 480.0, 0.2 + 0.1 * i, FUTURE, 0) for i, o in enumerate(objs)]
    cands.append(Candidate(objs[0], sofa, 480.0, 0.95, CURRENT, 0))
    chosen = planner.select(cands, 480, arrangement(h), leads, acc)
    assert len(chosen) == 3 and len({c.obj for c in chosen}) == 3
    assert chosen[0].obj == objs[0] and chosen[0].dst == sofa and chosen[0].source == CURRENT
    assert [c.utility for c in chosen] == sorted((c.utility for c in chosen), reverse=True)
    # never a destination inside the object itself
    assert planner.select([Candidate(objs[0], objs[0], 480.0, 0.9, FUTURE, 0)], 480, arrangement(h), leads, acc) == []


def test_future_candidates_come_from_the_goals_nodes(env):
    h, tg = env
    planner = Planner(GapConfig(), tg, h.info, 8)
    cands = planner.future_candidates([FutureGoal(0, 0.8, 480.0, 0)])
    assert {(h.info.label(c.obj), h.info.label(c.dst)) for c in cands} >= {("bowl", "table"), ("milk", "table")}
    assert all(c.source == FUTURE and c.conf == pytest.approx(0.8) for c in cands)
    by = {(h.info.label(c.obj), h.info.label(c.dst)): c for c in cands}
    assert by[("bowl", "sink")].time == pytest.approx(520.0) and by[("bowl", "sink")].prereqs == (node_id(h, "table"),)


def test_routine_moves_wait_for_the_person_to_use_our_placement_and_skip_the_acceptance_estimate(env):
    from initiative.robots.gap.planner import ROUTINE

    h, tg = env
    bowl, table, sink = ids(h, "bowl", "table", "sink")
    cfg = GapConfig(routine_hold=30.0, routine_accept=False)
    planner = Planner(cfg, tg, h.info, 8)
    leads, acc = fresh(cfg)
    on_table = arrangement(h, bowl="table")
    c = Candidate(bowl, sink, 520.0, 0.9, ROUTINE, -1)
    placed = {bowl: (table, 480.0)}  # we put it on the table for 08:00
    assert planner.select([c], 500, on_table, leads, acc, placed) == []  # not before 08:30
    assert len(planner.select([c], 520, on_table, leads, acc, placed)) == 1
    assert len(planner.select([c], 500, on_table, leads, acc)) == 1  # the person put it there: free to go on
    acc.rejected_now((bowl, sink))  # a rejection today holds goal moves back, not routine ones
    assert len(planner.select([c], 500, on_table, leads, acc)) == 1
    strict = Planner(GapConfig(routine_accept=True), tg, h.info, 8)
    assert strict.select([c], 500, on_table, leads, acc) == []


def test_hold_all_makes_goal_moves_wait_for_the_person_to_use_our_placement(env):
    h, tg = env
    bowl, table, sink = ids(h, "bowl", "table", "sink")
    on_table = arrangement(h, bowl="table")
    placed = {bowl: (table, 480.0)}  # we put it on the table for 08:00
    for source in (CURRENT, FUTURE):
        c = Candidate(bowl, sink, 505.0, 0.9, source, 0)
        held = Planner(GapConfig(routine_hold=30.0, hold_all=True), tg, h.info, 8)
        leads, acc = fresh()
        assert held.select([c], 500, on_table, leads, acc, placed) == []  # not before 08:30
        assert len(held.select([c], 520, on_table, leads, acc, placed)) == 1
        assert len(held.select([c], 500, on_table, leads, acc)) == 1  # the person put it there
        loose = Planner(GapConfig(routine_hold=30.0, hold_all=False), tg, h.info, 8)
        assert len(loose.select([c], 500, on_table, leads, acc, placed)) == 1  # only a precedence discount


def test_shipped_preset_holds_every_source_and_vetoes_futures_against_the_routine():
    shipped, paper = GapConfig.from_options({}), GapConfig.from_options({"preset": "paper"})
    assert shipped.hold_all and shipped.future_veto
    assert not paper.hold_all and not paper.future_veto
    from initiative.errors import UsageError

    with pytest.raises(UsageError, match="veto_ratio"):
        GapConfig.from_options({"veto_ratio": 0})
    with pytest.raises(UsageError, match="hold_unseen"):
        GapConfig.from_options({"hold_unseen": -5})
    assert shipped.hold_unseen > shipped.routine_hold and paper.hold_unseen == 0
