"""A2 particle filter on a two-goal household whose goals alternate through the day."""

from __future__ import annotations

import numpy as np
import pytest
from gap_toys import LOCS, OBJS

from initiative.data.toy import node_id, toy_household
from initiative.robots.gap.curators import LabelCurator
from initiative.robots.gap.observations import ObservedDay
from initiative.robots.gap.particle_filter import ParticleFilter
from initiative.robots.gap.taskgraph import TaskGraphs


def meal(t0):
    h, m = divmod(t0, 60)
    at = lambda k: f"{(t0 + k) // 60:02d}:{(t0 + k) % 60:02d}"  # noqa: E731
    return [(at(0), "bowl", "table", "meal"), (at(10), "milk", "table", "meal"), (at(30), "milk", "fridge", "meal"),
            (at(40), "bowl", "sink", "meal"), (at(50), "bowl", "cupboard", "meal")]


def tv(t0):
    at = lambda k: f"{(t0 + k) // 60:02d}:{(t0 + k) % 60:02d}"  # noqa: E731
    return [(at(0), "remote", "sofa", "tv"), (at(40), "remote", "tvstand", "tv")]


DAY = meal(480) + tv(600) + meal(780) + tv(960)  # meal, tv, meal, tv


@pytest.fixture(scope="module")
def setup():
    h = toy_household(LOCS, OBJS, [DAY] * 6)
    days = {d.index: ObservedDay.from_plan(d) for d in h.days}
    cur = LabelCurator(h.days, h.day_start, h.dt).update(list(days.values()))
    tg = TaskGraphs.fit(cur, days, gamma=1.0, alpha=0.5, hops=4)
    return h, tg


@pytest.fixture(scope="module")
def successors(setup):
    """The same household's graphs with the reference's smoothing (over observed successors only)."""
    h, _ = setup
    days = {d.index: ObservedDay.from_plan(d) for d in h.days}
    cur = LabelCurator(h.days, h.day_start, h.dt).update(list(days.values()))
    return h, TaskGraphs.fit(cur, days, gamma=1.0, alpha=0.5, hops=4, smoothing="successors")


def pf_of(setup, **kw):
    h, tg = setup
    return ParticleFilter(tg, h.ticks, h.dt, seed=0, **kw)


def top_goal(pf, tg):
    og = pf.open_goals()
    return (tg.goals[og[0].goal], og[0].weight) if og else (None, 0.0)


def run(pf, h, moves, upto=None):
    """Feed the day's moves tick by tick (until ``upto``)."""
    by_t = {}
    for t, obj, dst, _ in moves:
        hh, mm = map(int, t.split(":"))
        by_t.setdefault(hh * 60 + mm, []).append((node_id(h, obj), node_id(h, dst)))
    for t in h.ticks:
        if upto is not None and t > upto:
            break
        for o, d in by_t.get(t, []):
            pf.observe_user(t, o, d)
        pf.end_tick(t, bool(by_t.get(t)))


def test_filter_identifies_the_open_goal_as_the_goals_alternate(setup):
    h, tg = setup
    pf = pf_of(setup)
    checks = {480: "meal", 500: "meal", 600: "tv", 790: "meal", 960: "tv"}
    by_t = {}
    for t, obj, dst, _ in DAY:
        hh, mm = map(int, t.split(":"))
        by_t.setdefault(hh * 60 + mm, []).append((node_id(h, obj), node_id(h, dst)))
    for t in h.ticks:
        for o, d in by_t.get(t, []):
            assert pf.observe_user(t, o, d)
        pf.end_tick(t, bool(by_t.get(t)))
        if t in checks:
            goal, w = top_goal(pf, tg)
            assert goal == checks[t] and w > 0.8, (t, goal, w)
        assert ((pf.goal != pf.EMPTY).sum(axis=0) <= pf.K).all()
    hist = [tg.goals[g] for g, _, _ in pf.map_history()]
    assert hist == ["meal", "tv", "meal", "tv"]


def test_first_update_is_the_sum_of_the_three_possibilities(setup):
    h, tg = setup
    pf = pf_of(setup)
    v = tg.node(node_id(h, "bowl"), node_id(h, "table"))
    k = (480 - h.day_start) // h.dt
    expected = (pf.prior[: pf.G, k] * tg.best[:, tg.START, v]).sum() + pf.eps
    pf.observe_user(480, node_id(h, "bowl"), node_id(h, "table"))
    assert pf.stats["user_updates"] == 1
    # all particles were empty: the action is explained by opening a goal (or ε), the same for all
    assert pf.last_loglik == pytest.approx(np.log(expected)) and np.allclose(pf.logw, 0.0)
    assert tg.goals[pf.open_goals()[0].goal] == "meal"
    logw = pf.logw.copy()
    assert not pf.observe_user(490, node_id(h, "book"), node_id(h, "sofa"))  # unknown node: only ε explains it
    assert pf.stats["unknown_nodes"] == 1 and np.array_equal(pf.logw, logw)


