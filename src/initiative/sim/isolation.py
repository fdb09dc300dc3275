"""The spy's walk: everything reachable from what the loop hands a robot, by plain reflection.

It follows attributes, ``__slots__``, properties, mapping and sequence items, bound methods' ``__self__``,
closures and defaults (no gc; module globals and classes are not walked: a robot can import any module,
which is outside what the loop hands it), and reports every path to something privileged: the plan (a
Day, its moves, the household with its days), the person, the ledger and its outcome tags, or a secret
string such as an activity label. tests/test_isolation.py proves it on loops that leak on purpose;
``initiative.check_robot`` walks what every call hands the robot under check.
"""

from __future__ import annotations

import types
import warnings
from typing import Iterable

import numpy as np

from ..data.model import Day, Household, ScheduleEntry
from . import ledger as L
from .loop import DaySim
from .users.base import PlannedMove, ReactionContext, User

# the ledger's outcome tags: a robot learns what happened only from the events, never from how it was scored
OUTCOME_STRINGS = frozenset({L.SKIPPED, L.AS_IS, L.CORRECTED, "done_as_is", L.HELPFUL, L.UNDONE, L.REDIRECTED,
                             L.NEUTRAL, L.SUPERSEDED, L.UNRESOLVED})
FORBIDDEN_TYPES = (Day, Household, ScheduleEntry, DaySim, L.DayLedger, L.LedgerEntry, L.RobotMoveRecord,
                   User, PlannedMove, ReactionContext)


def plan_ids(household: Household) -> set[int]:
    """The ids of the household's plan objects (each day, its moves, activity labels and schedule)."""
    shared = [d.moves for d in household.days] + [d.activity for d in household.days] + [d.schedule for d in household.days]
    ids = {id(d) for d in household.days} | {id(m) for d in household.days for m in d.moves}
    return ids | {id(x) for x in shared if len(x)}  # an empty tuple is one shared object: no door


def walk(root: object, plan: set[int], secrets: Iterable[str] = (), limit: int = 200_000) -> list[str]:
    """Paths from ``root`` to anything privileged (``plan``: ids from :func:`plan_ids`; ``secrets``: strings,
    e.g. activity labels, beyond the outcome tags), found by reflection alone."""
    with warnings.catch_warnings():  # a deprecated property (an HTTP client's) is read all the same
        warnings.simplefilter("ignore")
        return _walk(root, plan, OUTCOME_STRINGS | set(secrets), limit)


def _walk(root: object, plan: set[int], secret: set[str] | frozenset[str], limit: int) -> list[str]:
    found: list[str] = []
    seen: set[int] = set()
    stack = [(root, "arg")]
    while stack and len(seen) < limit:
        obj, path = stack.pop()
        if id(obj) in seen or obj is None or isinstance(obj, (bool, int, float, complex, bytes, range)):
            continue
        seen.add(id(obj))
        if isinstance(obj, str):
            if obj in secret:
                found.append(f"{path} = {obj!r}")
            continue
        if isinstance(obj, (types.ModuleType, type)):
            continue
        if isinstance(obj, FORBIDDEN_TYPES) or id(obj) in plan:
            found.append(f"{path}: {type(obj).__name__}")
            continue
        if isinstance(obj, np.ndarray):
            if obj.dtype == object:
                stack += [(x, f"{path}[]") for x in obj.ravel().tolist()]
            continue
        if isinstance(obj, types.MappingProxyType) or hasattr(obj, "items") and callable(obj.items):
            try:
                items = list(obj.items())
            except Exception:  # noqa: BLE001 - not a mapping after all
                items = []
            for k, v in items:
                stack += [(k, f"{path}.key"), (v, f"{path}[{k!r}]")]
        if isinstance(obj, (list, tuple, set, frozenset)):
            stack += [(x, f"{path}[{i}]") for i, x in enumerate(obj)]
        if isinstance(obj, types.MethodType):
            stack += [(obj.__self__, f"{path}.__self__"), (obj.__func__, f"{path}.__func__")]
            continue
        if isinstance(obj, (types.FunctionType, types.LambdaType)):
            for i, cell in enumerate(obj.__closure__ or ()):
                try:
                    stack.append((cell.cell_contents, f"{path}.__closure__[{i}]"))
                except ValueError:
                    pass
            stack += [(obj.__defaults__, f"{path}.__defaults__"), (obj.__kwdefaults__, f"{path}.__kwdefaults__")]
            continue
        if isinstance(obj, (types.BuiltinFunctionType, types.MethodWrapperType)):
            continue
        names = set(getattr(obj, "__dict__", {}) or {})
        for cls in type(obj).__mro__:
            slots = cls.__dict__.get("__slots__", ())
            names |= {slots} if isinstance(slots, str) else set(slots)
        names |= {n for n in dir(obj) if not n.startswith("__")}
        for n in names:
            try:
                v = getattr(obj, n)
            except Exception:  # noqa: BLE001 - a property that raises is not a door
                continue
            stack.append((v, f"{path}.{n}"))
    return found


__all__ = ["FORBIDDEN_TYPES", "OUTCOME_STRINGS", "plan_ids", "walk"]
