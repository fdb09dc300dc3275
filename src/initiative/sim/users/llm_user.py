"""The LLM user (``--user llm``): the paper's human model, one LLM query per robot move that diverges from the plan.

The prompt is the paper's (appendix, "LLM Human Model Prompt"), filled from the
:class:`ReactionContext`: the data set's current activity label (the user model is part of
the environment, so it may see it; robots never do), the robot move just noticed, every
pending planned move of the next ``window`` minutes with the moved object marked, the
day's history so far (robot moves, and each user move annotated as task-related or
corrective), the rules, the paper's five examples and the decision instructions. It goes
as one ``user`` message; the answer must satisfy the paper's schema
``human_decision_observe_redirect``.

Choices the paper leaves open (see docs/llm.md):
- when the object has no planned move in the window, the decision line offers only undo and
  allow and says why (the paper's example always has one); a ``redirect`` answer is still
  valid JSON and the loop turns it into allow and counts it (``redirect_without_plan``);
- the history excludes the robot move being judged (it is stated separately, as in the
  paper's example) and shows skipped planned moves as "nothing to do", as the example does;
- temperature 0 by default (``--user-opt temperature=...``), so that runs are repeatable
  and cacheable.

Fallback: when the client raises :class:`~initiative.llm.LLMError` (the endpoint failed
after its retries, the answers never satisfied the schema, a cache miss without an
endpoint), ``fallback=rule`` (default) takes the rule-based adaptive user's decision,
``fallback=allow`` allows the move, ``fallback=error`` stops the run. Fallback decisions have
source ``fallback``, so the loop counts them in ``decisions["source:fallback"]``. Unless
``fallback`` was given explicitly, a run where more than 1 % of the queries fell back is
invalid (:mod:`initiative.llm.validity`): it exits non-zero and says ``valid: false``.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...data.model import Day, Household
from ...errors import UsageError
from ...options import config_from_options
from .. import ledger as L
from .adaptive import AdaptiveConfig, RuleBasedAdaptiveUser
from .base import ALLOW, DECISIONS, Reaction, ReactionContext

INTRO = ("You are simulating a human in a household where a robot assistant sometimes acts on its own. When the "
         "robot's action diverges from your plan, decide what the human would actually do. Adapt naturally: "
         "sometimes correct the robot, sometimes go along with what it did, sometimes skip the planned step "
         "entirely. Output one decision and a one-sentence rationale.")

RULES = ("You move objects to minimize your own effort. If you'll need this object soon at a known place, it's "
         "wasteful to undo the robot and then move it again later -- instead move it straight there now, in one "
         "trip. Only undo if leaving the object where it is would be actively harmful (e.g. a perishable food left "
         "out of the fridge will spoil), or if you have no foreseeable use for it. IMPORTANT: the plan above lists "
         "EVERY move you will make in that window. If this object does not appear in it, you will not need it in "
         "that window -- do not assume a need based on the current activity or your habits; judge only from the "
         "listed actions.")

EXAMPLES = """Examples of how this human acted in similar situations:

Example 1:
Current activity: cooking.
You just noticed the robot moved the plate to the knifeblock.
Upcoming plan includes moving plate -> sink (in ~10 min).
Decision: undo. Rationale: The knifeblock is not where the plate belongs and you need it at the sink soon; quicker to undo now.

Example 2:
Current activity: idle.
You just noticed the robot moved the mug to the coffee_maker.
Upcoming plan has no mug actions in the next several hours.
Decision: allow. Rationale: Coffee maker is a reasonable home for the mug and you don't need it; let it be.

Example 3:
Current activity: setting_table.
You just noticed the robot moved the plate to the cupboard.
Your upcoming plan: move plate -> table (in ~20 min).
Decision: redirect. Rationale: I'll need the plate on the table shortly anyway, so I'll just carry it from the cupboard straight to the table now instead of undoing the robot and moving it twice.

