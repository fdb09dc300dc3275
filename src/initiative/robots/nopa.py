"""NOPA (Puig, Shu, Tenenbaum, Torralba, ICRA 2023): online goal inference, then goal-conditioned help.

The family the paper sets GAP against: infer the goal of the person's *current* episode and help
with what is left of it. Three parts, as in NOPA and the authors' port (``Maithili/GAP``,
``agents/robot_policy_nopa.py``, its DESIGN §10a); written for our loop, see docs/nopa.md:

1. **Goal proposal network** q(g | s0, st). A goal is the episode's end state relative to its start:
   for each object, the place it ends the episode in, or "unchanged". The network reads Δs_t (per
   predicate (object, destination): true now? true at s0?) plus the clock, and gives one softmax per
   object over {unchanged, its destinations}: a factored goal distribution, like NOPA's per-predicate
   count heads. Retrained from scratch on all days seen so far, every ``n_retrain`` days.
2. **Inverse-planning particle filter.** K particles, each a goal drawn from q plus a plan (every
   remaining predicate gets an arrival time drawn from its clock prior; the plan is that order). A
   person's move (object, destination) that is not among the first ``T_prop`` steps of a particle's
   plan rejects the particle; an empty set, ``T_prop`` observed steps or a new episode draws K new
   goals from q. Moves outside the predicate vocabulary, and a person's undo of a robot placement,
   are not evidence and reject nothing.
3. **Helping planner.** Candidate subgoals are the believed goals' unmet predicates (and, for the
   robot's own placements that no particle wants any more, putting them back), scored by
   V = w_r·p(e)·|L_M − L_H|+ − w_c·L_H − w_m·ΔD; the argmax is made if V > ``min_value``, at most
   ``max_moves`` (1, as in NOPA's Alg. 3) per tick.

Episodes come from our own rule, never from the data set's labels (``episodes=gap``): a person's
move after ``episode_gap`` idle ticks starts a new episode, and so does a person's second move of
one object within an episode (so each goal is a consistent end state, one destination per object).
``episodes=labels`` is the privileged ablation that cuts episodes where the data set's activity
label changes (the reference's ``task_episodes``); its results are marked privileged.
``goals=counts`` is the reference's goal form instead of the end state: how many times the person makes
each (object, destination) move in the episode, in count bins {0, 1, 2, 3+}, one softmax per predicate
(so a goal may hold several destinations of one object, and a repeated object does not cut the episode).

What it sees: the events with their actor, the arrangement and the time (and, with
``episodes=labels`` only, the activity labels).
"""

from __future__ import annotations

import difflib
import math
import time
from dataclasses import dataclass, fields
from typing import Any, ClassVar, Mapping, Sequence

import numpy as np

from ..errors import UsageError
from ..sim.events import ROBOT, USER, DayLog, Event, View
from .base import RobotContext
from .predict import CheckpointFieldError, DayTrace, PredictiveRobot, Rollout, parse_options

EPISODE_RULES = ("gap", "labels")
GOAL_FORMS = ("end_state", "counts")
COUNT_BINS = 4  # goals=counts: a predicate's count in the episode, 0, 1, 2 or 3+ (the reference's n_counts)
NO_ACTIVITY = ("idle", "unknown", "")
REACTION_WINDOW = 20  # minutes: a person's move returning a robot placement this soon is an undo (the reference's)
CLOCK_PERIODS = (1440.0, 720.0, 360.0, 180.0)


# ``--robot-opt preset=NAME``: the values a preset changes from the dataclass defaults (as GAP's PRESETS).
# "harness" is the reference harness's NOPA cell (Maithili/GAP at commit 1e223a6e35be:
# run_benchmark_nopa.sh, config/base.yaml robot.nopa, agents/robot_policy_nopa.py); docs/baselines-harness.md
# maps every value to its flag or file.
PRESETS: dict[str, dict[str, Any]] = {
    "shipped": {},
    "harness": {
        "w_m": 5.0,  # policy.w_m: 5.0 (run_benchmark_nopa.sh)
        "lm_units": "steps",  # policy.lm_units: steps (the predicate's position in the particle's plan)
        "L_max": 100.0,  # policy.L_max: 100, L_M of a predicate beyond the plan's first T_prop steps
        "lm_reduce": "min",  # L_M = min over the particles that hold the predicate
        "L_H": 1.0,  # L_H == 1 for every edge (their _value)
        "episodes": "labels",  # task_episodes: true (GT activity segments): PRIVILEGED
        "replenish": False,  # particles are resampled only when every one is rejected (or after T_prop steps)
        "hidden": 256,  # a larger goal network (theirs ~279k parameters) ...
        "weighted": True,  # ... trained with a weighted cross-entropy
        "plan_order_gate": True,  # policy.plan_order_gate: true (one edge per object, gated before "already there")
        "goals": "counts",  # model/nopa_gpn.py: per-predicate count bins of the realised moves, not an end state
    },
}


