"""Every GAP setting in one typed dataclass, with the paper's values as defaults.

The paper's values come from §6 and the appendix "Hyperparameters for Reproducibility";
the few constants the paper names without a value (the idle-hazard and staleness time
constants, the beam width, the soft-precedence factor, the acceptance prior) are marked
``# not given in the paper`` and chosen by reasoning (docs/gap.md explains each).

Options reach the robot as ``--robot-opt key=value`` (values read as YAML) and are
checked here: an unknown key or a value of the wrong type is a :class:`UsageError`
naming the key.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from dataclasses import dataclass, fields
from typing import Any, Mapping

from ...errors import UsageError

CURATORS = ("offline", "label", "llm")
EMBEDDERS = ("auto", "minilm", "openai")
TRAIN_ON = ("all", "accepted", "helpful")
ROUTINE_MODELS = ("counts", "chain")
ACCEPT_RULES = ("fates", "next_tick")
ACCEPT_CREDITS = ("kept", "build_upon")
PRECEDENCES = ("soft", "graph")
SCORES = ("path", "decayed_sum")
SMOOTHINGS = ("goal", "successors")
RANKS = ("utility", "confidence")
UPCOMINGS = ("chain", "reference")
ROBOT_FILTERS = ("ours", "reference")
FILTER_RULES = ("ours", "reference")
DONE_FROM = ("log", "filter")
UNDO_FROM = ("window", "acceptance")

# ``--robot-opt preset=NAME``: the values a preset changes from the paper's (the dataclass defaults).
# "shipped" is what `--robot gap` runs without options; docs/gap.md says where each value was chosen.
PRESETS: dict[str, dict[str, Any]] = {
    "paper": {},
    "shipped": {  # chosen on generated households (seeds 0 and 1, households 0-3, 30 days; docs/gap.md)
        "routine": True,
        "routine_conf": 0.7,
        "routine_model": "chain",
        "routine_accept": False,
        "routine_hold": 30.0,
        "hold_all": True,
        "hold_unseen": 75.0,
        "future_veto": True,
        "veto_ratio": 0.5,
        "routine_min_days": 5.0,
        "routine_early": True,
        "next_goal_conf": 0.75,
        "warm_start": True,
        "train_window": 75,  # inactive up to 75 days (every HOMER+ stream); docs/long-run.md
        "retrain_stride": 2,  # beyond 75 days: retrain every 10 days (tuning seeds 7-9; docs/long-run.md)
    },
    # The knobs of the reference harness's GAP cells (Maithili/GAP README: `GATE=1 BUILDON=1 PFPBG=0.001
    # NOLEADGATE=1`, `HYBRID_CL=1` in the retrain shape, AB0 training data); docs/gap-harness.md maps each one.
    "harness": {
        "lead_gate": False,  # NOLEADGATE=1
        "accept_rule": "next_tick",  # GATE=1: a placement not at its destination one tick later is rejected
        "accept_credit": "build_upon",  # BUILDON=1
        "accept_prior_success": 2.0,  # P_accept = (a + 2) / (a + r + 2)
        "accept_prior_reject": 0.0,
        "accept_gamma": 0.9,
        "backoff_minutes": (20.0, 40.0, 60.0),  # within-day hard skip after the 1st, 2nd, 3rd+ rejection
        "precedence": "graph",  # Π_B [1 - P(B on path)(1 - P(B done))]
        "epsilon": 0.001,  # PFPBG=0.001 (our default already)
        "train_on": "helpful",  # AB0: of the robot's own moves only those that ended helpful
        "warm_start": True,  # HYBRID_CL=1: recency-weighted, warm-started retraining
        # its candidate scores (agents/robot_policy_hybrid.py, agents/task_graph.py; docs/gap-harness.md)
        "score": "decayed_sum",  # predict_next: Σ w p 0.9**step over the beam, min(1, ·) x P(open), max over goals
        "smoothing": "successors",  # TaskGraph.transition_probs: α over the observed successors only
        "one_per_object": False,  # candidates keyed by (object, destination): several per object per tick
        "rank_by": "confidence",  # the shortlist is in score order, before P_accept
        "skip_done": False,  # no "already done in this episode" filter
        # which upcoming goals it prepares (_prep_branch, ActivityTransformer.predict_next, map_segments)
        "upcoming": "reference",  # one step ahead: P(next) >= 0.5, expected start within 60 min, weight P(next)
        "upcoming_open": True,  # open activities are not left out
        "history_prepared": False,  # its transformer's history is the particle filter's segments only
        # a robot move advances each open goal's marker that has a path to it, each by its own draw, and a
        # person's move may open a goal from a node the robot placed today (agents/activity_particle_filter.py
        # observe_robot: `_draw(ADVANCE_P)`, `_path_credit(...) > 0`; _update_particle_state: `_robot_keys_today`)
        "robot_filter": "reference",
        # the filter's own bookkeeping as the reference's GraphParticleFilter keeps it: a done set per open
        # activity with the re-observation credit (`_reobs_credit`), timescales derived from the curation
        # (`derive_priors`), hazard and stale closing charged at each person's move (`observe`), no opening when
        # MAX_OPEN are open, a stochastic close at the graph's end (`_maybe_close`), robot advances refreshing
        # `last_t` against stale closing, the undo penalty per robot-done activity (`observe_reaction`)
        "filter_rules": "reference",
        # the precedence factor's P(step done) from those done sets (GraphParticleFilter.actuation_view, read by
        # _gate_precedence): a person's move counts in the goal its particle gave it to, an undone placement re-arms
        "done_from": "filter",
        # which person's move the filter takes as an undo of a robot placement (observe_reaction, not a goal step):
        # get_actions' `_find_revert_placement`, over the placements the acceptance gate still holds active, so a
        # placement that survived its first tick and is later moved straight back, at any time; a move back
        # within the placement's own tick is a goal step there (`_resolve_placements` has rejected it first)
        "undo_from": "acceptance",
        # its curator is gpt-4o, which cuts a day into fewer, tighter segments than our offline curator's defaults;
        # these thresholds make the offline curator cut recorded days as its curation did (goals and segments per
        # household, A's 20-minute within-segment gaps: experiments/data/reference_curation.json), fitted on the
        # recorded days with no closed loop (benchmarks/curator_fit.py); link_gap is already the fit's 20
        "excursion_gap": 40,
        "goal_match": 0.3,
        "link_affinity": 0.2,
        "link_same_room": False,
    },
}
DEFAULT_PRESET = "shipped"


@dataclass(frozen=True)
class GapConfig:
    """GAP's hyperparameters. Field comments give the paper's wording where it has one."""

    # -- G1/G2 grounding ------------------------------------------------------------------
    curator: str = "offline"  # offline (default, no LLM, no labels) | label (ablation: data-set labels) | llm
    embedder: str = "auto"  # auto: OpenAI text-embedding-3-small with the LLM curator, else MiniLM
    openai_embedding_model: str = "text-embedding-3-small"
    train_on: str = "all"  # all: user and robot moves (paper); accepted: drop robot moves the user rejected;
    # helpful: keep only the robot moves that ended helpful as far as the robot can tell (the reference harness's
    # "AB0" training data, which it bakes from ground truth; observations.helpful_only says how we judge it)
    retime_robot_moves: bool = False  # train on robot moves at the time of the user move they stood in for
    # offline curator (not in the paper: it replaces the LLM; docs/gap.md)
    link_gap: int = 20  # minutes: excursions that start this close may belong to one episode
    link_affinity: float = 0.5  # and their objects must start together on at least this share of days
    excursion_gap: int = 120  # minutes without a move of an object end its excursion
    goal_match: float = 0.4  # least similarity for an episode to reuse a goal
    goal_merge: float = 0.75  # goals at least this similar are merged
    link_same_room: bool = True  # ... and only excursions that start in the same room are linked
    # LLM curator
    llm_max_unassigned: float = 0.2  # share of a day's moves the LLM may leave unassigned
    llm_temperature: float = 0.0

    # -- A1 task graphs -------------------------------------------------------------------
    laplace_alpha: float = 0.5  # Laplace smoothing of transition probabilities
    gamma_grid: tuple[float, ...] = (0.85, 0.90, 0.95, 0.98, 1.0)  # prequential search for γ
    gamma: float | None = None  # fix γ instead of searching (ablations)

    # -- A2 particle filter ---------------------------------------------------------------
    n_particles: int = 1000
    pf_seed: int = 0
    max_open: int = 3  # MAX_OPEN concurrent open goals per particle
    cont_hops: int = 4  # CONT_HOPS continuation look-ahead
    epsilon: float = 0.001  # unclear-action probability
    robot_advance_p: float = 0.5  # a robot action advances a matching marker with this probability
    robot_filter: str = "ours"  # what a robot move does in the filter: ours (it advances each particle's
    # best-matching open goal holding the node, wherever its marker is) | reference (its observe_robot: every open
    # goal whose marker has a path to the node within cont_hops advances, each by its own draw, never a jump back;
    # and a person's later move may open a goal with the path credit from a node the robot placed that day)
    filter_rules: str = "ours"  # the filter's bookkeeping: ours (module docstring of particle_filter.py) |
    # reference (its GraphParticleFilter: a done set per open goal and the re-observation credit, stale gap and
    # idle tau derived from the curation at each retraining instead of stale_minutes / idle_tau, time charged at
    # each person's move, no opening in a full particle, a stochastic close at the end, robot advances refresh
    # the stale clock, the undo penalty per robot-done goal; docs/gap-harness.md)
    done_from: str = "log"  # precedence=graph, score=decayed_sum: where P(B done) in the precedence factor comes
    # from: log (the robot's log: B was made by anyone since the hypothesis opened, whichever goal the filter gave
    # it to) | filter (the reference's actuation_view: the weight of the particles with the goal open and B in that
    # slot's own done set, over P(open); needs filter_rules=reference, which keeps those sets)
    undo_from: str = "window"  # which person's move the filter takes as an undo of a robot placement (the
    # undo penalty, and no goal step): window (the object returned where the robot took it from within
    # reject_window minutes) | acceptance (the reference's: returned straight back while the next-tick acceptance
    # gate still holds the placement active, i.e. after it survived its first tick, at any time later; needs
    # accept_rule=next_tick)
    time_prior_std_floor: float = 20.0  # minutes, floor of the opening time prior's std
    idle_tau: float = 240.0  # minutes, idle hazard exp(-dt |open| / tau)  # not given in the paper
    stale_minutes: float = 60.0  # minutes, stale closing 1 - exp(-dt / stale)  # not given in the paper
    end_close_p: float = 0.5  # close a goal when P(end | last node) reaches this  # not given in the paper
    resample_frac: float = 0.5  # resample when ESS < resample_frac * N

    # -- A3 anticipation transformer ------------------------------------------------------
    d_model: int = 96
    n_layers: int = 2
    n_heads: int = 4
    d_ff: int = 192
    name_dim: int = 64  # learned projection of the goal-name embedding
    dropout: float = 0.2
    lr: float = 1e-3
    val_days: int = 7  # validation split (most recent days)
    patience: int = 50  # early stopping patience, epochs
    clock_loss_weight: float = 0.5
    time_periods_h: tuple[float, ...] = (24, 18, 12, 8, 4, 2, 1)
    max_epochs: int = 300  # cap on epochs per retraining (performance target)  # not given in the paper
    batch_days: int = 16  # days per optimiser step  # not given in the paper
    torch_threads: int = 1
    warm_start: bool = False  # start each retraining from the previous weights (not in the paper)
    train_window: int | None = None  # fit γ, the task graphs, the transformer and the routine prior on the newest
    # this many days only (None: all past days, the paper); the curation stays incremental over all days. Bounds
    # the cost of a retraining over a long deployment (docs/long-run.md; not in the paper)
    retrain_stride: int = 1  # once the history is longer than train_window, make only every this-th of the
    # loop's retrainings (docs/long-run.md; not in the paper)
    warm_patience: int = 15  # early-stopping patience of a warm-started retraining, epochs

    # -- P1/P2 planner --------------------------------------------------------------------
    c_thresh: float = 0.1  # candidate confidence threshold
    beam_depth: int = 3  # task-graph beam look-ahead
    beam_width: int = 8  # not given in the paper
    future_horizon: int = 60  # minutes: preparation window for upcoming goals
    next_goal_conf: float = 0.5  # least probability of the predicted next goal
    future_discount: float = 1.0  # per further goal in the look-ahead chain
    future_max_goals: int = 3  # goals chained inside the horizon  # not given in the paper
    upcoming: str = "chain"  # which upcoming goals are prepared: chain (a greedy chain of up to future_max_goals goals
    # with P(next | not started yet) >= next_goal_conf, weighted by P(next and within future_horizon)) | reference
    # (the reference's _prep_branch: one step ahead, every goal with P(next) >= next_goal_conf whose expected start
    # is within future_horizon, weighted by P(next); anticipation.py next_goals)
    upcoming_open: bool = False  # True = the reference's: a goal the filter finds open now may be prepared as the next
    # one too (False: goals with P(open) >= 0.5 are left out)
    history_prepared: bool = True  # the goals the robot prepared enter the transformer's history of today; False = the
    # reference's (its transformer sees the particle filter's goals only)
    precedence_factor: float = 0.05  # soft factor per unsatisfied same-object prerequisite  # not given
    lead_init: float = 30.0  # act_window_min: initial per-action lead time, minutes
    lead_alpha: float = 1.0 / 3.0  # target revert rate of the pinball update
    lead_step: float = 5.0  # lead_s, minutes per day
    lead_min: float = 0.0
    lead_max: float = 120.0
    accept_gamma: float = 0.9  # daily decay of the acceptance counts
    accept_prior_success: float = 1.0  # optimistic Laplace prior  # value not given in the paper
    accept_prior_reject: float = 0.0
    reject_backoff: float = 0.0  # within-day utility factor per rejection of a placement (0: skip it)
    reject_window: int = 10  # minutes: a user move of the object this soon after a robot move is a rejection
    # From the reference harness (Maithili/GAP, agents/robot_policy_hybrid.py; docs/gap-harness.md):
    lead_gate: bool = True  # False = NOLEADGATE=1: act as soon as a candidate clears c_thresh, whatever its time
    accept_rule: str = "fates"  # how the acceptance gate sees a rejection: fates (observations.py: undone,
    # redirected, corrected) | next_tick (the reference's GATE=1: a placement not at its destination at the next
    # tick is rejected, the person moving it straight back later is a rejection, moving it on an acceptance)
    accept_credit: str = "kept"  # what counts as accepted: kept (built upon or left in place) | build_upon (the
    # reference's BUILDON=1: only a placement the person moved on from; one left in place is neutral)
    backoff_minutes: tuple[float, ...] = ()  # the reference's within-day hard skip: after the n-th rejection
    # of a placement today it is not made for backoff_minutes[n-1] minutes (the last value repeats); empty: the
    # multiplicative reject_backoff
    precedence: str = "soft"  # soft (precedence_factor per unsatisfied prerequisite) | graph (the reference's
    # factor Π_B [1 - P(B on path)(1 - P(B done))] over same-object ancestors B that come earlier in the goal)
    max_moves: int | None = None  # moves per tick, at most the loop's cap (None: the loop's, 8; sim.protocols.tick_cap)
    score: str = "path"  # how a candidate's confidence is scored: path (each (goal, marker) hypothesis' weight times
    # the probability of the likeliest beam path to the node, summed over hypotheses and goals; upcoming goals: P(goal)
    # P(node in goal)) | decayed_sum (the reference's: per goal, a beam from the goal's marker distribution summing
    # w p score_decay**step over every path and step, times the graph precedence factor and P(goal open), clipped at 1,
    # the maximum over goals; upcoming goals: the same sum from START over future_depth steps, clipped at 1, times
    # P(goal); planner.py "Scores")
    score_decay: float = 0.9  # score=decayed_sum: the per-step decay of the beam's sum (the reference's 0.9)
    future_depth: int = 2  # score=decayed_sum: steps from START scored for an upcoming goal (the reference's 2)
    one_per_object: bool = True  # at most one move per object and tick (the best); False = the reference's: every
    # (object, destination) that clears the threshold, in rank order, each from where the previous one put it
    skip_done: bool = True  # a node done since its goal opened (or, for an upcoming goal, since lead_max before
    # its start) is not proposed again; False = the reference's (it proposes whatever the beam reaches)
    rank_by: str = "utility"  # which candidates the move cap keeps: utility (after the acceptance estimate) |
    # confidence (the reference's: its shortlist is ordered by the score before P_accept)
    smoothing: str = "goal"  # Laplace smoothing of P(v | u): goal (α over every node of the goal and END) |
    # successors (the reference's TaskGraph.transition_probs: α over u's observed successors only)

    # -- routine priors (not in the paper; routine.py, docs/gap.md "Beyond the paper") ----------
    routine: bool = False  # propose moves from per-object time-of-day routine priors
    routine_conf: float = 0.6  # least share of past days with that next move from here at this time
    routine_horizon: float = 60.0  # minutes: the next move must come this soon on those days
    routine_min_days: float = 3.0  # least (γ-weighted) past days with the object here at this time
    routine_early: bool = False  # make a routine move as soon as it qualifies (its prior covers routine_horizon)
    routine_model: str = "counts"  # counts (routine.py's exact-tick day counts) | chain (a time-of-day Markov chain)
    chain_bandwidth: float = 1.0  # routine_model=chain: the markov baseline's smoothing over ticks
    chain_prior_weight: float = 1.0  # and its pseudo-transitions
    routine_accept: bool = True  # discount routine moves by the acceptance estimate like the goals' moves
    routine_hold: float = 0.0  # minutes after a robot placement's expected use before a routine move takes it on
    future_veto: bool = False  # skip an upcoming goal's placement the routine chain finds the object unlikely to take next
    veto_ratio: float = 1.0  # ... when P(next move elsewhere) > veto_ratio x P(next move there)
    hold_all: bool = False  # routine_hold applies to every source's moves, not only the routine prior's
    hold_unseen: float = 0.0  # > 0: the hold lasts this long (minutes after the expected time) unless the person was
    # seen doing another step of a goal our placement belongs to

    # -- c_thresh per household (not in the paper; docs/gap.md) -------------------------------
    c_thresh_target: float | None = None  # aim: this share of the placements the robot saw rejected
    c_thresh_step: float = 1.25  # daily multiplicative step of the threshold toward the target
    c_thresh_min: float = 0.02
    c_thresh_max: float = 0.5
    c_thresh_memory: float = 0.8  # daily decay of the rejection and success counts it steers by

    # -- bookkeeping ----------------------------------------------------------------------
    seed: int | None = None  # torch seed (default: the run's seed)
    preset: str = "paper"  # which preset the other values started from (PRESETS); set by from_options

    def __post_init__(self) -> None:
        _choice("curator", self.curator, CURATORS)
        _choice("embedder", self.embedder, EMBEDDERS)
        _choice("train_on", self.train_on, TRAIN_ON)
        _choice("accept_rule", self.accept_rule, ACCEPT_RULES)
        _choice("accept_credit", self.accept_credit, ACCEPT_CREDITS)
        _choice("precedence", self.precedence, PRECEDENCES)
        _choice("score", self.score, SCORES)
        _choice("smoothing", self.smoothing, SMOOTHINGS)
        _choice("rank_by", self.rank_by, RANKS)
        _choice("upcoming", self.upcoming, UPCOMINGS)
        _choice("robot_filter", self.robot_filter, ROBOT_FILTERS)
        _choice("filter_rules", self.filter_rules, FILTER_RULES)
        _choice("done_from", self.done_from, DONE_FROM)
        if self.done_from == "filter" and self.filter_rules != "reference":
            raise UsageError("GAP option done_from=filter reads the filter's done sets, which only "
                             "filter_rules=reference keeps: set both (preset=harness does)")
        _choice("undo_from", self.undo_from, UNDO_FROM)
        if self.undo_from == "acceptance" and self.accept_rule != "next_tick":
            raise UsageError("GAP option undo_from=acceptance reads the next-tick acceptance gate's placements: "
                             "set accept_rule=next_tick too (preset=harness does)")
        if any(not (m > 0 and math.isfinite(m)) for m in self.backoff_minutes):
            raise UsageError(f"GAP option backoff_minutes must be minutes, each > 0, got {self.backoff_minutes!r}")
        _choice("preset", self.preset, tuple(PRESETS))
        positive = ("n_particles", "max_open", "cont_hops", "d_model", "n_layers", "n_heads", "d_ff", "name_dim",
                    "beam_depth", "beam_width", "idle_tau", "stale_minutes", "lr", "lead_step", "future_max_goals",
                    "max_epochs", "torch_threads", "batch_days", "routine_horizon", "warm_patience", "veto_ratio",
                    "retrain_stride", "future_depth")
        for name in positive:
            if getattr(self, name) <= 0:
                raise UsageError(f"GAP option {name} must be > 0, got {getattr(self, name)!r}")
        unit = ("epsilon", "robot_advance_p", "dropout", "c_thresh", "next_goal_conf", "lead_alpha", "accept_gamma",
                "precedence_factor", "reject_backoff", "llm_max_unassigned", "link_affinity", "goal_match",
                "goal_merge", "end_close_p", "resample_frac", "routine_conf", "score_decay")
        for name in unit:
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise UsageError(f"GAP option {name} must be in [0, 1], got {v!r}")
        _choice("routine_model", self.routine_model, ROUTINE_MODELS)
        if min(self.chain_bandwidth, self.chain_prior_weight, self.routine_hold, self.hold_unseen) < 0:
            raise UsageError("GAP options chain_bandwidth, chain_prior_weight, routine_hold and hold_unseen must be >= 0")
        if self.d_model % self.n_heads:
            raise UsageError(f"GAP option d_model ({self.d_model}) must be divisible by n_heads ({self.n_heads})")
        if not self.gamma_grid or any(not 0.0 < g <= 1.0 for g in self.gamma_grid):
            raise UsageError(f"GAP option gamma_grid must be values in (0, 1], got {self.gamma_grid!r}")
        if self.gamma is not None and not 0.0 < self.gamma <= 1.0:
            raise UsageError(f"GAP option gamma must be in (0, 1], got {self.gamma!r}")
        if not self.lead_min <= self.lead_init <= self.lead_max:
            raise UsageError("GAP options need lead_min <= lead_init <= lead_max")
        if self.c_thresh_target is not None and not 0.0 < self.c_thresh_target < 1.0:
            raise UsageError(f"GAP option c_thresh_target must be in (0, 1), got {self.c_thresh_target!r}")
        if not (self.c_thresh_step >= 1.0 and 0.0 < self.c_thresh_min <= self.c_thresh_max <= 1.0
                and 0.0 <= self.c_thresh_memory <= 1.0):
            raise UsageError("GAP options need c_thresh_step >= 1, 0 < c_thresh_min <= c_thresh_max <= 1 and "
                             "c_thresh_memory in [0, 1]")
        if self.train_window is not None and self.train_window < 1:
            raise UsageError(f"GAP option train_window must be a number of days >= 1, got {self.train_window!r}")
        non_negative = ("pf_seed", "val_days", "patience", "future_horizon", "reject_window", "link_gap")
        for name in non_negative + ("seed",):
            v = getattr(self, name)
            if v is not None and v < 0:
                raise UsageError(f"GAP option {name} must be >= 0, got {v!r}")
        if self.max_moves is not None and self.max_moves < 1:
            raise UsageError(f"GAP option max_moves must be >= 1 (leave it unset for the loop's cap), got "
                             f"{self.max_moves!r}")
        if not self.time_periods_h or any(not p > 0 for p in self.time_periods_h):
            raise UsageError(f"GAP option time_periods_h must be periods in hours, each > 0, got {self.time_periods_h!r}")
        if self.laplace_alpha <= 0:
            raise UsageError("GAP option laplace_alpha must be > 0")
        if self.accept_prior_success <= 0 or self.accept_prior_reject < 0:
            raise UsageError("GAP options need accept_prior_success > 0 and accept_prior_reject >= 0")

    @classmethod
    def from_options(cls, options: Mapping[str, Any] | None) -> "GapConfig":
        """Build from ``--robot-opt`` values on top of a preset (``preset=paper`` for the paper's
        configuration, the shipped one otherwise); unknown keys and wrong types raise a UsageError."""
        from ...options import renamed, unknown_option

        known = {f.name: f for f in fields(cls)}
        options = renamed(options, known, "GAP")
        unknown = sorted(k for k in options if k not in known)
        if unknown:
            raise unknown_option(unknown[0], known, "GAP", "`initiative robots gap`")
        preset = options.pop("preset", DEFAULT_PRESET)
        if preset not in PRESETS:
            raise UsageError(f"GAP option preset must be one of {', '.join(PRESETS)}, got {preset!r}")
        hints = typing.get_type_hints(cls)
        values = {**PRESETS[preset], **{k: _coerce(k, v, hints[k]) for k, v in options.items()}, "preset": preset}
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(self).items()}

    def changed(self) -> dict[str, Any]:
        """The options that differ from the paper's defaults (for reports)."""
        base = GapConfig()
        return {f.name: getattr(self, f.name) for f in fields(self)
                if f.name != "preset" and getattr(self, f.name) != getattr(base, f.name)}


