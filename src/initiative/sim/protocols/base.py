"""What a protocol is: one object that owns everything the benchmark varies between protocols.

A protocol (docs/protocols.md) decides how the person reads and resolves the plan (its :class:`Person`),
the ticks of a day, how the world is prepared for a stream, the schedule's shapes, the loop's per-tick cap,
what a robot observes, the outcome kinds and count keys of its ledger, and the spread its tables give.
The loop (sim/loop.py), the metrics, the reports, the CLI and the experiments ask the protocol object
(:func:`initiative.sim.protocols.get_protocol`) instead of testing its name.

The person talks to the loop only through :class:`Host` (public methods of ``DaySim``), so this package
never imports sim/loop.py: the loop imports the protocols, not the other way round.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Mapping, Protocol as _Interface, Sequence

from ...data.model import Day, Household, Move
from .. import ledger as L
from ..events import ROBOT, Event

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np

    from ..robot import Robot
    from ..users.base import PlannedMove, Reaction, User
    from ..world import World

DEFAULT_MAX_MOVES = 8  # the loop's nominal per-tick cap (LoopConfig.max_moves_per_tick)
TICKS, LINES = "ticks", "lines"  # what a robot observes: each object's net change per tick, or every line


class Host(_Interface):
    """What a :class:`Person` may use of the day it runs in (``sim.loop.DaySim``'s public part)."""

    h: Household
    day: Day
    cfg: Any  # the LoopConfig
    world: "World"
    user: "User"
    robot: "Robot | None"
    ledger: L.DayLedger
    rng: "np.random.Generator"

    def record(self, t: int, actor: str, kind: str, obj: int, src: int, dst: int, **kw) -> L.LedgerEntry:
        """Write a ledger entry (and, when something moved, an event)."""

    def ask_user(self, t: int, move: Move, rec: L.RobotMoveRecord, nxt: "PlannedMove | None",
                 upcoming: Sequence["PlannedMove"]) -> "Reaction":
        """Ask an adaptive user about a robot move."""

    def count_decision(self, reaction: "Reaction", decision: str, rec: L.RobotMoveRecord) -> None:
        """Count the user's (possibly rewritten) decision about a robot move."""


class Person(_Interface):
    """A protocol's person: reads the plan, reacts to robot moves, follows the plan, checks its ledger."""

    plan: Sequence

    def new_ledger(self, household: Household, day: Day, evaluated: bool) -> L.DayLedger: ...
    def robot_failed(self, t: int, move: Move, reason: str) -> None: ...
    def robot_moved(self, t: int, move: Move, rec: L.RobotMoveRecord) -> None: ...
    def user_turn(self, t: int) -> None: ...
    def end_tick(self, t: int) -> None: ...
    def finish(self) -> None: ...
    def check(self) -> None: ...


@dataclass
class Prepared:
    """What a protocol computes once per household stream: the per-day input of its person (the paper
    protocol's script lines) and the off-graph objects' initial places."""

    day_inputs: Mapping[str, Any] | None = None  # day name -> the person's plan input
    off_graph_initial: Mapping[int, int] = field(default_factory=dict)

    def day_input(self, day: Day) -> Any:
        return self.day_inputs[day.name] if self.day_inputs is not None else None

    def apply(self, world: "World") -> None:
        if self.off_graph_initial:
            world.set_off_graph_initial(dict(self.off_graph_initial))


class Protocol:
    """A protocol's rules. Subclasses set the class attributes and :meth:`make_person`."""

    name: str = ""
    title: str = ""  # one line for listings and help
    unit_name: str = "planned moves"  # what the ledger's outcomes are outcomes of
    outcome_kinds: tuple[str, ...] = L.OUTCOMES
    count_keys: tuple[str, ...] = ()
    effort_ledger: bool = False  # figures from the reference's effort ledger (metrics.paper_figures)
    ddof: int = 0  # tables' sd across households: 0 population, 1 sample
    shapes: tuple[str, ...] = ("retrain",)  # schedule shapes; the first is the default
    observations: tuple[str, ...] = (TICKS,)  # what a robot may observe; the first is the default
    capped: bool = True  # the loop enforces LoopConfig.max_moves_per_tick
    needs_plan_file: bool = False  # results depend on a data file beside the day records (its hash is kept)
    oracle_free_tick: bool = False  # the Oracle follows the reference's: a free tick before each move, no cap

    # -- the day ------------------------------------------------------------------------
    def make_person(self, host: Host, day_input: Any) -> Person:
        raise NotImplementedError

    def ticks(self, household: Household) -> Sequence[int]:
        return household.ticks

    def prepare(self, household: Household) -> Prepared:
        """Computed once per stream (run_stream, the Gymnasium env): nothing beyond the day records."""
        return Prepared()

    # -- the schedule ---------------------------------------------------------------------
    @property
    def has_shapes(self) -> bool:
        return len(self.shapes) > 1

    def warmup_for(self, cfg: Any, n_days: int) -> int:
        return cfg.warmup_days

    def schedule(self, cfg: Any, n_days: int) -> list[tuple[bool, bool, bool]]:
        """Per day of the stream: (act, retrain_due, reset the world at its start)."""
        return [(pos >= cfg.warmup_days, (pos + 1) % cfg.n_retrain == 0, True) for pos in range(n_days)]

    # -- the robot's turn -------------------------------------------------------------------
    def harness_cap(self, cfg: Any) -> int | None:
        """The loop's per-tick cap on robot moves (None: the loop cuts nothing; each robot keeps its own)."""
        return cfg.max_moves_per_tick if self.capped else None

    def counts(self, led: L.DayLedger) -> dict[str, int]:
        """A day ledger's counts (its keys are :attr:`count_keys`)."""
        return led.net_counts()

    def observe(self, events: Sequence[Event], mode: str) -> tuple[Event, ...]:
        """What a robot observes of one tick's events (``mode``: one of :attr:`observations`)."""
        return tuple(events)

    def __repr__(self) -> str:
        return f"<protocol {self.name}>"



def net_change(events: Sequence[Event]) -> tuple[Event, ...]:
    """The reference's per-tick observation (``_observe_human_moves`` in ``Maithili/GAP``'s robot policies).

    Every robot move appears as it was made (the reference's robot logs its own emitted moves); then one
    event per object whose place at the end of the tick differs from its place at the tick's start (``src``
    the start, ``dst`` the end, the actor of the last event that moved it), except where the object ends
    where a robot move of this tick put it (the reference skips "our own action from last tick"). An object
    moved away and back within the tick yields no event beyond the robot's own moves.
    """
    robot = [e for e in events if e.actor == ROBOT]
    placed = {(e.obj, e.dst) for e in robot}
    first: dict[int, Event] = {}
    last: dict[int, Event] = {}
    for e in events:
        first.setdefault(e.obj, e)
        last[e.obj] = e
    out = list(robot)
    for obj, e0 in first.items():  # in the order the objects first moved in the tick
        e1 = last[obj]
        if e1.dst != e0.src and (obj, e1.dst) not in placed:
            out.append(Event(e1.t, obj, e0.src, e1.dst, e1.actor))
    return tuple(out)
