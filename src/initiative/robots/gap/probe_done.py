"""A diagnostic variant of GAP, like those in ``probes.py``: the precedence factor read from the filter's done sets.

Under ``precedence=graph`` a candidate step C of an open goal g is scaled by Π_B [1 − P(B on path) · (1 − P(B done))]
over its same-object prerequisites B. The reference (``Maithili/GAP``, ``GraphParticleFilter.actuation_view``) takes
P(B done) from its particles: the weight of the particles in which g is open and B is in that open goal's own done
set, over P(g open). A node enters that set when the particle assigned a person's move to g, or when the robot made
the move while g was open there (``observe_robot``); an undo of a robot placement takes it out again
(``observe_reaction``). Ours (``planner.Planner._current_decayed``) takes it from the robot's own log: B is done for
a (goal, marker) hypothesis when anyone made that move since the hypothesis opened, whichever goal the filter gave
the move to, and an undone placement stays done. Under ``filter_rules=reference`` our filter keeps the reference's
done sets (``ParticleFilter.done``); this variant reads P(B done) from them.

It lives in its own module so that the published cells of the other probes keep their fingerprint. The measured
chain (``experiments/chain.py``) runs it as the step after ``reference_transformer``, whose components it keeps.
Load it with ``--robot initiative.robots.gap.probe_done:reference_done --robot-opt preset=harness``.
"""

from __future__ import annotations

from collections import defaultdict
from typing import Mapping, Sequence

import numpy as np

from ...errors import UsageError
from . import robot as _robot
from .particle_filter import OpenGoal, ParticleFilter
from .planner import CURRENT, Candidate, Pair, Planner
from .probes import ReferenceTransformerGap


def filter_done_share(pf: ParticleFilter, goal: int) -> np.ndarray:
    """P(node done | ``goal`` open) for every node: the weight of the particles in which ``goal`` is open with the
    node in that slot's done set, over the weight of those in which it is open (the reference's done_mass)."""
    slot_w = np.where(pf.goal == goal, pf.weights()[None, :], 0.0)  # [K, N]
    p_open = float(slot_w.sum())
    if p_open <= 0.0:
        return np.zeros(pf.S)
    return np.einsum("kn,kns->s", slot_w, pf.done) / p_open


class ReferenceDonePlanner(Planner):
    """The planner whose precedence factor takes P(B done) from the filter (``filter_done_share``)."""

    robot: "ReferenceDoneGap"

    def _current_decayed(self, hypotheses: Sequence[OpenGoal], done: Mapping[Pair, int]) -> list[Candidate]:
        g = self.g
        by_goal: dict[int, list[OpenGoal]] = defaultdict(list)
        for og in hypotheses:
            if og.weight > 0.0:
                by_goal[og.goal].append(og)
        agg: dict[Pair, Candidate] = {}
        for goal, hs in by_goal.items():
            p_open = sum(h.weight for h in hs)
            start: dict[int, float] = defaultdict(float)
            for h in hs:
                start[h.marker] += h.weight / p_open
            base = sum(h.weight * (h.last_t - (g.offset[goal, h.marker] if h.marker < g.V else 0.0))
                       for h in hs) / p_open
            share = filter_done_share(self.robot.pf, goal)
            pre = self._prereq_dsts(goal)
            for node, sc in self._decayed_scores(goal, start, self.cfg.beam_depth).items():
                obj, dst = g.index.nodes[node]
                f = 1.0
                for b, p_path in self.graph_prereqs(goal, node):
                    f *= 1.0 - p_path * (1.0 - float(share[b]))
                c = min(1.0, sc * f * p_open)
                if c <= 0.0:
                    continue
                cur = agg.get((obj, dst))
                if cur is None or c > cur.conf:
                    agg[(obj, dst)] = Candidate(obj, dst, base + float(g.offset[goal, node]), c, CURRENT, goal,
                                                pre.get(node, ()), node=node)
        return self._above_threshold(agg)


class ReferenceDoneGap(ReferenceTransformerGap):
    """The reference_transformer probe with the reference's P(B done) in the precedence factor."""

    name = "gap-probe-reference-done"

    def __init__(self, ctx):
        super().__init__(ctx)
        cfg = self.cfg
        if cfg.filter_rules != "reference" or cfg.score != "decayed_sum" or cfg.precedence != "graph" or cfg.skip_done:
            raise UsageError("the reference_done probe reads the reference's done sets: run it with preset=harness "
                             "(filter_rules=reference, score=decayed_sum, precedence=graph, skip_done=false)")

    def retrain(self, day: int) -> None:
        # GapRobot.retrain builds robot.py's Planner; the swap lasts this call only, as the transformer's does
        _robot.Planner = ReferenceDonePlanner
        try:
            super().retrain(day)
        finally:
            _robot.Planner = Planner
        self.planner.robot = self


def reference_done(ctx) -> ReferenceDoneGap:
    return ReferenceDoneGap(ctx)


__all__ = ["reference_done", "filter_done_share", "ReferenceDoneGap", "ReferenceDonePlanner"]
