"""The net protocol: our net-move loop (docs/protocols.md).

The plan is the day's net moves (one per object per tick at most); each is resolved against the world
after the robot's turn: object already at the destination -> skipped, at the source -> as-is, elsewhere ->
corrected (fetched from where the robot left it). An adaptive user is asked about a robot move unless it
matches the object's next planned move within the window; undo and redirect are immediate. A planned move
that would put an object inside its own descendant is preceded by an *unblock* user move (an extra move).
Every robot move is claimable, the loop caps robot moves per tick, and tables give the population sd.
"""

from __future__ import annotations

from collections import defaultdict
from typing import Any

from ...data.model import Day, Household, Move
from ...errors import InvariantError
from .. import ledger as L
from ..events import USER
from ..misses import explain_day, first_of_day_indices
from ..users.base import ALLOW, REDIRECT, UNDO, PlannedMove
from .base import Host, Protocol

COUNT_KEYS = ("baseline", "skipped", "as_is", "corrected", "undo", "robot_moves", "rejected", "unresolved")


class NetPerson:
    """The net-move protocol's person: the plan is the day's net moves, resolved one move per object per tick."""

    def __init__(self, sim: Host):
        self.sim = sim
        self.plan = sim.day.moves
        self.by_t: dict[int, list[int]] = defaultdict(list)
        self.pending: dict[int, list[int]] = defaultdict(list)  # obj -> plan indices, in order
        for i, m in enumerate(self.plan):
            self.by_t[m.t].append(i)
            self.pending[m.obj].append(i)
        self.ptr: dict[int, int] = defaultdict(int)
        self.last_robot: dict[int, L.RobotMoveRecord] = {}  # obj -> robot move still "holding" it

    def new_ledger(self, household: Household, day: Day, evaluated: bool) -> L.DayLedger:
        return L.DayLedger(household.key, day.index, day.name, evaluated, len(self.plan),
                           outcomes=[None] * len(self.plan))

    def next_pending(self, obj: int) -> int | None:
        lst = self.pending.get(obj)
        if not lst:
            return None
        k = self.ptr[obj]
        while k < len(lst) and self.sim.ledger.outcomes[lst[k]] is not None:
            k += 1
        self.ptr[obj] = k
        return lst[k] if k < len(lst) else None

    def _settle_robot(self, obj: int, fate: str) -> int | None:
        rec = self.last_robot.pop(obj, None)
        if rec is None:
            return None
        rec.fate = fate
        return rec.seq

    def _user_move(self, t: int, kind: str, obj: int, dst: int, **kw) -> None:
        """Apply a user move, first unblocking when ``dst`` lies inside ``obj``."""
        world = self.sim.world
        block = world.blocking_child(obj, dst)
        if block is not None:
            here = world.parent(obj)
            self._settle_robot(block, L.CAUSED_CORRECTION)
            was = world.apply(block, here)
            self.sim.record(t, USER, L.USER_UNBLOCK, block, was, here)
        src = world.apply(obj, dst)
        self.sim.record(t, USER, kind, obj, src, dst, **kw)

    def robot_failed(self, t: int, move: Move, reason: str) -> None:
        pass

    def robot_moved(self, t: int, move: Move, rec: L.RobotMoveRecord) -> None:
        prev = self.last_robot.get(move.obj)
        if prev is not None:
            prev.fate = L.SUPERSEDED
        self.last_robot[move.obj] = rec
        if self.sim.user.adaptive:
            self.react(t, move, rec)

    def react(self, t: int, move: Move, rec: L.RobotMoveRecord) -> None:
        sim, led = self.sim, self.sim.ledger
        horizon = t + sim.cfg.window
        nxt = self.next_pending(move.obj)
        nxt_pm = PlannedMove(nxt, self.plan[nxt]) if nxt is not None and self.plan[nxt].t <= horizon else None
        if nxt_pm is not None and nxt_pm.move.dst == move.dst:
            led.unqueried_matches += 1
            return
        upcoming = [PlannedMove(i, self.plan[i]) for tt in range(t, horizon + 1, sim.h.dt)
                    for i in self.by_t.get(tt, ()) if led.outcomes[i] is None]
        reaction = sim.ask_user(t, move, rec, nxt_pm, upcoming)
        decision = reaction.decision
        if decision == REDIRECT and nxt_pm is None:
            # Nothing planned for this object within the window: nowhere to redirect to.
            led.decisions["redirect_without_plan"] += 1
            decision = ALLOW
        sim.count_decision(reaction, decision, rec)
        if decision == UNDO:
            self._settle_robot(move.obj, L.UNDONE)
            self._user_move(t, L.USER_UNDO, move.obj, move.src, robot_seq=rec.seq)
        elif decision == REDIRECT:
            assert nxt_pm is not None
            self._settle_robot(move.obj, L.REDIRECTED)
            led.outcomes[nxt_pm.index] = L.CORRECTED
            self._user_move(t, L.USER_REDIRECT, move.obj, nxt_pm.move.dst, plan_index=nxt_pm.index, robot_seq=rec.seq)

    def user_turn(self, t: int) -> None:
        sim, led = self.sim, self.sim.ledger
        for i in self.by_t.get(t, ()):
            if led.outcomes[i] is not None:  # consumed by a redirect
                continue
            p = self.plan[i]
            here = sim.world.parent(p.obj)
            if here == p.dst:
                led.outcomes[i] = L.SKIPPED
                rs = self._settle_robot(p.obj, L.HELPFUL)
                sim.record(t, USER, L.PLAN_SKIPPED, p.obj, here, here, plan_index=i, robot_seq=rs)
                continue
            if here == p.src:
                led.outcomes[i] = L.AS_IS
                rs = self._settle_robot(p.obj, L.NEUTRAL)
                kind = L.USER_AS_IS
            else:
                led.outcomes[i] = L.CORRECTED
                rs = self._settle_robot(p.obj, L.CAUSED_CORRECTION)
                kind = L.USER_CORRECTED
            self._user_move(t, kind, p.obj, p.dst, plan_index=i, robot_seq=rs)

    def end_tick(self, t: int) -> None:
        pass

    def finish(self) -> None:
        led = self.sim.ledger
        if led.evaluated:
            reasons = explain_day(led, self.plan, self.sim.h.day_start, self.sim.robot)
            first = first_of_day_indices(self.plan)
            led.misses = [(i, reasons[i], i in first) for i in sorted(reasons)]

    def check(self) -> None:
        check_invariants(self.sim.ledger)


def check_invariants(led: L.DayLedger) -> None:
    """Every planned move ends as exactly one outcome; fail loudly otherwise (a bug, not bad input)."""
    if any(o is None for o in led.outcomes):
        missing = [i for i, o in enumerate(led.outcomes) if o is None]
        raise InvariantError(f"household {led.household} day {led.day_name}: planned moves {missing[:5]} never resolved")
    c = led.counts()
    if c["skipped"] + c["as_is"] + c["corrected"] != c["baseline"]:
        raise InvariantError(f"household {led.household} day {led.day_name}: skipped + as_is + corrected "
                             f"= {c['skipped']} + {c['as_is']} + {c['corrected']} != baseline {c['baseline']}")


class NetProtocol(Protocol):
    name = "net"
    title = "our net-move loop: every move claimable, the loop's cap, population sd (needs only the day records)"
    unit_name = "planned moves"
    outcome_kinds = L.OUTCOMES
    count_keys = COUNT_KEYS
    ddof = 0

    def make_person(self, host: Host, day_input: Any) -> NetPerson:
        return NetPerson(host)


NET = NetProtocol()

__all__ = ["COUNT_KEYS", "NET", "NetPerson", "NetProtocol", "check_invariants"]
