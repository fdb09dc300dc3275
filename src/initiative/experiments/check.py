"""``initiative.check_robot``: does a robot keep the contract, on a tiny household under every protocol?

Built from small checks, each failure one line naming its check (like Gymnasium's ``check_env``):

- ``interface``: the factory returns a robot (``start_day``, ``act``, ``observe``, ``end_of_day``); ``act``
  returns a sequence of ``Move``; ``report()`` returns a dict;
- ``moves``: every move names a movable object of the household and a real place (a location or another
  object; the loop rejects and counts a move onto the object itself or from where it no longer is);
- ``cap``: no tick's moves exceed the loop's per-tick cap (where the protocol has one);
- ``determinism``: the same seed gives the same ledgers and the same moves;
- ``report``: ``report()`` is JSON-serialisable;
- ``isolation``: nothing privileged reaches the robot (the spy of :mod:`initiative.sim.isolation` walks every
  argument of every call), and nothing privileged is *reached for*: the last day is run again with its plan
  cut after its middle move, and the robot's moves before that time must not change (a robot that reads the
  plan, by any route, acts on the cut part early). Robots whose spec declares privileged knowledge (the
  Oracle) skip this check.

The household is small (two rooms, five objects, three days) so that a check takes seconds for the simple
robots and under a minute for the learned ones.
"""

from __future__ import annotations

import dataclasses
import json
import tempfile
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from ..data.model import HOME_ID, Household, Move
from ..data.toy import toy_household
from ..errors import InitiativeError, UsageError
from ..metrics import day_record
from ..robots import RobotContext, privileged_days, robot_factory, robot_spec
from ..robots.base import Robot
from ..sim import isolation
from ..sim.loop import LoopConfig, run_stream
from ..sim.users import make_user, user_spec

CHECKS = ("interface", "moves", "cap", "determinism", "report", "isolation")
SECRET_LABEL = "zq_check_secret_label"  # an activity label: it must never reach the robot
CHECK_CAP = 2  # the per-tick cap the check's loop sets where a protocol has one: low enough to be felt

LOCS = {"kitchen": None, "table": "kitchen", "cupboard": "kitchen", "sink": "kitchen", "fridge": "kitchen",
        "office": None, "sofa": "office", "tvstand": "office", "shelf": "office", "desk": "office"}
OBJS = {"bowl": "cupboard", "spoon": "cupboard", "milk": "fridge", "remote": "tvstand", "book": "shelf"}


def _day(shift: int) -> list[tuple]:
    base = [(480, "bowl", "table"), (490, "spoon", "bowl"), (490, "milk", "table"), (510, "milk", "fridge"),
            (520, "bowl", "sink"), (520, "spoon", "sink"), (530, "bowl", "cupboard"), (530, "spoon", "cupboard"),
            (720, "remote", "sofa"), (770, "remote", "tvstand"), (960, "book", "desk"), (990, "book", "shelf")]
    return [(t + shift, o, d, SECRET_LABEL) for t, o, d in base]


def tiny_household(days: int = 3) -> Household:
    """The check's household: a morning routine, the TV at noon, reading in the afternoon, times shifting a
    little from day to day."""
    shifts = (0, 10, -10, 20, 0)
    return toy_household(LOCS, OBJS, [_day(shifts[i % len(shifts)]) for i in range(days)], name="HouseholdCheck",
                         key="Check")


def with_script_lines(h: Household, folder: Path) -> Household:
    """The household with a ``script_lines.json`` in ``folder`` (the person's fine plan, here its moves), for the
    protocols that read one."""
    from ..data.script_lines import script_lines_document

    name = {n.id: n.cls for n in h.nodes.values()}
    days = {d.name: [[float(m.t), m.obj, name[m.obj], m.dst, name[m.dst]] for m in d.moves] for d in h.days}
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "script_lines.json").write_text(json.dumps(script_lines_document(h.name, days)))
    return dataclasses.replace(h, path=str(folder))


def protocol_names() -> list[str]:
    """Every protocol of the registry (a protocol registered at run time is checked too)."""
    from ..sim.protocols import PROTOCOLS

    return list(PROTOCOLS)


