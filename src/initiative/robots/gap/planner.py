"""P1/P2 planning: candidate placements from the current and upcoming goals, and which to make now.

**Candidates (P2).** From the *current goal*: for every (goal, marker) hypothesis of the
particle filter, a beam search of ``beam_depth`` (3) steps over the goal's task graph from
the marker; a node reached with path probability ``p`` gets confidence ``w * p`` (``w``:
the hypothesis' posterior weight; summed over hypotheses), and an expected time anchored at
the last observed user action of that goal plus the node's mean offset after the marker's.
Nodes already performed today since that goal opened are not proposed again. From
*upcoming goals*: every node of a goal the transformer expects within the 60-minute
horizon, with confidence ``P(goal) * P(node in goal)`` and expected time ``start + offset``.
Candidates below ``c_thresh`` are dropped; each keeps its source as its tag
(``current`` / ``future``).

**Selection (P1).** A candidate's utility is its confidence times

- the *soft precedence factor*: ``precedence_factor`` for every unsatisfied same-object
  prerequisite on its path (a prerequisite is satisfied when the object is at its
  destination, or at the destination of a later one); a move the user has never made from
  where the object is now counts as one unsatisfied prerequisite, and so does a placement
  of the robot's own whose expected time has not come yet (the user has not used it: a
  skipped move leaves no event, so the robot waits until it would have happened);
- the *acceptance estimate* of the (object, destination) pair (optimistic Laplace prior,
  counts decayed by ``accept_gamma`` every day) and a within-day backoff
  ``reject_backoff ** rejections_today`` (0: a rejected placement is not repeated that day);

and it is made only when its expected time is at most the pair's *lead time* ahead. A routine move (every
source's, with ``hold_all``) of an object still where the robot put it, the person not having moved it
since, waits until ``routine_hold`` minutes after that placement's expected time, or ``hold_unseen`` minutes
while the person has not been seen doing another step of a goal the placement belongs to (not in the paper). The
lead time starts at 30 min and moves once a day by the pinball rule toward a revert rate of
1/3: ``+step * 1/3`` per success, ``-step * 2/3`` per revert or supersede, clamped to
[0, 120]. At most ``max_moves_per_tick`` moves, one per object, best utility first.

**The reference harness's variants** (``preset=harness``, docs/gap-harness.md): ``lead_gate=false`` drops the
lead-time gate; ``precedence=graph`` replaces the soft factor by Π_B [1 - P(B on path)(1 - P(B done))] over
same-object graph ancestors, applied to the candidates' confidence; ``NextTickAcceptance`` judges placements the
way the reference's acceptance gate does, and ``backoff_minutes`` turns the within-day backoff into a hard skip.

**Scores** (``score``). ``path`` is the above. ``decayed_sum`` is the reference's (its ``TaskGraph.predict_next``
and ``_candidate_actions_pf``): for each goal g with open hypotheses, P(open) is the sum of their weights and the
beam starts from the markers' distribution within g (weight / P(open)); at step k (0, 1, 2) every beam entry u with
mass w adds ``w P(v | u) decay**k`` to the score of each successor v and ``w P(v | u)`` to v's mass in the next beam,
which keeps the ``beam_width`` heaviest nodes (paths into one node merge). The confidence of (obj, dst) is
``min(1, score · precedence · P(open))`` (the graph precedence factor with P(B done) the share of g's hypothesis
weight in which B was done since that hypothesis opened), the largest over goals. An upcoming goal scores its nodes
the same way from START over ``future_depth`` steps with nothing done: ``min(1, score · precedence) · P(goal)``.
``one_per_object=false`` keeps every (object, destination) that clears the threshold (the largest confidence per
pair), ``rank_by=confidence`` lets the move cap keep the highest confidences before the acceptance estimate, and
``skip_done=false`` proposes nodes already done in the episode again: the reference's choices.
"""

from __future__ import annotations

import math
from collections import Counter, defaultdict
from dataclasses import dataclass
from typing import Iterable, Mapping, Sequence

import numpy as np

from ...data.model import HOME_ID, HouseholdInfo, is_ancestor
from .anticipation import FutureGoal
from .config import GapConfig
from .observations import BUILT_UPON, REJECTIONS, SUCCESSES, SUPERSEDED, Placement
from .particle_filter import OpenGoal, ParticleFilter
from .taskgraph import TaskGraphs

