"""GAP's diagnostic variants (robots/gap/probes.py) and the chain steps that run them past preset=harness."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from gap_toys import FakeEmbedder, routine_household

from initiative.errors import UsageError
from initiative.experiments import chain
from initiative.robots import robot_factory
from initiative.robots.base import RobotContext
from initiative.robots.gap import robot as gap_robot
from initiative.robots.gap.anticipation import AnticipationModel
from initiative.robots.gap.particle_filter import ParticleFilter
from initiative.robots.gap.observations import Habits, ObservedDay, helpful_only, placements
from initiative.robots.gap.probes import (ReferenceStampsFilter, ReferenceTrainedAnticipation, heaviest_particle_segments,
                                          one_move_per_tick)
from initiative.sim.events import Event
from initiative.sim.loop import LoopConfig, run_stream
from initiative.sim.users import ScriptedUser

TICKS = range(360, 1441, 10)


def _filter(logw, hlen, hist, open_goal=None):
    """A stand-in with the particle filter's arrays: 3 particles, 2 open slots, goal 9 = empty."""
    N, K, E = len(logw), 2, 9
    pf = SimpleNamespace(logw=np.array(logw, float), hlen=np.array(hlen), K=K, EMPTY=E,
                         hist_goal=np.full((N, 4), -1), hist_start=np.zeros((N, 4), int), hist_end=np.zeros((N, 4), int),
                         goal=np.full((K, N), E), hslot=np.zeros((K, N), int), last_t=np.zeros((K, N)))
    for n, segs in enumerate(hist):
        for i, (g, s, e) in enumerate(segs):
            pf.hist_goal[n, i], pf.hist_start[n, i], pf.hist_end[n, i] = g, s, e
    if open_goal is not None:
        n, slot, i, g, last = open_goal
        pf.goal[slot, n], pf.hslot[slot, n], pf.last_t[slot, n] = g, i, last
    return pf


def test_heaviest_particle_takes_the_first_of_equal_weights_and_ends_open_goals_at_their_last_step():
    hist = [[(1, 480, 500)], [(2, 600, 610), (3, 420, 430)], [(4, 700, 710)]]
    # after a resample every weight is equal: the reference's max() takes particle 0
    assert heaviest_particle_segments(_filter([0.0, 0.0, 0.0], [1, 2, 1], hist)) == [(1, 480, 500)]
    # the heaviest particle, its segments sorted by start, its open goal (slot 1, history index 0) ended at last_t
    pf = _filter([-3.0, -0.5, -0.5], [1, 2, 1], hist, open_goal=(1, 1, 0, 2, 655.0))
    assert heaviest_particle_segments(pf) == [(3, 420, 430), (2, 600, 655)]
    assert heaviest_particle_segments(_filter([0.0, -1.0, -1.0], [0, 2, 1], hist)) == []


def test_reference_trained_transformer_has_no_end_of_day_target_and_a_day_long_duration_scale():
    emb = FakeEmbedder(8).encode(["a", "b"])
    ours = AnticipationModel(emb, TICKS, seed=0)
    ref = ReferenceTrainedAnticipation(emb, TICKS, seed=0)
    day = [(0, 480, 660), (1, 700, 710)]
    assert (ours._batch([day])[3] == 2).sum() == 1  # ours: the position after the last segment is "end of day"
    tg = ref._batch([day])[3]
    assert (tg == 2).sum() == 0 and tg.tolist() == [[0, 1, -1]]
    assert np.isclose(ours._tokens(day)[1][0, -1], 1.0) and np.isclose(ref._tokens(day)[1][0, -1], 180 / 1440)


def test_reference_trained_transformer_is_seeded_augments_and_learns_the_order():
    emb = FakeEmbedder(8).encode(["a", "b", "c"])
    days = [[(0, 480, 500), (1, 600, 650), (2, 900, 930)]] * 12
    a = ReferenceTrainedAnticipation(emb, TICKS, max_epochs=80, patience=20, batch_days=1000, seed=3)
    b = ReferenceTrainedAnticipation(emb, TICKS, max_epochs=80, patience=20, batch_days=1000, seed=3)
    ra, rb = a.fit(days, [1.0] * 12), b.fit(days, [1.0] * 12)
    assert ra.sequences == 12 and ra.best_epoch == rb.best_epoch and np.allclose(a.predict([])[0], b.predict([])[0])
    p, _, _ = a.predict([(0, 480, 500)])
    assert int(np.argmax(p)) == 1
    rng = np.random.default_rng(0)
    copies = [a._augmented(days[0], rng) for _ in range(200)]
    assert any(len(c) < 3 for c in copies) and any(c != days[0] for c in copies if len(c) == 3)
    assert all(abs(s - s0) <= 10 for c in copies if len(c) == 3 for (_, s, _), (_, s0, _) in zip(c, days[0]))