@dataclass
class CheckReport:
    """What ``check_robot`` found: ``failures`` are one line each, ``"check: reason"``."""

    robot: str
    failures: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    protocols: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.failures

    def fail(self, check: str, reason: str, where: str = "") -> None:
        """Record a failure: the first of each check under each protocol (later ones repeat it)."""
        if any(f.startswith(f"{check}: ") and f.endswith(f"({where})") for f in self.failures) and where:
            return
        line = f"{check}: {' '.join(reason.split())}" + (f" ({where})" if where else "")
        if line not in self.failures:
            self.failures.append(line)

    def failed(self) -> set[str]:
        return {f.split(":", 1)[0] for f in self.failures}

    def text(self) -> str:
        lines = [f"check {self.robot} ({', '.join(self.protocols)})"]
        lines += [f"  FAIL {f}" for f in self.failures]
        lines += [f"  skip {s}" for s in self.skipped]
        passed = [c for c in CHECKS if c not in self.failed() and not any(s.startswith(c) for s in self.skipped)]
        lines.append(f"  pass {', '.join(passed)}" if passed else "  pass (none)")
        lines.append("ok" if self.ok else f"{len(self.failures)} failure(s)")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        return {"robot": self.robot, "ok": self.ok, "failures": self.failures, "skipped": self.skipped,
                "protocols": self.protocols}


class _Probe:
    """Stands between the loop and the robot: checks and records what the robot returns, walks what it is given."""

    def __init__(self, robot: Any, info: Any, report: CheckReport, where: str, cap: int | None,
                 spy: tuple[set[int], set[str]] | None):
        self._robot, self._info, self._report, self._where, self._cap, self._spy = robot, info, report, where, cap, spy
        self.actions: list[tuple[int, int, tuple[tuple[int, int], ...]]] = []  # (day, t, ((obj, dst), ...))
        self._day = -1
        self._arrangement: Mapping[int, int | None] = {}

    def __getattr__(self, name: str) -> Any:  # the optional hooks (explain_misses, llm_policy, ...)
        return getattr(self._robot, name)

    def _look(self, call: str, *args: Any) -> None:
        if self._spy is None:
            return
        for found in (isolation.walk(a, self._spy[0], self._spy[1]) for a in args):
            if found:
                self._report.fail("isolation", f"{call} was handed {found[0]}", self._where)

    def start_day(self, day: int, arrangement: Mapping[int, int | None]) -> None:
        self._look("start_day", day, arrangement)
        self._day = day
        self._robot.start_day(day, arrangement)

    def act(self, t: int, view: Any) -> Sequence[Move]:
        self._look("act", t, view)
        self._arrangement = view.arrangement
        out = self._robot.act(t, view)
        if out is None:
            out = []
        if not isinstance(out, (list, tuple)):
            self._report.fail("interface", f"act() returned {type(out).__name__}, not a list of Move", self._where)
            self.actions.append((self._day, t, ()))
            return []
        bad = [m for m in out if not isinstance(m, Move)]
        if bad:
            self._report.fail("interface", f"act() returned a {type(bad[0]).__name__} among its moves, not a Move",
                              self._where)
            out = [m for m in out if isinstance(m, Move)]
        nodes = self._info.nodes
        for m in out:
            obj, dst = m.obj, m.dst
            if obj not in nodes or nodes[obj].kind != "object" or not nodes[obj].movable:
                self._report.fail("moves", f"act() at t={t} moved {obj!r}, not a movable object of the household",
                                  self._where)
            elif dst not in nodes or dst == HOME_ID:
                self._report.fail("moves", f"act() at t={t} moved {nodes[obj].cls} to {dst!r}, not a place of the "
                                  "household", self._where)
        # a move the world refuses for where things are now (onto itself, into its own contents, from where it
        # no longer is, to where it already is) is the loop's to reject and count, not a broken contract
        if self._cap is not None and len(out) > self._cap:
            self._report.fail("cap", f"act() at t={t} made {len(out)} moves, over the loop's cap of {self._cap} per "
                              f"tick (read ctx.loop)", self._where)
        self.actions.append((self._day, t, tuple((m.obj, m.dst) for m in out)))
        return list(out)

    def observe(self, t: int, events: Any) -> None:
        self._look("observe", t, events)
        self._robot.observe(t, events)

    def end_of_day(self, log: Any) -> None:
        self._look("end_of_day", log)
        self._robot.end_of_day(log)