@dataclass
class NopaConfig:
    """NOPA's options (``--robot-opt key=value``).

    Where each default comes from: ``K``, ``T_prop``, ``w_r``, ``w_c``, ``max_moves`` and
    ``sigma_floor`` are the reference's (DESIGN §10a.5); ``min_value`` = 0 is NOPA's value of not
    helping; ``L_max`` = 6 ticks is the 60-minute window of the other robots (set, not tuned).
    ``episode_gap`` and ``w_m`` were chosen on generated tuning households (generator seed 0,
    households g0000-g0004, 40 days; ``benchmarks/nopa_tuning.py``, docs/nopa.md "Defaults"); the
    network's size and training counts so that a retraining takes seconds. None was chosen on the A–C
    closed-loop figures.
    """

    PRESETS: ClassVar[Mapping[str, Mapping[str, Any]]] = PRESETS
    preset: str = "shipped"  # which preset the other values started from (PRESETS)
    episodes: str = "gap"  # gap: our idle-gap rule; labels: the data set's activity labels (privileged ablation)
    episode_gap: int = 1  # idle ticks (no move of the person) that close an episode (tuned: 1 of 1, 2, 3)
    K: int = 20  # particles (the reference's K)
    T_prop: int = 15  # plan prefix checked by rejection; resample after this many observed steps (reference)
    w_r: float = 1.0  # weight of the effort saved
    w_c: float = 1.0  # weight of the helper's cost; inert here: L_H is the same for every move (as in the reference)
    w_m: float = 0.25  # weight of the disturbance ΔD (off / back to the episode-start place; tuned, reference 5)
    min_value: float = 0.0  # act only when V exceeds this (NOPA's idle action has value 0)
    L_max: float = 6.0  # cap on L_M, in ticks (beyond the plan's horizon, as NOPA's L_max)
    # L_M's unit: "ticks" until the particle expects the person to make the move (ours); "steps": the predicate's
    # position in the particle's plan, 1 for its next step, L_max beyond the first T_prop (the reference's)
    lm_units: str = "ticks"
    lm_reduce: str = "mean"  # over the particles that hold the predicate: "mean" (ours) or "min" (the reference's)
    L_H: float = 0.0  # the helper's cost to reach the edge (0: our robot's move lands first; the reference's 1)
    weighted: bool = False  # goal network loss: weight each target column by its inverse frequency
    restore: bool = True  # candidate edges that put back the robot's own placements no particle wants
    replenish: bool = True  # refill rejected particles with fresh proposals (false: only when all are rejected)
    hold: bool = False  # never move the robot's own placement again (but to put it back) until the person has
    # touched it: a guard against self-churn that NOPA does not have (off: docs/nopa.md measures both)
    # one candidate edge per object: the destination some particle plans earliest (the smallest sampled arrival),
    # and none when the object is already there (the reference's plan-order gate, which runs before its "already
    # at the destination" filter: a placement the robot made stays every particle's earliest predicate until the
    # person makes the move, so the object is not moved on to another particle's destination). Off (ours): every
    # (object, destination) of the particles is a candidate
    plan_order_gate: bool = False
    # the goal's form: "end_state" (ours: where each object ends the episode, one softmax per object, a person's
    # second move of an object opens a new episode); "counts" (the reference's: how often the person makes each
    # (object, destination) move in the episode, 4 count bins, one softmax per predicate, no repeat cut)
    goals: str = "end_state"
    max_moves: int = 1  # subgoals per tick (NOPA's Alg. 3: one)
    sigma_floor: float = 20.0  # minutes, floor of a predicate's arrival-time spread (the reference's)
    hidden: int = 96  # width of the goal proposal network's two hidden layers
    epochs: int = 40  # cap; early stopping on the newest tenth of the days ends training first
    patience: int = 4
    lr: float = 3e-3
    batch: int = 256  # rows (one per tick) per step
    threads: int = 1
    checkpoint: str = ""  # load a trained model from this file (written by save=)
    save: str = ""  # write the model to this file after every training round

    def check(self) -> None:
        if self.episodes not in EPISODE_RULES:
            hint = difflib.get_close_matches(self.episodes, EPISODE_RULES, n=1)
            raise UsageError(f"nopa option episodes={self.episodes!r}: choose gap or labels"
                             + (f" (did you mean {hint[0]!r}?)" if hint else ""))
        for name in ("K", "T_prop", "max_moves", "hidden", "epochs", "batch", "episode_gap"):
            if getattr(self, name) < 1:
                raise UsageError(f"nopa option {name}={getattr(self, name)!r}: must be >= 1")
        if self.patience < 0 or self.threads < 0:
            raise UsageError("nopa options patience and threads: must be >= 0")
        for name in ("w_r", "w_c", "w_m", "sigma_floor"):
            if getattr(self, name) < 0:
                raise UsageError(f"nopa option {name}={getattr(self, name)!r}: must be >= 0")
        if self.goals not in GOAL_FORMS:
            raise UsageError(f"nopa option goals={self.goals!r}: choose end_state or counts")
        if self.lm_units not in ("ticks", "steps") or self.lm_reduce not in ("mean", "min"):
            raise UsageError(f"nopa options lm_units={self.lm_units!r}, lm_reduce={self.lm_reduce!r}: choose "
                             "ticks|steps and mean|min")
        if self.L_H < 0:
            raise UsageError(f"nopa option L_H={self.L_H!r}: must be >= 0")
        if not self.lr > 0 or not self.L_max > 0:
            raise UsageError(f"nopa options lr={self.lr!r}, L_max={self.L_max!r}: must be > 0")


def parse_nopa_options(options: Mapping[str, Any]) -> NopaConfig:
    """Typed options; an unknown key names its nearest known one."""
    known = [f.name for f in fields(NopaConfig)]
    for key in options:
        if key not in known:
            hint = difflib.get_close_matches(key, known, n=1)
            raise UsageError(f"unknown robot 'nopa' option {key!r}"
                             + (f" (did you mean {hint[0]!r}?)" if hint else f" (known: {', '.join(known)})"))
    return parse_options(NopaConfig, options, "nopa")


# --------------------------------------------------------------------------------------------
# Episodes