def test_reference_trained_transformer_is_pre_ln_also_when_warm_started_and_unpickled():
    import pickle

    emb = FakeEmbedder(8).encode(["a", "b", "c"])
    days = [[(0, 480, 500), (1, 600, 650), (2, 900, 930)]] * 6
    ours = AnticipationModel(emb, TICKS, seed=1)
    ref = ReferenceTrainedAnticipation(emb, TICKS, seed=1)
    ours.net.eval(), ref.net.eval()
    assert all(not lyr.norm_first for lyr in ours.net.encoder.layers)
    assert all(lyr.norm_first for lyr in ref.net.encoder.layers)
    # the same weights (the same seed) through the other layer order: another prediction
    assert not np.allclose(ours.predict([(0, 480, 500)])[0], ref.predict([(0, 480, 500)])[0])
    ref.fit(days, [1.0] * 6)
    warm = ReferenceTrainedAnticipation(emb, TICKS, seed=1, init_from=ref)
    assert warm.warm and all(lyr.norm_first for lyr in warm.net.encoder.layers)
    back = pickle.loads(pickle.dumps(ref))  # the network pickles post-LN (its builder's arguments)
    assert all(lyr.norm_first for lyr in back.net.encoder.layers)
    h = [(0, 480, 500)]
    warm.net.eval()  # a new model is in training mode until its fit (dropout)
    assert np.allclose(back.predict(h)[0], ref.predict(h)[0]) and np.allclose(warm.predict(h)[0], ref.predict(h)[0])


@pytest.mark.parametrize("factory", ["heaviest_particle", "reference_transformer", "reference_stamps",
                                     "reference_rows", "reference_clock"])
def test_probes_run_in_the_closed_loop_and_restore_the_robot_module(factory):
    h = routine_household(9)
    make = robot_factory(f"initiative.robots.gap.probes:{factory}")
    ctx = RobotContext(h.info, options={"preset": "harness", "max_epochs": 40, "patience": 10}, seed=0,
                       loop=LoopConfig(protocol="net"), embedder=FakeEmbedder())
    robot = make(ctx)
    ledgers = run_stream(h, robot, ScriptedUser(), LoopConfig(protocol="net"))
    assert sum(len(led.robot_moves) for led in ledgers) > 0
    assert gap_robot.AnticipationModel is AnticipationModel  # the swap lasts the retraining only
    assert gap_robot.ParticleFilter is ParticleFilter
    if factory != "heaviest_particle":
        assert isinstance(robot.model, ReferenceTrainedAnticipation)
    assert isinstance(robot.pf, ReferenceStampsFilter) == (factory in ("reference_stamps", "reference_rows",
                                                                       "reference_clock"))
    assert gap_robot.helpful_only is helpful_only
    if factory == "reference_rows":
        assert robot.report()["own_tick_placements_dropped"] >= 0
    with pytest.raises(UsageError, match="preset=harness"):
        make(RobotContext(h.info, options={}, seed=0, loop=LoopConfig(protocol="net"), embedder=FakeEmbedder()))


