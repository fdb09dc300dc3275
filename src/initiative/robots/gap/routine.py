"""Routine priors per object and time of day, the third source of GAP's anticipation.

The task graphs and the transformer anticipate *goals*: a step is proposed once the
filter sees its goal open, or once the transformer expects the goal within the horizon.
The miss counts (``initiative explain``) show where that leaves recall: most missed moves
that were never proposed at all are an object's first move of the day, made before any
step of its goal is visible. The routine prior answers the question a person's habits
answer: *on past days, when this object stood where it stands now at this time of day,
where did it go next, and how soon?*

For tick ``t`` and an object at ``here``, over past days ``d`` (weight ``γ^age``) on which
the object was at ``here`` at ``t``: the share of them on which its next move went to
``dst`` within ``horizon`` minutes is the candidate's confidence, the mean time of those
moves its expected time. A prior needs ``min_days`` such days; the destination must be
the most frequent one. The days are the robot's training days with its rejected moves
dropped and its accepted ones moved to the time of the user move they stood in for, so
the prior learns the person's times, not the robot's.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from ..predict import TraceBuilder
from ..models import TimeOfDayChain
from .observations import ObservedDay

NO_MOVE = -1


class RoutinePrior:
    def __init__(self, days: Sequence[ObservedDay], weights: Sequence[float], objects: Sequence[int],
                 initial: Mapping[int, int], ticks: Sequence[int]):
        self.objects = np.array(sorted(objects), dtype=np.int64)
        self.col = {int(o): i for i, o in enumerate(self.objects)}
        self.ticks = np.array(list(ticks), dtype=np.int64)
        self.t0, self.dt = int(self.ticks[0]), int(self.ticks[1] - self.ticks[0]) if len(self.ticks) > 1 else 1
        D, K, n = len(days), len(self.ticks), len(self.objects)
        self.w = np.asarray(weights, dtype=float)
        self.loc = np.zeros((D, K, n), dtype=np.int64)  # parent when the robot acts at tick k
        self.next_t = np.full((D, K, n), np.iinfo(np.int64).max // 4, dtype=np.int64)  # time of the next move
        self.next_dst = np.full((D, K, n), NO_MOVE, dtype=np.int64)
        init = np.array([int(initial.get(int(o), NO_MOVE)) for o in self.objects], dtype=np.int64)
        for d, day in enumerate(days):
            by_obj: dict[int, list] = {}
            for e in day.moves:
                if e.obj in self.col:
                    by_obj.setdefault(self.col[e.obj], []).append(e)
            self.loc[d] = init[None, :]
            for i, evs in by_obj.items():
                times = np.array([e.t for e in evs], dtype=np.int64)
                dsts = np.array([e.dst for e in evs], dtype=np.int64)
                # moves before tick k (strictly): the robot acts before the person at k
                before = np.searchsorted(times, self.ticks, side="left")
                self.loc[d, :, i] = np.where(before > 0, dsts[np.maximum(before - 1, 0)], evs[0].src)
                has = before < len(evs)
                idx = np.minimum(before, len(evs) - 1)
                self.next_t[d, :, i] = np.where(has, times[idx], self.next_t[d, :, i])
                self.next_dst[d, :, i] = np.where(has, dsts[idx], NO_MOVE)

    def candidates(self, t: int, arrangement: Mapping[int, int | None], horizon: float, min_days: float
                   ) -> list[tuple[int, int, float, float]]:
        """(object, destination, confidence, expected time) of every object with a routine prior now."""
        if not len(self.w):
            return []
        k = int(np.clip((t - self.t0) // self.dt, 0, len(self.ticks) - 1))
        here = np.array([arrangement.get(int(o), NO_MOVE) if arrangement.get(int(o)) is not None else NO_MOVE
                         for o in self.objects], dtype=np.int64)
        same = self.loc[:, k, :] == here[None, :]  # [D, n]
        support = (same * self.w[:, None]).sum(axis=0)
        soon = same & (self.next_t[:, k, :] - t <= horizon) & (self.next_dst[:, k, :] != NO_MOVE)
        cols = np.flatnonzero(soon.any(axis=0) & (support >= min_days))
        out = []
        for i in cols:
            rows = np.flatnonzero(soon[:, i])
            dsts = self.next_dst[rows, k, i]
            w = self.w[rows]
            uniq, inv = np.unique(dsts, return_inverse=True)
            mass = np.bincount(inv, weights=w)
            j = int(np.argmax(mass))
            sel = inv == j
            t_exp = float((self.next_t[rows[sel], k, i] * w[sel]).sum() / max(w[sel].sum(), 1e-12))
            out.append((int(self.objects[i]), int(uniq[j]), float(mass[j] / support[i]), t_exp))
        return out


class ChainPrior:
    """``routine_model=chain``: the same question answered by a time-of-day Markov chain (the markov
    baseline's model, smoothed over neighbouring ticks) fitted on the routine days.

    The confidence is the chain's probability that the object's *next* move goes to the destination
    within the horizon: the chance that it stays until step s, then leaves for it, summed over s. (The
    markov baseline's rule, the first step at which the most likely location changes, skips a place
    the object only passes through, e.g. the sink between the table and the cupboard.)"""

    def __init__(self, days: Sequence[ObservedDay], info, bandwidth: float, prior_weight: float):
        self.builder = TraceBuilder(info)
        self.dt = int(info.dt)
        self.chain = TimeOfDayChain(bandwidth, prior_weight).fit(
            [self.builder.from_events(d.index, d.moves) for d in days], self.builder.initial, self.builder.n_ticks)
        # (object, tick, location, steps) -> the next move's (location index, probability, probability-weighted
        # steps), or None: a pure function of the fitted chain, asked again at the same tick of every day until
        # the next retraining fits a new prior
        self._next: dict[tuple[int, int, int, int], tuple[int, np.float64, np.float64] | None] = {}

    def candidates(self, t: int, arrangement: Mapping[int, int | None], horizon: float, min_days: float
                   ) -> list[tuple[int, int, float, float]]:
        steps = max(1, int(np.ceil(horizon / self.dt)))
        k0 = self.builder.tick_index(t)
        out = []
        for i, obj in enumerate(self.builder.objects):
            here = arrangement.get(obj)
            locs = self.chain.locs[i]
            j = int(np.searchsorted(locs, here)) if here is not None else len(locs)
            if j >= len(locs) or locs[j] != here or len(locs) == 1:
                continue  # never seen here (or never moves)
            key = (i, k0, j, steps)
            if key not in self._next:
                self._next[key] = self._next_move(i, j, k0, steps)
            found = self._next[key]
            if found is None:
                continue
            d, p, when = found
            out.append((int(obj), int(locs[d]), float(p), float(t + self.dt * when / p)))
        return out

    def _next_move(self, i: int, j: int, k0: int, steps: int) -> tuple[int, np.float64, np.float64] | None:
        """Object i, at location j at tick k0: the likeliest place its next move within ``steps`` ticks goes to,
        that move's probability and its probability-weighted step count; None when it surely stays."""
        K = self.builder.n_ticks
        locs = self.chain.locs[i]
        stay, nxt, when = 1.0, np.zeros(len(locs)), np.zeros(len(locs))
        for s in range(steps):
            if k0 + s >= K:
                break
            row = self.chain.P[i][k0 + s][j]
            leave = stay * row
            leave[j] = 0.0
            nxt += leave
            when += leave * s
            stay *= float(row[j])
        d = int(np.argmax(nxt))
        if nxt[d] <= 0.0:
            return None
        return d, nxt[d], when[d]

    def next_elsewhere(self, obj: int, here: int, dst: int, t: int, ratio: float = 1.0) -> bool:
        """Whether the chain finds the object's next move today (whenever it comes) more than ``ratio``
        times likelier to go somewhere other than ``dst`` than to ``dst``; False where it has never seen
        the object here."""
        i = self.builder.index.get(obj)
        if i is None:
            return False
        locs = self.chain.locs[i]
        j = int(np.searchsorted(locs, here))
        if j >= len(locs) or locs[j] != here:
            return False
        rows = self.chain.P[i][max(0, self.builder.tick_index(t)):, j, :]  # [S, L]
        stay = np.concatenate(([1.0], np.cumprod(rows[:-1, j])))  # still here at step s
        nxt = (stay[:, None] * rows).sum(axis=0)
        nxt[j] = 0.0
        d = int(np.searchsorted(locs, dst))
        to_dst = float(nxt[d]) if d < len(locs) and locs[d] == dst else 0.0
        return float(nxt.sum()) - to_dst > ratio * to_dst


__all__ = ["ChainPrior", "RoutinePrior"]
