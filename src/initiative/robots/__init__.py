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
    options = resolved_options(name, options)
    return ((name == "gap" and options.get("curator") == "label") or (name == "nopa" and options.get("episodes") == "labels")
            or (name == "slatepro" and bool(options.get("activity_input"))))


def resolved_options(name: str, options: dict | None) -> dict:
    """``options`` with the values of the preset they name merged under them (STREAK, SLaTe-PRO and NOPA declare
    ``PRESETS`` beside their config class); other robots' options as given."""
    options = dict(options or {})
    name = canonical(name)
    if name not in ("streak", "slatepro", "nopa"):
        return options
    from importlib import import_module

    from .predict import with_preset

    mod = import_module(f"{__name__}.{name}")
    cls = {"streak": "StreakConfig", "slatepro": "SlateProConfig", "nopa": "NopaConfig"}[name]
    try:
        return with_preset(getattr(mod, cls), options, name)
    except Exception:  # an unknown preset is reported by the robot itself, with its own message
        return options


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
    robot = robot_factory(name)(ctx)
    if not isinstance(robot, Robot):
        raise UsageError(f"--robot {name}: the factory returned {type(robot).__name__}, not a robot "
                         "(it needs start_day, act, observe and end_of_day)")
    return robot


__all__ = ["BaseRobot", "Robot", "RobotContext", "ROBOTS", "PRIVILEGED", "PRIVILEGED_MODEL", "make_robot", "needs_model",
           "needs_privileged", "privileged_days", "resolved_options", "robot_factory", "robot_names"]
