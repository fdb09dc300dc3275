"""The paper protocol: the authors' harness (``Maithili/GAP``) reproduced as one swappable part of the loop.

The loop (sim/loop.py) is shared; :class:`PaperPerson` is what changes, with :class:`PaperProtocol`'s rules
(docs/protocols.md sets them beside the reference's harness; docs/loop.md has the loop they plug into):

- The plan is the day's fine script lines (``script_lines.json``). At tick ``t`` the person runs every
  line with timestamp <= ``t``, in script order (the reference's last tick is 1430).
- Each line is tagged against the world as it stands after the robot's turn (a line sees the place an
  earlier line of the same tick sent its object to) and against the day's *pending* robot moves (at most
  one per object: a newer robot move of the object makes the older one ``unseen``):

  ========================================  ======================================  =====================
  object already at the line's destination  a pending robot move put it there       skipped (then
                                                                                    skipped_repeated)
                                            otherwise                               no_need_to_move
  object elsewhere                          pending robot move to this destination  skipped / _repeated,
                                                                                    and the line is *not*
                                                                                    executed
                                            pending robot move elsewhere            corrected / _repeated
                                            no pending robot move                   done_as_is
  ========================================  ======================================  =====================

  "_repeated": the robot move was already tagged this tick (tags settle at the end of the tick).
  The reference's accommodation quirk is kept: a line tagged skipped while its object is elsewhere (an
  earlier line of the tick moved it off the robot's spot) is dropped, so the object stays at the
  intermediate place although the script moves it on.
- All executed lines of a tick are applied after the tagging, in order; a line that would put an object
  inside its own descendant is skipped at no cost (``human_cycle_skipped``).
- Adaptive users are asked about every robot move. Undo and redirect are immediate; a redirect with no
  planned line of the object within the window is an undo, one to the robot's own destination an allow;
  the line a redirect satisfied early is ``done_early`` when the person reaches it.
- Objects that are not nodes (towel, blanket, ...) are tracked beside the world; robots never see them.
- A robot observes (``LoopConfig.observe``) by default what the reference's robots observe: its own moves
  and each object's net change over the tick (:func:`~initiative.sim.protocols.base.net_change`); ``lines``
  hands it every executed line instead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Sequence

from ...data.model import Day, Household, Move
from ...errors import InvariantError, UsageError
from .. import ledger as L
from ..events import USER, Event
from ..misses import NOT_A_NODE, explain_day, first_of_day_indices
from ..users.base import ALLOW, REDIRECT, UNDO, PlannedMove
from ..world import INTO_DESCENDANT
from .base import LINES, TICKS, Host, Prepared, Protocol, net_change

if TYPE_CHECKING:  # pragma: no cover
    from ...data.script_lines import ScriptLine

CORRECT, ACCEPT, SKIP = "correct", "accept", "skip"  # script-time decisions of a deciding user


@dataclass(frozen=True)
class LineDecision:
    """What a deciding user sees when a script line reaches an object a pending robot move touched."""

    t: int
    line: "ScriptLine"
    found: int | None  # where the object is (or where an earlier line of the tick sent it)
    robot_move: L.RobotMoveRecord  # the pending robot move of the object
    sim: Host
    index: int = 0  # the line's position in the day's script


# robot-move fate for each tag a line gives it
_FATE = {L.P_SKIPPED: L.HELPFUL, L.P_CORRECTED: L.CAUSED_CORRECTION, L.P_CDC: L.CAUSED_CORRECTION,
         L.P_ACCEPTED: L.ACCEPTED}
_REPEATED = {L.P_SKIPPED: L.P_SKIPPED_REP, L.P_CORRECTED: L.P_CORRECTED_REP}


def line_tick(t: float, day_start: int, dt: int) -> int:
    """The first tick at which a line with timestamp ``t`` runs (ticks run lines with timestamp <= tick)."""
    return day_start + max(0, math.ceil((t - day_start) / dt)) * dt


class PaperPerson:
    """The reference's scripted person, with the reference's reactions for adaptive users."""

    def __init__(self, sim: Host, lines: Sequence["ScriptLine"]):
        self.sim = sim
        self.lines = tuple(lines)
        self.plan = self.lines
        self.ptr = 0
        self.pending: dict[int, L.RobotMoveRecord] = {}  # obj -> the day's robot move of it not yet settled
        self.moved_early: set[tuple[int, int]] = set()  # (obj, dst) a redirect already carried there
        self.as_is_src: dict[int, int | None] = {}  # line -> where the object was when the person did it as-is
        nodes = sim.h.nodes
        self.on_graph = [ln.obj in nodes for ln in self.lines]
        bind = getattr(sim.user, "bind_person", None)
        if callable(bind):  # a user that renders the fine plan itself (the reference's LLM person)
            bind(self)

    def new_ledger(self, household: Household, day: Day, evaluated: bool) -> L.DayLedger:
        return L.DayLedger(household.key, day.index, day.name, evaluated, len(self.lines),
                           outcomes=[None] * len(self.lines), protocol="paper")

    # -- where things are ----------------------------------------------------------------
    def location(self, obj: int) -> int | None:
        w = self.sim.world
        return w.parent(obj) if obj in w.nodes else w.off_graph.get(obj)

    def _tag(self, rec: L.RobotMoveRecord, outcome: str) -> str:
        """Tag a pending robot move with the line's outcome, or give the line the repeated outcome."""
        if rec.fate == L.UNRESOLVED:
            rec.fate = _FATE[outcome]
            return outcome
        return _REPEATED.get(outcome, outcome)

    # -- the robot's turn ------------------------------------------------------------------
    def robot_failed(self, t: int, move: Move, reason: str) -> None:
        # the reference marks the object's earlier pending move unseen before its executor refuses a cycle
        if reason == INTO_DESCENDANT:
            prev = self.pending.pop(move.obj, None)
            if prev is not None:
                prev.fate = L.SUPERSEDED

    def robot_moved(self, t: int, move: Move, rec: L.RobotMoveRecord) -> None:
        prev = self.pending.pop(move.obj, None)
        if prev is not None:
            prev.fate = L.SUPERSEDED  # "unseen": robot self-churn, in no metric
        self.pending[move.obj] = rec
        if self.sim.user.adaptive:
            self.react(t, move, rec)

    def _planned(self, i: int, now_loc: int | None) -> PlannedMove:
        ln = self.lines[i]
        src = now_loc
        for j in range(i - 1, self.ptr - 1, -1):  # where the plan has the object just before this line
            if self.lines[j].obj == ln.obj:
                src = self.lines[j].dst
                break
        return PlannedMove(i, Move(line_tick(ln.t, self.sim.h.day_start, self.sim.h.dt), ln.obj,
                                   src if src is not None else ln.dst, ln.dst))

    def react(self, t: int, move: Move, rec: L.RobotMoveRecord) -> None:
        """Asked about every robot move (the reference does not skip moves that match the plan)."""
        sim, led = self.sim, self.sim.ledger
        horizon = t + sim.cfg.window
        nxt = None
        upcoming = []
        for i in range(self.ptr, len(self.lines)):
            if self.lines[i].t > horizon:
                break
            if not self.on_graph[i]:
                continue
            pm = self._planned(i, move.src if self.lines[i].obj == move.obj else None)
            upcoming.append(pm)
            if nxt is None and self.lines[i].obj == move.obj:
                nxt = pm
        reaction = sim.ask_user(t, move, rec, nxt, upcoming)
        decision = reaction.decision
        if decision == REDIRECT and nxt is None:
            led.decisions["redirect_without_plan"] += 1  # the reference undoes it
            decision = UNDO
        elif decision == REDIRECT and nxt is not None and nxt.move.dst == move.dst:
            led.decisions["redirect_to_robot_destination"] += 1  # the robot got it right: allow
            decision = ALLOW
        sim.count_decision(reaction, decision, rec)
        if decision == ALLOW:
            return
        self.pending.pop(move.obj, None)
        if decision == REDIRECT:
            assert nxt is not None
            if not sim.world.is_ancestor(move.obj, nxt.move.dst):
                rec.fate = L.REDIRECTED
                self.moved_early.add((move.obj, nxt.move.dst))
                src = sim.world.apply(move.obj, nxt.move.dst)
                sim.record(t, USER, L.USER_REDIRECT, move.obj, src, nxt.move.dst, plan_index=nxt.index,
                           robot_seq=rec.seq)
                return
            led.decisions["redirect_failed"] += 1  # counted as an undo, as the reference does
        rec.fate = L.UNDONE
        if not sim.world.is_ancestor(move.obj, move.src):
            src = sim.world.apply(move.obj, move.src)
            sim.record(t, USER, L.USER_UNDO, move.obj, src, move.src, robot_seq=rec.seq)

    # -- the person's turn -----------------------------------------------------------------
    def _line_decider(self, rec: L.RobotMoveRecord | None):
        """The user, when it decides at script time about an object the robot moved (the reference's LLM
        person: ``decide_at_dest`` -> skip/correct, ``decide_unexpected`` -> correct/accept/skip)."""
        if rec is None or not hasattr(self.sim.user, "decide_unexpected"):
            return None
        return self.sim.user

    def user_turn(self, t: int) -> None:
        sim, led = self.sim, self.sim.ledger
        moved: dict[int, int] = {}  # obj -> where an earlier line of this tick sent it
        actions: list[tuple[int, str, L.RobotMoveRecord | None]] = []
        while self.ptr < len(self.lines) and self.lines[self.ptr].t <= t:
            i = self.ptr
            self.ptr += 1
            ln = self.lines[i]
            o, dst = ln.obj, ln.dst
            where = moved[o] if o in moved else self.location(o)
            rec = self.pending.get(o)
            decide = self._line_decider(rec)
            if where == dst:
                match = rec is not None and rec.dst == dst
                if (o, dst) in self.moved_early:
                    self.moved_early.discard((o, dst))
                    out = L.P_EARLY
                elif decide is not None and decide.decide_at_dest(LineDecision(t, ln, where, rec, sim, i)) == CORRECT:
                    # the person moves it although the robot got it right (no move is made, as in the reference)
                    if match and rec.fate == L.UNRESOLVED:
                        rec.fate = L.CAUSED_CORRECTION
                    out = L.P_CDC
                elif match:
                    out = self._tag(rec, L.P_SKIPPED)
                else:
                    out = L.P_NO_NEED
            else:
                choice = decide.decide_unexpected(LineDecision(t, ln, where, rec, sim, i)) if decide is not None else SKIP
                if choice == CORRECT:
                    if rec.fate == L.UNRESOLVED:
                        rec.fate = L.CAUSED_CORRECTION
                    moved[o] = dst
                    out = L.P_CORRECTED
                    actions.append((i, L.USER_CORRECTED, rec))
                elif choice == ACCEPT:  # kept where the robot put it: a true positive, the line is not done
                    if rec.fate == L.UNRESOLVED:
                        rec.fate = L.ACCEPTED
                    out = L.P_ACCEPTED
                elif rec is not None and rec.dst == dst:
                    if decide is None:  # the scripted person's record of where the line sent it (the quirk)
                        moved[o] = dst
                    out = self._tag(rec, L.P_SKIPPED)  # the accommodation quirk: the line is not executed
                elif rec is not None:
                    moved[o] = dst
                    out = self._tag(rec, L.P_CORRECTED)
                    actions.append((i, L.USER_CORRECTED, rec))
                else:
                    self.as_is_src[i] = where
                    moved[o] = dst
                    out = L.P_AS_IS
                    actions.append((i, L.USER_AS_IS, None))
            if out in (L.P_SKIPPED, L.P_SKIPPED_REP, L.P_NO_NEED, L.P_EARLY) and self.on_graph[i]:
                here = self.location(o)
                sim.record(t, USER, L.PLAN_SKIPPED, o, here, here, plan_index=i,
                           robot_seq=rec.seq if rec is not None and rec.dst == dst else None)
            led.outcomes[i] = out
            done = getattr(sim.user, "line_done", None)
            if callable(done):
                done(t, ln, out)
        world = sim.world
        for i, kind, rec in actions:
            ln = self.lines[i]
            if not self.on_graph[i]:
                world.off_graph[ln.obj] = ln.dst
                continue
            if world.is_ancestor(ln.obj, ln.dst):
                led.extra["human_cycle_skipped"] = led.extra.get("human_cycle_skipped", 0) + 1
                continue
            src = world.apply(ln.obj, ln.dst)
            sim.record(t, USER, kind, ln.obj, src, ln.dst, plan_index=i, robot_seq=rec.seq if rec else None)

    def end_tick(self, t: int) -> None:
        for o in [o for o, r in self.pending.items() if r.fate != L.UNRESOLVED]:
            del self.pending[o]

    def finish(self) -> None:
        """Why each line done as-is was missed (sim/misses.py), as the net protocol records it per move."""
        led, h = self.sim.ledger, self.sim.h
        if not led.evaluated:
            return
        src = self.as_is_src
        plan = [Move(line_tick(ln.t, h.day_start, h.dt), ln.obj, ln.dst if src.get(i) is None else src[i], ln.dst)
                for i, ln in enumerate(self.lines)]
        on_graph = [o if self.on_graph[i] else None for i, o in enumerate(led.outcomes)]
        reasons = explain_day(led, plan, h.day_start, self.sim.robot, as_is=L.P_AS_IS, outcomes=on_graph)
        for i, o in enumerate(led.outcomes):
            if o == L.P_AS_IS and not self.on_graph[i]:
                reasons[i] = NOT_A_NODE
        first = first_of_day_indices(plan)
        led.misses = [(i, reasons[i], i in first) for i in sorted(reasons)]

    def check(self) -> None:
        """Every line the person reached has exactly one outcome; the lines past the last tick have none."""
        led = self.sim.ledger
        for i, o in enumerate(led.outcomes):
            if (o is None) != (i >= self.ptr) or (o is not None and o not in L.PAPER_OUTCOMES):
                raise InvariantError(f"household {led.household} day {led.day_name}: script line {i} "
                                     f"(t={self.lines[i].t}) has outcome {o!r}")


