"""The closed loop of one household: the robot acts, the person reacts and follows the plan.

There is one loop and two protocols (``LoopConfig.protocol``; docs/protocols.md): the protocol is
the person's part (``DaySim.person``: how the plan is read, how a step is resolved and tagged), the
scoring (metrics.py) and the schedule (``LoopConfig.schedule``: acting days, retraining, whether the
world is reset). Below is the *net* protocol; the *paper* protocol is sim/protocols.py.

For each day (every day starts from the household's initial arrangement)::

    for t in ticks:
        robot moves  <- robot.act(t, view)        # none on warm-up days; at most max_moves_per_tick
        for each:  check (rejections counted), apply, let an adaptive user react
        for each planned user move at t: resolve against the state
            object already at dst -> skipped   (effort saved)
            object at src         -> as-is
            elsewhere             -> corrected (fetched from where the robot left it)
        robot.observe(t, everything that happened at t)
    robot.end_of_day(log)                          # log.retrain_due every n_retrain days
                                                   # (after it: why each as-is move was missed, sim/misses.py)

An adaptive user is asked about a robot move of ``obj`` to ``d`` unless ``d`` is the
destination of the person's next planned move of ``obj`` within the predictive window.
*undo* moves the object back (an extra user move); *redirect* moves it now to the next
planned destination, and that planned move counts as corrected and is consumed.

Documented repair: a planned user move that would put an object inside its own
descendant (only possible after a robot move, e.g. a bowl the robot set on the spoon
that the person now puts into the bowl) is preceded by an *unblock* user move that puts
the node in the way where the object was. It counts as an extra user move (with undos).
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import asdict, dataclass
from typing import Callable, Iterable, Sequence

import numpy as np

from ..data.model import Day, Household, Move
from ..errors import InvariantError, UsageError
from . import ledger as L
from .events import ROBOT, USER, DayLog, Event, View
from .misses import explain_day, first_of_day_indices
from .robot import Robot
from .users.base import ALLOW, REDIRECT, UNDO, PlannedMove, ReactionContext, User
from .world import OVER_CAP, World

PROTOCOLS = ("net", "paper")
DEFAULT_PROTOCOL = "paper"  # what the paper describes and the authors' harness ran (docs/protocols.md)
SHAPES = ("retrain", "act-reset")


@dataclass(frozen=True)
class LoopConfig:
    """Settings shared by every method so that results are comparable (DESIGN.md)."""

    warmup_days: int = 5  # the robot observes but does not act on the first days
    n_retrain: int = 5  # log.retrain_due on every n-th day
    max_moves_per_tick: int = 8
    window: int = 120  # the adaptive user's predictive window, minutes
    seed: int = 0
    # how the plan is read, steps resolved and scored, and whether the world carries over (DESIGN "Two
    # protocols"): "paper" (the default: the authors' harness, sim/protocols.py; it needs the household's
    # script_lines.json) or "net" (our net-move loop, which needs only the day records)
    protocol: str = DEFAULT_PROTOCOL
    shape: str = "retrain"  # paper protocol only: "retrain" or "act-reset"
    act_days: int = 10  # paper act-reset: acting days at the end of the stream (the test split)

    # smallest valid value of each setting: fewer retrain days than 1 would never train
    MINIMUM = {"warmup_days": 0, "n_retrain": 1, "max_moves_per_tick": 0, "window": 0, "seed": 0, "act_days": 1}

    def __post_init__(self) -> None:
        for name, low in self.MINIMUM.items():
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < low:
                raise UsageError(f"loop setting {name}={value!r}: must be an integer >= {low}")
        if self.seed >= 2**63:
            raise UsageError(f"loop setting seed={self.seed}: must be below 2**63")
        if self.protocol not in PROTOCOLS:
            raise UsageError(f"loop setting protocol={self.protocol!r}: must be one of {', '.join(PROTOCOLS)}")
        if self.shape not in SHAPES:
            raise UsageError(f"loop setting shape={self.shape!r}: must be one of {', '.join(SHAPES)}")
        if self.protocol == "net" and self.shape != "retrain":
            raise UsageError(f"loop setting shape={self.shape!r} needs protocol=paper (the net protocol has one shape)")

    @property
    def harness_cap(self) -> int | None:
        """The loop's per-tick cap on robot moves: none under the paper protocol (each robot keeps its own)."""
        return self.max_moves_per_tick if self.protocol == "net" else None

    def warmup_for(self, n_days: int) -> int:
        """Days observed without acting, for a stream of ``n_days`` (act-reset: all but the acting days)."""
        if self.protocol == "paper" and self.shape == "act-reset":
            return max(n_days - self.act_days, 0)
        return self.warmup_days

    def schedule(self, n_days: int) -> list[tuple[bool, bool, bool]]:
        """Per day of the stream: (act, retrain_due, reset the world at its start)."""
        if self.protocol == "net":
            return [(pos >= self.warmup_days, (pos + 1) % self.n_retrain == 0, True) for pos in range(n_days)]
        warm = self.warmup_for(n_days)
        if self.shape == "act-reset":  # one training, after the last observed day; the world reset every day
            return [(pos >= warm, pos == warm - 1, True) for pos in range(n_days)]
        # retrain: the reference trains after days warm-1, warm-1+n, ... while a scored day follows; the world
        # carries over from one day to the next (only the first day starts from the initial arrangement)
        return [(pos >= warm, warm <= pos + 1 < n_days and (pos + 1 - warm) % self.n_retrain == 0, pos == 0)
                for pos in range(n_days)]

    def to_dict(self) -> dict:
        return asdict(self)


