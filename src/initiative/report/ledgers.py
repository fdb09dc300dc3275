"""Per-move day ledgers beside ``results.json``, so a finished run can be looked at move by move.

``results.json`` keeps per-day counts only. ``RUN_DIR/ledgers/KEY.jsonl.gz`` keeps, for each household,
what happened to every move: one gzip JSON line of header (format, household, the names of the nodes the
day moves touch, the clock), then one line per day (warm-up days too)::

    {"day": 5, "name": "train/005", "evaluated": true,
     "plan": [[t, obj, src, dst], ...],          # the person's planned moves (the baseline plan); under the
                                                 # paper protocol the day's script lines (src null: not recorded)
     "ledger": {...}}                            # DayLedger.to_dict(): outcomes, entries, robot moves, ...

About 2 KB a day once compressed. Runs written before this file existed have no ``ledgers/`` folder:
:func:`read_ledgers` then returns ``None`` and the view says so.
"""

from __future__ import annotations

import gzip
import io
import json
import os
from pathlib import Path
from typing import Any, Iterable, Mapping

from ..atomic import atomic_write
from ..data.errors import DataError
from ..sim.protocols import protocol_of

LEDGER_DIR = "ledgers"
LEDGER_FORMAT = 1


def ledger_path(run_dir: str | os.PathLike, key: str) -> Path:
    return Path(run_dir) / LEDGER_DIR / f"{key}.jsonl.gz"


def header(household: Any, lines: Mapping[str, Any] | None = None) -> dict:
    """What a reader needs to draw a day without the data: node names (with the script lines' objects that
    are not nodes, towel and the like) and the clock."""
    nodes = {str(i): [n.cls, n.kind] for i, n in household.nodes.items()}
    for day_lines in (lines or {}).values():
        for ln in day_lines:
            nodes.setdefault(str(ln.obj), [ln.obj_class, "object"])
    return {"format": LEDGER_FORMAT, "household": household.key, "name": household.name,
            "data_version": household.data_version, "dt": household.dt, "day_start": household.day_start,
            "day_end": household.day_end, "nodes": nodes}


def compact_day(led: Any, household: Any, lines: Mapping[str, Any] | None = None) -> dict:
    """One day's line: the plan the ledger's outcomes index into (the net moves, or under the paper protocol
    the day's script lines) and the ledger itself."""
    day = next(d for d in household.days if d.index == led.day)
    if protocol_of(led).needs_plan_file:
        if lines is None:
            raise ValueError("a paper-protocol ledger needs the household's script lines")
        plan = [[ln.t, ln.obj, None, ln.dst] for ln in lines[day.name]]
    else:
        plan = [[m.t, m.obj, m.src, m.dst] for m in day.moves]
    return {"day": led.day, "name": led.day_name, "evaluated": led.evaluated, "plan": plan, "ledger": led.to_dict()}


def _script_lines(household: Any, ledgers: list) -> Mapping[str, Any] | None:
    """The household's script lines when a ledger is the paper protocol's (its outcomes index into them)."""
    if not any(protocol_of(led).needs_plan_file for led in ledgers):
        return None
    from ..data.script_lines import load_script_lines

    return load_script_lines(household)


def encode(household: Any, ledgers: Iterable[Any]) -> bytes:
    ledgers = list(ledgers)
    lines = _script_lines(household, ledgers)
    buf = io.BytesIO()
    # mtime=0: the same run gives the same bytes
    with gzip.GzipFile(fileobj=buf, mode="wb", mtime=0, compresslevel=6) as gz:
        gz.write((json.dumps(header(household, lines), separators=(",", ":")) + "\n").encode())
        for led in ledgers:
            gz.write((json.dumps(compact_day(led, household, lines), separators=(",", ":")) + "\n").encode())
    return buf.getvalue()


def write_ledgers(out_dir: str | os.PathLike, results: Mapping) -> list[Path]:
    """Write one ledger file per household of an in-memory run (those with ``_ledgers`` and ``_household``).

    Files of households that are not in this run are removed, so a folder never mixes two runs.
    """
    d = Path(out_dir) / LEDGER_DIR
    written = []
    keys = set()
    for key, h in results.get("households", {}).items():
        leds, hh = h.get("_ledgers"), h.get("_household")
        if not leds or hh is None:
            continue
        d.mkdir(parents=True, exist_ok=True)
        written.append(atomic_write(ledger_path(out_dir, key), encode(hh, leds)))
        keys.add(key)
    if d.is_dir():
        for p in d.glob("*.jsonl.gz"):
            if p.name[: -len(".jsonl.gz")] not in keys:
                p.unlink(missing_ok=True)
    return written


def read_ledgers(run_dir: str | os.PathLike, key: str) -> tuple[dict, dict[int, dict]] | None:
    """``(header, {day index: day line})`` of one household, or None when the run has no ledger file."""
    p = ledger_path(run_dir, key)
    if not p.is_file():
        return None
    days: dict[int, dict] = {}
    try:
        with gzip.open(p, "rt", encoding="utf-8") as f:
            lines = [ln for ln in f if ln.strip()]
    except (OSError, EOFError, UnicodeDecodeError) as exc:
        raise DataError(p, None, f"not a readable gzip JSON-lines ledger ({exc})") from None
    if not lines:
        raise DataError(p, None, "empty ledger file")
    try:
        head = json.loads(lines[0])
        for n, ln in enumerate(lines[1:], start=2):
            rec = json.loads(ln)
            if not isinstance(rec, dict) or not isinstance(rec.get("day"), int) or not isinstance(rec.get("ledger"), dict):
                raise DataError(p, f"line {n}", "must be an object with an integer 'day' and a 'ledger' object")
            days[rec["day"]] = rec
    except ValueError as exc:
        if isinstance(exc, DataError):
            raise
        raise DataError(p, None, f"not JSON lines ({exc})") from None
    if not isinstance(head, dict) or head.get("format") != LEDGER_FORMAT or not isinstance(head.get("nodes"), dict):
        raise DataError(p, "line 1", f"not a ledger header of format {LEDGER_FORMAT}")
    return head, days


def in_memory(h: Mapping) -> tuple[dict, dict[int, dict]] | None:
    """The same as :func:`read_ledgers` from a household section still holding its ledgers (``initiative.run``)."""
    leds, hh = h.get("_ledgers"), h.get("_household")
    if not leds or hh is None:
        return None
    lines = _script_lines(hh, list(leds))
    return header(hh, lines), {led.day: compact_day(led, hh, lines) for led in leds}