def test_robot_action_advances_about_half_of_the_matching_markers_and_undo_downweights(setup):
    h, tg = setup
    pf = pf_of(setup)
    bowl, milk = node_id(h, "bowl"), node_id(h, "milk")
    pf.observe_user(480, bowl, node_id(h, "table"))
    pf.end_tick(480, True)
    v = tg.node(milk, node_id(h, "table"))
    pf.observe_robot(490, milk, node_id(h, "table"))
    on_v = (pf.marker == v).any(axis=0).mean()
    assert 0.4 < on_v < 0.6
    marked = (pf.rmark_node == v).any(axis=0)
    w_before = pf.weights().copy()
    pf.observe_undo(490, milk, node_id(h, "table"))
    w_after = pf.weights()
    ratio_marked = w_after[marked].sum() / w_before[marked].sum()
    assert ratio_marked < 0.05  # ε / (ε + p_node) with p_node = 1 is about 0.001 (before resampling)
    assert not (pf.rmark_node == v).any()


@pytest.mark.parametrize("mode", ["ours", "reference"])
def test_robot_action_advances_forward_in_both_modes(setup, mode):
    h, tg = setup
    pf = pf_of(setup, robot_filter=mode)
    milk, table = node_id(h, "milk"), node_id(h, "table")
    pf.observe_user(480, node_id(h, "bowl"), table)
    pf.end_tick(480, True)
    pf.observe_robot(490, milk, table)  # the meal's next step: a path from every meal marker
    assert 0.4 < (pf.marker == tg.node(milk, table)).any(axis=0).mean() < 0.6


def test_reference_robot_filter_never_jumps_a_marker_back(successors):
    """The reference's observe_robot advances a marker only along a path to the node: a robot move of a step the
    person has already passed leaves every marker where it is, where ours (``ours``) moves about half back. With
    the reference's smoothing (over observed successors only) the meal has no path back; ours (over every node
    of the goal) reaches every node, so there the two modes differ only in their draws."""
    h, tg = successors
    milk, table = node_id(h, "milk"), node_id(h, "table")
    behind = tg.node(milk, table)
    on = {}
    for mode in ("ours", "reference"):
        pf = ParticleFilter(tg, h.ticks, h.dt, seed=0, robot_filter=mode)
        run(pf, h, meal(480)[:4], upto=520)  # the person is at bowl -> sink, past milk -> table
        before = pf.marker.copy()
        pf.observe_robot(530, milk, table)
        on[mode] = (pf.marker == behind).any(axis=0).mean() - (before == behind).any(axis=0).mean()
        if mode == "reference":
            assert np.array_equal(pf.marker, before)
            assert not (pf.rmark_node == behind).any()
    assert on["ours"] > 0.3 and on["reference"] == 0.0  # the share of particles moved back onto milk -> table


def test_reference_robot_filter_opens_a_goal_from_a_robot_placed_node(successors):
    """The reference lets a person's move open a goal with the path credit from a node the robot placed that
    day: the robot took the bowl to the sink (the meal's fourth step), and the person's bowl -> cupboard (its
    fifth) then opens the meal, which from START it cannot (five steps, beyond ``cont_hops`` = 4)."""
    h, tg = successors
    meal_goal = tg.goals.index("meal")
    share = {}
    for mode in ("ours", "reference"):
        pf = ParticleFilter(tg, h.ticks, h.dt, seed=0, robot_filter=mode)
        pf.observe_robot(470, node_id(h, "bowl"), node_id(h, "sink"))  # no goal open: no marker to advance
        pf.end_tick(470, False)
        pf.observe_user(490, node_id(h, "bowl"), node_id(h, "cupboard"))
        # the meal's last step closes it at once: it is in the particles' history of today
        share[mode] = float(((pf.hist_goal == meal_goal).any(axis=1) * pf.weights()).sum())
        pf.reset()
        assert pf._robot_nodes == []  # a new day forgets the robot's placements
    assert share["ours"] == 0.0 and share["reference"] > 0.9


