"""A1 task graphs: how the user tends to perform each goal.

Per goal, a directed graph whose nodes are *moves of an object to a destination*
``(obj, dst)``, with a virtual START and END node. Each node keeps its visit count, how
many of those visits the robot made, and its mean timing offset from the goal's start;
each edge a transition count. Counts are recency-weighted: a segment seen ``k`` days
before the newest day weighs ``γ**k``. Transition probabilities are normalised over a
node's outgoing edges with Laplace smoothing ``α`` over the goal's own nodes (and END):

    P(v | u) = (c(u, v) + α) / (Σ_w c(u, w) + α K_g)

(``smoothing="successors"``, the reference harness's ``TaskGraph.transition_probs``: α over u's observed
successors only, ``P(v | u) = (c(u, v) + α) / (Σ_w c(u, w) + α b_u)`` for the ``b_u`` nodes (or END) that
followed u, and 0 for the rest.)

The particle filter needs, for every goal, the highest-probability path of at most
``CONT_HOPS`` hops between any two nodes; it is precomputed here as the max-product
closure ``best[g, u, v]``, on one global node index so that the filter can look rows up
for all particles at once.

γ is chosen at each retraining by a prequential (one-step-ahead) grid search: for each
candidate γ, each of the newest days is scored by the log-likelihood of its segments'
node sequences under graphs fitted on the days before it.
"""

from __future__ import annotations

import math
from collections import Counter, defaultdict
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from .curators.base import Curation
from .observations import ROBOT, ObservedDay

Node = tuple[int, int]  # (object, destination)


@dataclass(frozen=True)
class GraphStats:
    goals: int
    nodes: int
    edges: int
    robot_share: float


class NodeIndex:
    """A stable global index of (object, destination) nodes; START and END follow the nodes."""

    def __init__(self, nodes: Sequence[Node] = ()):
        self.nodes: list[Node] = []
        self.index: dict[Node, int] = {}
        for n in nodes:
            self.add(n)

    def add(self, node: Node) -> int:
        v = self.index.get(node)
        if v is None:
            v = self.index[node] = len(self.nodes)
            self.nodes.append(node)
        return v

    def get(self, obj: int, dst: int) -> int | None:
        return self.index.get((obj, dst))

    def __len__(self) -> int:
        return len(self.nodes)


def _segments(curation: Curation, days: Mapping[int, ObservedDay], index: NodeIndex):
    """(day, goal name, start, [(node, offset, is_robot, src)]) for every curated segment."""
    for d in sorted(curation.days):
        day = days.get(d)
        if day is None:
            continue
        for s in curation.days[d]:
            seq = []
            for i in s.moves:
                m = day.moves[i]
                seq.append((index.add((m.obj, m.dst)), m.t - s.start, m.actor == ROBOT, m.src))
            if seq:
                yield d, s.goal, s.start, seq


def max_product_closure(P: np.ndarray, hops: int) -> np.ndarray:
    """best[u, v] = the largest product of transition probabilities over paths u -> v of 1..hops edges."""
    best = P.copy()
    cur = P
    for _ in range(hops - 1):
        cur = np.max(cur[:, :, None] * P[None, :, :], axis=1)
        np.maximum(best, cur, out=best)
    return best


