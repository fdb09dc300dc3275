"""GAP (paper §6): Grounding, Anticipation and Planning as one robot of the benchmark.

Per tick the robot updates its particle filter with what it saw (A2), asks the
transformer which goals come next (A3), turns both into candidate placements and picks
the ones worth making now (P1/P2). Every ``n_retrain`` days it re-curates the new days
(G1/G2), chooses γ, refits the task graphs (A1) and retrains the transformer on all
past days (user and robot moves; ``train_on=accepted`` drops the rejected robot moves).
It makes no move before its first training (the loop's warm-up days).

What it sees is only what the loop shows a robot: events with their actor, the
arrangement and the time. The label curator ablation alone reads the data set's
activity labels, through ``RobotContext.privileged_days``.
"""

from __future__ import annotations

import time
from collections import Counter
from typing import Any, Mapping, Sequence

import numpy as np

from ...data.model import Move
from ...errors import UsageError
from ...sim.events import ROBOT, DayLog, Event, View
from ...sim.protocols import tick_cap
from ..base import BaseRobot, RobotContext
from .anticipation import AnticipationModel
from .config import GapConfig
from .curators import Curator, LabelCurator, OfflineCurator
from .embeddings import Embedder, make_embedder
from .observations import (REJECTIONS, SUCCESSES, UNDONE, Habits, ObservedDay, PlacementTracker, accepted_only,
                           helpful_only, placements)
from .particle_filter import ParticleFilter, derived_timescales
from .planner import (CURRENT, FUTURE, ROUTINE, STAGE_NAMES, LeadTimes, NextTickAcceptance, Planner, Trace,
                      make_acceptance)
from .routine import ChainPrior, RoutinePrior
from .taskgraph import NodeIndex, TaskGraphs, select_gamma


def make_curator(cfg: GapConfig, ctx: RobotContext) -> Curator:
    info = ctx.household
    if cfg.curator == "offline":
        return OfflineCurator.from_config(info, cfg)
    if cfg.curator == "label":
        return LabelCurator(ctx.privileged_days, info.day_start, info.dt)
    if cfg.curator == "llm":
        from .curators.llm import LLMCurator

        return LLMCurator(info, ctx.llm, max_unassigned=cfg.llm_max_unassigned, temperature=cfg.llm_temperature)
    raise UsageError(f"unknown curator {cfg.curator!r}")  # pragma: no cover - the config checks it


def segment_gaps(curation: Any, days: Mapping[int, ObservedDay]) -> list[float]:
    """Minutes between consecutive moves of every curated segment of ``days`` (the reference's derive_priors
    reads its tagged days the same way: sorted move times per segment)."""
    gaps: list[float] = []
    for d in sorted(days):
        moves = days[d].moves
        for seg in curation.segments(d):
            ts = sorted(moves[i].t for i in seg.moves)
            gaps.extend(float(b - a) for a, b in zip(ts, ts[1:]))
    return gaps


def retime(day: ObservedDay, expected: Mapping[tuple[int, int], float], day_end: int) -> ObservedDay:
    """Training copy of a day with each robot move at the time of the user move it stood in
    for (its expected time, a multiple of the tick), never after the object's next move.

    The robot moves objects up to its lead time early; learning from those times would make
    it act earlier still on every retraining (docs/gap.md, "deviations").
    """
    moves = list(day.moves)
    nxt: dict[int, int] = {}
    next_t = [day_end] * len(moves)
    for i in range(len(moves) - 1, -1, -1):
        next_t[i] = nxt.get(moves[i].obj, day_end)
        nxt[moves[i].obj] = moves[i].t
    out = []
    for i, m in enumerate(moves):
        t = m.t
        if m.actor == ROBOT and (m.t, m.obj) in expected:
            want = int(round(expected[(m.t, m.obj)] / 10.0) * 10)
            t = min(max(m.t, want), next_t[i], day_end)
        out.append((t, i, Event(t, m.obj, m.src, m.dst, m.actor)))
    out.sort(key=lambda x: (x[0], x[1]))
    return ObservedDay(day.index, tuple(e for _, _, e in out))


