"""NOPA: episodes, goal inference and helping on a household where the right answers are known."""

from __future__ import annotations

import numpy as np
import pytest

from initiative.data.errors import DataError
from initiative.data.toy import toy_household
from initiative.errors import UsageError
from initiative.experiments.offline import feed_training_days
from initiative.experiments.runner import RunSpec, run_household
from initiative.robots import RobotContext, make_robot, needs_privileged
from initiative.robots.nopa import EpisodeTracker
from initiative.sim.events import ROBOT, USER, Event, View
from initiative.sim.loop import LoopConfig

LOCS = {"kitchen": None, "table": "kitchen", "cupboard": "kitchen", "fridge": "kitchen",
        "lounge": None, "sofa": "lounge", "shelf": "lounge", "tvstand": "lounge"}
OBJS = {"bowl": "cupboard", "spoon": "cupboard", "milk": "fridge", "book": "shelf", "remote": "tvstand",
        "glasses": "shelf"}
# Two routines with disjoint objects, each three moves ten minutes apart, put back two hours later.
BREAKFAST = [("bowl", "table", "cupboard"), ("spoon", "table", "cupboard"), ("milk", "table", "fridge")]
TV = [("book", "sofa", "shelf"), ("remote", "sofa", "tvstand"), ("glasses", "sofa", "shelf")]


def _routine(moves, start: int, label: str) -> list:
    out = []
    for k, (obj, dst, home) in enumerate(moves):
        out.append((start + 10 * k, obj, dst, label))
        out.append((start + 120 + 10 * k, obj, home, label + "_cleanup"))
    return out


def _day(i: int) -> list:
    """Breakfast at 8:00 and TV at 17:00 on even days, the other way round on odd days: the clock alone
    cannot tell which routine has begun; its first move can."""
    first, second = (BREAKFAST, TV) if i % 2 == 0 else (TV, BREAKFAST)
    names = ("breakfast", "tv") if i % 2 == 0 else ("tv", "breakfast")
    return sorted(_routine(first, 480, names[0]) + _routine(second, 1020, names[1]))


@pytest.fixture(scope="module")
def house():
    return toy_household(LOCS, OBJS, [_day(i) for i in range(13)])


def _robot(house, privileged=False, **opts):
    opts = {"epochs": 60, "patience": 60, **opts}
    ctx = RobotContext(house.info, options=opts, seed=0, loop=LoopConfig(protocol="net"),
                       privileged_days=house.days if privileged else None)
    return make_robot("nopa", ctx)


@pytest.fixture(scope="module")
def trained(house):
    robot = _robot(house)
    feed_training_days(robot, house, house.days[:-1])
    assert robot.train_pending()
    return robot


def _id(house, name):
    return next(n for n, node in house.info.nodes.items() if node.cls == name)


def _drive(robot, house, day, until: int, act_from: int | None = None):
    """Run ``day`` of ``house`` through the robot up to tick ``until`` (exclusive): observe every tick, act
    from ``act_from`` on. Returns the arrangement and the robot's moves made, by tick."""
    info = house.info
    arr = dict(info.initial_arrangement)
    robot.start_day(day.index, arr)
    made = {}
    for t in info.ticks:
        if t >= until:
            break
        events = []
        if act_from is not None and t >= act_from:
            view = View(t, day.index, arr, info, ())
            for m in robot.act(t, view):
                events.append(Event(t, m.obj, arr[m.obj], m.dst, ROBOT))
                arr[m.obj] = m.dst
            made[t] = [(e.obj, e.dst) for e in events]
        for m in day.moves:
            if m.t == t and arr[m.obj] != m.dst:
                events.append(Event(t, m.obj, arr[m.obj], m.dst, USER))
                arr[m.obj] = m.dst
        robot.observe(t, events)
    return arr, made