def test_robot_filter_mode_is_checked(setup):
    with pytest.raises(ValueError, match="robot_filter must be ours or reference"):
        pf_of(setup, robot_filter="sideways")


def test_idle_time_closes_goals_and_resampling_keeps_n(setup):
    h, tg = setup
    pf = pf_of(setup)
    pf.observe_user(480, node_id(h, "bowl"), node_id(h, "table"))
    for t in range(490, 490 + 10 * 40, 10):  # 400 idle minutes
        pf.end_tick(t, False)
    assert (pf.goal != pf.EMPTY).mean() < 0.01
    pf.resample()
    assert pf.goal.shape == (pf.K, pf.N) and pf.ess() == pytest.approx(pf.N)


def test_seeded_filter_is_deterministic(setup):
    h, tg = setup
    a, b = pf_of(setup), pf_of(setup)
    for pf in (a, b):
        run(pf, h, DAY, 800)
    assert np.array_equal(a.goal, b.goal) and np.array_equal(a.marker, b.marker) and np.allclose(a.logw, b.logw)


# -- filter_rules="reference": the reference's GraphParticleFilter bookkeeping --------------------------------------
def test_derived_timescales_are_the_reference_percentile_and_mean(setup):
    from initiative.robots.gap.curators import LabelCurator
    from initiative.robots.gap.particle_filter import derived_timescales
    from initiative.robots.gap.robot import segment_gaps

    h, _ = setup
    days = {d.index: ObservedDay.from_plan(d) for d in h.days}
    cur = LabelCurator(h.days, h.day_start, h.dt).update(list(days.values()))
    gaps = segment_gaps(cur, days)
    # each day: two meals (moves at +0, +10, +30, +40, +50) and two tv sessions (+0, +40)
    assert sorted(gaps) == sorted([10.0, 20.0, 10.0, 10.0, 40.0] * 2 * len(days))
    assert derived_timescales(gaps) == (40.0, 40.0)  # 95th percentile 40; mean 18 is below it
    assert derived_timescales([0.0] * 19 + [30.0]) == (0.0, 1.5)  # tau is at least the mean (and 1 minute)
    assert derived_timescales([]) == (120.0, 120.0)


def _meal_open_everywhere(pf, tg, h):
    """Every particle with the meal open at its first step (bowl -> table) at 480, as the person's move leaves it
    where the goal did not close at once."""
    v = tg.node(node_id(h, "bowl"), node_id(h, "table"))
    pf.goal[0], pf.marker[0], pf.open_t[0], pf.last_t[0] = tg.goals.index("meal"), v, 480, 480
    if pf.ref_rules:
        pf.done[0, :, v], pf.touch_t[0] = True, 480
    return v


def test_reference_rules_give_a_done_step_the_reobservation_credit_not_a_path(setup):
    h, tg = setup
    bowl, table = node_id(h, "bowl"), node_id(h, "table")
    pf = pf_of(setup, filter_rules="reference")
    pf.observe_user(480, bowl, table)  # a real opening marks its step done in the goal it opened
    v = tg.node(bowl, table)
    open_ = pf.goal != pf.EMPTY
    assert open_.any() and np.array_equal(pf.done[:, :, v], open_)
    lik = {}
    for rules in ("ours", "reference"):
        pf = pf_of(setup, filter_rules=rules)
        v = _meal_open_everywhere(pf, tg, h)
        pf.observe_user(490, bowl, table)  # the same step again
        lik[rules] = pf.last_loglik
        if rules == "ours":
            meal_goal = tg.goals.index("meal")
            assert lik[rules] == pytest.approx(np.log(tg.best[meal_goal, v, v] + 1e-3))
    # once per meal: multiplicity 1, no re-observation credit, so only eps continues it (and eps explains it)
    assert lik["reference"] == pytest.approx(np.log(2 * 1e-3))
    assert lik["ours"] > lik["reference"] + 1.0  # ours: a path from the step back to itself


def test_reference_rules_open_nothing_in_a_full_particle(setup):
    h, tg = setup
    opened = {}
    for rules in ("ours", "reference"):
        pf = pf_of(setup, filter_rules=rules, max_open=1, stale_minutes=1e9, idle_tau=1e9)  # nothing goes stale
        _meal_open_everywhere(pf, tg, h)
        pf.observe_user(600, node_id(h, "remote"), node_id(h, "sofa"))  # the tv's first step, the meal open
        opened[rules] = float((pf.goal[0] == tg.goals.index("tv")).mean())
    assert opened["ours"] > 0.9 and opened["reference"] == 0.0


