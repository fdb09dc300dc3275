"""The day ledger: every event of a day with its actor and outcome (hidden from robots).

Every planned user move ends as exactly one of *skipped* / *as-is* / *corrected*;
undos (and the rare unblocking move) are extra user moves. Each robot move gets a
*fate* so that precision can be broken down by the robot's own tags.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import asdict, dataclass, field
from typing import Callable

# Planned-move outcomes
SKIPPED = "skipped"
AS_IS = "as_is"
CORRECTED = "corrected"
OUTCOMES = (SKIPPED, AS_IS, CORRECTED)

# Per-line outcomes of the paper protocol (the reference harness's tags, sim/protocols/paper.py)
P_SKIPPED = "skipped"
P_SKIPPED_REP = "skipped_repeated"
P_CORRECTED = "corrected"
P_CORRECTED_REP = "corrected_repeated"
P_CDC = "corrected_despite_correct"
P_AS_IS = "done_as_is"
P_EARLY = "done_early"
P_ACCEPTED = "accepted"
P_NO_NEED = "no_need_to_move"
PAPER_OUTCOMES = (P_SKIPPED, P_SKIPPED_REP, P_CORRECTED, P_CORRECTED_REP, P_CDC, P_AS_IS, P_EARLY, P_ACCEPTED,
                  P_NO_NEED)
# the effort ledger's denominator ("solo": what the person would do alone); no_need_to_move is outside it
SOLO_OUTCOMES = (P_CORRECTED, P_CORRECTED_REP, P_CDC, P_AS_IS, P_EARLY, P_ACCEPTED, P_SKIPPED, P_SKIPPED_REP)

# Ledger entry kinds
ROBOT_MOVE = "robot"
USER_AS_IS = "as_is"  # planned move done as recorded (task-related)
USER_CORRECTED = "corrected"  # planned move done from where the robot left the object
USER_REDIRECT = "redirect"  # adaptive reaction: planned move done early, from the robot's spot
USER_UNDO = "undo"  # adaptive reaction: object returned, an extra move
USER_UNBLOCK = "unblock"  # repair: a node taken out of the way so a planned move makes no cycle
PLAN_SKIPPED = "skipped"  # no movement: the object was already where the person wanted it

# Robot move fates
HELPFUL = "helpful"  # a planned move was skipped thanks to it
UNDONE = "undone"
REDIRECTED = "redirected"
CAUSED_CORRECTION = "corrected"
NEUTRAL = "neutral"  # the object ended up where the person picked it up anyway
SUPERSEDED = "superseded"  # the robot moved the same object again
UNRESOLVED = "unresolved"  # nobody touched the object again that day
ACCEPTED = "accepted"  # paper protocol, LLM person: kept where the robot put it (a true positive)
FATES = (HELPFUL, UNDONE, REDIRECTED, CAUSED_CORRECTION, NEUTRAL, SUPERSEDED, UNRESOLVED, ACCEPTED)


@dataclass(slots=True)
class LedgerEntry:
    seq: int
    t: int
    actor: str  # "user" or "robot"
    kind: str
    obj: int
    src: int
    dst: int
    plan_index: int | None = None  # the planned move this entry resolves, if any
    robot_seq: int | None = None  # the robot move it responds to, if any
    tag: str | None = None  # the robot's tag on its own moves


@dataclass(slots=True)
class RobotMoveRecord:
    seq: int
    t: int
    obj: int
    src: int
    dst: int
    tag: str | None
    fate: str = UNRESOLVED
    queried: bool = False
    decision: str | None = None


@dataclass(slots=True)
class Rejection:
    t: int
    obj: int
    dst: int
    reason: str
    tag: str | None = None


@dataclass
class DayLedger:
    """Everything that happened on one day of one household, for metrics and figures."""

    household: str
    day: int
    day_name: str
    evaluated: bool  # False on warm-up days
    baseline: int  # number of planned moves
    outcomes: list[str | None] = field(default_factory=list)  # per planned move
    entries: list[LedgerEntry] = field(default_factory=list)
    robot_moves: list[RobotMoveRecord] = field(default_factory=list)
    rejections: list[Rejection] = field(default_factory=list)
    decisions: Counter = field(default_factory=Counter)  # allow / undo / redirect, and fallbacks
    queries: int = 0  # times the adaptive user was asked
    unqueried_matches: int = 0  # robot moves that matched the next planned move (no question)
    # why each as-is move was missed: [plan index, reason, object's first move of the day] (sim/misses.py)
    misses: list = field(default_factory=list)
    protocol: str = "net"  # "paper": outcomes are per script line, with the reference's tags
    extra: dict = field(default_factory=dict)  # protocol counters (paper: human_cycle_skipped, ...)

    def counts(self) -> dict[str, int]:
        """The ledger's counts, by its protocol's rule (sim/protocols/ registers each in COUNT_RULES)."""
        rule = COUNT_RULES.get(self.protocol)
        return rule(self) if rule is not None else self.net_counts()

    def net_counts(self) -> dict[str, int]:
        """The net protocol's counts (per planned move)."""
        oc = Counter(self.outcomes)
        kinds = Counter(e.kind for e in self.entries)
        return {
            "baseline": self.baseline,
            "skipped": oc[SKIPPED],
            "as_is": oc[AS_IS],
            "corrected": oc[CORRECTED],
            "undo": kinds[USER_UNDO] + kinds[USER_UNBLOCK],
            "robot_moves": len(self.robot_moves),
            "rejected": len(self.rejections),
            "unresolved": sum(1 for r in self.robot_moves if r.fate == UNRESOLVED),
        }

    def paper_counts(self) -> dict[str, int]:
        """Every outcome count of the paper protocol; ``baseline`` is the effort ledger's solo."""
        oc = Counter(self.outcomes)
        fates = Counter(r.fate for r in self.robot_moves)
        c = {k: oc[k] for k in PAPER_OUTCOMES}
        c.update({
            "lines": self.baseline,
            "not_run": oc[None],
            "baseline": sum(oc[k] for k in SOLO_OUTCOMES),
            "undo": fates[UNDONE],
            "redirected": fates[REDIRECTED],
            "unseen": fates[SUPERSEDED],
            "robot_moves": len(self.robot_moves),
            "rejected": len(self.rejections),
            "unresolved": fates[UNRESOLVED],
            "human_cycle_skipped": int(self.extra.get("human_cycle_skipped", 0)),
        })
        return c

    def to_dict(self) -> dict:
        """JSON-ready form (kept in sweep cells for the days a figure needs)."""
        d = asdict(self)
        d["decisions"] = dict(self.decisions)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "DayLedger":
        d = dict(d)
        d["entries"] = [LedgerEntry(**e) for e in d.get("entries", [])]
        d["robot_moves"] = [RobotMoveRecord(**r) for r in d.get("robot_moves", [])]
        d["rejections"] = [Rejection(**r) for r in d.get("rejections", [])]
        d["decisions"] = Counter(d.get("decisions", {}))
        d["misses"] = [tuple(m) for m in d.get("misses", [])]
        return cls(**d)


# protocol name -> how a ledger of that protocol counts (filled by sim/protocols/, which owns the rule; the
# ledger cannot import the protocols, which import it)
COUNT_RULES: dict[str, Callable[[DayLedger], dict[str, int]]] = {}
