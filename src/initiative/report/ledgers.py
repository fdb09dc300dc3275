"""Per-move day ledgers beside ``results.json``: now kept with the rest of the run folder in
:mod:`initiative.report.store` (format, writing as one unit with results.json, capped and hash-checked reading).
These names stay importable from here."""

from __future__ import annotations

from .store import (LEDGER_DIR, LEDGER_FORMAT, compact_day, encode, header, in_memory, ledger_path,  # noqa: F401
                    read_ledgers)