def test_reference_rules_charge_idle_time_at_the_next_move_and_close_at_the_end_by_chance(setup):
    h, tg = setup
    bowl, milk, table = node_id(h, "bowl"), node_id(h, "milk"), node_id(h, "table")
    pf = pf_of(setup, filter_rules="reference")
    pf.observe_user(480, bowl, table)
    goal, logw = pf.goal.copy(), pf.logw.copy()
    for t in range(480, 880, 10):
        pf.end_tick(t, False)  # nothing charged per tick
    assert np.array_equal(pf.goal, goal) and np.array_equal(pf.logw, logw) and (goal != pf.EMPTY).any()
    pf.observe_user(880, node_id(h, "remote"), node_id(h, "sofa"))  # 400 minutes later
    meal_goal = tg.goals.index("meal")
    assert (pf.goal == meal_goal).any(axis=0).mean() < 0.01  # 1 - exp(-400 / 60) of them closed as stale

    v = tg.node(milk, table)
    p_end = float(tg.P[meal_goal, v, tg.END])
    assert 0.01 < p_end < 0.5  # below end_close_p: ours never closes the meal here
    closed = {}
    for rules in ("ours", "reference"):
        pf = pf_of(setup, filter_rules=rules)
        pf.observe_user(480, bowl, table)
        pf.observe_user(490, milk, table)
        cont = (pf.marker == v) & (pf.goal == meal_goal)
        closed[rules] = 1.0 - cont.any(axis=0).mean()
    assert closed["ours"] < 0.01 and abs(closed["reference"] - closed["ours"] - p_end) < 0.03  # (a few chose ε)


def test_reference_rules_mark_robot_steps_done_and_an_undo_penalises_each_goal_once(setup):
    h, tg = setup
    milk, table = node_id(h, "milk"), node_id(h, "table")
    pf = pf_of(setup, filter_rules="reference", robot_filter="reference")
    pf.observe_user(480, node_id(h, "bowl"), table)
    v = tg.node(milk, table)
    pf.observe_robot(490, milk, table)
    meal_open = pf.goal == tg.goals.index("meal")
    assert np.array_equal(pf.robot_done[:, :, v], meal_open) and np.array_equal(pf.done[:, :, v], meal_open)
    advanced = pf.marker == v
    assert 0.4 < advanced.any(axis=0).mean() < 0.6
    assert (pf.touch_t[advanced] == 490).all() and (pf.last_t[advanced] == 480).all()  # the pace stays the person's
    w = pf.weights().copy()
    pf.observe_undo(490, milk, table)
    assert not pf.done[:, :, v].any() and not pf.robot_done[:, :, v].any()
    # every particle with the meal open had the step robot-done: all are penalised alike, so the weights stay equal
    assert np.allclose(pf.weights(), w)


def test_reference_rules_keep_done_sets_aligned_through_resampling(setup):
    h, tg = setup
    pf = pf_of(setup, filter_rules="reference", robot_filter="reference")
    run(pf, h, DAY, 1000)
    assert pf.stats["resamples"] > 0
    empty = pf.goal == pf.EMPTY
    assert not pf.done[empty].any()
    k, n = np.nonzero(~empty)
    assert pf.done[k, n, pf.marker[k, n]].all()  # an open goal's marker step is done in it


def test_filter_rules_is_checked(setup):
    from initiative.errors import UsageError
    from initiative.robots.gap.config import GapConfig

    with pytest.raises(ValueError, match="filter_rules must be ours or reference"):
        pf_of(setup, filter_rules="both")
    with pytest.raises(UsageError, match="filter_rules"):
        GapConfig(filter_rules="both")  # checked in __post_init__


def test_the_reference_curations_stored_counts_agree_and_give_its_timescales():
    from initiative.experiments.reference_curation import reference_curation, reference_gaps, reference_timescales

    ref = reference_curation()
    assert ref["source"]["repo"] == "Maithili/GAP" and len(ref["source"]["commit"]) == 40
    days = ref["tagged_days"]["A"]
    assert sorted(days) == [f"{d:03d}" for d in range(65)]
    for d, e in days.items():  # a segment of k moves has k - 1 gaps
        assert sum(e["gaps"].values()) == e["n_assigned"] - e["n_segments"], d
        assert e["n_assigned"] <= e["n_events"]
    assert sum(e["n_segments"] for e in days.values()) == ref["activities"]["A"]["segments"] == 804
    assert len(reference_gaps("A")) == 3330
    assert reference_timescales("A") == (20.0, 20.0)  # against our fixed 60 / 240 and, from our curation, ~50 / 50