@dataclass
class Episode:
    start: int  # tick at which it opened
    s0: np.ndarray  # [O] parents when it opened
    label: str = ""
    user_moved: set | None = None
    end: np.ndarray | None = None  # [O] parents when it closed
    arrival: dict | None = None  # obj -> tick of the move that put it where it ended
    first_user: int | None = None  # tick of the person's first move in it
    move_ticks: dict | None = None  # (obj, dst) -> the ticks of the person's moves in it (evidence only)

    @property
    def moves(self) -> dict[tuple[int, int], int]:
        """(obj, dst) -> how many times the person made that move in it."""
        return {key: len(ticks) for key, ticks in self.move_ticks.items()}

    def goal(self) -> dict[int, int]:
        """Object index -> destination, for every object whose end place differs from its start place."""
        assert self.end is not None
        return {int(i): int(self.end[i]) for i in np.flatnonzero(self.end != self.s0)}


class EpisodeTracker:
    """Our episode rule, run the same way on past days (training) and online (acting).

    ``before_act(t)`` is called when the robot acts at tick ``t`` (it has seen everything up to
    ``t - dt``); ``apply(t, events)`` afterwards with the events of tick ``t`` (robot's first).
    """

    def __init__(self, index: Mapping[int, int], start: np.ndarray, dt: int, day_start: int, rule: str, gap: int,
                 labels: Sequence[str] | None = None, cut_repeats: bool = True):
        self.index, self.dt, self.day_start, self.rule, self.gap = index, dt, day_start, rule, gap
        self.cut_repeats = cut_repeats  # a person's second move of an object opens a new episode
        self.labels = labels
        self.state = start.copy()
        self.episodes: list[Episode] = []
        self.last_user: int | None = None
        self.robot_placed: dict[int, tuple[int, int]] = {}  # obj index -> (tick, where it was before)
        self.undos = 0
        self._open(day_start, "")

    def _label(self, t: int) -> str:
        if not self.labels:
            return ""
        k = min(max((t - self.day_start) // self.dt, 0), len(self.labels) - 1)
        return self.labels[k] or ""

    def _open(self, t: int, label: str) -> None:
        if self.episodes:
            self._close()
        self.episodes.append(Episode(t, self.state.copy(), label, set(), None, {}, move_ticks={}))

    def _close(self) -> None:
        ep = self.episodes[-1]
        ep.end = self.state.copy()

    @property
    def current(self) -> Episode:
        return self.episodes[-1]

    def before_act(self, t: int) -> bool:
        """Open a new (still empty) episode if the current one has ended by now; True if it did."""
        ep = self.current
        if self.rule == "labels":
            lab = self._label(t)
            if lab not in NO_ACTIVITY and lab != ep.label and (ep.user_moved or ep.label):
                self._open(t, lab)
                return True
            if lab not in NO_ACTIVITY and not ep.label:
                ep.label = lab
            return False
        if ep.user_moved and self.last_user is not None and t - self.last_user > self.gap * self.dt:
            self._open(t, "")
            return True
        return False

    def is_undo(self, e: Event) -> bool:
        i = self.index.get(e.obj)
        placed = self.robot_placed.get(i) if i is not None else None
        return placed is not None and e.t - placed[0] <= REACTION_WINDOW and e.dst == placed[1]

    def apply(self, t: int, events: Sequence[Event]) -> tuple[list[tuple[int, int]], bool]:
        """Apply tick ``t``'s events; returns the person's moves that are evidence ((obj idx, dst) pairs)
        and whether a new episode opened (a person's second move of an object in one episode)."""
        evidence: list[tuple[int, int]] = []
        opened = False
        for e in events:
            i = self.index.get(e.obj)
            if i is None:
                continue
            if e.actor == ROBOT:
                self.robot_placed[i] = (e.t, int(e.src))
                self.state[i] = e.dst
                continue
            if self.is_undo(e):
                self.undos += 1
                self.robot_placed.pop(i, None)
                self.state[i] = e.dst
                continue
            self.robot_placed.pop(i, None)
            ep = self.current
            if self.cut_repeats and i in ep.user_moved and not opened:
                self._open(t, ep.label if self.rule == "labels" else "")
                opened = True
                ep = self.current
            ep.user_moved.add(i)
            if ep.first_user is None:
                ep.first_user = t
            self.state[i] = e.dst
            ep.arrival[i] = t
            self.last_user = t
            key = (i, int(e.dst))
            ep.move_ticks.setdefault(key, []).append(t)
            evidence.append(key)
        for i in np.flatnonzero(self.state != self.current.s0):  # robot-made changes arrive too
            self.current.arrival.setdefault(int(i), t)
        return evidence, opened

    def finish(self) -> list[Episode]:
        self._close()
        return self.episodes


# --------------------------------------------------------------------------------------------
# The goal proposal network


class Vocabulary:
    """Predicates (object index, destination) seen in training goals, grouped by object."""

    def __init__(self, predicates: Sequence[tuple[int, int]], n_objects: int):
        self.predicates = sorted(set((int(o), int(d)) for o, d in predicates))
        self.pid = {p: k for k, p in enumerate(self.predicates)}
        self.objects = sorted({o for o, _ in self.predicates})  # object indices with a column group
        self.group_of_obj = {o: g for g, o in enumerate(self.objects)}
        self.P, self.G = len(self.predicates), len(self.objects)
        # columns: P predicate columns, then one "unchanged" column per group
        self.col_group = np.array([self.group_of_obj[o] for o, _ in self.predicates] + list(range(self.G)),
                                  dtype=np.int64)
        self.p_obj = np.array([o for o, _ in self.predicates], dtype=np.int64)
        self.p_dst = np.array([d for _, d in self.predicates], dtype=np.int64)
        self.n_objects = n_objects

    def features(self, s0: np.ndarray, st: np.ndarray) -> np.ndarray:
        """[R, 2P] Δs: each predicate true now, true at the episode's start."""
        return np.concatenate([(st[:, self.p_obj] == self.p_dst), (s0[:, self.p_obj] == self.p_dst)],
                              axis=1).astype(np.float32)

    def count_features(self, s0: np.ndarray, so_far: Sequence[Mapping[tuple[int, int], int]]) -> np.ndarray:
        """goals=counts: [R, P·(C+1)] per predicate the one-hot of its count so far in the episode and whether it
        held at s0 (the reference's encode_gpn_input without its clock, which ``time_features`` gives)."""
        out = np.zeros((len(so_far), self.P, COUNT_BINS + 1), dtype=np.float32)
        counts = self.count_matrix(so_far)
        np.put_along_axis(out, counts[:, :, None], 1.0, axis=2)
        out[:, :, COUNT_BINS] = s0[:, self.p_obj] == self.p_dst
        return out.reshape(len(so_far), -1)

    def count_matrix(self, counts: Sequence[Mapping[tuple[int, int], int]]) -> np.ndarray:
        """[R, P] each predicate's count, clipped to the last bin (3+); moves outside the vocabulary are dropped."""
        out = np.zeros((len(counts), self.P), dtype=np.int64)
        for r, c in enumerate(counts):
            for key, n in c.items():
                k = self.pid.get(key)
                if k is not None:
                    out[r, k] = min(n, COUNT_BINS - 1)
        return out

    def targets(self, goals: Sequence[Mapping[int, int]]) -> np.ndarray:
        """[R, G] column index of each object's end state (its "unchanged" column if not in the vocabulary)."""
        out = np.empty((len(goals), self.G), dtype=np.int64)
        out[:] = self.P + np.arange(self.G)
        for r, g in enumerate(goals):
            for o, d in g.items():
                k = self.pid.get((o, d))
                if k is not None:
                    out[r, self.group_of_obj[o]] = k
        return out


def time_features(t: np.ndarray, since: np.ndarray, n_user: np.ndarray) -> np.ndarray:
    """Clock (sines over 24, 12, 6, 3 h), hours since the episode opened, and whether the person has begun."""
    t = np.asarray(t, dtype=np.float32)
    ang = 2 * math.pi * t[:, None] / np.array(CLOCK_PERIODS, dtype=np.float32)
    return np.concatenate([np.sin(ang), np.cos(ang), np.minimum(np.asarray(since, np.float32)[:, None] / 60.0, 4.0),
                           (np.asarray(n_user)[:, None] > 0).astype(np.float32),
                           np.minimum(np.asarray(n_user, np.float32)[:, None] / 4.0, 2.0)], axis=1)


N_TIME = 2 * len(CLOCK_PERIODS) + 3


def _gpn(n_in: int, n_out: int, hidden: int):
    import torch.nn as nn

    return nn.Sequential(nn.Linear(n_in, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(),
                         nn.Linear(hidden, n_out))


def group_log_softmax(logits, mask, col_group, n_groups: int):
    """Log-softmax within each object's columns; masked columns (predicates true at s0) get -inf."""
    import torch

    logits = logits.masked_fill(mask, float("-inf"))
    B = logits.shape[0]
    idx = torch.as_tensor(col_group).expand(B, -1)
    m = torch.full((B, n_groups), float("-inf")).scatter_reduce(1, idx, logits.detach(), "amax", include_self=True)
    shifted = logits - m.gather(1, idx)
    s = torch.zeros((B, n_groups)).scatter_add(1, idx, shifted.exp())
    return shifted - s.log().gather(1, idx)


# --------------------------------------------------------------------------------------------
# The robot


@dataclass
class Particle:
    goal: dict  # end_state: obj index -> destination (the unmet and the met part); counts: (obj, dst) -> count
    tau: dict[tuple[int, int], float]  # (obj, dst) -> sampled arrival (minutes) of each unmet predicate
    prefix: set  # (obj, dst) of the first T_prop unmet predicates, by tau


class NopaRobot(PredictiveRobot):
    name = "nopa"
    architecture_fields = ("hidden", "episodes", "episode_gap", "goals")

    def __init__(self, ctx: RobotContext):
        super().__init__(ctx)
        self.cfg = self.act_cfg = parse_nopa_options(ctx.options)
        from .graphnet import set_torch_threads

        set_torch_threads(self.cfg.threads)
        self.privileged = self.cfg.episodes == "labels"
        self.counts = self.cfg.goals == "counts"
        self.labels: dict[int, Sequence[str]] = {}
        if self.privileged:
            if ctx.privileged_days is None:
                raise UsageError("nopa option episodes=labels needs the data set's activity labels, which only the "
                                 "experiment runner provides (privileged_days); it is an ablation")
            self.labels = {d.index: d.activity for d in ctx.privileged_days}
        self.rng = np.random.default_rng(ctx.seed)
        self.days: list[tuple[int, np.ndarray, tuple[Event, ...]]] = []  # (day, start arrangement, events)
        self.vocab: Vocabulary | None = None
        self.net = None
        self.clock: dict[int, tuple[float, float]] = {}  # pid -> (mean, sd) minutes after the person's first move
        self.train_log: list[dict] = []
        self.stats = {"resample": {}, "oov": 0, "undo": 0, "rejected_particles": 0, "emitted": {"goal": 0,
                                                                                                 "restore": 0}}
        self._tracker: EpisodeTracker | None = None
        self._particles: list[Particle] = []
        self._steps = 0
        self._need: str | None = "day_start"
        self._prepared_t: int | None = None
        self._mine: dict[int, int] = {}  # obj index -> dst: the robot's placements in the current episode
        if self.cfg.checkpoint:
            self.load_checkpoint(self.cfg.checkpoint)

    # -- checkpoints ------------------------------------------------------------------------
    def checkpoint_state(self) -> dict[str, Any]:
        assert self.vocab is not None and self.net is not None
        return {"predicates": [list(p) for p in self.vocab.predicates], "net": self.net.state_dict(),
                "clock": {int(k): [float(v[0]), float(v[1])] for k, v in self.clock.items()},
                "training": self.train_log}

    def load_checkpoint_state(self, state: Mapping[str, Any]) -> None:
        preds = state["predicates"]
        O = len(self.objects)
        if not isinstance(preds, list) or not all(isinstance(p, list) and len(p) == 2 for p in preds):
            raise CheckpointFieldError("predicates", "must be a list of [object index, destination] pairs")
        if any(not 0 <= int(o) < O or int(d) not in self.household.nodes for o, d in preds):
            raise CheckpointFieldError("predicates", "names an object or destination this household does not have")
        vocab = Vocabulary([tuple(p) for p in preds], O)
        net = _gpn(*self._net_shape(vocab), self.cfg.hidden)
        net.load_state_dict(state["net"])
        clock = {int(k): (float(v[0]), float(v[1])) for k, v in dict(state["clock"]).items()}
        if set(clock) != set(range(vocab.P)):
            raise CheckpointFieldError("clock", "must give an arrival prior for every predicate")
        self.vocab, self.net, self.clock = vocab, net.eval(), clock
        self.train_log = list(state.get("training", []))

    def _net_shape(self, vocab: Vocabulary) -> tuple[int, int]:
        """(inputs, outputs) of the goal network for this goal form."""
        if self.counts:
            return vocab.P * (COUNT_BINS + 1) + N_TIME, vocab.P * COUNT_BINS
        return 2 * vocab.P + N_TIME, vocab.P + vocab.G

    # -- data -----------------------------------------------------------------------------
    def _replay(self, day: int, start: np.ndarray, events: Sequence[Event]) -> tuple[list[Episode], list[tuple]]:
        """Run the episode rule over a past day: its episodes and one row per tick
        (episode number, s0, state, tick, minutes since the episode opened, person's moves in it, and with
        goals=counts their counts so far by predicate)."""
        info = self.household
        tr = EpisodeTracker(self.builder.index, start, info.dt, info.day_start, self.cfg.episodes,
                            self.cfg.episode_gap, self.labels.get(day), cut_repeats=not self.counts)
        by_t: dict[int, list[Event]] = {}
        for e in events:
            by_t.setdefault(e.t, []).append(e)
        rows = []
        for t in info.ticks:
            tr.before_act(t)
            ep = tr.current
            rows.append((len(tr.episodes) - 1, ep.s0, tr.state.copy(), t, t - ep.start, len(ep.user_moved),
                         ep.moves if self.counts else None))  # goals=counts: the counts so far
            tr.apply(t, by_t.get(t, ()))
        return tr.finish(), rows

    def fit(self, traces: Sequence[DayTrace], warm: bool) -> None:
        import torch

        from .graphnet import set_torch_threads

        set_torch_threads(self.cfg.threads)
        t0 = time.perf_counter()
        cfg = self.cfg
        O = len(self.objects)
        day_rows, preds, arrivals = [], set(), {}
        for day, start, events in self.days:
            eps, rows = self._replay(day, start, events)
            goals = [ep.moves if self.counts else ep.goal() for ep in eps]
            for ep, g in zip(eps, goals):
                # arrival as an offset from the person's first move of the episode (the reference's
                # task-relative clock): a routine's order is steadier than its time of day
                ref = ep.first_user if ep.first_user is not None else ep.start
                if self.counts:  # every realised move of a predicate is a sample of its arrival
                    for key, ticks in ep.move_ticks.items():
                        preds.add(key)
                        arrivals.setdefault(key, []).extend(max(t - ref, 0) for t in ticks)
                    continue
                for o, dst in g.items():
                    preds.add((o, dst))
                    arrivals.setdefault((o, dst), []).append(max(ep.arrival.get(o, ref) - ref, 0))
            day_rows.append((rows, goals))
        if not preds:
            self.train_log.append({"days": len(self.days), "predicates": 0, "note": "no goals yet"})
            return
        vocab = Vocabulary(sorted(preds), O)
        clock = {}
        for k, p in enumerate(vocab.predicates):
            ts = np.array(arrivals[p], dtype=np.float64)
            sd = float(ts.std(ddof=1)) if len(ts) > 1 else 0.0
            clock[k] = (float(ts.mean()), max(sd, cfg.sigma_floor))

        def tensors(chunk):
            rows = [r for rs, _ in chunk for r in rs]
            goals = [gs[r[0]] for rs, gs in chunk for r in rs]
            s0 = np.stack([r[1] for r in rows])
            st = np.stack([r[2] for r in rows])
            tf = time_features(np.array([r[3] for r in rows]), np.array([r[4] for r in rows]),
                               np.array([r[5] for r in rows]))
            if self.counts:  # no mask: a predicate true at s0 can still be made later in the episode
                x = np.concatenate([vocab.count_features(s0, [r[6] for r in rows]), tf], axis=1)
                return (torch.from_numpy(x), torch.zeros((len(rows), 0), dtype=torch.bool),
                        torch.from_numpy(vocab.count_matrix(goals)))
            x = np.concatenate([vocab.features(s0, st), tf], axis=1)
            mask = np.concatenate([s0[:, vocab.p_obj] == vocab.p_dst, np.zeros((len(rows), vocab.G), bool)], axis=1)
            return torch.from_numpy(x), torch.from_numpy(mask), torch.from_numpy(vocab.targets(goals))

        n_val = max(1, len(day_rows) // 10) if len(day_rows) > 1 else 0
        x, mask, y = tensors(day_rows[:len(day_rows) - n_val] if n_val else day_rows)
        xv, maskv, yv = tensors(day_rows[len(day_rows) - n_val:]) if n_val else (x, mask, y)
        seed = self.ctx.seed * 1000 + len(self.days)
        torch.manual_seed(seed)
        gen = torch.Generator().manual_seed(seed)
        net = _gpn(*self._net_shape(vocab), cfg.hidden)
        opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)

        col_w = None
        if cfg.weighted and self.counts:  # inverse frequency of each count bin (the reference's count_bin_weights)
            counts = torch.bincount(y.reshape(-1), minlength=COUNT_BINS).float()
            col_w = torch.where(counts > 0, counts.sum() / (counts.clamp(min=1) * COUNT_BINS), torch.ones_like(counts))
        elif cfg.weighted:  # inverse frequency of each target column in the training rows, mean weight 1
            counts = torch.bincount(y.reshape(-1), minlength=vocab.P + vocab.G).float()
            col_w = torch.where(counts > 0, counts.sum() / (counts.clamp(min=1) * int((counts > 0).sum())),
                                torch.zeros_like(counts))

        def nll(xb, mb, yb):
            if self.counts:  # one softmax over the count bins per predicate
                logits = net(xb).view(len(xb) * vocab.P, COUNT_BINS)
                return torch.nn.functional.cross_entropy(logits, yb.reshape(-1), weight=col_w)
            logp = group_log_softmax(net(xb), mb, vocab.col_group, vocab.G).gather(1, yb)
            if col_w is None:
                return -logp.mean()
            w = col_w[yb]
            return -(logp * w).sum() / w.sum().clamp(min=1e-9)

        best, best_state, since, epochs = float("inf"), None, 0, 0
        for epoch in range(cfg.epochs):
            net.train()
            order = torch.randperm(len(x), generator=gen)
            for b in range(0, len(order), cfg.batch):
                sel = order[b:b + cfg.batch]
                loss = nll(x[sel], mask[sel], y[sel])
                opt.zero_grad()
                loss.backward()
                opt.step()
            net.eval()
            with torch.no_grad():
                v = float(nll(xv, maskv, yv))
            epochs = epoch + 1
            if v < best - 1e-4:
                best, best_state, since = v, {k: t.detach().clone() for k, t in net.state_dict().items()}, 0
            else:
                since += 1
                if since > cfg.patience:
                    break
        if best_state is not None:
            net.load_state_dict(best_state)
        self.vocab, self.net, self.clock = vocab, net.eval(), clock
        n_eps = sum(len(gs) for _, gs in day_rows)
        self.train_log.append({"days": len(self.days), "episodes": n_eps, "predicates": vocab.P,
                               "rows": int(len(x) + (len(xv) if n_val else 0)), "epochs": epochs,
                               "val_nll": round(best, 4), "seconds": round(time.perf_counter() - t0, 2)})

    # -- robot protocol --------------------------------------------------------------------
    def start_day(self, day: int, arrangement: Mapping[int, int | None]) -> None:
        super().start_day(day, arrangement)
        if self.privileged and day not in self.labels:
            raise UsageError(f"nopa episodes=labels: no activity labels for day {day}")
        self._tracker = EpisodeTracker(self.builder.index, self._start_state, self.household.dt,
                                       self.household.day_start, self.cfg.episodes, self.cfg.episode_gap,
                                       self.labels.get(day), cut_repeats=not self.counts)
        self._particles, self._steps, self._need, self._prepared_t, self._mine = [], 0, "day_start", None, {}

    def end_of_day(self, log: DayLog) -> None:
        super().end_of_day(log)
        # the day's own start: under a protocol that carries the world over, days do not start alike
        self.days.append((log.day, self._start_state.copy(), tuple(log.events)))
        if self._tracker is not None:
            self.stats["undo"] += self._tracker.undos

    def observe(self, t: int, events: Sequence[Event]) -> None:
        super().observe(t, events)
        if self._tracker is None:
            return
        if self._prepared_t != t and self._tracker.before_act(t):  # a tick it did not act in (warm-up)
            self._new_episode("episode")
        evidence, opened = self._tracker.apply(t, events)
        for e in events:
            i = self.builder.index.get(e.obj)
            if i is not None and e.actor == USER:
                self._mine.pop(i, None)  # the person has taken over: no longer the robot's to put back
        if opened:
            self._new_episode("repeat")
            return
        if self.vocab is None:
            return
        for i, d in evidence:
            if (i, d) not in self.vocab.pid:
                self.stats["oov"] += 1
                continue
            self._steps += 1
            alive = [p for p in self._particles if (i, d) in p.prefix]
            self.stats["rejected_particles"] += len(self._particles) - len(alive)
            self._particles = alive
            for p in self._particles:
                p.tau.pop((i, d), None)
                p.prefix.discard((i, d))
        for p in self._particles:
            self._refresh_prefix(p)
        if not self._particles:
            self._need = self._need or "empty"
        elif self._steps >= self.cfg.T_prop:
            self._need = self._need or "horizon"
        elif len(self._particles) < self.cfg.K and self.cfg.replenish:
            self._need = self._need or "replenish"

    def _new_episode(self, reason: str) -> None:
        self._particles, self._steps, self._mine = [], 0, {}
        self._need = reason

    def _prepare(self, t: int, state: np.ndarray) -> None:
        """Bring the belief to tick ``t``: the episode rule, then a new particle set where one is due."""
        if self._prepared_t == t:
            return
        self._prepared_t = t
        if self._tracker.before_act(t):
            self._new_episode("episode")
        if self._need and self.net is not None:
            self._resample(t, state)

    def _goal_probs(self, t: int, state: np.ndarray) -> np.ndarray:
        import torch

        v, ep = self.vocab, self._tracker.current
        s0, st = ep.s0[None], state[None]
        tf = time_features(np.array([t]), np.array([t - ep.start]), np.array([len(ep.user_moved)]))
        if self.counts:  # [P, C]: each predicate's count-bin distribution
            x = np.concatenate([v.count_features(s0, [ep.moves]), tf], axis=1)
            with torch.inference_mode():
                logits = self.net(torch.from_numpy(x)).view(v.P, COUNT_BINS)
                return torch.softmax(logits, dim=-1).numpy().astype(np.float64)
        x = np.concatenate([v.features(s0, st), tf], axis=1)
        mask = np.concatenate([s0[:, v.p_obj] == v.p_dst, np.zeros((1, v.G), bool)], axis=1)
        with torch.inference_mode():
            logp = group_log_softmax(self.net(torch.from_numpy(x)), torch.from_numpy(mask), v.col_group, v.G)
        return logp.exp()[0].numpy().astype(np.float64)

    def _resample(self, t: int, state: np.ndarray) -> None:
        """K new particles, or (``replenish``) new ones in place of the rejected, drawn from q(g | s0, st)."""
        reason, self._need = self._need, None
        self.stats["resample"][reason] = self.stats["resample"].get(reason, 0) + 1
        keep = self._particles if reason == "replenish" else []
        v = self.vocab
        probs = self._goal_probs(t, state)
        if self.counts:
            self._resample_counts(t, probs, keep)
            return
        # one categorical draw per object over its columns (destinations, then "unchanged")
        cols_of = [np.flatnonzero(v.col_group == g) for g in range(v.G)]
        draws = []
        for g, cols in enumerate(cols_of):
            p = probs[cols]
            s = p.sum()
            p = p / s if s > 0 else np.full(len(cols), 1.0 / len(cols))
            draws.append(cols[self.rng.choice(len(cols), size=self.cfg.K, p=p)])
        self._particles = list(keep)
        ep = self._tracker.current
        for k in range(self.cfg.K - len(keep)):
            goal = {}
            for g in range(v.G):
                c = int(draws[g][k])
                if c < v.P:
                    goal[int(v.p_obj[c])] = int(v.p_dst[c])
            # what the person did in this episode is part of the goal (a goal may not contradict it)
            for i in ep.user_moved:
                goal[i] = int(state[i])
            tau = {}
            ref = ep.first_user if ep.first_user is not None else t  # not begun yet: as if beginning now
            for o, d in goal.items():
                if state[o] == d:
                    continue
                mu, sd = self.clock.get(v.pid.get((o, d), -1), (0.0, self.cfg.sigma_floor))
                tau[(o, d)] = ref + self._truncated(mu, sd, float(t - ref))
            p = Particle(goal, tau, set())
            self._refresh_prefix(p)
            self._particles.append(p)
        if not keep:
            self._steps = 0

    def _resample_counts(self, t: int, probs: np.ndarray, keep: list[Particle]) -> None:
        """goals=counts: each new particle draws every predicate's count from its own softmax (at least what the
        person has already done of it in this episode); its plan is the predicates it still lacks, each with an
        arrival drawn from its clock prior, including those already true now (the reference's _make_plan)."""
        v, ep = self.vocab, self._tracker.current
        so_far = v.count_matrix([ep.moves])[0]
        n_new = self.cfg.K - len(keep)
        cum = probs.cumsum(axis=1)
        u = self.rng.random((n_new, v.P))
        draws = np.minimum((u[:, :, None] > cum[None, :, :]).sum(axis=2), COUNT_BINS - 1)
        draws = np.maximum(draws, so_far[None, :])
        ref = ep.first_user if ep.first_user is not None else t  # not begun yet: as if beginning now
        self._particles = list(keep)
        for k in range(n_new):
            goal, tau = {}, {}
            for c in np.flatnonzero(draws[k]):
                key = v.predicates[c]
                goal[key] = int(draws[k, c])
                if draws[k, c] > so_far[c]:
                    mu, sd = self.clock.get(int(c), (0.0, self.cfg.sigma_floor))
                    tau[key] = ref + self._truncated(mu, sd, float(t - ref))
            p = Particle(goal, tau, set())
            self._refresh_prefix(p)
            self._particles.append(p)
        if not keep:
            self._steps = 0

    def _refresh_prefix(self, p: Particle) -> None:
        p.prefix = set(sorted(p.tau, key=lambda key: p.tau[key])[:self.cfg.T_prop])

    def _truncated(self, mu: float, sd: float, low: float) -> float:
        """A draw of N(mu, sd) truncated below at ``low`` (inverse CDF)."""
        from statistics import NormalDist

        nd = NormalDist(mu, sd)
        a = nd.cdf(low)
        if a > 1 - 1e-9:
            return low + self.rng.exponential(sd / 4)
        return nd.inv_cdf(min(a + (1 - a) * float(self.rng.random()), 1 - 1e-12))

    def candidates(self, t: int, state: np.ndarray) -> list[tuple[float, int, int, str, float, float]]:
        """(V, object index, destination, kind, p(e), L_M) of every candidate subgoal, best first."""
        cfg, ep = self.cfg, self._tracker.current
        n = len(self._particles)
        if not n:
            return []
        support: dict[tuple[int, int], int] = {}
        lm: dict[tuple[int, int], float] = {}
        first: dict[int, tuple[float, int]] = {}  # object -> (earliest planned arrival, its destination)
        steps = cfg.lm_units == "steps"
        for p in self._particles:
            rank = {k: r for r, k in enumerate(sorted(p.tau, key=lambda k: p.tau[k]))} if steps else {}
            for key, tau in p.tau.items():
                o = key[0]
                if tau < first.get(o, (math.inf, -1))[0]:
                    first[o] = (tau, key[1])
                support[key] = support.get(key, 0) + 1
                if steps:  # the predicate's plan step (1 = next), L_max beyond the checked prefix
                    v = float(rank[key] + 1) if rank[key] < cfg.T_prop else cfg.L_max
                else:  # ticks until the person is expected to have made it, this tick counting as one
                    v = max(tau - t, 0.0) / self.household.dt + 1.0
                if cfg.lm_reduce == "min":
                    lm[key] = min(lm.get(key, math.inf), v)
                else:
                    lm[key] = lm.get(key, 0.0) + v
        out = []
        held = self._tracker.robot_placed if cfg.hold else {}
        gate = cfg.plan_order_gate
        for (o, d), c in support.items():
            if (gate and first[o][1] != d) or state[o] == d or o in held:
                continue
            # L_M: the mean (or the minimum) over the particles that hold e
            p_e, l_m = c / n, (lm[(o, d)] if cfg.lm_reduce == "min" else lm[(o, d)] / c)
            dd = 1.0 if state[o] == ep.s0[o] else (-1.0 if d == ep.s0[o] else 0.0)
            out.append((self._value(p_e, l_m, dd), o, d, "goal", p_e, l_m))
        if cfg.restore:
            wanted = {o for (o, _d) in support}
            for o, d in self._mine.items():
                if state[o] == d and o not in wanted and state[o] != ep.s0[o]:
                    out.append((self._value(1.0, 0.0, -1.0), o, int(ep.s0[o]), "restore", 1.0, 0.0))
        out.sort(key=lambda c: (-c[0], c[1]))
        return out

    def _value(self, p_e: float, l_m: float, dd: float) -> float:
        """V = w_r·p(e)·|L_M − L_H|+ − w_c·L_H − w_m·ΔD. L_H = 0 by default: in our loop the robot's move lands before
        the person's turn in the same tick and costs no travel, so help never loses the race that |·|+
        guards against, and the helper-cost term is the same for every move (w_c is inert, as in the
        reference, where L_H ≡ 1)."""
        cfg = self.cfg
        l_h = cfg.L_H
        return cfg.w_r * p_e * max(0.0, min(l_m, cfg.L_max) - l_h) - cfg.w_c * l_h - cfg.w_m * dd

    def act(self, t: int, view: View) -> Sequence[Any]:
        if self.net is None or self._tracker is None:
            return ()
        state = self.builder.state_of(view.arrangement)
        self._prepare(t, state)
        moves = []
        used: set[int] = set()
        for v, o, d, kind, _p, _l in self.candidates(t, state):
            if len(moves) >= self.cfg.max_moves or v <= self.cfg.min_value:
                break
            obj = self.objects[o]
            if o in used or self._is_inside(view.arrangement, d, obj) or d not in self.household.nodes:
                continue
            used.add(o)
            moves.append(view.move(obj, d, tag=self.name))
            self.stats["emitted"][kind] += 1
            if kind == "goal":
                self._mine[o] = d
            else:
                self._mine.pop(o, None)
        return moves

    def rollout(self, t: int, today: np.ndarray, current: np.ndarray, horizon: int) -> Rollout:
        """What the belief says happens next: each object goes to its best-supported unmet predicate at the
        tick its earliest particle expects, with p(e) as the confidence (offline evaluation)."""
        if self._tracker is None or self.net is None:
            return Rollout.stay(t, self.household.dt, self.objects, current, horizon)
        self._prepare(t, current)
        parent = np.tile(current, (horizon, 1))
        conf = np.ones((horizon, len(current)))
        best: dict[int, tuple[float, int, float]] = {}
        for _v, o, d, kind, p_e, l_m in self.candidates(t, current):
            if kind == "goal" and (o not in best or p_e > best[o][0]):
                best[o] = (p_e, d, l_m)
        for o, (p_e, d, l_m) in best.items():
            s = min(int(l_m) - 1, horizon - 1) if math.isfinite(l_m) else horizon - 1
            parent[max(s, 0):, o] = d
            conf[max(s, 0):, o] = p_e
        return Rollout(t, self.household.dt, self.objects, current, parent, conf)

    def report(self) -> dict[str, Any]:
        rep = super().report()
        rep.update({"variant": "nopa+labels(privileged)" if self.privileged else "nopa",
                    "privileged": self.privileged,
                    "episodes": ("data-set activity labels (privileged)" if self.privileged else
                                 f"idle gap >= {self.cfg.episode_gap} ticks or a repeated object"),
                    "parameters": sum(p.numel() for p in self.net.parameters()) if self.net is not None else 0,
                    "config": dict(self.cfg.__dict__), "training": self.train_log, "filter": self.stats})
        return rep


def make(ctx: RobotContext) -> NopaRobot:
    return NopaRobot(ctx)
