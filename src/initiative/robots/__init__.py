"""Robots (policies), by name. Each method is one module or package; ``module:factory`` also works."""

from __future__ import annotations

import importlib
import inspect
from typing import Callable, Sequence

from ..data.model import Day
from ..errors import UsageError
from ..options import suggest
from .base import BaseRobot, Robot, RobotContext

# name -> "module:factory". Imports are lazy so that a run of the Oracle never imports torch.
ROBOTS: dict[str, str] = {
    "gap": "initiative.robots.gap:make",
    "nopa": "initiative.robots.nopa:make",
    "nothing": "initiative.robots.nothing:make",
    "oracle": "initiative.robots.oracle:make",
    "plain-llm": "initiative.robots.plain_llm:make",
    "markov": "initiative.robots.simple:make_markov",
    "fremen": "initiative.robots.simple:make_fremen",
    "slatepro": "initiative.robots.slatepro:make",
    "streak": "initiative.robots.streak:make",
    "routine-oracle": "initiative.robots.routine_oracle:make",
}
ALIASES = {"do-nothing": "nothing", "none": "nothing"}
# Robots that need the baseline plan (privileged information), i.e. the Oracle.
PRIVILEGED = {"oracle"}
# Robots that need the generated household's person model (its folder; privileged too): the routine oracle.
PRIVILEGED_MODEL = {"routine-oracle"}


def needs_privileged(name: str, options: dict | None = None) -> bool:
    """Whether the runner must hand this robot the recorded days (``RobotContext.privileged_days``).

    Always for the Oracle; for GAP only with ``curator=label`` and for NOPA only with ``episodes=labels``,
    the ablations that read the data set's activity labels (they read nothing else).
    """
    name = canonical(name)
    if name in PRIVILEGED:
        return True
    options = options or {}
    return (name == "gap" and options.get("curator") == "label") or (name == "nopa" and options.get("episodes") == "labels")


def needs_model(name: str) -> bool:
    """Whether the runner must hand this robot the household's folder (``RobotContext.privileged_source``)."""
    return canonical(name) in PRIVILEGED_MODEL


def privileged_days(name: str, options: dict | None, days: Sequence[Day]) -> tuple[Day, ...] | None:
    """What the runner puts in ``RobotContext.privileged_days``: the recorded days for the Oracle;
    for GAP's label curator label-only copies (no plan, no schedule: the activity labels alone);
    None for every other robot."""
    if not needs_privileged(name, options):
        return None
    if canonical(name) in PRIVILEGED:
        return tuple(days)
    return tuple(Day(d.index, d.split, d.split_index, (), tuple(d.activity), ()) for d in days)


def robot_names() -> list[str]:
    return sorted(ROBOTS)


def canonical(name: str) -> str:
    return ALIASES.get(name, name)


def robot_factory(name: str) -> Callable[[RobotContext], Robot]:
    spec = ROBOTS.get(canonical(name))
    if spec is None:
        if ":" not in name:
            raise UsageError(f"unknown robot {name!r}{suggest(name, list(ROBOTS) + list(ALIASES))}: "
                             "`initiative robots` lists them; or give module:factory")
        spec = name
    mod, _, attr = spec.partition(":")
    try:
        factory = getattr(importlib.import_module(mod), attr)
    except (ImportError, AttributeError, ValueError) as exc:
        raise UsageError(f"cannot load robot {name!r} from {spec!r}: {exc}") from None
    if not _takes_one_argument(factory):
        raise UsageError(f"--robot {name}: {spec!r} is not a robot factory (a callable taking one RobotContext)")
    return factory


def _takes_one_argument(factory: object) -> bool:
    if not callable(factory):
        return False
    try:
        inspect.signature(factory).bind(None)
    except TypeError:
        return False
    except ValueError:  # a builtin without a signature: let the call decide
        return True
    return True


def make_robot(name: str, ctx: RobotContext) -> Robot:
    factory = robot_factory(name)
    if canonical(name) in ROBOTS:
        robot = factory(ctx)
    else:  # a module:factory the user named (``os:system``, ``builtins:len``): a TypeError is theirs, one line
        try:
            robot = factory(ctx)
        except TypeError as exc:
            raise UsageError(f"--robot {name}: calling it with a RobotContext failed ({exc}); a robot factory "
                             "takes one RobotContext and returns a robot") from None
    if not isinstance(robot, Robot):
        raise UsageError(f"--robot {name}: the factory returned {type(robot).__name__}, not a robot "
                         "(it needs start_day, act, observe and end_of_day)")
    return robot


__all__ = ["BaseRobot", "Robot", "RobotContext", "ROBOTS", "PRIVILEGED", "PRIVILEGED_MODEL", "make_robot", "needs_model",
           "needs_privileged", "privileged_days", "robot_factory", "robot_names"]