def test_probe_steps_follow_the_harness_step_cumulatively_and_run_their_own_robot():
    from initiative.experiments.reproduce import Plan, ReproduceOptions

    probes = chain.probe_steps("gap")
    assert [p.slug for p in probes] == ["history", "transformer", "stamps", "rows"] and all(p.robot for p in probes)
    assert probes[0].options == {"preset": "harness"} and probes[1].options["preset"] == "harness"
    assert probes[1].options["max_epochs"] == 400 and chain.probe_steps("nopa") == []
    assert probes[2].options == probes[1].options == probes[3].options  # cumulative: the transformer's training stays
    knobs = [st.slug for st in chain.chain_steps("gap")]
    assert knobs.index("done_from") == knobs.index("filter_rules") + 1  # it reads the sets filter_rules keeps
    assert chain.harness_sweep("gap") == "paper_chain_gap_harness"  # the knob chain's end is unchanged
    plan = Plan(ReproduceOptions(), ["A"], 75, have_llm=False)
    for p in probes:
        cfg = plan.sweeps[chain.sweep_name("gap", p)]
        assert cfg.robots == [p.robot] and cfg.robot_options == dict(p.options) and cfg.users == ["scripted"]


def _rows(values):
    summ = [{"net_saved_pct": {"mean": n}, "perturbed_pct": {"mean": q}, "f1": {"mean": 0.4}} for n, q in values]
    rows = {"paper_table2": [{"robot": "gap", "user": "scripted", "robot_options": {}, "summary": summ[0]}]}
    steps = chain.chain_steps("gap")[1:] + chain.probe_steps("gap")
    for st, s in zip(steps, summ[1:]):
        rows[chain.sweep_name("gap", st)] = [{"robot": st.robot or "gap", "user": "scripted", "summary": s}]
    return rows


def test_cause_and_shipped_lines_with_probe_steps():
    knobs = len(chain.chain_steps("gap"))
    vals = [(41.0, 12.0)] + [(40.0, 12.0)] * (knobs - 2) + [(30.0, 12.0), (32.0, 11.0), (32.5, 10.8), (32.8, 10.7),
                                                             (33.0, 10.6)]
    measured = chain.measured_chain("gap", _rows(vals))
    assert [c["probe"] for c in measured[-5:]] == [False, True, True, True, True]
    cause = chain.cause_line("gap", measured)
    assert "to preset=harness and 4 diagnostic steps past it" in cause
    assert "net saved -0.6" in cause  # the last probe (33.0) against the reference's 33.6
    assert "+11.0 net saved" in chain.shipped_line("gap", measured)  # shipped against preset=harness, not a probe
    md, _ = chain.chain_section(_rows(vals), ["gap"])
    assert any(line.startswith("Not measured (gap):") and "gpt-4o" in line for line in md)



def test_the_curator_bound_runs_gap_itself_beside_the_chain_and_its_line_comes_from_its_cells():
    from initiative.experiments.reproduce import Plan, ReproduceOptions

    (bound,) = chain.bound_steps("gap")
    assert bound.options == {"preset": "harness", "curator": "label"} and bound.privileged and bound.robot is None
    assert chain.bound_steps("nopa") == []
    plan = Plan(ReproduceOptions(), ["A"], 75, have_llm=False)
    cfg = plan.sweeps[chain.bound_sweep("gap", bound)]
    assert cfg.robots == ["gap"] and cfg.robot_options == dict(bound.options) and cfg.users == ["scripted"]
    knobs = len(chain.chain_steps("gap"))
    vals = [(41.0, 12.0)] + [(40.0, 12.0)] * (knobs - 2) + [(30.0, 12.0), (32.0, 11.0), (33.0, 10.6)]
    rows = _rows(vals)
    md, _ = chain.chain_section(rows, ["gap"])
    assert not any(line.startswith("Bound (gap") for line in md)  # no cells, no line
    for net in (32.5, 29.0):
        rows[chain.bound_sweep("gap", bound)] = [{"robot": "gap", "user": "scripted", "summary": {
            "net_saved_pct": {"mean": net}, "perturbed_pct": {"mean": 12.5}, "f1": {"mean": 0.45}}}]
        md, causes = chain.chain_section(rows, ["gap"])
        (line,) = [x for x in md if x.startswith("Bound (gap, curator; privileged):")]
        assert f"{net:.1f} / 12.5 / 0.450" in line
        assert f"net saved {net - 30.0:+.1f}, perturbed +0.5" in line  # from the preset=harness step (30.0 / 12.0)
        assert "net saved -0.6" in causes["gap"]  # the cause line still ends at the last probe, not the bound