class NetPerson:
    """The net-move protocol's person: the plan is the day's net moves, resolved one move per object per tick."""

    def __init__(self, sim: "DaySim"):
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
            self.sim._entry(t, USER, L.USER_UNBLOCK, block, was, here)
        src = world.apply(obj, dst)
        self.sim._entry(t, USER, kind, obj, src, dst, **kw)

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
                sim._entry(t, USER, L.PLAN_SKIPPED, p.obj, here, here, plan_index=i, robot_seq=rs)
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


class DaySim:
    """State of one simulated day; kept in one object so the tick loop stays flat.

    The protocol's part (how the plan is read and a person's step resolved and tagged) is ``self.person``:
    :class:`NetPerson` or the paper protocol's :class:`~initiative.sim.protocols.PaperPerson`.
    """

    def __init__(self, household: Household, day: Day, robot: "Robot | None", user: User, cfg: LoopConfig,
                 world: World, evaluated: bool, rng: np.random.Generator, lines: Sequence | None = None):
        self.h, self.day, self.robot, self.user, self.cfg = household, day, robot, user, cfg
        self.world, self.rng = world, rng
        if cfg.protocol == "paper":
            from .protocols import PaperPerson

            if lines is None:
                raise UsageError(f"household {household.key} day {day.name}: the paper protocol needs the day's "
                                 "script lines (data.script_lines.load_script_lines)")
            self.person = PaperPerson(self, lines)
        else:
            self.person = NetPerson(self)
        self.ticks = day_ticks(household, cfg.protocol)
        self.plan = self.person.plan
        self.ledger = self.person.new_ledger(household, day, evaluated)
        self.events: list[Event] = []
        self.tick_events: list[Event] = []
        self.seq = 0

    # -- bookkeeping ---------------------------------------------------------------------
    def _entry(self, t: int, actor: str, kind: str, obj: int, src: int, dst: int, **kw) -> L.LedgerEntry:
        e = L.LedgerEntry(self.seq, t, actor, kind, obj, src, dst, **kw)
        self.seq += 1
        self.ledger.entries.append(e)
        if src != dst:
            ev = Event(t, obj, src, dst, actor)
            self.events.append(ev)
            self.tick_events.append(ev)
        return e

    def ask_user(self, t: int, move: Move, rec: L.RobotMoveRecord, nxt: PlannedMove | None,
                 upcoming: Sequence[PlannedMove]):
        k = (t - self.h.day_start) // self.h.dt
        ctx = ReactionContext(t, move, self.h, self.day, self.world.arrangement, nxt, tuple(upcoming),
                              tuple(self.ledger.entries), self.day.activity[k] if k < len(self.day.activity) else "",
                              self.cfg.window)
        reaction = self.user.react(ctx)
        self.ledger.queries += 1
        rec.queried = True
        return reaction

    def count_decision(self, reaction, decision: str, rec: L.RobotMoveRecord) -> None:
        self.ledger.decisions[decision] += 1
        if reaction.source not in ("rule", "llm"):
            self.ledger.decisions[f"source:{reaction.source}"] += 1
        rec.decision = decision

    # -- the robot's turn ----------------------------------------------------------------
    def robot_turn(self, t: int) -> None:
        view = View(t, self.day.index, self.world.arrangement, self.h.info, tuple(self.events))
        self.apply_robot_moves(t, list(self.robot.act(t, view) or ()))

    def apply_robot_moves(self, t: int, moves: Sequence[Move]) -> None:
        cap = self.cfg.harness_cap
        for k, m in enumerate(moves):
            if cap is not None and k >= cap:
                self.ledger.rejections.append(L.Rejection(t, m.obj, m.dst, OVER_CAP, m.tag))
                continue
            reason = self.world.check_robot_move(m.obj, m.src, m.dst)
            if reason is not None:
                self.ledger.rejections.append(L.Rejection(t, m.obj, m.dst, reason, m.tag))
                self.person.robot_failed(t, m, reason)
                continue
            self.world.apply(m.obj, m.dst)
            e = self._entry(t, ROBOT, L.ROBOT_MOVE, m.obj, m.src, m.dst, tag=m.tag)
            rec = L.RobotMoveRecord(e.seq, t, m.obj, m.src, m.dst, m.tag)
            self.ledger.robot_moves.append(rec)
            self.person.robot_moved(t, Move(t, m.obj, m.src, m.dst, m.tag), rec)

    # -- the person's turn ---------------------------------------------------------------
    def user_turn(self, t: int) -> None:
        self.person.user_turn(t)

    def begin(self) -> None:
        if self.robot is not None:
            self.robot.start_day(self.day.index, self.world.arrangement)
        self.user.start_day(self.h, self.day, self.rng)

    def tick(self, t: int, act: bool, moves: Sequence[Move] | None = None) -> tuple[Event, ...]:
        """One tick: robot moves (from the robot, or given), reactions, then the person's planned moves."""
        self.tick_events = []
        if moves is not None:
            self.apply_robot_moves(t, moves)
        elif act and self.robot is not None:
            self.robot_turn(t)
        self.user_turn(t)
        self.person.end_tick(t)
        events = tuple(self.tick_events)
        if self.robot is not None:
            self.robot.observe(t, events)
        return events

    def finish(self, retrain_due: bool) -> L.DayLedger:
        if self.robot is not None:
            self.robot.end_of_day(DayLog(self.day.index, tuple(self.events), retrain_due, dict(self.world.arrangement)))
        self.person.finish()  # after end_of_day: the misses (as-is outcomes) never reach the day's learning
        self.person.check()
        return self.ledger

    def run(self, act: bool, retrain_due: bool) -> L.DayLedger:
        self.begin()
        for t in self.ticks:
            self.tick(t, act)
        return self.finish(retrain_due)


