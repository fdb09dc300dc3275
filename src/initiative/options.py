"""Typed option dataclasses from ``--robot-opt`` / ``--user-opt`` dictionaries (values already read as YAML)."""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping, TypeVar

from .errors import UsageError

T = TypeVar("T")


def config_from_options(cls: type[T], options: Mapping[str, Any] | None, what: str) -> T:
    """Build ``cls`` (a dataclass with defaults) from ``options``; unknown keys and wrong types are UsageErrors.

    The expected type of a field is the type of its default: an int is accepted for a
    float, a list (or comma-separated text) for a tuple, and for a float a number written as
    text (YAML 1.1, which reads ``--robot-opt``, takes ``1e-3`` for a string); nothing else is
    converted.
    """
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    values: dict[str, Any] = {}
    for key, value in dict(options or {}).items():
        if key not in fields:
            raise UsageError(f"unknown {what} option {key!r} (known: {', '.join(sorted(fields))})")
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