CURRENT = "current"
FUTURE = "future"
ROUTINE = "routine"
Pair = tuple[int, int]  # (object, destination)

# How far a placement got on its way to being made, per tick (for the miss reasons, sim/misses.py)
BELOW_THRESHOLD = 1  # proposed with confidence under c_thresh
EXPECTED_LATER = 2  # confident, but its expected time was more than the lead time ahead
NOT_PLACEABLE = 3  # the world would not take it now (inside the object, unknown node)
WAITING_PREREQUISITE = 4  # utility under c_thresh from the soft precedence factor
LOW_ACCEPTANCE = 5  # utility under c_thresh from the acceptance estimate (earlier rejections)
OUTRANKED = 6  # another destination of the same object was worth more
OVER_CAP = 7  # cut by max_moves_per_tick
CHOSEN = 8
STAGE_NAMES = {BELOW_THRESHOLD: "conf_below_threshold", EXPECTED_LATER: "expected_later",
               NOT_PLACEABLE: "not_placeable", WAITING_PREREQUISITE: "waiting_on_prerequisite",
               LOW_ACCEPTANCE: "low_acceptance", OUTRANKED: "outranked_same_object", OVER_CAP: "over_move_cap",
               CHOSEN: "chosen"}


class Trace:
    """The furthest stage each (object, destination) reached at each tick of the day."""

    def __init__(self) -> None:
        self.t = 0
        self.stages: dict[Pair, dict[int, int]] = defaultdict(dict)

    def note(self, pair: Pair, stage: int) -> None:
        d = self.stages[pair]
        if d.get(self.t, 0) < stage:
            d[self.t] = stage

    def best(self, pair: Pair, since: int, until: int) -> int:
        d = self.stages.get(pair)
        if not d:
            return 0
        return max((s for t, s in d.items() if since < t <= until), default=0)

    def clear(self) -> None:
        self.stages.clear()


@dataclass
class Candidate:
    obj: int
    dst: int
    time: float  # expected time of the user's move
    conf: float
    source: str  # CURRENT or FUTURE
    goal: int
    prereqs: tuple[int, ...] = ()  # same-object destinations that come first on the path, in order
    utility: float = 0.0
    node: int = -1
    goal_start: float | None = None  # for future candidates: the goal's expected start


class LeadTimes:
    """Per-action lead time (minutes ahead of the expected time a move may be made)."""

    def __init__(self, init: float, alpha: float, step: float, lo: float, hi: float):
        self.init, self.alpha, self.step, self.lo, self.hi = init, alpha, step, lo, hi
        self.lead: dict[Pair, float] = {}
        self.updates = 0

    def get(self, pair: Pair) -> float:
        return self.lead.get(pair, self.init)

    def update_day(self, placements: Iterable[Placement]) -> None:
        """The daily pinball update from the day's robot placements."""
        delta: dict[Pair, float] = defaultdict(float)
        for p in placements:
            key = (p.obj, p.dst)
            if p.fate in SUCCESSES:
                delta[key] += self.step * self.alpha
            elif p.fate in REJECTIONS or p.fate == SUPERSEDED:
                delta[key] -= self.step * (1.0 - self.alpha)
        for key, d in delta.items():
            self.lead[key] = float(min(self.hi, max(self.lo, self.get(key) + d)))
            self.updates += 1

    def summary(self) -> dict:
        vals = np.array(list(self.lead.values())) if self.lead else np.array([])
        out = {"init": self.init, "actions_updated": int(len(vals))}
        if len(vals):
            out.update({"mean": round(float(vals.mean()), 2), "median": round(float(np.median(vals)), 2),
                        "min": round(float(vals.min()), 2), "max": round(float(vals.max()), 2),
                        "below_init": int((vals < self.init).sum()), "above_init": int((vals > self.init).sum()),
                        "at_zero": int((vals <= self.lo).sum())})
        return out