class TaskGraphs:
    """The task graphs of every goal, fitted on curated days with recency weight γ."""

    def __init__(self, goals: Sequence[str], index: NodeIndex, alpha: float, hops: int, smoothing: str = "goal"):
        self.goals = list(goals)
        self.goal_index = {g: i for i, g in enumerate(self.goals)}
        self.index = index
        self.alpha, self.hops = alpha, hops
        self.smoothing = smoothing
        G, V = len(self.goals), len(index)
        self.V, self.S = V, V + 2
        self.START, self.END = V, V + 1
        self.count = np.zeros((G, V))
        self.robot = np.zeros((G, V))
        self.offset_sum = np.zeros((G, V))
        self.trans = np.zeros((G, self.S, self.S))
        self.seg_weight = np.zeros(G)
        self.dur_sum = np.zeros(G)
        self.starts: list[list[tuple[int, float]]] = [[] for _ in range(G)]
        self.src: dict[int, Counter] = defaultdict(Counter)  # node -> weighted sources
        self.day_weight = 0.0
        self.gamma = 1.0

    # -- fitting ---------------------------------------------------------------------------
    @classmethod
    def fit(cls, curation: Curation, days: Mapping[int, ObservedDay], gamma: float, alpha: float = 0.5,
            hops: int = 4, index: NodeIndex | None = None, ref_day: int | None = None, smoothing: str = "goal"
            ) -> "TaskGraphs":
        index = index if index is not None else NodeIndex()
        segs = list(_segments(curation, days, index))
        day_ids = sorted(d for d in curation.days if d in days)
        ref = ref_day if ref_day is not None else (max(day_ids) if day_ids else 0)
        tg = cls(curation.names, index, alpha, hops, smoothing)
        tg.gamma = gamma
        tg.day_weight = float(sum(gamma ** (ref - d) for d in day_ids))
        for d, goal, start, seq in segs:
            g = tg.goal_index.get(goal)
            if g is None:
                continue
            w = gamma ** (ref - d)
            tg.seg_weight[g] += w
            tg.starts[g].append((start, w))
            tg.dur_sum[g] += w * seq[-1][1]
            prev = tg.START
            for v, off, is_robot, src in seq:
                tg.count[g, v] += w
                tg.offset_sum[g, v] += w * off
                if is_robot:
                    tg.robot[g, v] += w
                tg.src[v][src] += w
                tg.trans[g, prev, v] += w
                prev = v
            tg.trans[g, prev, tg.END] += w
        tg._finish()
        return tg

    def _finish(self) -> None:
        G, S = len(self.goals), self.S
        self.P = np.zeros((G, S, S))
        self.best = np.zeros((G, S, S))
        self.local: list[np.ndarray] = []
        for g in range(G):
            nodes = np.flatnonzero(self.count[g] > 0)
            self.local.append(nodes)
            if not len(nodes):
                continue
            rows = np.concatenate([nodes, [self.START]])
            cols = np.concatenate([nodes, [self.END]])
            c = self.trans[g][np.ix_(rows, cols)]
            support = np.ones_like(c)
            support[np.arange(len(nodes)), np.arange(len(nodes))] = 0.0  # an object cannot go where it is
            if self.smoothing == "successors":
                support = support * (c > 0)  # only what was seen to follow (the reference's smoothing)
            num = (c + self.alpha) * support
            p = num / np.maximum(num.sum(axis=1, keepdims=True), 1e-300)
            self.P[g][np.ix_(rows, cols)] = p
            # closure on the local square matrix [nodes + START + END]
            k = len(nodes)
            L = np.zeros((k + 2, k + 2))
            L[np.ix_(np.r_[0:k, k], np.r_[0:k, k + 1])] = p
            B = max_product_closure(L, self.hops)
            full = np.concatenate([nodes, [self.START, self.END]])
            self.best[g][np.ix_(full, full)] = B
        with np.errstate(invalid="ignore", divide="ignore"):
            self.offset = np.where(self.count > 0, self.offset_sum / np.maximum(self.count, 1e-12), 0.0)
            self.p_node = np.minimum(1.0, self.count / np.maximum(self.seg_weight[:, None], 1e-12))
            self.duration = self.dur_sum / np.maximum(self.seg_weight, 1e-12)

    # -- queries ---------------------------------------------------------------------------
    def node(self, obj: int, dst: int) -> int | None:
        v = self.index.get(obj, dst)
        return v if v is not None and v < self.V else None

    def rate(self) -> np.ndarray:
        """Expected occurrences of each goal per day."""
        return self.seg_weight / max(self.day_weight, 1e-12)

    def time_prior(self, ticks: Sequence[int], std_floor: float, dt: int) -> np.ndarray:
        """P(goal g starts in the tick ending at t) for every goal and tick: the goal's rate
        times a Gaussian kernel density of its start times (bandwidth: the std floor)."""
        ticks = np.asarray(list(ticks), dtype=float)
        out = np.zeros((len(self.goals), len(ticks)))
        rate = self.rate()
        sigma = float(std_floor)
        for g, st in enumerate(self.starts):
            if not st:
                continue
            s = np.array([a for a, _ in st], dtype=float)
            w = np.array([b for _, b in st], dtype=float)
            dens = np.exp(-0.5 * ((ticks[:, None] - s[None, :]) / sigma) ** 2) / (sigma * math.sqrt(2 * math.pi))
            out[g] = rate[g] * (dens @ w) / w.sum() * dt
        return np.minimum(out, 1.0)

    def source_share(self, v: int, src: int) -> float:
        """Share of the times node ``v`` was performed from ``src`` (1.0 when never seen)."""
        c = self.src.get(v)
        if not c:
            return 1.0
        tot = sum(c.values())
        return c.get(src, 0.0) / tot if tot else 1.0

    def successors(self, g: int, u: int) -> list[tuple[int, float]]:
        row = self.P[g, u]
        nz = np.flatnonzero(row)
        return [(int(v), float(row[v])) for v in nz]

    def stats(self) -> GraphStats:
        edges = int(sum(np.count_nonzero(self.trans[g]) for g in range(len(self.goals))))
        tot = float(self.count.sum())
        return GraphStats(len(self.goals), int(self.V), edges, float(self.robot.sum() / tot) if tot else 0.0)


