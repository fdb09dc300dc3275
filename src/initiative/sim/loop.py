"""The closed loop of one household: the robot acts, the person reacts and follows the plan.

There is one loop and two protocols (``LoopConfig.protocol``; docs/protocols.md): the protocol is
the person's part (``DaySim.person``: how the plan is read, how a step is resolved and tagged), the
scoring (metrics.py) and the schedule (``LoopConfig.schedule``: acting days, retraining, whether the
world is reset). Each protocol is one object in sim/protocols/ (net.py, paper.py); below is the net one.

For each day (every day starts from the household's initial arrangement)::

    for t in ticks:
        robot moves  <- robot.act(t, view)        # none on warm-up days; at most max_moves_per_tick
        for each:  check (rejections counted), apply, let an adaptive user react
        for each planned user move at t: resolve against the state
            object already at dst -> skipped   (effort saved)
            object at src         -> as-is
            elsewhere             -> corrected (fetched from where the robot left it)
        robot.observe(t, what happened at t)      # the protocol's observation rule (LoopConfig.observe)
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

from dataclasses import asdict, dataclass
from typing import Callable, Iterable, Sequence

import numpy as np

from ..data.model import Day, Household, Move
from ..errors import UsageError
from . import ledger as L
from .events import ROBOT, DayLog, Event, View
from .protocols import DEFAULT_MAX_MOVES, DEFAULT_PROTOCOL, PROTOCOLS, Prepared, get_protocol
from .protocols.net import check_invariants
from .robot import Robot
from .users.base import PlannedMove, ReactionContext, User
from .world import OVER_CAP, World

# every schedule shape some protocol has, the default first (LoopConfig.shape)
SHAPES = tuple(dict.fromkeys(s for p in PROTOCOLS.values() for s in p.shapes))


@dataclass(frozen=True)
class LoopConfig:
    """Settings shared by every method so that results are comparable (docs/loop.md)."""

    warmup_days: int = 5  # the robot observes but does not act on the first days
    n_retrain: int = 5  # log.retrain_due on every n-th day
    max_moves_per_tick: int = DEFAULT_MAX_MOVES
    window: int = 120  # the adaptive user's predictive window, minutes
    seed: int = 0
    # how the plan is read, steps resolved and scored, and whether the world carries over (docs/protocols.md;
    # sim/protocols/): "paper" (the default: the authors' harness; it needs the household's
    # script_lines.json) or "net" (our net-move loop, which needs only the day records)
    protocol: str = DEFAULT_PROTOCOL
    shape: str = "retrain"  # a shape of the protocol's (the paper protocol: "retrain" or "act-reset")
    act_days: int = 10  # paper act-reset: acting days at the end of the stream (the test split)
    # what a robot observes (the protocol's rule; None: the protocol's default): "ticks", each object's net
    # change over a tick (what the reference's robots see; the net protocol's only one), or "lines", every
    # move the person makes (the paper protocol's script lines)
    observe: str | None = None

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
        proto = get_protocol(self.protocol)
        if self.observe is None:
            object.__setattr__(self, "observe", proto.observations[0])
        if self.observe not in proto.observations:
            having = [name for name, p in PROTOCOLS.items() if self.observe in p.observations]
            raise UsageError(f"loop setting observe={self.observe!r}: the {proto.name} protocol observes "
                             f"{' or '.join(proto.observations)}"
                             + (f" (observe={self.observe} needs protocol={' or '.join(having)})" if having else ""))
        if self.shape not in proto.shapes:
            having = [name for name, p in PROTOCOLS.items() if self.shape in p.shapes]
            raise UsageError(f"loop setting shape={self.shape!r} needs protocol={' or '.join(having)} (the "
                             f"{proto.name} protocol has {'one shape' if len(proto.shapes) == 1 else 'the shapes ' + ', '.join(proto.shapes)})")

    @property
    def harness_cap(self) -> int | None:
        """The loop's per-tick cap on robot moves (the protocol's rule; None: each robot keeps its own)."""
        return get_protocol(self.protocol).harness_cap(self)

    def warmup_for(self, n_days: int) -> int:
        """Days observed without acting, for a stream of ``n_days`` (the protocol's rule)."""
        return get_protocol(self.protocol).warmup_for(self, n_days)

    def schedule(self, n_days: int) -> list[tuple[bool, bool, bool]]:
        """Per day of the stream: (act, retrain_due, reset the world at its start), by the protocol's shape."""
        return get_protocol(self.protocol).schedule(self, n_days)

    def to_dict(self) -> dict:
        return asdict(self)


class DaySim:
    """State of one simulated day; kept in one object so the tick loop stays flat.

    The protocol's part (how the plan is read and a person's step resolved and tagged) is ``self.person``,
    made by the protocol object (sim/protocols/); the person calls back only the public methods below
    (``record``, ``ask_user``, ``count_decision``: the protocols' ``Host``). ``lines`` is the person's plan
    input for the day when the protocol has one (the paper protocol's script lines; ``Protocol.prepare``).
    """

    def __init__(self, household: Household, day: Day, robot: "Robot | None", user: User, cfg: LoopConfig,
                 world: World, evaluated: bool, rng: np.random.Generator, lines: Sequence | None = None):
        self.h, self.day, self.robot, self.user, self.cfg = household, day, robot, user, cfg
        self.world, self.rng = world, rng
        self.protocol = get_protocol(cfg.protocol)
        self.person = self.protocol.make_person(self, lines)
        self.ticks = self.protocol.ticks(household)
        self.plan = self.person.plan
        self.ledger = self.person.new_ledger(household, day, evaluated)
        self.events: list[Event] = []
        self.tick_events: list[Event] = []
        self.seq = 0

    # -- bookkeeping ---------------------------------------------------------------------
    def record(self, t: int, actor: str, kind: str, obj: int, src: int, dst: int, **kw) -> L.LedgerEntry:
        """A ledger entry; when something moved, also an event of the tick."""
        e = L.LedgerEntry(self.seq, t, actor, kind, obj, src, dst, **kw)
        self.seq += 1
        self.ledger.entries.append(e)
        if src != dst:
            self.tick_events.append(Event(t, obj, src, dst, actor))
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
            e = self.record(t, ROBOT, L.ROBOT_MOVE, m.obj, m.src, m.dst, tag=m.tag)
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
        events = self.protocol.observe(self.tick_events, self.cfg.observe)  # what the robot sees of the tick
        self.events.extend(events)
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
    ``day_end`` (360..1440, 109 ticks): the protocol's ``ticks`` (sim/protocols/). docs/protocols.md prints
    these from here."""
    return get_protocol(protocol).ticks(household)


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
    prepared: Prepared = get_protocol(cfg.protocol).prepare(household)
    prepared.apply(world)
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
                      reset=reset, lines=prepared.day_input(day))
        ledgers.append(led)
        if on_day:
            on_day(led)
        if after_day:
            after_day(world, ledgers)
    return ledgers


__all__ = ["DEFAULT_PROTOCOL", "PROTOCOLS", "SHAPES", "DaySim", "LoopConfig", "check_invariants", "run_day",
           "run_stream"]