def test_the_curation_line_comes_from_the_cells_robot_reports():
    (bound,) = chain.bound_steps("gap")
    knobs = len(chain.chain_steps("gap"))
    rows = _rows([(41.0, 12.0)] + [(40.0, 12.0)] * (knobs - 2) + [(30.0, 12.0), (31.0, 11.5), (32.0, 11.0), (33.0, 10.6)])
    md, _ = chain.chain_section(rows, ["gap"])
    assert not any(line.startswith("Curation (gap") for line in md)  # no robot reports, no line

    def report(n_goals, count, stale):
        return {"robot_report": {"curator": {"goals": [{"name": f"g{i}", "count": count} for i in range(n_goals)]},
                                 "filter_timescales": [{"day": 4, "stale_minutes": 60.0},
                                                       {"day": 69, "stale_minutes": stale}]}}

    summary = {"net_saved_pct": {"mean": 30.0}, "perturbed_pct": {"mean": 12.0}, "f1": {"mean": 0.4}}
    rows["paper_table2_gap_harness"] = [
        {"robot": "gap", "user": "adaptive", "summary": summary, "households": {"A": report(99, 1, 1.0)}},
        {"robot": "gap", "user": "scripted", "summary": summary,
         "households": {"A": report(7, 30, 10.0), "B": report(5, 20, 30.0)}}]
    rows[chain.bound_sweep("gap", bound)] = [{"robot": "gap", "user": "scripted", "summary": {
        "net_saved_pct": {"mean": 31.0}, "perturbed_pct": {"mean": 12.5}, "f1": {"mean": 0.45}},
        "households": {"A": report(3, 100, 20.0)}}]
    md, _ = chain.chain_section(rows, ["gap"])
    (line,) = [x for x in md if x.startswith("Curation (gap")]
    assert "preset=harness 7 / 5 goals and 210 / 100 segments on A / B, stale gap 10 / 30 min" in line
    assert "the curator bound 3 goals and 300 segments on A, stale gap 20 min" in line
    assert "gpt-4o 15 / 19 / 15 goals and 804 / 738 / 888 segments over 65 days, stale gap 20 min on A" in line
    assert "99" not in line  # the scripted user's cells only


def test_the_reference_done_share_is_the_weight_of_the_particles_with_the_step_in_the_open_goals_done_set():
    from initiative.robots.gap.particle_filter import ParticleFilter

    # 2 slots x 3 particles, 4 nodes; goal 1 open in particles 0 (slot 0) and 2 (slot 1), goal 5 = empty
    goal = np.array([[1, 5, 0], [5, 5, 1]])
    done = np.zeros((2, 3, 4), dtype=bool)
    done[0, 0, 2] = True  # node 2 done in particle 0's goal 1
    done[1, 2, 3] = True  # node 3 done in particle 2's goal 1
    done[0, 2, 2] = True  # node 2 done in particle 2's goal 0: not goal 1's
    w = np.array([0.5, 0.2, 0.3])
    pf = SimpleNamespace(goal=goal, done=done, S=4, weights=lambda: w)
    share = ParticleFilter.done_share(pf, 1)
    assert np.allclose(share, [0.0, 0.0, 0.5 / 0.8, 0.3 / 0.8])
    assert np.allclose(ParticleFilter.done_share(pf, 0), [0.0, 0.0, 1.0, 0.0])
    assert np.allclose(ParticleFilter.done_share(pf, 7), 0.0)  # not open anywhere


def test_done_from_filter_reads_the_filters_done_sets_in_the_closed_loop(monkeypatch):
    """preset=harness sets done_from=filter (the reference's actuation_view); the log's share stays the default."""
    from initiative.robots.gap.config import PRESETS, GapConfig
    from initiative.robots.gap.particle_filter import ParticleFilter

    assert PRESETS["harness"]["done_from"] == "filter" and GapConfig().done_from == "log"
    calls = []
    real = ParticleFilter.done_share
    monkeypatch.setattr(ParticleFilter, "done_share", lambda self, goal: calls.append(goal) or real(self, goal))
    h = routine_household(9)
    for opts, read in (({"preset": "harness"}, True), ({"preset": "harness", "done_from": "log"}, False)):
        calls.clear()
        ctx = RobotContext(h.info, options={**opts, "max_epochs": 40, "patience": 10}, seed=0,
                           loop=LoopConfig(protocol="net"), embedder=FakeEmbedder())
        ledgers = run_stream(h, robot_factory("gap")(ctx), ScriptedUser(), LoopConfig(protocol="net"))
        assert sum(len(led.robot_moves) for led in ledgers) > 0
        assert bool(calls) is read, opts
    with pytest.raises(UsageError, match="done_from=filter"):
        GapConfig.from_options({"preset": "harness", "filter_rules": "ours"})