def _load(robot: str | Callable) -> tuple[str, Callable[[RobotContext], Any]]:
    if callable(robot):
        return f"{getattr(robot, '__module__', '?')}:{getattr(robot, '__qualname__', repr(robot))}", robot
    return robot, robot_factory(robot)


def check_robot(robot: str | Callable[[RobotContext], Any], *, user: str = "adaptive",
                options: Mapping[str, Any] | None = None, user_options: Mapping[str, Any] | None = None,
                household: Household | None = None, days: int = 3, seed: int = 0, llm: Any = None,
                protocols: Sequence[str] | None = None) -> CheckReport:
    """Check a robot (a factory, ``module:factory`` or a registered name) against ``user`` on a tiny household
    under every protocol; returns a :class:`CheckReport` (``.ok``, ``.failures``, ``.text()``).

    ``household`` replaces the tiny one (the routine oracle needs a generated household's folder); ``llm`` is
    handed to the robot and to an LLM user, as a run's client is.
    """
    name, factory = _load(robot)
    report = CheckReport(robot=name)
    spec = robot_spec(name) if isinstance(robot, str) else None
    options = dict(options or {})
    base = household or tiny_household(days)
    privileged = spec is not None and spec.is_privileged(options)
    uspec = user_spec(user)
    for protocol in protocols or protocol_names():
        if uspec is not None and uspec.protocols and protocol not in uspec.protocols:
            report.skipped.append(f"protocol {protocol}: user {user} runs under {', '.join(uspec.protocols)} only")
            continue
        with tempfile.TemporaryDirectory(prefix="initiative-check-") as tmp:
            h = base if household is not None else with_script_lines(base, Path(tmp))
            cfg = _loop(protocol, seed)
            try:
                _check_protocol(report, name, factory, spec, privileged, options, user, dict(user_options or {}),
                                h, cfg, llm)
            except _Stop:
                pass
        report.protocols.append(protocol)
        if "interface" in report.failed():
            break  # the rest would repeat it
    if privileged:
        report.skipped.append("isolation: the robot's spec declares privileged knowledge "
                              f"({spec.privileged})")  # type: ignore[union-attr]
    return report


def _loop(protocol: str, seed: int) -> LoopConfig:
    """One warm-up day, retraining after every day, and the loop's cap (where it has one) at CHECK_CAP."""
    return LoopConfig(protocol=protocol, warmup_days=1, n_retrain=1, seed=seed, max_moves_per_tick=CHECK_CAP)


def _cap(cfg: LoopConfig) -> int | None:
    """The loop's per-tick cap under this protocol (None: the protocol has none)."""
    return cfg.harness_cap


class _Stop(Exception):
    """A check failed in a way that makes the rest of this protocol's checks meaningless."""


def _run(report: CheckReport, name: str, factory: Callable, spec: Any, options: dict, user: str, user_opts: dict,
         h: Household, cfg: LoopConfig, llm: Any, where: str, spy: bool) -> tuple[_Probe, list, Any]:
    ctx = RobotContext(household=h.info, options=dict(options), seed=cfg.seed, loop=cfg, llm=llm,
                       privileged_days=privileged_days(name, options, h.days) if spec is not None else None,
                       privileged_source=h.path if spec is not None and spec.privileged == "model" else None)
    watch = (isolation.plan_ids(h), {SECRET_LABEL}) if spy else None
    if watch is not None:
        shown = dataclasses.replace(ctx, privileged_days=None, privileged_source=None)  # declared ones aside
        found = isolation.walk(shown, *watch)
        if found:
            report.fail("isolation", f"the robot's context holds {found[0]}", where)
    try:
        robot = factory(ctx)
    except InitiativeError:
        raise
    except Exception as exc:  # noqa: BLE001 - the robot's own code
        report.fail("interface", f"the factory raised {type(exc).__name__}: {exc}", where)
        raise _Stop from None
    missing = [m for m in ("start_day", "act", "observe", "end_of_day") if not callable(getattr(robot, m, None))]
    if missing or not isinstance(robot, Robot):
        report.fail("interface", f"the factory returned {type(robot).__name__}, which lacks "
                    f"{', '.join(missing) or 'the Robot methods'}", where)
        raise _Stop
    probe = _Probe(robot, h.info, report, where, _cap(cfg), watch)
    uopts = dict(user_opts)
    if llm is not None and user_spec(user) is not None and user_spec(user).needs_llm:  # type: ignore[union-attr]
        uopts.setdefault("client", llm)
    try:
        ledgers = run_stream(h, probe, make_user(user, **uopts), cfg)  # type: ignore[arg-type]
    except InitiativeError:
        raise
    except Exception as exc:  # noqa: BLE001 - the robot's own code (or what it returned) broke the loop
        frame = traceback.extract_tb(exc.__traceback__)[-1]
        report.fail("interface", f"the run raised {type(exc).__name__}: {exc} at {Path(frame.filename).name}:"
                    f"{frame.lineno}", where)
        raise _Stop from None
    return probe, ledgers, robot