# -- γ selection ---------------------------------------------------------------------------
def select_gamma(curation: Curation, days: Mapping[int, ObservedDay], grid: Sequence[float], eval_days: Sequence[int],
                 alpha: float) -> tuple[float, dict[float, float]]:
    """Prequential grid search: the γ whose graphs (fitted on earlier days) best predict each
    of ``eval_days``' segments, by mean log-likelihood per transition."""
    index = NodeIndex()
    segs = list(_segments(curation, days, index))
    goals = {g: i for i, g in enumerate(curation.names)}
    S = len(index) + 2
    START, END = S - 2, S - 1
    rows = []  # (day, goal, u, v)
    for d, goal, _start, seq in segs:
        g = goals.get(goal)
        if g is None:
            continue
        prev = START
        for v, *_ in seq:
            rows.append((d, g, prev, v))
            prev = v
        rows.append((d, g, prev, END))
    if not rows:
        return float(grid[-1]), {}
    arr = np.array(rows, dtype=np.int64)
    G = len(goals)
    flat = (arr[:, 1] * S + arr[:, 2]) * S + arr[:, 3]
    node_flat = arr[:, 1] * S + arr[:, 3]
    evals = [d for d in eval_days if np.any(arr[:, 0] < d) and np.any(arr[:, 0] == d)]
    scores: dict[float, float] = {}
    if not evals:
        return float(grid[-1]), scores
    for gamma in grid:
        total, n = 0.0, 0
        for d in evals:
            past = arr[:, 0] < d
            w = np.power(float(gamma), (d - 1 - arr[past, 0]).astype(float))
            c = np.bincount(flat[past], weights=w, minlength=G * S * S).reshape(G, S, S)
            seen = np.bincount(node_flat[past], weights=w, minlength=G * S).reshape(G, S) > 0  # nodes (and END)
            rowsum = c.sum(axis=2)
            k_targets = seen.sum(axis=1)  # nodes of the goal + END
            test = arr[:, 0] == d
            for _d, g, u, v in arr[test]:
                if not seen[g].any():
                    continue  # a goal first seen today: nothing to predict it with
                k = k_targets[g] - (1 if u != START and seen[g, u] else 0) + (0 if seen[g, v] else 1)
                p = (c[g, u, v] + alpha) / (rowsum[g, u] + alpha * max(k, 1))
                total += math.log(max(p, 1e-12))
                n += 1
        scores[float(gamma)] = total / n if n else float("-inf")
    best = max(scores, key=lambda g: (scores[g], g))
    return best, scores