def check_invariants(led: L.DayLedger) -> None:
    """Every planned move ends as exactly one outcome; fail loudly otherwise (a bug, not bad input)."""
    if any(o is None for o in led.outcomes):
        missing = [i for i, o in enumerate(led.outcomes) if o is None]
        raise InvariantError(f"household {led.household} day {led.day_name}: planned moves {missing[:5]} never resolved")
    c = led.counts()
    if c["skipped"] + c["as_is"] + c["corrected"] != c["baseline"]:
        raise InvariantError(f"household {led.household} day {led.day_name}: skipped + as_is + corrected "
                             f"= {c['skipped']} + {c['as_is']} + {c['corrected']} != baseline {c['baseline']}")


def run_day(household: Household, day: Day, robot: Robot, user: User, cfg: LoopConfig = LoopConfig(),
            act: bool = True, retrain_due: bool = False, world: World | None = None,
            rng: np.random.Generator | None = None, reset: bool = True, lines: Sequence | None = None
            ) -> L.DayLedger:
    """Simulate one day, from the household's initial arrangement unless ``reset`` is False
    (the paper protocol's retrain shape carries the world over from the day before)."""
    world = world or World(household)
    if reset:
        world.reset()
    rng = rng if rng is not None else np.random.default_rng([cfg.seed, day.index])
    return DaySim(household, day, robot, user, cfg, world, evaluated=act, rng=rng, lines=lines).run(act, retrain_due)


def day_ticks(household: Household, protocol: str) -> range:
    """The ticks of a day (``t`` in minutes from midnight): under the paper protocol from ``day_start`` while
    ``t < day_end`` (the reference's ``while t < 1440``: 360..1430, 108 ticks), under the net one through
    ``day_end`` (360..1440, 109 ticks). docs/protocols.md prints these from here."""
    if protocol == "paper":
        return range(household.day_start, household.day_end, household.dt)
    return household.ticks


def run_stream(household: Household, robot: Robot, user: User, cfg: LoopConfig = LoopConfig(),
               progress: Callable[[Iterable], Iterable] | None = None,
               on_day: Callable[[L.DayLedger], None] | None = None,
               resume_from: tuple[World, list[L.DayLedger]] | None = None,
               after_day: Callable[[World, list[L.DayLedger]], None] | None = None) -> list[L.DayLedger]:
    """Run the household's whole day stream in order; warm-up days are observed only.

    The protocol's schedule (LoopConfig.schedule) says, per day, whether the robot acts, whether it
    retrains after the day, and whether the world is reset at the day's start. ``resume_from`` (the world and
    the ledgers of the days done, from a checkpoint) starts at the next day; ``after_day`` is called after each
    day with both, to write that checkpoint (experiments/runner.py, ``initiative run --resume``).
    """
    world = World(household)
    lines_by_day = None
    if cfg.protocol == "paper":
        from ..data.script_lines import load_script_lines, off_graph_initial

        lines_by_day = load_script_lines(household)
        world.set_off_graph_initial(off_graph_initial(household, lines_by_day))
    ledgers = []
    if resume_from is not None:
        world, ledgers = resume_from[0], list(resume_from[1])
    days: Sequence[Day] = household.days
    plan = cfg.schedule(len(days))
    for pos, day in enumerate(progress(days) if progress else days):
        if pos < len(ledgers):  # done before the checkpoint
            continue
        act, retrain_due, reset = plan[pos]
        rng = np.random.default_rng([cfg.seed, pos])
        led = run_day(household, day, robot, user, cfg, act=act, retrain_due=retrain_due, world=world, rng=rng,
                      reset=reset, lines=lines_by_day[day.name] if lines_by_day is not None else None)
        ledgers.append(led)
        if on_day:
            on_day(led)
        if after_day:
            after_day(world, ledgers)
    return ledgers