def test_after_the_first_move_the_belief_is_the_right_routine_and_it_helps_with_the_next_object(house, trained):
    """Test day 12 (even): breakfast at 8:00. After the bowl goes to the table, the particles hold
    breakfast's other objects, not TV's, and the one move the robot makes is breakfast's next object."""
    robot = trained
    day = house.days[12]
    arr, _ = _drive(robot, house, day, until=490)  # sees bowl -> table at 8:00, acts not yet
    state = robot.builder.state_of(arr)
    robot._prepare(490, state)
    cands = {(robot.objects[o], d): p for _v, o, d, kind, p, _l in robot.candidates(490, state) if kind == "goal"}
    table, sofa = _id(house, "table"), _id(house, "sofa")
    spoon, milk, book = _id(house, "spoon"), _id(house, "milk"), _id(house, "book")
    assert cands.get((spoon, table), 0) > 0.8 and cands.get((milk, table), 0) > 0.8
    assert cands.get((book, sofa), 0) < 0.2
    moves = robot.act(490, View(490, day.index, arr, house.info, ()))
    assert len(moves) == 1 and moves[0].obj in (spoon, milk) and moves[0].dst == table


def test_no_move_outside_the_inferred_goal_and_at_most_one_per_tick(house, trained):
    day = house.days[12]
    _arr, made = _drive(trained, house, day, until=520, act_from=490)
    moved = [m for ms in made.values() for m in ms]
    assert all(len(ms) <= 1 for ms in made.values())
    breakfast = {_id(house, o) for o, _d, _h in BREAKFAST}
    assert moved and all(o in breakfast for o, _d in moved)


def test_episodes_split_at_an_idle_gap_and_at_a_repeated_object(house):
    info = house.info
    index = {o: i for i, o in enumerate(info.objects)}
    start = np.array([info.initial_arrangement[o] for o in info.objects])
    bowl, spoon, milk = (_id(house, n) for n in ("bowl", "spoon", "milk"))
    table, cupboard = _id(house, "table"), _id(house, "cupboard")
    tr = EpisodeTracker(index, start, info.dt, info.day_start, "gap", gap=2)
    moves = {480: [Event(480, bowl, cupboard, table, USER)], 490: [Event(490, spoon, cupboard, table, USER)],
             # 500-520 idle: three ticks > gap 2 -> the next move opens a new episode
             530: [Event(530, milk, _id(house, "fridge"), table, USER)],
             540: [Event(540, milk, table, cupboard, USER)]}  # milk again in one episode -> new episode
    opened_at = []
    for t in info.ticks:
        if tr.before_act(t):
            opened_at.append(t)
        _ev, opened = tr.apply(t, moves.get(t, ()))
        if opened:
            opened_at.append(t)
    eps = tr.finish()
    goals = [{info.objects[i]: d for i, d in ep.goal().items()} for ep in eps]
    # the gap closes an episode as soon as the robot can tell (at act time, two idle ticks seen); the
    # repeated milk opens one at once; the idle ticks after it open an (empty) last one
    assert opened_at == [520, 540, 570]
    assert goals == [{bowl: table, spoon: table}, {milk: table}, {milk: cupboard}, {}]
    # the robot's own placement, returned by the person within 20 minutes, is an undo, not evidence
    tr = EpisodeTracker(index, start, info.dt, info.day_start, "gap", gap=2)
    tr.apply(480, [Event(480, bowl, cupboard, table, ROBOT)])
    ev, _ = tr.apply(490, [Event(490, bowl, table, cupboard, USER)])
    assert ev == [] and tr.undos == 1


def test_checkpoint_round_trip(house, trained, tmp_path):
    path = tmp_path / "nopa.pt"
    trained.save_checkpoint(path)
    other = _robot(house, checkpoint=str(path))
    assert other.vocab.predicates == trained.vocab.predicates
    state = trained.builder.initial.copy()
    for r in (trained, other):
        r.start_day(12, house.info.initial_arrangement)
    np.testing.assert_allclose(other._goal_probs(480, state), trained._goal_probs(480, state), rtol=1e-6)
    with pytest.raises(UsageError, match="episode_gap"):
        _robot(house, checkpoint=str(path), episode_gap=5)
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(DataError, match="bad.pt"):
        _robot(house, checkpoint=str(bad))


@pytest.mark.parametrize("opts,match", [({"episode_gaps": 3}, "did you mean 'episode_gap'"),
                                        ({"episodes": "label"}, "did you mean 'labels'"),
                                        ({"K": 0}, "K=0"), ({"w_m": -1.0}, "w_m")])
def test_bad_options_are_rejected_with_a_suggestion(house, opts, match):
    with pytest.raises(UsageError, match=match):
        _robot(house, **opts)


