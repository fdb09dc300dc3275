"""The protocols: the benchmark's main axis, one object each (docs/protocols.md).

``PROTOCOLS`` maps a name to its :class:`Protocol`; everything outside this package asks the object
(``get_protocol(name).count_keys``, ``.ddof``, ``.unit_name``, ``.has_shapes``, ...) instead of testing a
name. A new protocol is one module defining a :class:`Protocol` subclass and one line in ``PROTOCOLS``
(tests may :func:`register` one of their own).
"""

from __future__ import annotations

from typing import Any, Mapping

from ...errors import UsageError
from .. import ledger as L
from .base import DEFAULT_MAX_MOVES, LINES, TICKS, Host, Person, Prepared, Protocol
from .net import NET, NetPerson
from .paper import ACCEPT, CORRECT, PAPER, SKIP, LineDecision, PaperPerson, line_tick

PROTOCOLS: dict[str, Protocol] = {NET.name: NET, PAPER.name: PAPER}
L.COUNT_RULES.update({name: p.counts for name, p in PROTOCOLS.items()})
DEFAULT_PROTOCOL = PAPER.name  # what the paper describes and the authors' harness ran (docs/protocols.md)


def get_protocol(name: str) -> Protocol:
    """The protocol of that name; a usage error naming the known ones otherwise."""
    try:
        return PROTOCOLS[name]
    except (KeyError, TypeError):
        raise UsageError(f"protocol {name!r}: must be one of {', '.join(PROTOCOLS)}") from None


def register(protocol: Protocol) -> Protocol:
    """Add a protocol to the registry (a plug-in's or a test's); its name must be new."""
    if not protocol.name or protocol.name in PROTOCOLS:
        raise UsageError(f"protocol {protocol.name!r}: a protocol needs a new name")
    PROTOCOLS[protocol.name] = protocol
    L.COUNT_RULES[protocol.name] = protocol.counts
    return protocol


def unregister(name: str) -> None:
    if name in (NET.name, PAPER.name):
        raise UsageError(f"protocol {name!r}: a built-in protocol stays registered")
    PROTOCOLS.pop(name, None)
    L.COUNT_RULES.pop(name, None)


# Records written before protocols were named (ledgers and results.json of 0.1) are the net protocol's.
LEGACY_PROTOCOL = NET.name


def _recorded_name(record: Any) -> str | None:
    if isinstance(record, Mapping):
        if record.get("protocol") in PROTOCOLS:
            return record["protocol"]
        for key in ("loop", "config"):
            inner = record.get(key)
            if isinstance(inner, Mapping):
                name = _recorded_name(inner)
                if name is not None:
                    return name
        return None
    name = getattr(record, "protocol", None)
    return name if isinstance(name, str) else None


def protocol_of(record: Any) -> Protocol:
    """The protocol a DayLedger, a LoopConfig, a results.json dict (or its ``config``), or a sweep cell was run
    under: the one place that reads it back. Records from before protocols were named are the net one's; an
    offline result's ``config.protocol`` ("offline") names no closed-loop protocol and is passed over."""
    name = _recorded_name(record)
    return get_protocol(name if name is not None else LEGACY_PROTOCOL)


def tick_cap(loop: Any, requested: int | None = None, *, own: bool = False) -> int | None:
    """The one cap rule: the most moves a robot makes in one tick (None: no cap).

    ``loop`` is the run's LoopConfig (None: a robot made outside a run, under the nominal cap of
    ``DEFAULT_MAX_MOVES``); ``requested`` is the robot's own ``max_moves`` option (None: "the loop's cap",
    the one sentinel); ``own``: the robot keeps ``loop.max_moves_per_tick`` as its own cap where the
    protocol's loop cuts nothing (GAP under the paper protocol, as the reference's GAP keeps 8). A
    requested cap can only lower the loop's.
    """
    if loop is None:
        limit: int | None = DEFAULT_MAX_MOVES
    else:
        limit = get_protocol(loop.protocol).harness_cap(loop)
        if limit is None and own:
            limit = loop.max_moves_per_tick
    if requested is None:
        return limit
    return requested if limit is None else min(requested, limit)


__all__ = ["ACCEPT", "CORRECT", "DEFAULT_MAX_MOVES", "DEFAULT_PROTOCOL", "LINES", "PROTOCOLS", "SKIP", "TICKS", "Host",
           "LineDecision", "NetPerson", "PaperPerson", "Person", "Prepared", "Protocol", "get_protocol", "line_tick",
           "protocol_of", "register", "tick_cap", "unregister"]
