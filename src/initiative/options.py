"""Typed option dataclasses from ``--robot-opt`` / ``--user-opt`` dictionaries (values already read as YAML)."""

from __future__ import annotations

import dataclasses
import difflib
import math
import sys
from typing import Any, Iterable, Mapping, TypeVar

from .errors import UsageError

T = TypeVar("T")

# Old option spellings -> the one name now used, accepted for one release with a deprecation line.
# The move cap: --max-moves on the command line, robot option max_moves, LoopConfig.max_moves_per_tick
# (and a sweep file's loop.max_moves_per_tick) for the loop's own cap.
RENAMED_OPTIONS = {"max_moves_per_tick": "max_moves"}


def suggest(name: str, known: Iterable[str], n: int = 3) -> str:
    """``" (did you mean: a, b?)"`` for the nearest known names, or ``""`` when none is close."""
    near = difflib.get_close_matches(name, list(known), n=n, cutoff=0.6)
    return f" (did you mean: {', '.join(near)}?)" if near else ""


def unknown_option(key: str, known: Iterable[str], what: str, listing: str = "`initiative robots NAME`") -> UsageError:
    """The error for an unknown option key: the nearest known keys, not the whole list (GAP has 80)."""
    return UsageError(f"unknown {what} option {key!r}{suggest(key, known)}; {listing} lists every option")


def renamed(options: Mapping[str, Any] | None, known: Iterable[str], what: str) -> dict[str, Any]:
    """``options`` with an old spelling (RENAMED_OPTIONS) moved to its new key, with a deprecation line on
    stderr; both spellings at once is a UsageError."""
    out = dict(options or {})
    known = set(known)
    for old, new in RENAMED_OPTIONS.items():
        if old in out and old not in known and new in known:
            if new in out:
                raise UsageError(f"{what} options {old} and {new}: give only {new} ({old} is its old name)")
            print(f"deprecated: {what} option {old}: use {new}={out[old]}", file=sys.stderr)
            out[new] = out.pop(old)
    return out


def config_from_options(cls: type[T], options: Mapping[str, Any] | None, what: str) -> T:
    """Build ``cls`` (a dataclass with defaults) from ``options``; unknown keys and wrong types are UsageErrors.

    The expected type of a field is the type of its default: an int is accepted for a
    float, a list (or comma-separated text) for a tuple, and for a float a number written as
    text (YAML 1.1, which reads ``--robot-opt``, takes ``1e-3`` for a string); nothing else is
    converted.
    """
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    values: dict[str, Any] = {}
    for key, value in renamed(options, fields, what).items():
        if key not in fields:
            raise unknown_option(key, fields, what)
        f = fields[key]
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[misc]
        if isinstance(default, bool):
            ok = isinstance(value, bool)
        elif isinstance(default, float):
            if isinstance(value, str):  # YAML 1.1 reads 1e-3 (no dot) as text: take it as the number it spells
                value = _number_or_text(value)
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
            value = float(value) if ok else value
            if ok and not math.isfinite(value):
                raise UsageError(f"{what} option {key}={value!r}: expected a finite number")
        elif isinstance(default, int):
            ok = isinstance(value, int) and not isinstance(value, bool)
        elif isinstance(default, tuple):
            if isinstance(value, str):
                value = tuple(v.strip() for v in value.split(",") if v.strip())
            ok = isinstance(value, (list, tuple))
            value = tuple(value) if ok else value
        elif isinstance(default, str):
            ok = isinstance(value, str)
        else:
            ok = True
        if not ok:
            raise UsageError(f"{what} option {key}={value!r}: expected {type(default).__name__}")
        values[key] = value
    return cls(**values)


def _number_or_text(text: str) -> Any:
    try:
        return float(text.strip())
    except ValueError:
        return text


@dataclasses.dataclass(frozen=True)
class Spec:
    """What a robot or a simulated user is, in one place (``robots.spec.RobotSpec``, ``sim.users.spec.UserSpec``).

    Factory and config class are ``module:attr`` strings, loaded on demand, so that listing the robots never
    imports torch. Presets are read from a ``PRESETS`` mapping on the config class or beside it in its module
    (GAP's ``robots/gap/config.py``), so a preset added there shows up with no edit here.
    """

    name: str
    factory: str  # "module:callable"
    title: str  # how tables and reports name it, e.g. "SLaTe-PRO"
    description: str  # one line, for `initiative robots`
    config: str | None = None  # "module:ConfigClass" of its options (--robot-opt / --user-opt); None: no options
    needs_llm: bool = False  # cannot run without an LLM endpoint or a filled cache
    doc: str = "baselines.md"  # the docs page with its background (the options reference links it)

    def load(self) -> Any:
        """The factory itself (imports its module)."""
        return load_attr(self.factory)

    def config_class(self) -> type | None:
        return load_attr(self.config) if self.config else None

    def presets(self) -> dict[str, dict[str, Any]]:
        """``preset`` name -> the values it sets, from the config class (or its module); {} when it has none."""
        cls = self.config_class()
        if cls is None:
            return {}
        presets = getattr(cls, "PRESETS", None)
        if presets is None:
            presets = getattr(sys.modules[cls.__module__], "PRESETS", None)
        return dict(presets) if isinstance(presets, Mapping) else {}


def load_attr(path: str) -> Any:
    """``"package.module:attr"`` -> the attribute (ImportError / AttributeError as Python raises them)."""
    import importlib

    mod, _, attr = path.partition(":")
    return getattr(importlib.import_module(mod), attr)