PAPER_COUNT_KEYS = (*L.PAPER_OUTCOMES, "baseline", "lines", "not_run", "undo", "redirected", "unseen", "robot_moves",
                    "rejected", "unresolved", "human_cycle_skipped")


class PaperProtocol(Protocol):
    name = "paper"
    title = ("the authors' harness: the person's fine script lines, per-line outcomes and effort ledger, sample sd "
             "(needs the household's script_lines.json)")
    unit_name = "script lines"
    outcome_kinds = L.PAPER_OUTCOMES
    count_keys = PAPER_COUNT_KEYS
    effort_ledger = True
    ddof = 1  # the reference's tables give the sample sd
    shapes = ("retrain", "act-reset")
    # what a robot observes: by default what the reference's robots observe, each object's net change per tick
    # (``_observe_human_moves``); "lines": every script line the person executes
    observations = (TICKS, LINES)
    capped = False  # no harness cap: each robot keeps its own (docs/protocols.md)
    needs_plan_file = True
    oracle_free_tick = True

    def counts(self, led: L.DayLedger) -> dict[str, int]:
        return led.paper_counts()

    def observe(self, events: Sequence[Event], mode: str) -> tuple[Event, ...]:
        return net_change(events) if mode == TICKS else tuple(events)

    def make_person(self, host: Host, day_input: Any) -> PaperPerson:
        if day_input is None:
            raise UsageError(f"household {host.h.key} day {host.day.name}: the paper protocol needs the day's "
                             "script lines (data.script_lines.load_script_lines)")
        return PaperPerson(host, day_input)

    def ticks(self, household: Household) -> Sequence[int]:
        return range(household.day_start, household.day_end, household.dt)  # the reference stops at 1430

    def prepare(self, household: Household) -> Prepared:
        """The day's script lines and the off-graph objects' initial places, read once per stream."""
        from ...data.script_lines import load_script_lines, off_graph_initial

        lines = load_script_lines(household)
        return Prepared(lines, off_graph_initial(household, lines))

    def warmup_for(self, cfg: Any, n_days: int) -> int:
        """Days observed without acting (act-reset: all but the acting days)."""
        if cfg.shape == "act-reset":
            return max(n_days - cfg.act_days, 0)
        return cfg.warmup_days

    def schedule(self, cfg: Any, n_days: int) -> list[tuple[bool, bool, bool]]:
        warm = self.warmup_for(cfg, n_days)
        if cfg.shape == "act-reset":  # one training, after the last observed day; the world reset every day
            return [(pos >= warm, pos == warm - 1, True) for pos in range(n_days)]
        # retrain: the reference trains after days warm-1, warm-1+n, ... while a scored day follows; the world
        # carries over from one day to the next (only the first day starts from the initial arrangement)
        return [(pos >= warm, warm <= pos + 1 < n_days and (pos + 1 - warm) % cfg.n_retrain == 0, pos == 0)
                for pos in range(n_days)]


PAPER = PaperProtocol()

__all__ = ["ACCEPT", "CORRECT", "PAPER", "PAPER_COUNT_KEYS", "SKIP", "LineDecision", "PaperPerson", "PaperProtocol",
           "line_tick"]
