"""The Plain LLM baseline (``--robot plain-llm``): ask the LLM at every tick which objects to move where.

At every tick of an acting day the robot sends the paper's prompt (appendix, "Plain LLM
Baseline Prompt"): up to ``history_days`` (14) most recent observed days and today's moves
so far, each as ``i. HH:MM object: source -> destination``, and asks for up to
``max_predictions`` (10) relocations in the paper's ``predict_relocations`` schema, whose
enums are the household's object class names and location class names (every node but
the home root, movable objects included, as in the paper's 61 / 85). Every prediction is
turned into a robot move and handed to the loop, which applies it or rejects it with a
counted reason (already there, into its own descendant, over the per-tick cap, ...).
Nothing is dropped on the robot's side.

Observations are what any robot sees: the moves of the person *and of the robot*. The
robot's own moves are listed with a ``(robot)`` mark (``show_robot_moves=false`` leaves them
out; the paper's example prompt shows days without robot moves, so it does not say).

Class names back to node ids: a class with one node maps to it. A class with several
nodes (HOMER+ has three ``kitchen_counter``, three ``bookshelf``, two ``table``, ``chair``
and ``sofa``) maps, deterministically, to the node of that class where *the person* (never
the robot) has put this object most often in the days observed so far; ties, and objects
never put on such a node, go to the node of that class the person has used most as a
destination for any object; remaining ties to the first node in the household's source
order. Moves resolved this way carry the tag ``plain-llm:duplicate-class`` (others
``plain-llm``), so the results break precision down by it.

Fallback: when the client raises :class:`~initiative.llm.LLMError` the robot makes no move
at that tick; the number of such ticks is ``llm_failures`` in the robot report. Unless
``--robot-opt fallback=nothing`` was given explicitly, a run where more than 1 % of the ticks
failed so is invalid (:mod:`initiative.llm.validity`); ``fallback=error`` stops the run instead.
"""

from __future__ import annotations

from collections import Counter, deque
from dataclasses import dataclass
from typing import Any, Sequence

from ..data.model import Move
from ..errors import UsageError
from ..options import config_from_options
from ..sim.events import ROBOT, USER, DayLog, Event, View
from .base import BaseRobot, RobotContext

INTRO = ("You are a proactive household robot living with one person. You watch where they move objects each day. "
         "Learn their routine from the past days of observations, then - given today's observations so far - "
         "predict which objects they will need moved next and where, so the robot can pre-place them. Predict "
         "only moves that genuinely help the person's routine right now or very soon.")

TAG = "plain-llm"
TAG_DUPLICATE = "plain-llm:duplicate-class"


@dataclass(frozen=True)
class PlainLLMConfig:
    history_days: int = 14  # most recent observed days in the prompt
    max_predictions: int = 10  # "Predict up to N object relocations" (the loop still caps moves per tick)
    temperature: float = 0.0
    show_robot_moves: bool = True  # list the robot's own moves, marked "(robot)"
    fallback: str = "nothing"  # on LLMError: nothing (no move at that tick) | error (stop the run)

    def __post_init__(self) -> None:
        if self.history_days < 0 or self.max_predictions < 1 or self.temperature < 0:
            raise UsageError("plain-llm options: history_days >= 0, max_predictions >= 1, temperature >= 0")
        if self.fallback not in ("nothing", "error"):
            raise UsageError(f"plain-llm option fallback={self.fallback!r}: choose nothing or error")


def hhmm(t: int) -> str:
    return f"{t // 60:02d}:{t % 60:02d}"