class GapRobot(BaseRobot):
    name = "gap"

    def __init__(self, ctx: RobotContext):
        super().__init__(ctx)
        self.cfg = cfg = GapConfig.from_options(ctx.options)
        self.seed = cfg.seed if cfg.seed is not None else ctx.seed
        self.curator = make_curator(cfg, ctx)
        self.embedder: Embedder = make_embedder(cfg.embedder, cfg.curator, ctx.llm, ctx.embedder,
                                                cfg.openai_embedding_model)
        # its own cap: the loop's nominal one even where the protocol's loop cuts nothing (the reference's GAP)
        self.max_moves = tick_cap(ctx.loop, cfg.max_moves, own=True)
        self.days: dict[int, ObservedDay] = {}  # training data, one entry per past day
        self.habits = Habits()
        self.leads = LeadTimes(cfg.lead_init, cfg.lead_alpha, cfg.lead_step, cfg.lead_min, cfg.lead_max)
        self.accept = make_acceptance(cfg)
        self._next_tick = isinstance(self.accept, NextTickAcceptance)
        self.index = NodeIndex()
        self.graphs: TaskGraphs | None = None
        self._mates: tuple[TaskGraphs | None, dict[int, np.ndarray]] = (None, {})  # see _goal_mates
        self.pf: ParticleFilter | None = None
        self.model: AnticipationModel | None = None
        self.planner: Planner | None = None
        self.retrains: list[dict[str, Any]] = []
        self.moves_by_tag: Counter = Counter()
        self.fates: Counter = Counter()
        self.seconds: Counter = Counter()
        self.proposed: dict[str, int] = {CURRENT: 0, FUTURE: 0, ROUTINE: 0}
        self.routine: RoutinePrior | ChainPrior | None = None
        self._routine_days: dict[int, ObservedDay] = {}  # the person's times: rejected moves out, retimed
        self.pf_stats: Counter = Counter()
        self.timescales: list[dict[str, float]] = []  # filter_rules="reference": derived at each retraining
        self._day = -1
        self._tags: dict[tuple[int, int], str] = {}
        self._done: dict[tuple[int, int], int] = {}
        self._prepared: dict[int, tuple[int, int]] = {}  # goal -> (start, end) the robot prepared today
        self._placed: dict[int, tuple[int, float, int]] = {}  # object -> (destination, expected time, tick) of our
        # latest placement, until the person moves the object
        self._user_today: list[tuple[int, int, int]] = []  # (t, object, destination) of the person's moves today
        self._expected: dict[tuple[int, int], float] = {}  # (tick, object) of a robot move -> expected user time
        self._tracker = PlacementTracker(self.habits, cfg.reject_window)
        self._embedder_dim: int | None = None
        self._trace = Trace()
        self.c_thresh = cfg.c_thresh  # moved per household toward c_thresh_target, when one is set
        self._seen_rejected = self._seen_accepted = 0.0
        self.c_thresh_history: list[float] = []
        self._long_due = 0  # retrainings the loop asked for once the history outgrew train_window

    # -- the loop's calls ------------------------------------------------------------------
    def start_day(self, day: int, arrangement: Mapping[int, int | None]) -> None:
        self._day = day
        self._tags.clear()
        self._done.clear()
        self._prepared.clear()
        self._placed.clear()
        self._user_today.clear()
        self._expected.clear()
        self._tracker = PlacementTracker(self.habits, self.cfg.reject_window)
        self._trace.clear()
        if self.pf is not None:
            self.pf.reset()

    def act(self, t: int, view: View) -> Sequence[Move]:
        if self.pf is None or self.planner is None:
            return ()
        c0 = time.perf_counter()
        if self._next_tick:
            self.accept.resolve(t, view.arrangement)
        self._trace.t = t
        self.planner.trace = self._trace
        self.planner.c_thresh = self.c_thresh
        hyps = self.pf.open_goals()
        cands = self.planner.current_candidates(hyps, self._done, filt=self.pf)
        if self.model is not None:
            open_now = (set() if self.cfg.upcoming_open
                        else set(np.flatnonzero(self.pf.goal_marginals() >= 0.5).tolist()))  # not "upcoming"
            if self.cfg.upcoming == "reference":
                futures = self.model.next_goals(self._history(), t, self.cfg.future_horizon, self.cfg.next_goal_conf,
                                                exclude=open_now)
            else:
                futures = self.model.upcoming(self._history(), t, self.cfg.future_horizon, self.cfg.next_goal_conf,
                                              self.cfg.future_discount, self.cfg.future_max_goals,
                                              self.graphs.duration, exclude=open_now)
            fut = self.planner.future_candidates(futures, self._done)
            if self.cfg.future_veto and isinstance(self.routine, ChainPrior):
                fut = [c for c in fut if view.arrangement.get(c.obj) is None
                       or not self.routine.next_elsewhere(c.obj, view.arrangement[c.obj], c.dst, t, self.cfg.veto_ratio)]
            cands += fut
        if self.routine is not None:
            cands += self.planner.routine_candidates(
                self.routine.candidates(t, view.arrangement, self.cfg.routine_horizon, self.cfg.routine_min_days))
        hold, unseen = self.cfg.routine_hold, self.cfg.hold_unseen
        placed = {o: (d, te, te + (unseen if unseen > 0 and not self._goal_seen(o, d, tp) else hold))
                  for o, (d, te, tp) in self._placed.items()}  # (destination, expected time, held until)
        chosen = self.planner.select(cands, t, view.arrangement, self.leads, self.accept, placed)
        moves = []
        moved: dict[int, int] = {}  # object -> where an earlier move of this tick puts it (one_per_object=false)
        for c in chosen:
            if c.source == FUTURE and c.goal_start is not None:
                s0 = self._prepared.get(c.goal)
                if s0 is None or abs(s0[0] - c.goal_start) > self.cfg.lead_max:
                    dur = float(self.graphs.duration[c.goal])
                    self._prepared[c.goal] = (int(round(c.goal_start)), int(round(c.goal_start + dur)))
            if c.obj in moved:  # the reference makes each of them, in turn: this one takes it on from there
                moves.append(Move(t, c.obj, moved[c.obj], c.dst, c.source))
            else:
                moves.append(view.move(c.obj, c.dst, tag=c.source))
            moved[c.obj] = c.dst
            self._placed[c.obj] = (c.dst, c.time, t)
            self._expected[(t, c.obj)] = c.time
            self._tags[(t, c.obj)] = c.source
            self.moves_by_tag[c.source] += 1
        self.seconds["acting"] += time.perf_counter() - c0
        return moves

    def _goal_seen(self, obj: int, dst: int, since: int) -> bool:
        """Whether the person, since our placement of ``obj`` at ``dst``, moved another object in a way
        that is a step of a goal the placement is a step of: a sign that they have used it (a skipped
        move leaves no event of its own)."""
        g = self.graphs
        v = g.node(obj, dst) if g is not None else None
        if v is None:
            return False
        mates = self._goal_mates(g, v)
        for t, o, d in reversed(self._user_today):
            if t < since:
                break
            u = g.node(o, d)
            if o != obj and u is not None and mates[u]:
                return True
        return False

    def _goal_mates(self, g: TaskGraphs, v: int) -> np.ndarray:
        """[V] whether each node is a step of some goal node ``v`` is a step of. Asked for every held placement
        at every tick; a fitted graph's counts never change, so the answer is kept per node until the next
        retraining replaces the graphs."""
        if self._mates[0] is not g:
            self._mates = (g, {})
        cache = self._mates[1]
        m = cache.get(v)
        if m is None:
            m = cache[v] = (g.count[np.flatnonzero(g.count[:, v] > 0)] > 0).any(axis=0)
        return m

    def _history(self) -> list[tuple[int, int, int]]:
        """Today's goals for the transformer: the filter's (user-observed) goal sequence (open goals
        included, ended at their last step), plus (``history_prepared``) the goals the robot prepared
        itself, which the filter cannot see start when the robot did their first steps (without them
        the transformer would keep predicting them)."""
        hist = self.pf.map_history() if self.pf is not None else []
        if not self.cfg.history_prepared:  # the reference's: the transformer sees the recognised goals only
            return hist
        for g, (s, e) in self._prepared.items():
            if not any(h[0] == g and abs(h[1] - s) <= self.cfg.lead_max for h in hist):
                hist.append((g, s, e))
        return sorted(hist, key=lambda x: x[1])

    def observe(self, t: int, events: Sequence[Event]) -> None:
        c0 = time.perf_counter()
        user_acted = False
        for e in events:
            if e.actor == ROBOT:
                self._tracker.robot_move(e, tag=self._tags.get((e.t, e.obj)))
                if self._next_tick:
                    self.accept.robot_move(e.t, e.obj, e.src, e.dst)
                if self.pf is not None:
                    self.pf.observe_robot(t, e.obj, e.dst)
            else:
                self._placed.pop(e.obj, None)
                settled = self._tracker.user_move(e)
                reverted = None
                if self._next_tick:
                    reverted = self.accept.user_move(e.obj, e.src, e.dst)
                elif settled is not None and settled.fate in REJECTIONS:
                    self.accept.rejected_now((settled.obj, settled.dst), e.t)
                if self.cfg.undo_from == "acceptance":  # the reference's revert: the gate's, at any time
                    undone = reverted["dst"] if reverted is not None else None
                else:
                    undone = settled.dst if settled is not None and settled.fate == UNDONE else None
                if undone is not None:
                    if self.pf is not None:
                        self.pf.observe_undo(t, e.obj, undone)
                    continue  # an undo answers the robot; it is not a step of a goal
                user_acted = True
                self._user_today.append((e.t, e.obj, e.dst))
                if self.pf is not None:
                    self.pf.observe_user(t, e.obj, e.dst)
            self._done[(e.obj, e.dst)] = t
        if self.pf is not None:
            self.pf.end_tick(t, user_acted)
        self.seconds["filtering"] += time.perf_counter() - c0

    def end_of_day(self, log: DayLog) -> None:
        day = ObservedDay.from_events(log.day, log.events)
        fates = placements(day, self.habits, self.cfg.reject_window)
        self.fates.update(p.fate for p in fates)
        self.leads.update_day(fates)
        self.accept.end_day(fates)
        self.habits.add_day(day)
        self._steer_threshold(fates)
        if self.cfg.train_on == "accepted":
            train = accepted_only(day, fates)
        elif self.cfg.train_on == "helpful":
            train = helpful_only(day, fates, self.habits)
        else:
            train = day
        if self.cfg.retime_robot_moves:
            train = retime(train, self._expected, self.household.day_end)
        self.days[day.index] = train
        if self.cfg.routine:
            self._routine_days[day.index] = retime(accepted_only(day, fates), self._expected, self.household.day_end)
        if log.retrain_due:
            cfg = self.cfg
            if cfg.retrain_stride > 1 and cfg.train_window is not None and len(self.days) > cfg.train_window:
                self._long_due += 1  # a long history: make only every retrain_stride-th retraining
                if self._long_due % cfg.retrain_stride:
                    return
            self.retrain(day.index)

    def _steer_threshold(self, fates: Sequence[Any]) -> None:
        """c_thresh per household: lower it while the user rejects fewer of the robot's placements
        (as far as the robot can tell) than ``c_thresh_target``, raise it while more."""
        cfg = self.cfg
        if cfg.c_thresh_target is None:
            return
        rej = sum(1 for p in fates if p.fate in REJECTIONS)
        ok = sum(1 for p in fates if p.fate in SUCCESSES)
        self._seen_rejected = cfg.c_thresh_memory * self._seen_rejected + rej
        self._seen_accepted = cfg.c_thresh_memory * self._seen_accepted + ok
        total = self._seen_rejected + self._seen_accepted
        if total < 1.0:
            return
        share = self._seen_rejected / total
        step = cfg.c_thresh_step if share > cfg.c_thresh_target else 1.0 / cfg.c_thresh_step
        self.c_thresh = float(min(cfg.c_thresh_max, max(cfg.c_thresh_min, self.c_thresh * step)))
        self.c_thresh_history.append(round(self.c_thresh, 4))

    def explain_misses(self, misses: Sequence[Any]) -> list[str]:
        """The loop's miss-reason hook (sim/misses.py): the furthest a missed placement got in its
        window, from today's planner trace; ``not_in_task_graphs`` when no goal has that step
        (the curator never grouped it into a goal), ``never_proposed`` when a goal has it but
        neither the filter nor the transformer brought it up."""
        if self.graphs is None:
            return ["no_model"] * len(misses)
        out = []
        g = self.graphs
        for m in misses:
            stage = self._trace.best((m.obj, m.dst), m.since, m.t)
            if stage:
                out.append(STAGE_NAMES[stage])
                continue
            v = g.index.get(m.obj, m.dst)
            known = v is not None and v < g.V and bool((g.count[:, v] > 0).any())
            out.append("never_proposed" if known else "not_in_task_graphs")
        return out

    # -- continual learning ----------------------------------------------------------------
    def retrain(self, day: int) -> None:
        """Re-curate, choose γ, refit the task graphs and the filter, retrain the transformer."""
        cfg = self.cfg
        c0 = time.perf_counter()
        days = [self.days[d] for d in sorted(self.days)]
        curation = self.curator.update(days)  # incremental: only the new days are curated
        c1 = time.perf_counter()
        # train_window: the models are fitted on the newest days only, so that a retraining costs the same in
        # month 12 as in month 1 (docs/long-run.md); the node index then holds the window's nodes only
        train = self.days
        if cfg.train_window is not None and len(self.days) > cfg.train_window:
            train = {d: self.days[d] for d in sorted(self.days) if d > day - cfg.train_window}
        windowed = train is not self.days
        prev = self.retrains[-1]["day"] if self.retrains else -1
        new_days = [d for d in sorted(train) if d > prev]
        if cfg.gamma is not None:
            gamma, scores = cfg.gamma, {}
        else:
            gamma, scores = select_gamma(curation, train, cfg.gamma_grid, new_days, cfg.laplace_alpha)
        graphs = TaskGraphs.fit(curation, train, gamma, cfg.laplace_alpha, cfg.cont_hops,
                                index=NodeIndex() if windowed else self.index, ref_day=day, smoothing=cfg.smoothing)
        info = self.household
        self.graphs = graphs
        if self.pf is not None:
            self.pf_stats.update(self.pf.stats)
        stale, tau = cfg.stale_minutes, cfg.idle_tau
        if cfg.filter_rules == "reference":  # the reference's derive_priors: from the curated segments' gaps
            stale, tau = derived_timescales(segment_gaps(curation, train))
            self.timescales.append({"day": day, "stale_minutes": stale, "idle_tau": tau})
        self.pf = ParticleFilter(graphs, info.ticks, info.dt, n_particles=cfg.n_particles, max_open=cfg.max_open,
                                 epsilon=cfg.epsilon, robot_advance_p=cfg.robot_advance_p,
                                 robot_filter=cfg.robot_filter, filter_rules=cfg.filter_rules,
                                 std_floor=cfg.time_prior_std_floor, idle_tau=tau,
                                 stale_minutes=stale, end_close_p=cfg.end_close_p,
                                 resample_frac=cfg.resample_frac, seed=cfg.pf_seed)
        self.planner = Planner(cfg, graphs, info, self.max_moves, proposed=self.proposed)
        if cfg.routine:
            rd = [self._routine_days[d] for d in sorted(self._routine_days) if d in train]
            objects = {e.obj for dd in rd for e in dd.moves}
            if cfg.routine_model == "chain":
                self.routine = ChainPrior(rd, info, cfg.chain_bandwidth, cfg.chain_prior_weight)
            else:
                self.routine = RoutinePrior(rd, [gamma ** (day - dd.index) for dd in rd], objects,
                                            info.initial_arrangement, info.ticks)
        c2 = time.perf_counter()
        report = None
        if graphs.goals:
            emb = self.embedder.encode(graphs.goals)
            self._embedder_dim = int(emb.shape[1])
            c3 = time.perf_counter()
            self.seconds["embedding"] += c3 - c2
            gi = graphs.goal_index
            seqs, weights = [], []
            for d in sorted(curation.days):
                if d not in train:
                    continue
                seqs.append([(gi[s.goal], s.start, s.end) for s in curation.days[d] if s.goal in gi])
                weights.append(gamma ** (day - d))
            self.model = AnticipationModel(
                emb, info.ticks, d_model=cfg.d_model, n_layers=cfg.n_layers, n_heads=cfg.n_heads, d_ff=cfg.d_ff,
                name_dim=cfg.name_dim, dropout=cfg.dropout, lr=cfg.lr, val_days=cfg.val_days,
                patience=cfg.patience, clock_loss_weight=cfg.clock_loss_weight, periods_h=cfg.time_periods_h,
                max_epochs=cfg.max_epochs, batch_days=cfg.batch_days, seed=self.seed + len(self.retrains),
                threads=cfg.torch_threads, init_from=self.model if cfg.warm_start else None,
                warm_patience=cfg.warm_patience)
            report = self.model.fit(seqs, weights)
            self.seconds["transformer"] += time.perf_counter() - c3
        st = graphs.stats()
        self.seconds["curation"] += c1 - c0
        self.seconds["task_graphs"] += c2 - c1
        self.retrains.append({
            "day": day, "days": len(days), **({"window_days": len(train)} if windowed else {}), "gamma": gamma,
            "gamma_scores": {str(k): round(v, 4) for k, v in scores.items()},
            "goals": st.goals, "nodes": st.nodes, "robot_share_of_nodes": round(st.robot_share, 4),
            "transformer": None if report is None else {
                "epochs": report.epochs, "best_epoch": report.best_epoch, "sequences": report.sequences,
                "warm_start": self.model.warm,
                "train_loss": round(report.train_loss, 4),
                "val_loss": None if report.val_loss is None else round(report.val_loss, 4),
                "seconds": round(report.seconds, 2)},
        })

    # -- results ---------------------------------------------------------------------------
    def report(self) -> dict[str, Any]:
        cur = self.curator.report()
        total = sum(self.moves_by_tag.values())
        return {
            "method": "GAP (paper §6)",
            "curator": cur,
            "grounding": ("upper bound on grounding: goals are the data set's activity labels"
                          if self.curator.upper_bound else cur["description"]),
            "embedder": {"name": self.embedder.name, "dim": self._embedder_dim},
            "train_on": self.cfg.train_on,
            "options_changed": self.cfg.changed(),
            "goal_vocabulary_size": cur["vocabulary_size"],
            "gamma_per_retraining": [r["gamma"] for r in self.retrains],
            "retrains": self.retrains,
            "lead_time": self.leads.summary(),
            "acceptance": self.accept.summary(),
            "moves_by_source": {k: int(v) for k, v in sorted(self.moves_by_tag.items())},
            "future_share": round(self.moves_by_tag[FUTURE] / total, 4) if total else 0.0,
            "candidates_proposed": dict(self.proposed),
            "c_thresh": {"start": self.cfg.c_thresh, "end": round(self.c_thresh, 4),
                         "target": self.cfg.c_thresh_target, "per_day": self.c_thresh_history},
            "placements_as_seen": dict(sorted(self.fates.items())),
            "particle_filter": dict(self.pf_stats + Counter(self.pf.stats if self.pf else {})),
            "seconds": {k: round(v, 2) for k, v in sorted(self.seconds.items())},
            **({"filter_timescales": self.timescales} if self.timescales else {}),
        }


def make(ctx: RobotContext) -> GapRobot:
    return GapRobot(ctx)


__all__ = ["GapRobot", "make", "make_curator"]
