"""The rule-based adaptive user (``--user adaptive``): the LLM user's decision without an LLM.

It applies the rules that the paper's human-model prompt states and its five examples
illustrate, in this order, to a robot move of object *o* to *d* that the loop asks about
(the loop never asks when *d* is the destination of *o*'s next planned move in the window):

1. **allow** when *d* is where the next planned move of *o* in the window picks it up (its
   source): typically the robot put it back where it was. The plan goes on unchanged and
   that move is done as-is at its time; no trip is saved by carrying it early, and a
   redirect would count a move the person makes exactly as planned as corrected.
2. **redirect** when the plan moves *o* again within the window: it is needed at a known
   place soon, so the person carries it there now, in one trip (prompt: "If you'll need this
   object soon at a known place ... move it straight there now"; example 3).
3. **undo** when leaving it is harmful: *o* is perishable (it starts the day in cold
   storage, i.e. inside a ``fridge``/``freezer``) and the robot took it out of cold storage
   to a place that is not cold (prompt: "a perishable food left out of the fridge will
   spoil"; example 4).
4. **undo** when *d* is not a place where this person ever puts *o*: no recorded move of
   the household's days puts *o* on or in a node of *d*'s class, nor is that class where
   *o* starts the day (example 1: "The knifeblock is not where the plate belongs"; the
   prompt's "or if you have no foreseeable use for it", read with examples 2 and 5, which
   allow an unneeded object left at a reasonable place). Off with ``unfamiliar_undo=false``.
5. otherwise **allow** (examples 2 and 5: "a reasonable home for the mug and you don't need
   it; let it be").

With probability ``noise`` (seeded by the loop's per-day generator, two draws per query
whatever the rate, so runs that differ only in ``noise`` share their random numbers) the
decision is replaced by another feasible one chosen uniformly (redirect is feasible only
when the object has a planned move in the window); those decisions have source ``noise``.

How this differs from the LLM user: it sees the same context but reads only the object's
next planned move, the object's cold-storage status and the person's recorded places for
it. It ignores the current activity, the day's history and the rationale; it never
redirects without a planned move, never undoes an object it needs in the window (the LLM
may, as in example 1) and never allows a harmful placement. It is deterministic apart from
the seeded noise, where the LLM is stochastic and may also be inconsistent.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from ...data.model import Day, Household
from ...errors import UsageError
from ...options import config_from_options
from .base import ALLOW, REDIRECT, UNDO, Reaction, ReactionContext

COLD_STORAGE = ("fridge", "freezer")


@dataclass(frozen=True)
class AdaptiveConfig:
    noise: float = 0.0  # probability of replacing the rule's decision by another feasible one
    unfamiliar_undo: bool = True  # rule 3
    cold_storage: tuple = COLD_STORAGE  # class names whose initial contents are perishable

    def __post_init__(self) -> None:
        if not 0.0 <= self.noise <= 1.0:
            raise UsageError(f"adaptive user option noise={self.noise}: must be between 0 and 1")


def _inside(node: int | None, arrangement: Mapping[int, int | None], cold: set[int]) -> bool:
    seen = 0
    while node is not None and seen < 10_000:
        if node in cold:
            return True
        node = arrangement.get(node)
        seen += 1
    return False


class _HouseholdHabits:
    """What the person knows about their own household: cold storage, perishables, usual places."""

    def __init__(self, household: Household, cold_classes: tuple):
        label = household.info.label
        self.cold = {n.id for n in household.nodes.values() if n.cls in cold_classes}
        start = {**household.static_parent, **household.initial_arrangement}
        self.perishable = {o for o in household.initial_arrangement if _inside(start[o], start, self.cold)}
        places: dict[int, set[str]] = {o: {label(p)} for o, p in household.initial_arrangement.items()}
        for day in household.days:
            for m in day.moves:
                places.setdefault(m.obj, set()).add(label(m.dst))
        self.places = places


class RuleBasedAdaptiveUser:
    """Allow / undo / redirect by the prompt's rules, with seeded noise. See the module docstring."""

    name = "adaptive"
    adaptive = True

    def __init__(self, config: AdaptiveConfig = AdaptiveConfig()):
        self.config = config
        self._habits: dict[int, _HouseholdHabits] = {}
        self._rng = np.random.default_rng(0)
        self.rules: Counter = Counter()

    def habits(self, household: Household) -> _HouseholdHabits:
        h = self._habits.get(id(household))
        if h is None:
            h = self._habits[id(household)] = _HouseholdHabits(household, tuple(self.config.cold_storage))
        return h

    def start_day(self, household: Household, day: Day, rng: np.random.Generator) -> None:
        self._rng = rng
        self.habits(household)

    def decide(self, ctx: ReactionContext) -> tuple[str, str, str]:
        """(decision, rule, rationale) by the rules alone, without noise."""
        h = self.habits(ctx.household)
        label = ctx.household.info.label
        o, d = label(ctx.move.obj), label(ctx.move.dst)
        if ctx.next_planned is not None and ctx.next_planned.move.src == ctx.move.dst:
            p = ctx.next_planned.move
            return ALLOW, "at_plan_source", (f"The {o} is back on the {d}, where I pick it up at "
                                             f"{p.t // 60:02d}:{p.t % 60:02d} anyway; nothing to change.")
        if ctx.next_planned is not None:
            p = ctx.next_planned.move
            return REDIRECT, "needed_in_window", (f"I need the {o} at the {label(p.dst)} at {p.t // 60:02d}:"
                                                  f"{p.t % 60:02d}, so I carry it there now in one trip.")
        if (ctx.move.obj in h.perishable and _inside(ctx.move.src, ctx.arrangement, h.cold)
                and not _inside(ctx.move.dst, ctx.arrangement, h.cold)):
            return UNDO, "perishable_out_of_cold", f"The {o} will spoil on the {d}; it goes back in the cold."
        if self.config.unfamiliar_undo and d not in h.places.get(ctx.move.obj, ()):
            return UNDO, "unfamiliar_place", f"The {d} is not where the {o} belongs and I don't need it soon."
        return ALLOW, "fine_where_it_is", f"The {d} is a fine place for the {o} and I don't need it soon."

    def react(self, ctx: ReactionContext) -> Reaction:
        decision, rule, why = self.decide(ctx)
        draw, which = self._rng.random(2)  # always drawn: common random numbers across noise rates
        if draw < self.config.noise:
            options = [x for x in (ALLOW, UNDO, REDIRECT) if x != decision and (x != REDIRECT or ctx.next_planned)]
            pick = options[min(int(which * len(options)), len(options) - 1)]
            self.rules[f"noise:{rule}->{pick}"] += 1
            return Reaction(pick, f"(noise) instead of {decision}: {why}", "noise")
        self.rules[rule] += 1
        return Reaction(decision, why, "rule")

    def report(self) -> dict:
        return {"kind": "adaptive", "noise": self.config.noise, "unfamiliar_undo": self.config.unfamiliar_undo,
                "cold_storage": list(self.config.cold_storage), "rules": dict(sorted(self.rules.items()))}


def make(**options) -> RuleBasedAdaptiveUser:
    return RuleBasedAdaptiveUser(config_from_options(AdaptiveConfig, options, "adaptive user"))
