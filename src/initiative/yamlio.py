"""YAML as we read it everywhere: safe, and a mapping that gives a key twice is an error, not the last value.

PyYAML's ``safe_load`` keeps the last of two equal keys without a word, so a sweep file with two ``robots:``
lines ran only the second list. :func:`load` raises a :class:`DuplicateKeyError` (a ``yaml.YAMLError``, so
the callers' existing handlers name the file) with the key and both lines.

Caps before work: a text over :data:`MAX_BYTES`, a document nested deeper than :data:`MAX_DEPTH`, or one whose
aliases expand to more than :data:`MAX_NODES` values (a 1 KB "billion laughs" file once took 1.6 GB and 49 s
before the sweep's own error) is a :class:`TooLargeError`, also a ``yaml.YAMLError``, raised from the parsed
node graph before any Python object is built. The caps are far above any config this project ships (the
largest, configs/*.yaml, is a few hundred nodes).
"""

from __future__ import annotations

from typing import Any

import yaml

MAX_BYTES = 1 << 20  # 1 MiB of YAML text
MAX_DEPTH = 64  # nested sequences / mappings
MAX_NODES = 100_000  # values after alias expansion


class DuplicateKeyError(yaml.constructor.ConstructorError):
    pass


class TooLargeError(yaml.YAMLError):
    """A document over one of the caps (size, depth, values after alias expansion)."""


class UniqueKeyLoader(yaml.SafeLoader):
    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            self.flatten_mapping(node)  # merge keys (<<) may repeat on purpose; flattened before the check
            seen: dict[Any, Any] = {}
            for key_node, _value in node.value:
                key = self.construct_object(key_node, deep=True)
                try:
                    first = seen.get(key)
                except TypeError:  # an unhashable key: the base class reports it
                    break
                if first is not None:
                    raise DuplicateKeyError(
                        None, None,
                        f"duplicate key {key!r} (lines {first.line + 1} and {key_node.start_mark.line + 1})",
                        key_node.start_mark)
                seen[key] = key_node.start_mark
        return super().construct_mapping(node, deep=deep)


def _check_expansion(root: yaml.Node) -> None:
    """Count the values ``root`` expands to (each alias counted as often as it is used); raise over a cap.

    Sizes are memoised per node, so the count costs one visit per distinct node even when it is 10**30.
    """
    sizes: dict[int, int] = {}
    active: set[int] = set()

    def size(node: yaml.Node, depth: int) -> int:
        if depth > MAX_DEPTH:
            raise TooLargeError(f"nested more than {MAX_DEPTH} levels deep (line {node.start_mark.line + 1})")
        key = id(node)
        if key in sizes:
            return sizes[key]
        if key in active:
            raise TooLargeError(f"an alias refers to a value that contains it (line {node.start_mark.line + 1})")
        active.add(key)
        n = 1
        if isinstance(node, yaml.SequenceNode):
            for child in node.value:
                n += size(child, depth + 1)
                if n > MAX_NODES:
                    break
        elif isinstance(node, yaml.MappingNode):
            for k, v in node.value:
                n += size(k, depth + 1) + size(v, depth + 1)
                if n > MAX_NODES:
                    break
        active.discard(key)
        if n > MAX_NODES:
            raise TooLargeError(f"expands to more than {MAX_NODES} values (aliases included; line "
                                f"{node.start_mark.line + 1})")
        sizes[key] = n
        return n

    size(root, 0)


def load(text: str | bytes) -> Any:
    """``yaml.safe_load`` that refuses a repeated mapping key and a document over the caps."""
    if len(text) > MAX_BYTES:
        raise TooLargeError(f"{len(text)} bytes, more than the {MAX_BYTES} a config may have")
    loader = UniqueKeyLoader(text)  # noqa: S506 - a SafeLoader subclass
    try:
        try:
            node = loader.get_single_node()
        except RecursionError:
            raise TooLargeError(f"nested too deeply (more than {MAX_DEPTH} levels)") from None
        if node is None:
            return None
        _check_expansion(node)
        return loader.construct_document(node)
    finally:
        loader.dispose()


__all__ = ["DuplicateKeyError", "MAX_BYTES", "MAX_DEPTH", "MAX_NODES", "TooLargeError", "UniqueKeyLoader", "load"]