def test_undo_from_acceptance_hands_the_filter_every_revert_the_gate_sees_and_nothing_else(monkeypatch):
    """preset=harness (undo_from=acceptance): a person's move straight back from a placement that survived its
    first tick is an undo for the filter, however late (the reference's `_find_revert_placement`); undo_from=window
    (every other preset) takes the tracker's returns within reject_window minutes instead."""
    from initiative.robots.gap.config import PRESETS, GapConfig
    from initiative.robots.gap.observations import PlacementTracker
    from initiative.robots.gap.particle_filter import ParticleFilter
    from initiative.robots.gap.planner import NextTickAcceptance

    assert PRESETS["harness"]["undo_from"] == "acceptance" and GapConfig().undo_from == "window"
    undos, reverts, quick = [], [], []
    real_undo, real_user, real_track = ParticleFilter.observe_undo, NextTickAcceptance.user_move, \
        PlacementTracker.user_move
    monkeypatch.setattr(ParticleFilter, "observe_undo",
                        lambda self, t, obj, dst: undos.append((t, obj, dst)) or real_undo(self, t, obj, dst))

    def user_move(self, obj, src, dst):
        p = real_user(self, obj, src, dst)
        if p is not None:
            reverts.append(p["dst"])
        return p

    def track(self, e, index=None):  # the robot's online tracker (observe), not its day-end recount
        import sys

        p = real_track(self, e, index)
        if p is not None and p.fate == "undone" and sys._getframe(1).f_code.co_name == "observe":
            quick.append(p.dst)
        return p

    monkeypatch.setattr(NextTickAcceptance, "user_move", user_move)
    monkeypatch.setattr(PlacementTracker, "user_move", track)
    h = routine_household(9)
    seen = {}
    for undo_from in ("acceptance", "window"):
        undos.clear(), reverts.clear(), quick.clear()
        opts = {"preset": "harness", "undo_from": undo_from, "max_epochs": 40, "patience": 10}
        ctx = RobotContext(h.info, options=opts, seed=0, loop=LoopConfig(protocol="net"), embedder=FakeEmbedder())
        run_stream(h, robot_factory("gap")(ctx), ScriptedUser(), LoopConfig(protocol="net"))
        assert [d for _t, _o, d in undos] == (reverts if undo_from == "acceptance" else quick)
        seen[undo_from] = (len(reverts), len(quick))
    assert seen["acceptance"][0] > 0 or seen["window"][1] > 0, seen  # the toy household makes some undo at all
    with pytest.raises(UsageError, match="undo_from=acceptance"):
        GapConfig.from_options({"undo_from": "acceptance"})


def test_the_next_tick_gate_reverts_a_placement_that_survived_its_tick_however_late():
    """What undo_from=acceptance hands the filter: a move straight back after the placement's first tick (even
    hours later) is a revert; a move back within its own tick leaves it for resolve, which rejects it."""
    from initiative.robots.gap.planner import NextTickAcceptance

    acc = NextTickAcceptance(0.9, 2.0, 0.0, 0.0, backoff_minutes=(20, 40, 60), credit="build_upon")
    acc.robot_move(600, obj=1, src=10, dst=20)
    acc.resolve(610, {1: 20})  # still there at the next tick: survived
    p = acc.user_move(1, 20, 10)  # 4 hours later, straight back
    assert p is not None and p["status"] == "reverted" and p["dst"] == 20
    acc.robot_move(900, obj=2, src=10, dst=30)
    assert acc.user_move(2, 30, 10) is None  # the same tick: not settled yet
    acc.resolve(910, {2: 10})
    assert acc.placed[2][0]["status"] == "rejected"
    acc.robot_move(1000, obj=3, src=10, dst=30)
    acc.resolve(1010, {3: 30})
    assert acc.user_move(3, 30, 40) is None and acc.placed[3][0]["status"] == "continued"  # moved on: no revert