class PlainLLMRobot(BaseRobot):
    name = "plain-llm"

    def __init__(self, ctx: RobotContext):
        super().__init__(ctx)
        from ..llm import schemas

        self.config = config_from_options(PlainLLMConfig, ctx.options, "plain-llm")
        self.fallback_explicit = "fallback" in ctx.options
        if ctx.llm is None:
            raise UsageError("the plain-llm robot needs an LLM: set OPENAI_API_KEY (OpenAI), or --llm-base-url URL / "
                             "$OPENAI_BASE_URL (a local server such as Ollama, vLLM or llama.cpp), or "
                             "--llm-cache DIR to replay a cache")
        self.llm = ctx.llm
        info = self.household
        self.label = info.label
        self._objects_by_class: dict[str, list[int]] = {}
        for o in info.objects:
            self._objects_by_class.setdefault(info.label(o), []).append(o)
        self._locations_by_class: dict[str, list[int]] = {}
        for n in info.locations:
            self._locations_by_class.setdefault(info.label(n), []).append(n)
        self.schema = schemas.predict_relocations(sorted(self._objects_by_class), sorted(self._locations_by_class))
        # past days as finished text blocks: they never change, and a replay from the cache would
        # otherwise spend its time formatting the same ~1000 lines at every tick
        self._past: deque[str] = deque(maxlen=self.config.history_days or None)
        self._placed: dict[int, Counter] = {}  # obj -> Counter(node): where the person put it
        self._used: Counter = Counter()  # node -> times the person put anything there
        self.stats: Counter = Counter()

    # -- observing -----------------------------------------------------------------------
    def observe(self, t: int, events: Sequence[Event]) -> None:
        for e in events:
            if e.actor == USER:
                self._placed.setdefault(e.obj, Counter())[e.dst] += 1
                self._used[e.dst] += 1

    def end_of_day(self, log: DayLog) -> None:
        if self.config.history_days:
            self._past.append("\n".join(self._lines(log.events) or ["(no moves)"]))

    # -- the prompt ----------------------------------------------------------------------
    def _lines(self, events: Sequence[Event]) -> list[str]:
        out = []
        for e in events:
            if e.actor == ROBOT and not self.config.show_robot_moves:
                continue
            mark = " (robot)" if e.actor == ROBOT else ""
            out.append(f"{len(out)}. {hhmm(e.t)} {self.label(e.obj)}: {self.label(e.src)} -> {self.label(e.dst)}{mark}")
        return out

    def prompt(self, t: int, today: Sequence[Event]) -> str:
        n = len(self._past)
        parts = [INTRO, "", f"## Past {n} day{'' if n == 1 else 's'} of observations (learn the person's routine "
                            "from these)"]
        for i, block in enumerate(self._past):
            parts += [f"### Day -{n - i}", block, ""]
        if not n:
            parts += ["(none yet)", ""]
        parts += [f"## Today so far (incomplete; current time is {hhmm(t)})", *(self._lines(today) or ["(nothing yet)"]),
                  "", f"## Predict up to {self.config.max_predictions} object relocations the robot should do RIGHT NOW "
                      "(object and destination), based on what the person will need next in their routine."]
        return "\n".join(parts)

    # -- names back to node ids ------------------------------------------------------------
    def resolve(self, obj_cls: str, dst_cls: str) -> tuple[int, int, bool]:
        """(object id, destination id, whether a duplicate class name had to be resolved)."""
        objs = self._objects_by_class[obj_cls]
        obj = objs[0]  # object class names are unique in HOMER+; otherwise the first in source order
        cands = self._locations_by_class[dst_cls]
        if len(cands) == 1:
            return obj, cands[0], len(objs) > 1
        placed = self._placed.get(obj, Counter())
        order = {n: i for i, n in enumerate(cands)}
        best = max(cands, key=lambda n: (placed[n], self._used[n], -order[n]))
        return obj, best, True

    # -- acting --------------------------------------------------------------------------
    def act(self, t: int, view: View) -> Sequence[Move]:
        from ..llm import LLMError

        text = self.prompt(t, view.events_today)
        self.stats["queries"] += 1
        self.stats["prompt_chars"] += len(text)
        try:
            answer = self.llm.chat_json([{"role": "user", "content": text}], self.schema,
                                        temperature=self.config.temperature)
        except LLMError:
            self.stats["llm_failures"] += 1
            if self.config.fallback == "error":
                raise
            return ()
        moves = []
        for p in answer["predictions"]:
            obj, dst, dup = self.resolve(p["object"], p["destination"])
            self.stats["predictions"] += 1
            self.stats["duplicate_class_resolutions"] += int(dup)
            moves.append(view.move(obj, dst, TAG_DUPLICATE if dup else TAG))
        if len(moves) > self.config.max_predictions:
            self.stats["answers_over_limit"] += 1  # still passed on: the loop's cap rejects and counts the rest
        return moves

    def llm_policy(self) -> dict:
        """Its schema's role and whether its fallback was asked for (read by the run's validity check)."""
        # per_tick: one query at every acting tick, so the run's queries are bounded (LLMClient.bound_queries)
        return {self.schema["name"]: {"role": "robot", "accepted": self.fallback_explicit, "per_tick": 1}}

    def report(self) -> dict[str, Any]:
        q = self.stats["queries"]
        return {
            "queries": int(q),
            "llm_failures": int(self.stats["llm_failures"]),
            "predictions": int(self.stats["predictions"]),
            "duplicate_class_resolutions": int(self.stats["duplicate_class_resolutions"]),
            "answers_over_limit": int(self.stats["answers_over_limit"]),
            "mean_prompt_chars": round(self.stats["prompt_chars"] / q, 1) if q else 0.0,
            "enum_sizes": {"objects": len(self._objects_by_class), "destinations": len(self._locations_by_class)},
            "config": dict(self.config.__dict__),
        }


def make(ctx: RobotContext) -> PlainLLMRobot:
    return PlainLLMRobot(ctx)