class Acceptance:
    """Per (object, destination) acceptance estimate with an optimistic Laplace prior and daily decay.

    ``credit``: which settled placements count as accepted (``kept``: built upon or left; ``build_upon``:
    only built upon, the reference harness's BUILDON). ``backoff_minutes``: the reference's within-day hard
    skip (the n-th rejection today blocks the pair for ``backoff_minutes[n-1]`` minutes) instead of the
    multiplicative ``backoff ** n``."""

    def __init__(self, gamma: float, prior_success: float, prior_reject: float, backoff: float,
                 backoff_minutes: Sequence[float] = (), credit: str = "kept"):
        self.gamma, self.a, self.b, self.backoff = gamma, prior_success, prior_reject, backoff
        self.backoff_minutes = tuple(float(m) for m in backoff_minutes)
        self.credit = credit
        self.success_fates = SUCCESSES if credit == "kept" else frozenset({BUILT_UPON})
        self.success: dict[Pair, float] = defaultdict(float)
        self.reject: dict[Pair, float] = defaultdict(float)
        self.today: dict[Pair, int] = defaultdict(int)
        self.until: dict[Pair, float] = {}  # pair -> blocked before this time (backoff_minutes)

    def p(self, pair: Pair) -> float:
        s, r = self.success.get(pair, 0.0), self.reject.get(pair, 0.0)
        return (s + self.a) / (s + r + self.a + self.b)

    def factor(self, pair: Pair, t: float | None = None) -> float:
        k = self.today.get(pair, 0)
        if self.backoff_minutes:
            return 0.0 if k and t is not None and t < self.until.get(pair, -math.inf) else self.p(pair)
        return self.p(pair) * (self.backoff ** k if k else 1.0)

    def rejected_now(self, pair: Pair, t: float | None = None) -> None:
        self.today[pair] += 1
        if self.backoff_minutes and t is not None:
            k = self.today[pair]
            self.until[pair] = t + self.backoff_minutes[min(k, len(self.backoff_minutes)) - 1]

    def _decay(self) -> None:
        for key in list(self.success):
            self.success[key] *= self.gamma
        for key in list(self.reject):
            self.reject[key] *= self.gamma
        self.today.clear()
        self.until.clear()

    def end_day(self, placements: Iterable[Placement]) -> None:
        self._decay()
        for p in placements:
            key = (p.obj, p.dst)
            if p.fate in self.success_fates:
                self.success[key] += 1.0
            elif p.fate in REJECTIONS:
                self.reject[key] += 1.0

    def summary(self) -> dict:
        keys = set(self.success) | set(self.reject)
        vals = np.array([self.p(k) for k in keys]) if keys else np.array([])
        out = {"pairs": int(len(vals)), "prior": [self.a, self.b], "decay": self.gamma}
        if self.backoff_minutes or self.credit != "kept":
            out.update({"credit": self.credit, "backoff_minutes": list(self.backoff_minutes)})
        if len(vals):
            out.update({"mean": round(float(vals.mean()), 3), "min": round(float(vals.min()), 3),
                        "below_half": int((vals < 0.5).sum())})
        return out