def _choice(name: str, value: str, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise UsageError(f"GAP option {name} must be one of {', '.join(allowed)}, got {value!r}")


def _coerce(name: str, value: Any, hint: Any) -> Any:
    """Check one option value against its annotation (YAML already gave ints, floats, lists)."""
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        return _coerce(name, value, inner[0])
    if origin is tuple:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            value = [value]
        if not isinstance(value, (list, tuple)):
            raise UsageError(f"GAP option {name} expects a list (e.g. {name}=[0.9,1.0]), got {value!r}")
        return tuple(_coerce(name, v, args[0]) for v in value)
    if hint is bool:
        if isinstance(value, bool):
            return value
        raise UsageError(f"GAP option {name} expects true or false, got {value!r}")
    if isinstance(value, float) and not math.isfinite(value):
        raise UsageError(f"GAP option {name} expects a finite number, got {value!r}")
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or int(value) != value:
            raise UsageError(f"GAP option {name} expects an integer, got {value!r}")
        return int(value)
    if hint is float:
        if isinstance(value, str):  # YAML 1.1 reads 1e-3 (no dot) as text: take it as the number it spells
            try:
                value = float(value)
            except ValueError:
                pass
            else:
                if not math.isfinite(value):
                    raise UsageError(f"GAP option {name} expects a finite number, got {value!r}")
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise UsageError(f"GAP option {name} expects a number, got {value!r}")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise UsageError(f"GAP option {name} expects a string, got {value!r}")
        return value
    return value  # pragma: no cover - every field has one of the types above


# Where defaults were chosen beyond what the field comments and the presets say, for `initiative robots gap` and
# the options reference (docs/gap.md "Provenance"): option -> a note ("" = no claim: a compute or bookkeeping
# setting, not a hyperparameter); "*" is every option not named, not in the shipped preset and not marked "not
# given in the paper" in its comment.
PROVENANCE: dict[str, str] = {
    "*": "the paper (appendix hyperparameters)",
    **{k: "first chosen on HOMER+ A–C development runs, re-checked on generated tuning seed 0 (docs/gap.md)"
       for k in ("link_gap", "link_affinity", "link_same_room", "excursion_gap", "goal_match", "goal_merge")},
    **{k: "set by reasoning, some checked on HOMER+ A–C development runs (docs/gap.md)"
       for k in ("retime_robot_moves", "reject_window", "end_close_p", "future_max_goals", "precedence_factor",
                 "beam_width", "max_epochs", "batch_days", "idle_tau", "stale_minutes")},
    "warm_patience": "ours: chosen with warm_start, for speed (docs/gap.md)",
    "curator": "ours: the offline curator stands in for the paper's LLM curator",
    "embedder": "ours: MiniLM offline; the paper's OpenAI embedding with the LLM curator",
    **{k: "" for k in ("torch_threads", "openai_embedding_model", "llm_max_unassigned", "llm_temperature", "pf_seed",
                       "max_moves")},
    **{k: "the reference harness (Maithili/GAP; docs/gap-harness.md)"
       for k in ("lead_gate", "accept_rule", "accept_credit", "backoff_minutes", "precedence", "score", "score_decay",
                 "future_depth", "one_per_object", "skip_done", "rank_by", "smoothing", "upcoming", "upcoming_open",
                 "history_prepared", "robot_filter", "filter_rules", "done_from", "undo_from")},
}


__all__ = ["GapConfig", "CURATORS", "EMBEDDERS", "TRAIN_ON", "ACCEPT_RULES", "ACCEPT_CREDITS", "PRECEDENCES", "SCORES",
           "SMOOTHINGS", "RANKS", "UPCOMINGS", "ROBOT_FILTERS", "FILTER_RULES", "DONE_FROM", "PRESETS",
           "DEFAULT_PRESET", "PROVENANCE"]