def test_reference_stamps_let_the_stale_closing_reach_a_goal_the_robot_advanced_in_the_same_tick():
    """The reference stamps a person's move one tick late (when its frames see it) and the robot's at its own
    tick, so a robot advance never shields a goal at the person's next move; ours, stamping both with the tick,
    does."""
    def filt(cls, touch):
        f = object.__new__(cls)
        f.dt, f.tau, f.stale, f.EMPTY = 10, 1e9, 1e-9, 9  # stale tiny: every eligible goal closes
        f.goal = np.zeros((1, 2), dtype=int)  # one open goal in each of two particles
        f.touch_t = np.array([touch], dtype=np.int32)
        f.logw, f._w, f.rng, f._t_last_obs = np.zeros(2), np.ones(2), np.random.default_rng(0), 0
        f.closed = []
        f._close = lambda flat: f.closed.extend(int(x) for x in flat)
        return f

    # particle 0's goal was advanced by the robot at tick 10, particle 1's by the person at tick 0
    ours, ref = filt(ParticleFilter, [10, 0]), filt(ReferenceStampsFilter, [10, 0 + 10])
    ours._charge_time(10), ref._charge_time(10)  # the person's move of tick 10
    assert ours.closed == [1] and ref.closed == [0, 1]
    assert ref.touch_t.tolist() == [[10, 10]]  # put back after the comparison
    ref.S, ref.done = 3, np.zeros((1, 2, 3), dtype=bool)
    ref._step_done(np.array([1]), 2, 20)  # a person's move of tick 20 carries the reference's stamp, 30
    assert ref.touch_t.tolist() == [[10, 30]] and ref.done[0, 1, 2]


def test_the_reference_clock_prior_is_one_at_the_mean_start_with_a_floored_sd_and_no_daily_rate():
    from initiative.robots.gap.probes import reference_clock_prior

    ticks = range(360, 1440, 10)
    # goal 0: starts 480 and 500 (sd 14.1, floored at 20), weights ignored; goal 1: one start; goal 2: none
    p = reference_clock_prior([[(480, 1.0), (500, 0.1)], [(900, 3.0)], []], ticks)
    k = {t: i for i, t in enumerate(ticks)}
    assert p.shape == (3, len(ticks)) and np.isclose(p[0, k[490]], 1.0) and np.isclose(p[1, k[900]], 1.0)
    assert np.isclose(p[0, k[510]], np.exp(-0.5)) and np.isclose(p[1, k[920]], np.exp(-0.5))
    assert not p[2].any()



def test_reference_rows_keep_no_placement_the_person_answered_in_its_own_tick():
    """Object 1 goes a -> d1 by the robot and on to d2 by the person in the same tick (t=600): ours (train_on=helpful)
    learns the chain a -> d1 -> d2 (the person's net move a -> d2 is a habit, so the placement was built upon); the
    reference's frame of that tick holds one move, so the probe's day has the person's a -> d2 alone. Object 2's
    placement, built upon a tick later, stays in both."""
    a, d1, d2, b, c = 10, 11, 12, 20, 21
    R, U = "robot", "user"
    habits = Habits()
    habits.add_day(ObservedDay(0, (Event(600, 1, a, d2, U), Event(700, 2, b, c, U), Event(710, 2, c, b, U))))
    day = ObservedDay(1, (Event(600, 1, a, d1, R), Event(600, 1, a, d2, U),
                          Event(690, 2, b, c, R), Event(700, 2, c, b, U)))
    fates = placements(day, habits, reject_window=0)
    ours = helpful_only(day, fates, habits)
    assert [(e.obj, e.src, e.dst, e.actor) for e in ours.moves] == [(1, a, d1, R), (1, d1, d2, U), (2, b, c, R),
                                                                     (2, c, b, U)]
    dropped: list = []
    ref = one_move_per_tick(day, fates, habits, dropped)
    assert [(e.obj, e.src, e.dst, e.actor) for e in ref.moves] == [(1, a, d2, U), (2, b, c, R), (2, c, b, U)]
    assert [(p.obj, p.t) for p in dropped] == [(1, 600)]
    assert [p.fate for p in fates] == [p.fate for p in placements(day, habits, reject_window=0)]  # fates untouched
