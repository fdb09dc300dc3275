"""Robots (policies), by name. Each method is one module or package; ``module:factory`` also works."""

from __future__ import annotations

import importlib
import inspect
from typing import Callable, Sequence

from ..data.model import Day
from ..errors import UsageError
from ..options import suggest
from .base import BaseRobot, Robot, RobotContext

from .spec import BY_NAME, ROBOT_SPECS, RobotSpec, all_specs, robot_spec

# Views of ROBOT_SPECS (robots/spec.py, the one table): name -> "module:factory" (imports are lazy, so that a
# run of the Oracle never imports torch) and alias -> name.
ROBOTS: dict[str, str] = {s.name: s.factory for s in ROBOT_SPECS}
ALIASES: dict[str, str] = {a: s.name for s in ROBOT_SPECS for a in s.aliases}


def resolved_options(name: str, options: dict | None) -> dict:
    """``options`` with the values of the preset they name merged under them (what the robot will run with)."""
    spec = robot_spec(name)
    return spec.resolved_options(options) if spec is not None else dict(options or {})


def needs_privileged(name: str, options: dict | None = None) -> bool:
    """Whether the runner must hand this robot the recorded days (``RobotContext.privileged_days``): its spec's
    privileged rule, on the options with the preset they name merged under them (the Oracle always; GAP with
    ``curator=label``, NOPA with ``episodes=labels`` and SLaTe-PRO with ``activity_input``, the variants that read
    the data set's activity labels and nothing else)."""
    spec = robot_spec(name)
    return spec is not None and spec.privileged in ("plan", "labels") and spec.is_privileged(options)


def needs_model(name: str) -> bool:
    """Whether the runner must hand this robot the household's folder (``RobotContext.privileged_source``)."""
    spec = robot_spec(name)
    return spec is not None and spec.privileged == "model"


def privileged_days(name: str, options: dict | None, days: Sequence[Day]) -> tuple[Day, ...] | None:
    """What the runner puts in ``RobotContext.privileged_days``: the recorded days for the Oracle;
    for GAP's label curator label-only copies (no plan, no schedule: the activity labels alone);
    None for every other robot."""
    if not needs_privileged(name, options):
        return None
    if robot_spec(name).privileged == "plan":  # type: ignore[union-attr]
        return tuple(days)
    return tuple(Day(d.index, d.split, d.split_index, (), tuple(d.activity), ()) for d in days)


def robot_names() -> list[str]:
    return sorted(s.name for s in all_specs())


def canonical(name: str) -> str:
    spec = robot_spec(name)
    return spec.name if spec is not None else name


def robot_factory(name: str) -> Callable[[RobotContext], Robot]:
    found = robot_spec(name)
    if found is None:
        if ":" not in name:
            raise UsageError(f"unknown robot {name!r}{suggest(name, list(BY_NAME))}: "
                             "`initiative robots` lists them; or give module:factory")
    spec = found.factory if found is not None else name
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


__all__ = ["BaseRobot", "Robot", "RobotContext", "ROBOTS", "ROBOT_SPECS", "RobotSpec", "make_robot", "needs_model",
           "needs_privileged", "privileged_days", "resolved_options", "robot_factory", "robot_names", "robot_spec"]