def _check_protocol(report: CheckReport, name: str, factory: Callable, spec: Any, privileged: bool, options: dict,
                    user: str, user_opts: dict, h: Household, cfg: LoopConfig, llm: Any) -> None:
    where = f"protocol {cfg.protocol}"
    first, ledgers, robot = _run(report, name, factory, spec, options, user, user_opts, h, cfg, llm, where,
                                 spy=not privileged)
    rep = getattr(robot, "report", None)
    if callable(rep):
        out = rep()
        if not isinstance(out, dict):
            report.fail("interface", f"report() returned {type(out).__name__}, not a dict", where)
        else:
            try:
                json.dumps(out, allow_nan=False)
            except (TypeError, ValueError) as exc:
                report.fail("report", f"report() is not JSON-serialisable: {exc}", where)
    second, again, _ = _run(report, name, factory, spec, options, user, user_opts, h, cfg, llm, where, spy=False)
    records = [json.dumps(day_record(led), sort_keys=True) for led in ledgers]
    records2 = [json.dumps(day_record(led), sort_keys=True) for led in again]
    if first.actions != second.actions or records != records2:
        diff = next(((a, b) for a, b in zip(first.actions, second.actions) if a != b), None)
        at = f"day {diff[0][0]} t={diff[0][1]}" if diff else "its ledgers"
        report.fail("determinism", f"the same seed gave different moves at {at} (seed every random "
                    "source from ctx.seed)", where)
        return  # the cut-plan comparison below needs a deterministic robot
    if not privileged:
        _check_peek(report, name, factory, spec, options, user, user_opts, h, cfg, llm, where, first)


def _check_peek(report: CheckReport, name: str, factory: Callable, spec: Any, options: dict, user: str,
                user_opts: dict, h: Household, cfg: LoopConfig, llm: Any, where: str, first: _Probe) -> None:
    """The last day again with its plan cut after its middle move: the robot's moves before then must not change."""
    last = h.days[-1]
    if len(last.moves) < 2:
        return
    cut = sorted(m.t for m in last.moves)[len(last.moves) // 2]
    kept = tuple(m for m in last.moves if m.t < cut)
    days = (*h.days[:-1], dataclasses.replace(last, moves=kept))
    variant = dataclasses.replace(h, days=days)
    if h.path and (Path(h.path) / "script_lines.json").exists():
        variant = with_script_lines(variant, Path(h.path) / "cut")
    probe, _, _ = _run(report, name, factory, spec, options, user, user_opts, variant, cfg, llm, where, spy=False)
    before = [a for a in first.actions if a[0] == last.index and a[1] < cut]
    after = [a for a in probe.actions if a[0] == last.index and a[1] < cut]
    if before != after:
        t = next((a[1] for a, b in zip(before, after) if a != b), cut)
        report.fail("isolation", f"the robot's moves at t={t} on the last day changed when only the plan after "
                    f"t={cut} did: it reads the person's plan", where)


def check_or_raise(robot: str | Callable, **kwargs: Any) -> CheckReport:
    """``check_robot`` that raises a UsageError naming every failure (for scripts and tests)."""
    report = check_robot(robot, **kwargs)
    if not report.ok:
        raise UsageError(f"robot {report.robot} fails its check: " + "; ".join(report.failures))
    return report


__all__ = ["CHECKS", "CheckReport", "check_or_raise", "check_robot", "protocol_names", "tiny_household"]