def test_labels_ablation_reads_the_labels_and_is_marked_privileged(house):
    with pytest.raises(UsageError, match="episodes=labels"):
        _robot(house, episodes="labels")
    assert needs_privileged("nopa", {"episodes": "labels"}) and not needs_privileged("nopa", {})
    spec = RunSpec(robot="nopa", households=[house.key], robot_options={"episodes": "labels"},
                   loop=LoopConfig(protocol="net", warmup_days=5))
    res = run_household(spec, house.subset(range(7)))
    rep = res["robot_report"]
    assert rep["privileged"] is True and rep["variant"] == "nopa+labels(privileged)"
    c = res["counts"]
    assert c["skipped"] + c["as_is"] + c["corrected"] == c["baseline"]
    plain = run_household(RunSpec(robot="nopa", households=[house.key], loop=LoopConfig(protocol="net", warmup_days=5)),
                          house.subset(range(7)))
    assert plain["robot_report"]["privileged"] is False


def test_hold_keeps_the_robots_own_untouched_placements(house, trained):
    """``hold=true`` (not NOPA; off by default) never re-moves an object the robot placed and the person has
    not touched since; without it the same object stays a candidate."""
    day = house.days[12]
    arr, _ = _drive(trained, house, day, until=490)
    state = trained.builder.state_of(arr)
    trained._prepare(490, state)
    objs = {o for _v, o, _d, kind, _p, _l in trained.candidates(490, state) if kind == "goal"}
    o = min(objs)
    trained._tracker.robot_placed[o] = (480, int(state[o]))
    try:
        assert o in {c[1] for c in trained.candidates(490, state)}
        trained.cfg.hold = True
        assert o not in {c[1] for c in trained.candidates(490, state)}
    finally:
        trained.cfg.hold = False
        trained._tracker.robot_placed.pop(o, None)


def test_plan_order_gate_keeps_one_edge_per_object_and_none_once_it_is_there(house, trained):
    """The reference's plan-order gate (``plan_order_gate=true``, in ``preset=harness``): an object's only
    candidate is the destination some particle plans earliest, and it has none when it is already there, so the
    robot does not move its own placement on to a later particle's destination. Off (ours), it may."""
    from initiative.robots.nopa import Particle

    day = house.days[12]
    arr, _ = _drive(trained, house, day, until=490)
    state = trained.builder.state_of(arr)
    trained._prepare(490, state)
    saved = trained._particles
    o = 0
    here, there = int(state[o]), next(d for d in house.info.nodes if d != int(state[o]))
    early = Particle({o: there}, {(o, there): 495.0}, set())
    other = next(d for d in house.info.nodes if d not in (here, there))
    late = Particle({o: other}, {(o, other): 600.0}, set())

    def edges():
        return {(c[1], c[2]) for c in trained.candidates(490, state) if c[3] == "goal"}

    try:
        trained._particles = [early, late]
        assert edges() == {(o, there), (o, other)}
        trained.cfg.plan_order_gate = True
        assert edges() == {(o, there)}  # the earliest planned destination only
        state[o] = there  # the robot put it there: the gate leaves the object no candidate
        assert edges() == set()
        trained.cfg.plan_order_gate = False
        assert edges() == {(o, other)}  # ours moves it on
    finally:
        trained.cfg.plan_order_gate = False
        trained._particles = saved


def test_counts_goals_keep_a_repeated_object_in_its_episode_and_count_each_move(house):
    """``goals=counts`` (the reference's goal form): a person's second move of an object stays in the episode
    (no repeat cut), and the episode counts every move by (object, destination)."""
    info = house.info
    index = {o: i for i, o in enumerate(info.objects)}
    start = np.array([info.initial_arrangement[o] for o in info.objects])
    bowl, table, cupboard = (_id(house, n) for n in ("bowl", "table", "cupboard"))
    tr = EpisodeTracker(index, start, info.dt, info.day_start, "gap", gap=2, cut_repeats=False)
    moves = {480: [Event(480, bowl, cupboard, table, USER)], 490: [Event(490, bowl, table, cupboard, USER)],
             500: [Event(500, bowl, cupboard, table, USER)]}
    for t in (480, 490, 500):
        assert not tr.before_act(t)
        _ev, opened = tr.apply(t, moves[t])
        assert not opened
    i = index[bowl]
    assert tr.current.moves == {(i, table): 2, (i, cupboard): 1}
    assert tr.current.move_ticks[(i, table)] == [480, 500]