class NextTickAcceptance(Acceptance):
    """The reference harness's acceptance gate (``GATE=1``): it judges its placements by what it sees,
    not by the person's moves alone.

    A placement is resolved at the first tick after it was made: if the object is not at its destination
    then, it was *rejected* (a rejection now: the within-day backoff starts at that tick). A placement that
    survived is *reverted* when the person later moves the object straight back where the robot took it from
    (a rejection for the daily counts, no backoff) and *continued* when the person moves it on anywhere else
    (an acceptance); a robot move of the object *supersedes* it (neutral); one still in place at the end of the
    day is *active*: accepted under ``credit=kept``, neutral under ``build_upon`` (BUILDON=1)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.placed: dict[int, list[dict]] = defaultdict(list)  # object -> today's placements, in order
        self.statuses: Counter = Counter()

    def _active(self, obj: int) -> list[dict]:
        return [p for p in self.placed.get(obj, ()) if p["status"] == "active"]

    def robot_move(self, t: int, obj: int, src: int, dst: int) -> None:
        for p in self._active(obj):
            p["status"] = "superseded"
        self.placed[obj].append({"t": t, "src": src, "dst": dst, "status": "active", "resolved": False})

    def resolve(self, t: int, arrangement: Mapping[int, int | None]) -> None:
        """At the robot's turn of tick ``t``: settle the placements made at earlier ticks not settled yet."""
        for obj, plist in self.placed.items():
            for p in plist:
                if p["resolved"] or p["status"] != "active" or p["t"] >= t:
                    continue
                p["resolved"] = True
                if arrangement.get(obj) != p["dst"]:
                    p["status"] = "rejected"
                    self.rejected_now((obj, p["dst"]), t)

    def user_move(self, obj: int, src: int, dst: int) -> dict | None:
        """A person's move of ``obj`` from ``src``; a placement made this very tick is left for ``resolve``
        (the object is gone from its destination: it will be found rejected). Returns the placement it
        reverted, if it did (``undo_from=acceptance`` hands it to the filter as an undo)."""
        settled = [p for p in self._active(obj) if p["resolved"]]
        for p in reversed(settled):
            if p["dst"] == src and p["src"] == dst:
                p["status"] = "reverted"
                return p
        for p in reversed(settled):
            if p["dst"] == src:
                p["status"] = "continued"
                return None
        return None

    def end_day(self, placements: Iterable[Placement] = ()) -> None:
        self._decay()
        for obj, plist in self.placed.items():
            for p in plist:
                key, st = (obj, p["dst"]), p["status"]
                self.statuses[st] += 1
                if st == "continued" or (st == "active" and self.credit == "kept"):
                    self.success[key] += 1.0
                elif st in ("rejected", "reverted"):
                    self.reject[key] += 1.0
        self.placed.clear()

    def summary(self) -> dict:
        out = super().summary()
        out["rule"] = "next_tick"
        out["placements"] = dict(sorted(self.statuses.items()))
        return out


def make_acceptance(cfg: GapConfig) -> Acceptance:
    cls = NextTickAcceptance if cfg.accept_rule == "next_tick" else Acceptance
    return cls(cfg.accept_gamma, cfg.accept_prior_success, cfg.accept_prior_reject, cfg.reject_backoff,
               backoff_minutes=cfg.backoff_minutes, credit=cfg.accept_credit)


