"""A small JSON-schema checker for the subset that structured outputs use.

The paper's response formats (and OpenAI's ``strict`` mode) only use ``type`` (object,
array, string, integer, number, boolean, null), ``enum``, ``properties``, ``required``,
``additionalProperties`` and ``items``; this checks exactly those (plus ``minItems``/
``maxItems``, ``minimum``/``maximum`` and ``anyOf``). A schema that uses any other
validation keyword is refused with :class:`SchemaError` instead of being half-checked,
so nobody believes an answer was checked when it was not. Written here rather than
depending on ``jsonschema`` because the subset is this small and the messages name the
failing path the way the retry log wants them.
"""

from __future__ import annotations

from typing import Any, Mapping

_TYPES = {"object", "array", "string", "integer", "number", "boolean", "null"}
_ANNOTATIONS = {"title", "description", "$schema", "$comment", "default", "examples"}
_SUPPORTED = {"type", "enum", "properties", "required", "additionalProperties", "items", "minItems", "maxItems",
              "minimum", "maximum", "anyOf"} | _ANNOTATIONS


class SchemaError(ValueError):
    """The schema itself uses something this checker does not implement (a programming error)."""


class SchemaViolation(ValueError):
    """The instance does not satisfy the schema; ``path`` points at the offending value."""

    def __init__(self, path: str, message: str):
        super().__init__(f"{path}: {message}")
        self.path = path


def _is_type(value: Any, name: str) -> bool:
    if name == "object":
        return isinstance(value, dict)
    if name == "array":
        return isinstance(value, list)
    if name == "string":
        return isinstance(value, str)
    if name == "boolean":
        return isinstance(value, bool)
    if name == "null":
        return value is None
    if name == "integer":  # JSON has no int/float split: 3.0 is an integer, True is not
        return (isinstance(value, int) and not isinstance(value, bool)) or (isinstance(value, float) and value.is_integer())
    if name == "number":
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    raise SchemaError(f"unknown type {name!r}")


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def validate(instance: Any, schema: Mapping[str, Any], path: str = "$") -> None:
    """Raise :class:`SchemaViolation` when ``instance`` does not satisfy ``schema``."""
    unknown = set(schema) - _SUPPORTED
    if unknown:
        raise SchemaError(f"schema at {path} uses unsupported keyword(s) {sorted(unknown)}")
    if "anyOf" in schema:
        _check_any_of(instance, schema["anyOf"], path)
    if "type" in schema:
        _check_type(instance, schema["type"], path)
    if "enum" in schema and instance not in schema["enum"]:
        raise SchemaViolation(path, f"{_short(instance)} is not one of the {len(schema['enum'])} allowed values")
    if isinstance(instance, bool):
        return
    if isinstance(instance, (int, float)):
        _check_range(instance, schema, path)
    if isinstance(instance, dict):
        _check_object(instance, schema, path)
    if isinstance(instance, list):
        _check_array(instance, schema, path)


def _check_any_of(instance: Any, options: Any, path: str) -> None:
    problems = []
    for sub in options:
        try:
            validate(instance, sub, path)
            return
        except SchemaViolation as exc:
            problems.append(str(exc))
    raise SchemaViolation(path, "matches none of anyOf: " + "; ".join(problems))


def _check_type(instance: Any, declared: Any, path: str) -> None:
    types = declared if isinstance(declared, list) else [declared]
    for t in types:
        if t not in _TYPES:
            raise SchemaError(f"schema at {path} has unknown type {t!r}")
    if not any(_is_type(instance, t) for t in types):
        raise SchemaViolation(path, f"expected {'/'.join(types)}, got {type(instance).__name__} {_short(instance)}")


def _check_range(instance: int | float, schema: Mapping[str, Any], path: str) -> None:
    if "minimum" in schema and instance < schema["minimum"]:
        raise SchemaViolation(path, f"{instance} < minimum {schema['minimum']}")
    if "maximum" in schema and instance > schema["maximum"]:
        raise SchemaViolation(path, f"{instance} > maximum {schema['maximum']}")


def _check_object(instance: dict, schema: Mapping[str, Any], path: str) -> None:
    props = schema.get("properties", {})
    for key in schema.get("required", ()):
        if key not in instance:
            raise SchemaViolation(path, f"missing required property {key!r}")
    extra = schema.get("additionalProperties", True)
    for key, value in instance.items():
        sub = f"{path}.{key}"
        if key in props:
            validate(value, props[key], sub)
        elif extra is False:
            raise SchemaViolation(path, f"unexpected property {key!r}")
        elif isinstance(extra, Mapping):
            validate(value, extra, sub)


def _check_array(instance: list, schema: Mapping[str, Any], path: str) -> None:
    if "minItems" in schema and len(instance) < schema["minItems"]:
        raise SchemaViolation(path, f"{len(instance)} items < minItems {schema['minItems']}")
    if "maxItems" in schema and len(instance) > schema["maxItems"]:
        raise SchemaViolation(path, f"{len(instance)} items > maxItems {schema['maxItems']}")
    if "items" in schema:
        for i, value in enumerate(instance):
            validate(value, schema["items"], f"{path}[{i}]")