@pytest.fixture(scope="module")
def counting(house):
    robot = _robot(house, goals="counts", weighted=True)
    feed_training_days(robot, house, house.days[:-1])
    assert robot.train_pending()
    return robot


def test_counts_goals_infer_the_routine_and_help_with_its_next_object(house, counting):
    robot = counting
    day = house.days[12]
    arr, _ = _drive(robot, house, day, until=490)
    state = robot.builder.state_of(arr)
    robot._prepare(490, state)
    probs = robot._goal_probs(490, state)
    assert probs.shape == (robot.vocab.P, 4) and np.allclose(probs.sum(axis=1), 1.0)
    cands = {(robot.objects[o], d): p for _v, o, d, kind, p, _l in robot.candidates(490, state) if kind == "goal"}
    table, sofa = _id(house, "table"), _id(house, "sofa")
    spoon, milk, book = _id(house, "spoon"), _id(house, "milk"), _id(house, "book")
    assert cands.get((spoon, table), 0) > 0.5 and cands.get((milk, table), 0) > 0.5
    assert cands.get((book, sofa), 0) < cands.get((spoon, table), 0)


def test_counts_particles_hold_what_is_left_and_the_gate_keeps_the_earliest_destination(house, counting):
    """A particle draws each predicate's count (at least what the person has done of it in the episode) and
    plans only what is still to do, including a predicate true now; several destinations of one object may be
    planned, and the plan-order gate keeps the earliest."""
    robot = counting
    day = house.days[12]
    arr, _ = _drive(robot, house, day, until=490)
    state = robot.builder.state_of(arr)
    robot._prepare(490, state)
    v, ep = robot.vocab, robot._tracker.current
    saved, saved_moves = robot._particles, dict(ep.move_ticks)
    by_obj: dict = {}
    for k, (o, d) in enumerate(v.predicates):
        by_obj.setdefault(o, []).append(k)
    o, (a, b) = next((o, ks[:2]) for o, ks in by_obj.items() if len(ks) >= 2)
    probs = np.tile([1.0, 0.0, 0.0, 0.0], (v.P, 1))
    probs[a], probs[b] = [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]  # a once, b twice
    done = next(k for k in range(v.P) if k not in (a, b))
    try:
        ep.move_ticks = {v.predicates[done]: [480]}  # the person has made this move once; the network says 0 times
        robot._resample_counts(490, probs, [])
        for p in robot._particles:
            assert p.goal == {v.predicates[a]: 1, v.predicates[b]: 2, v.predicates[done]: 1}
            assert set(p.tau) == {v.predicates[a], v.predicates[b]}  # the done one is not planned again
        robot.cfg.plan_order_gate = True
        first = {}
        for p in robot._particles:
            for key, tau in p.tau.items():
                if tau < first.get(key[0], (np.inf, None))[0]:
                    first[key[0]] = (tau, key)
        there = state.copy()
        there[o] = -1  # neither destination holds yet
        edges = {(c[1], c[2]) for c in robot.candidates(490, there) if c[3] == "goal"}
        assert edges == {first[o][1]}
    finally:
        robot.cfg.plan_order_gate = False
        robot._particles, ep.move_ticks = saved, saved_moves


def test_counts_goals_run_in_the_closed_loop_and_keep_their_checkpoint(house, counting, tmp_path):
    path = tmp_path / "counts.pt"
    counting.save_checkpoint(path)
    other = _robot(house, goals="counts", weighted=True, checkpoint=str(path))
    state = counting.builder.initial.copy()
    for r in (counting, other):
        r.start_day(12, house.info.initial_arrangement)
    np.testing.assert_allclose(other._goal_probs(480, state), counting._goal_probs(480, state), rtol=1e-6)
    with pytest.raises(UsageError, match="goals"):
        _robot(house, checkpoint=str(path))  # an end-state robot cannot load a counts checkpoint
    with pytest.raises(UsageError, match="end_state or counts"):
        _robot(house, goals="count")
    spec = RunSpec(robot="nopa", households=[house.key], robot_options={"goals": "counts", "weighted": True},
                   loop=LoopConfig(protocol="net", warmup_days=5))
    res = run_household(spec, house.subset(range(8)))
    assert res["robot_report"]["config"]["goals"] == "counts" and res["counts"]["robot_moves"] > 0