class Planner:
    def __init__(self, cfg: GapConfig, graphs: TaskGraphs, info: HouseholdInfo, max_moves: int,
                 proposed: dict[str, int] | None = None):
        self.cfg, self.g, self.info = cfg, graphs, info
        self.max_moves = max_moves
        self.proposed = proposed if proposed is not None else {CURRENT: 0, FUTURE: 0}
        self.proposed.setdefault(ROUTINE, 0)
        self._future_cache: dict[int, list[tuple[int, float, float, tuple[int, ...]]]] = {}
        self.trace: Trace | None = None
        self.c_thresh = cfg.c_thresh  # the robot may move it per household (c_thresh_target)
        self._beam_cache: dict[tuple[int, int], list] = {}
        self._prereq_cache: dict[tuple[int, int], list[tuple[int, float]]] = {}
        self._reach: dict[int, tuple[dict[int, int], np.ndarray]] = {}
        self._succ: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}
        self._start_scores: dict[int, dict[int, float]] = {}
        self._pre_cache: dict[int, dict[int, tuple[int, ...]]] = {}

    # -- P2: candidates --------------------------------------------------------------------
    def current_candidates(self, hypotheses: Sequence[OpenGoal], done: Mapping[Pair, int],
                           min_weight: float = 0.005, filt: ParticleFilter | None = None) -> list[Candidate]:
        """``filt``: the particle filter, whose done sets ``done_from="filter"`` reads."""
        if self.cfg.score == "decayed_sum":
            return self._current_decayed(hypotheses, done, filt)
        g = self.g
        agg: dict[Pair, Candidate] = {}
        for og in hypotheses:
            if og.weight < min_weight:
                break
            best: dict[int, tuple[float, float, tuple[int, ...]]] = {}
            m_off = g.offset[og.goal, og.marker] if og.marker < g.V else 0.0
            for node, prob, path in self._beam(og.goal, og.marker):
                obj, dst = g.index.nodes[node]
                if self.cfg.skip_done and done.get((obj, dst), -1) >= og.open_t:
                    continue  # already done in this episode
                if node in best and best[node][0] >= prob:
                    continue
                t_exp = og.last_t + max(0.0, g.offset[og.goal, node] - m_off)
                pre = tuple(g.index.nodes[u][1] for u in path if g.index.nodes[u][0] == obj)
                best[node] = (prob, t_exp, pre)
            graph_prec = self.cfg.precedence == "graph"
            for node, (prob, t_exp, pre) in best.items():
                obj, dst = g.index.nodes[node]
                c = og.weight * prob
                if graph_prec:
                    c *= self.graph_precedence(og.goal, node, done, og.open_t)
                    if c <= 0.0:
                        continue  # a prerequisite on every path is not done yet
                cur = agg.get((obj, dst))
                if cur is None:
                    agg[(obj, dst)] = Candidate(obj, dst, t_exp, c, CURRENT, og.goal, pre, node=node)
                else:
                    tot = cur.conf + c
                    cur.time = (cur.time * cur.conf + t_exp * c) / tot
                    if c > cur.conf:
                        cur.goal, cur.prereqs = og.goal, pre
                    cur.conf = tot
        return self._above_threshold(agg)

    def _current_decayed(self, hypotheses: Sequence[OpenGoal], done: Mapping[Pair, int],
                         filt: ParticleFilter | None = None) -> list[Candidate]:
        """``score=decayed_sum``: the reference's scores of the open goals' next steps (module docstring)."""
        g = self.g
        by_goal: dict[int, list[OpenGoal]] = defaultdict(list)
        for og in hypotheses:
            if og.weight > 0.0:
                by_goal[og.goal].append(og)
        graph_prec = self.cfg.precedence == "graph"
        agg: dict[Pair, Candidate] = {}
        for goal, hs in by_goal.items():
            p_open = sum(h.weight for h in hs)
            start: dict[int, float] = defaultdict(float)
            for h in hs:
                start[h.marker] += h.weight / p_open
            base = sum(h.weight * (h.last_t - (g.offset[goal, h.marker] if h.marker < g.V else 0.0))
                       for h in hs) / p_open
            open_t = sum(h.weight * h.open_t for h in hs) / p_open

            def logged_done(b: int, hs=hs, p_open=p_open) -> float:
                t = done.get(g.index.nodes[b])
                if t is None:
                    return 0.0
                return sum(h.weight for h in hs if t >= h.open_t) / p_open

            done_share = logged_done
            if graph_prec and self.cfg.done_from == "filter":
                if filt is None:
                    raise ValueError("done_from=filter: current_candidates needs the particle filter (filt)")
                share = filt.done_share(goal)  # the reference's done mass (done_from)
                done_share = lambda b, share=share: float(share[b])  # noqa: E731

            pre = self._prereq_dsts(goal)
            for node, sc in self._decayed_scores(goal, start, self.cfg.beam_depth).items():
                obj, dst = g.index.nodes[node]
                if self.cfg.skip_done and done.get((obj, dst), -1) >= open_t:
                    continue  # already done in this episode
                f = 1.0
                if graph_prec:
                    for b, p_path in self.graph_prereqs(goal, node):
                        f *= 1.0 - p_path * (1.0 - done_share(b))
                c = min(1.0, sc * f * p_open)
                if c <= 0.0:
                    continue
                cur = agg.get((obj, dst))
                if cur is None or c > cur.conf:
                    agg[(obj, dst)] = Candidate(obj, dst, base + float(g.offset[goal, node]), c, CURRENT, goal,
                                                pre.get(node, ()), node=node)
        return self._above_threshold(agg)

    def _above_threshold(self, agg: Mapping[Pair, Candidate]) -> list[Candidate]:
        """The current goals' candidates that clear ``c_thresh`` (the others noted in the trace), counted."""
        out = [c for c in agg.values() if c.conf >= self.c_thresh]
        if self.trace is not None:
            for pair, c in agg.items():
                if c.conf < self.c_thresh:
                    self.trace.note(pair, BELOW_THRESHOLD)
        self.proposed[CURRENT] += len(out)
        return out

    def _successors(self, goal: int, u: int) -> tuple[np.ndarray, np.ndarray]:
        key = (goal, u)
        hit = self._succ.get(key)
        if hit is None:
            row = self.g.P[goal, u, : self.g.V]
            nz = np.flatnonzero(row)
            hit = self._succ[key] = (nz, row[nz])
        return hit

    def _decayed_scores(self, goal: int, start: Mapping[int, float], depth: int) -> dict[int, float]:
        """Σ over steps k < ``depth`` and beam entries u (mass w) of w P(v | u) decay**k, per node v; the beam
        keeps the ``beam_width`` nodes of most mass after each step (the reference's ``predict_next``)."""
        decay = self.cfg.score_decay
        scores: dict[int, float] = defaultdict(float)
        beam = dict(start)
        for k in range(depth):
            nxt: dict[int, float] = defaultdict(float)
            f = decay ** k
            for u, w in beam.items():
                idx, ps = self._successors(goal, u)
                for v, p in zip(idx.tolist(), ps.tolist()):
                    q = w * p
                    scores[v] += q * f
                    nxt[v] += q
            if not nxt:
                break
            beam = dict(sorted(nxt.items(), key=lambda kv: -kv[1])[: self.cfg.beam_width])
        return scores

    def _prereq_dsts(self, goal: int) -> dict[int, tuple[int, ...]]:
        """node -> the destinations of its goal's earlier same-object nodes (``_goal_nodes``), for the soft factor."""
        hit = self._pre_cache.get(goal)
        if hit is None:
            hit = self._pre_cache[goal] = {node: pre for node, _p, _off, pre in self._goal_nodes(goal)}
        return hit

    def _beam(self, goal: int, marker: int):
        """(node, path probability, nodes before it on the path) for nodes 1..beam_depth steps ahead.
        Memoised: the task graphs do not change between retrainings (a new planner comes with new graphs)."""
        key = (goal, marker)
        hit = self._beam_cache.get(key)
        if hit is None:
            hit = self._beam_cache[key] = self._beam_search(goal, marker)
        return hit

    def _beam_search(self, goal: int, marker: int):
        g = self.g
        beams: list[tuple[float, int, tuple[int, ...]]] = [(1.0, marker, ())]
        out = []
        for _ in range(self.cfg.beam_depth):
            nxt = []
            for prob, u, path in beams:
                row = g.P[goal, u]
                for v in np.flatnonzero(row[: g.V]):
                    p = prob * float(row[v])
                    nxt.append((p, int(v), path + ((u,) if u < g.V else ())))
            nxt.sort(key=lambda x: -x[0])
            beams = nxt[: self.cfg.beam_width]
            out.extend((v, p, path) for p, v, path in beams)
            if not beams:
                break
        return out

    def future_candidates(self, futures: Sequence[FutureGoal], done: Mapping[Pair, int] | None = None
                          ) -> list[Candidate]:
        """Nodes of upcoming goals; a node performed today since ``lead_max`` before the goal's
        expected start is not proposed again (that preparation is done)."""
        if self.cfg.score == "decayed_sum":
            return self._future_decayed(futures, done or {})
        out = []
        done = done or {}
        for fg in futures:
            since = fg.start - self.cfg.lead_max
            for node, p_node, offset, pre in self._goal_nodes(fg.goal):
                c = fg.prob * p_node
                if self.cfg.precedence == "graph":
                    c *= self.graph_precedence(fg.goal, node)  # the goal has not started: nothing is done
                self._keep_future(out, fg, node, c, fg.start + offset, pre, since, done)
        self.proposed[FUTURE] += len(out)
        return out

    def _keep_future(self, out: list[Candidate], fg: FutureGoal, node: int, c: float, t_exp: float,
                     pre: tuple, since: float, done: Mapping[Pair, int]) -> None:
        """Add an upcoming goal's node to ``out`` when it clears ``c_thresh`` (else note it in the trace) and,
        with ``skip_done``, was not performed since ``since``."""
        obj, dst = self.g.index.nodes[node]
        if c < self.c_thresh:
            if self.trace is not None:
                self.trace.note((obj, dst), BELOW_THRESHOLD)
            return
        if self.cfg.skip_done and done.get((obj, dst), -1) >= since:
            return
        out.append(Candidate(obj, dst, t_exp, c, FUTURE, fg.goal, pre, node=node, goal_start=fg.start))

    def _future_decayed(self, futures: Sequence[FutureGoal], done: Mapping[Pair, int]) -> list[Candidate]:
        """``score=decayed_sum`` for upcoming goals: the beam score from START over ``future_depth`` steps,
        with the graph precedence factor of a goal not started (nothing done)."""
        g = self.g
        out = []
        for fg in futures:
            scores = self._start_scores.get(fg.goal)
            if scores is None:
                scores = self._start_scores[fg.goal] = self._decayed_scores(fg.goal, {g.START: 1.0},
                                                                            self.cfg.future_depth)
            pre = self._prereq_dsts(fg.goal)
            since = fg.start - self.cfg.lead_max
            for node, sc in scores.items():
                f = self.graph_precedence(fg.goal, node) if self.cfg.precedence == "graph" else 1.0
                c = min(1.0, sc * f) * fg.prob
                self._keep_future(out, fg, node, c, fg.start + float(g.offset[fg.goal, node]), pre.get(node, ()),
                                  since, done)
        self.proposed[FUTURE] += len(out)
        return out

    def routine_candidates(self, priors: Sequence[tuple[int, int, float, float]]) -> list[Candidate]:
        """Routine-prior moves (routine.py) whose share of past days reaches ``routine_conf``; their
        confidence is that share (it is already conditioned on where the object is now)."""
        out = []
        for obj, dst, share, t_exp in priors:
            if share < self.cfg.routine_conf:
                if self.trace is not None:
                    self.trace.note((obj, dst), BELOW_THRESHOLD)
                continue
            out.append(Candidate(obj, dst, t_exp, share, ROUTINE, -1))
        self.proposed[ROUTINE] += len(out)
        return out

    def _goal_nodes(self, goal: int):
        """Nodes of a goal with P(node), mean offset and same-object prerequisites (earlier nodes)."""
        hit = self._future_cache.get(goal)
        if hit is not None:
            return hit
        g = self.g
        nodes = np.flatnonzero(g.count[goal] > 0)
        info = []
        for v in nodes:
            obj, dst = g.index.nodes[v]
            earlier = [u for u in nodes if u != v and g.index.nodes[u][0] == obj and g.p_node[goal, u] >= 0.3
                       and g.offset[goal, u] < g.offset[goal, v]]
            earlier.sort(key=lambda u: g.offset[goal, u])
            info.append((int(v), float(g.p_node[goal, v]), float(g.offset[goal, v]),
                         tuple(g.index.nodes[u][1] for u in earlier)))
        self._future_cache[goal] = info
        return info

    def graph_prereqs(self, goal: int, node: int) -> list[tuple[int, float]]:
        """The reference harness's same-object prerequisites of ``node`` in ``goal``: nodes B of the same
        object from which ``node`` can be reached along the goal's observed transitions and whose mean offset
        is earlier, each with P(B on the path) = its share of the goal's segments."""
        key = (goal, node)
        hit = self._prereq_cache.get(key)
        if hit is not None:
            return hit
        g = self.g
        reach = self._reach.get(goal)
        if reach is None:
            nodes = g.local[goal]
            adj = g.trans[goal][np.ix_(nodes, nodes)] > 0
            r = adj.copy()
            while True:
                nxt = r | ((r.astype(np.int64) @ adj.astype(np.int64)) > 0)
                if (nxt == r).all():
                    break
                r = nxt
            reach = self._reach[goal] = ({int(v): i for i, v in enumerate(nodes)}, r)
        pos, r = reach
        out: list[tuple[int, float]] = []
        j = pos.get(node)
        if j is not None:
            obj = g.index.nodes[node][0]
            off = g.offset[goal, node]
            for b, i in pos.items():
                if b != node and g.index.nodes[b][0] == obj and r[i, j] and g.offset[goal, b] < off - 1e-6:
                    out.append((b, float(min(1.0, g.p_node[goal, b]))))
        self._prereq_cache[key] = out
        return out

    def graph_precedence(self, goal: int, node: int, done: Mapping[Pair, int] | None = None,
                         since: float = math.inf) -> float:
        """Π_B [1 - P(B on path) (1 - P(B done))]; B counts as done when it was performed (by anyone)
        at or after ``since``, the opening of the goal hypothesis."""
        f = 1.0
        for b, p_path in self.graph_prereqs(goal, node):
            done_b = 1.0 if done is not None and done.get(self.g.index.nodes[b], -1) >= since else 0.0
            f *= 1.0 - p_path * (1.0 - done_b)
        return f

    # -- P1: selection ---------------------------------------------------------------------
    def precedence(self, c: Candidate, here: int) -> float:
        """The soft precedence factor of a candidate when its object is at ``here``."""
        f = self.cfg.precedence_factor
        unsatisfied = len(c.prereqs)
        for i, d in enumerate(c.prereqs):
            if d == here:
                unsatisfied = len(c.prereqs) - 1 - i
        factor = f ** unsatisfied
        if unsatisfied == 0 and c.node >= 0 and self.g.source_share(c.node, here) <= 0.0:
            factor *= f  # never made from here: some prerequisite we do not know is missing
        return factor

    def select(self, candidates: Iterable[Candidate], t: int, arrangement: Mapping[int, int | None],
               leads: LeadTimes, accept: Acceptance, placed: Mapping[int, tuple[int, float]] | None = None
               ) -> list[Candidate]:
        """The moves to make now. ``placed``: object -> (destination, expected time) of the robot's
        own placements today; one the user has not had time to use yet (the object is still
        there and its expected time has not passed) is an unsatisfied prerequisite of moving
        that object on."""
        best: dict[int | Pair, Candidate] = {}  # per object, or per (object, destination) without one_per_object
        placed = placed or {}
        trace = self.trace
        note = trace.note if trace is not None else (lambda pair, stage: None)
        for c in candidates:
            here = arrangement.get(c.obj)
            if here is None or here == c.dst:
                continue
            if not self._placeable(c.obj, c.dst, arrangement):
                note((c.obj, c.dst), NOT_PLACEABLE)
                continue
            early = c.source == ROUTINE and self.cfg.routine_early  # its prior already says "next, and soon"
            if self.cfg.lead_gate and not early and c.time - t > leads.get((c.obj, c.dst)):
                note((c.obj, c.dst), EXPECTED_LATER)
                continue
            graph_prec = self.cfg.precedence == "graph"  # already in the confidence (candidates)
            prec = 1.0 if graph_prec else self.precedence(c, here)
            mine = placed.get(c.obj)
            release = mine[2] if mine is not None and len(mine) > 2 else (mine[1] + self.cfg.routine_hold if mine else 0)
            if (c.source == ROUTINE or self.cfg.hold_all) and mine is not None and mine[0] == here and t <= release:
                note((c.obj, c.dst), WAITING_PREREQUISITE)  # the person has not used our placement yet
                continue
            if not graph_prec and mine is not None and mine[0] == here and t <= mine[1]:
                prec *= self.cfg.precedence_factor  # the user has not used our placement yet
            acc = accept.factor((c.obj, c.dst), t)
            if c.source == ROUTINE and not self.cfg.routine_accept:
                acc = 1.0  # its days already leave the rejected placements out (accepted_only)
            u = c.conf * prec * acc
            if u < self.c_thresh:
                note((c.obj, c.dst), LOW_ACCEPTANCE if c.conf * acc < self.c_thresh else WAITING_PREREQUISITE)
                continue
            c.utility = u
            key = c.obj if self.cfg.one_per_object else (c.obj, c.dst)
            cur = best.get(key)
            if cur is None or u > cur.utility:
                if cur is not None and self.cfg.one_per_object:
                    note((cur.obj, cur.dst), OUTRANKED)
                best[key] = c
            elif self.cfg.one_per_object:
                note((c.obj, c.dst), OUTRANKED)
        if self.cfg.rank_by == "confidence":
            chosen = sorted(best.values(), key=lambda c: (-c.conf, c.time, c.obj, c.dst))
        else:
            chosen = sorted(best.values(), key=lambda c: (-c.utility, c.time, c.obj))
        if trace is not None:
            for k, c in enumerate(chosen):
                note((c.obj, c.dst), CHOSEN if k < self.max_moves else OVER_CAP)
        return chosen[: self.max_moves]

    def _placeable(self, obj: int, dst: int, arrangement: Mapping[int, int | None]) -> bool:
        """A destination the world would accept: a known node, not the object or inside it."""
        if dst == obj or dst == HOME_ID or dst not in self.info.nodes:
            return False
        return not is_ancestor(arrangement, obj, dst)