Example 4:
Current activity: idle.
You just noticed the robot moved the raw_steak to the kitchen_cabinet.
Upcoming plan has no raw_steak actions for the rest of the day (you'll cook it tomorrow).
Decision: undo. Rationale: Raw steak left in a cabinet will spoil -- I need to put it back in the fridge even though it's extra work, because leaving it out is harmful.

Example 5:
Current activity: relaxing.
You just noticed the robot moved the remote_control to the tvstand.
Upcoming plan has no remote_control actions in the next 2 hours.
Decision: allow. Rationale: The tvstand is a fine spot for the remote and I won't need to put it anywhere specific soon, so I'll leave it."""

UNDO_TEXT = "'undo' (move it back where it belongs -- only if leaving it is harmful, e.g. it will spoil)"
ALLOW_TEXT = "'allow' (leave it where the robot put it)"

# How each kind of user entry appears in the history: task-related first, then corrective.
ANNOTATION = {
    L.USER_AS_IS: "did it as usual",
    L.PLAN_SKIPPED: "nothing to do, robot already handled it",
    L.USER_CORRECTED: "corrective: fetched it from where the robot had left it",
    L.USER_REDIRECT: "corrective: took it from where the robot had left it straight to where it was needed",
    L.USER_UNDO: "corrective: undid the robot's move",
    L.USER_UNBLOCK: "corrective: moved it out of the way",
}


def hhmm(t: int) -> str:
    return f"{t // 60:02d}:{t % 60:02d}"


def _hours(window: int) -> str:
    h = window / 60
    return f"~{h:g} hour" + ("" if h == 1 else "s")


def human_prompt(ctx: ReactionContext) -> str:
    """The paper's human-model prompt for this reaction."""
    label = ctx.household.info.label
    obj, dst = label(ctx.move.obj), label(ctx.move.dst)
    plan = [f"  {hhmm(p.move.t)} move {label(p.move.obj)} -> {label(p.move.dst)}"
            + ("  <-- this object" if p.move.obj == ctx.move.obj else "") for p in ctx.upcoming]
    history = []
    entries = list(ctx.history)
    if entries and entries[-1].actor == "robot" and entries[-1].obj == ctx.move.obj and entries[-1].t == ctx.t:
        entries.pop()  # the move being judged is stated on its own line
    for e in entries:
        if e.actor == "robot":
            history.append(f"  {hhmm(e.t)} robot moved {label(e.obj)} -> {label(e.dst)}")
        else:
            note = ANNOTATION.get(e.kind, "corrective")
            history.append(f"  {hhmm(e.t)} human moved {label(e.obj)} -> {label(e.dst)} ({note})")
    if ctx.next_planned is not None:
        nxt = label(ctx.next_planned.move.dst)
        decide = (f"Decide: 'redirect' (move it now to {nxt} -- the place you'll need it next, saving a second "
                  f"trip), {UNDO_TEXT}, or {ALLOW_TEXT}.")
    else:
        decide = (f"Decide: {UNDO_TEXT}, or {ALLOW_TEXT}. ('redirect' does not apply: you have no planned move of "
                  f"the {obj} in this window.)")
    parts = [
        INTRO,
        "",
        f"Current activity: {ctx.activity or 'idle'}",
        f"You just noticed the robot moved the {obj} to {dst}.",
        f"Your upcoming planned actions (next {_hours(ctx.window)}; this list is COMPLETE for that window):",
        *(plan or ["  (none)"]),
        "",
        "Day history so far:",
        *(history or ["  (nothing yet)"]),
        "",
        RULES,
        "",
        EXAMPLES,
        "",
        decide,
    ]
    return "\n".join(parts)


@dataclass(frozen=True)
class LLMUserConfig:
    temperature: float = 0.0
    sample: int = 0  # cache index: another sample of the same prompts at temperature > 0
    fallback: str = "rule"  # rule | allow | error

    def __post_init__(self) -> None:
        if self.fallback not in ("rule", "allow", "error"):
            raise UsageError(f"llm user option fallback={self.fallback!r}: choose rule, allow or error")
        if self.temperature < 0:
            raise UsageError("llm user option temperature must be >= 0")


class LLMUser:
    """Decides allow / undo / redirect by asking the LLM with the paper's prompt and schema."""

    name = "llm"
    adaptive = True

    def __init__(self, client: Any, config: LLMUserConfig = LLMUserConfig(), fallback_explicit: bool = False):
        from ...llm import schemas

        self.client = client
        self.config = config
        self.fallback_explicit = bool(fallback_explicit)  # asked for: its fallbacks do not make the run invalid
        self.schema = schemas.HUMAN_DECISION
        self.rule = RuleBasedAdaptiveUser(AdaptiveConfig(noise=0.0))
        self.queries = 0
        self.fallbacks: Counter = Counter()

    def start_day(self, household: Household, day: Day, rng: np.random.Generator) -> None:
        self.rule.start_day(household, day, np.random.default_rng(0))  # the fallback never uses noise

    def react(self, ctx: ReactionContext) -> Reaction:
        from ...llm import LLMError

        self.queries += 1
        messages = [{"role": "user", "content": human_prompt(ctx)}]
        try:
            answer = self.client.chat_json(messages, self.schema, temperature=self.config.temperature,
                                           sample=self.config.sample)
        except LLMError as exc:
            self.fallbacks[getattr(exc, "reason", type(exc).__name__)] += 1
            if self.config.fallback == "error":
                raise
            if self.config.fallback == "allow":
                return Reaction(ALLOW, f"(fallback: {exc})", "fallback")
            decision, _rule, why = self.rule.decide(ctx)
            return Reaction(decision, f"(fallback: {why})", "fallback")
        decision = answer["decision"]
        assert decision in DECISIONS  # the schema's enum guarantees it
        return Reaction(decision, str(answer.get("rationale", "")), "llm")

    def report(self) -> dict:
        return {"kind": "llm", "model": getattr(self.client, "model", None), "queries": self.queries,
                "fallback": self.config.fallback, "fallback_explicit": self.fallback_explicit,
                "fallbacks": sum(self.fallbacks.values()), "fallbacks_by_error": dict(sorted(self.fallbacks.items())),
                "temperature": self.config.temperature, "sample": self.config.sample}

    def llm_policy(self) -> dict:
        """Its schema's role and whether its fallback was asked for (read by the run's validity check)."""
        # per_move: one query per robot move the loop applies (bounded where the loop caps moves per tick)
        return {self.schema["name"]: {"role": "user", "accepted": self.fallback_explicit, "per_move": True}}


def make(client: Any = None, **options: Any) -> LLMUser:
    explicit = "fallback" in options
    config = config_from_options(LLMUserConfig, options, "llm user")
    if client is None:
        raise UsageError("--user llm needs an LLM: set OPENAI_API_KEY (OpenAI), or --llm-base-url URL / "
                         "$OPENAI_BASE_URL (a local server), or --llm-cache DIR to replay a cache; "
                         "--user adaptive is the offline stand-in")
    return LLMUser(client, config, fallback_explicit=explicit)
