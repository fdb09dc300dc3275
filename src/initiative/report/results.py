"""The results of a closed-loop run as one object: what ``initiative.run`` returns and ``load_results`` reads.

Light on purpose (json and pathlib only): the Python API imports it from ``import initiative`` time. Writing,
reading and checking the run folder is :mod:`initiative.report.store`'s; this is the object over it.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Mapping

from ..errors import InitiativeError
from . import store
from .store import resolve_day  # noqa: F401 - its old home


def __getattr__(name: str) -> Any:
    if name == "HEADLINE":  # defined once, in metrics (loaded only when asked: it imports numpy)
        return store.HEADLINE
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class Results(dict):
    """A run's ``results.json`` as a dict (same keys, see docs/tutorial.md), with a few helpers.

    It *is* the dict that ``results.json`` holds, so ``res["summary"]["f1"]["mean"]`` works as in the file.
    A fresh result of :func:`initiative.run` also holds the per-move ledgers in memory (keys starting with
    ``_``, never written to results.json), so :meth:`view` works before anything is saved.
    """

    path: Path | None  # the run directory it was read from or saved to, if any

    def __init__(self, data: Mapping, path: str | os.PathLike | None = None):
        super().__init__(data)
        self.path = Path(path) if path is not None else None

    # -- reading -------------------------------------------------------------------------
    @property
    def config(self) -> dict:
        return self.get("config", {})

    @property
    def summary(self) -> dict:
        """Mean and standard deviation across households of each headline figure."""
        return self.get("summary", {})

    @property
    def household_keys(self) -> list[str]:
        return list(self.get("households", {}))

    def metric(self, name: str, household: str | None = None) -> float:
        """One headline figure: a household's (pooled over its evaluated days) or the mean across households."""
        headline = store.HEADLINE
        if name not in headline:
            raise InitiativeError(f"unknown metric {name!r}; one of {', '.join(headline)}")
        if household is None:
            return float(self.summary[name]["mean"])
        return float(self._household(household)[name])

    def days(self, household: str) -> list[dict]:
        """Per-day records of one household (``day``, ``name``, ``evaluated``, the figures and ``counts``)."""
        return list(self._household(household).get("days", []))

    def table(self) -> str:
        """The run's table as ``initiative run`` prints it: one row per household, then mean ± std."""
        from ..experiments.tables import run_table

        return run_table(self)

    def to_dict(self) -> dict:
        """A JSON-ready copy: exactly what ``results.json`` holds (no in-memory ledgers)."""
        return json.loads(json.dumps(store.strip_private(self)))

    def ledger(self, household: str, day: int | str):
        """The :class:`~initiative.sim.ledger.DayLedger` of one day (every move and its outcome), or None
        when the run kept none (results.json written before ``ledgers/`` existed)."""
        from ..sim.ledger import DayLedger

        found = self.ledger_records(household)
        if found is None:
            return None
        _head, days = found
        rec = days.get(resolve_day(self, household, day))
        return DayLedger.from_dict(rec["ledger"]) if rec else None

    # -- writing -------------------------------------------------------------------------
    def save(self, out_dir: str | os.PathLike) -> Path:
        """Write ``results.json`` (and ``ledgers/`` when held in memory) to ``out_dir``; return results.json."""
        path = store.write_results(self, out_dir)
        owned = json.loads(path.read_text(encoding="utf-8")).get(store.LEDGERS_KEY)
        if owned is not None:
            self[store.LEDGERS_KEY] = owned  # the set this folder's results.json owns
        self.path = path.parent
        return path

    def view(self, out: str | os.PathLike | None = None, household: str | None = None,
             day: int | str | None = None) -> Path:
        """Write the HTML page of ``initiative view`` for one day; return its path."""
        from .view import default_out, write_view

        if out is None:
            if self.path is None:
                raise InitiativeError("view: give out=FILE.html (this result was never saved, so it has no folder)")
            out = default_out(self, household, day)
        return write_view(self, out, household=household, day=day)

    # -- helpers -------------------------------------------------------------------------
    def _household(self, key: str) -> dict:
        hh = self.get("households", {})
        if key not in hh:
            raise InitiativeError(f"unknown household {key!r}; this run has {', '.join(hh) or 'none'}")
        return hh[key]

    def ledger_records(self, key: str) -> tuple[dict, dict[int, dict]] | None:
        """``(header, {day index: day line})`` of report/ledgers.py, from memory or RUN_DIR/ledgers/; None if
        the run kept none."""
        self._household(key)
        return store.ledger_records(self, self.path, key)

    def __repr__(self) -> str:
        cfg = self.config
        s = self.summary
        figs = ", ".join(f"{k} {s[k]['mean']:.3g}" for k in ("net_saved_pct", "perturbed_pct", "f1") if k in s)
        where = f", path={str(self.path)!r}" if self.path else ""
        return (f"Results(robot={cfg.get('robot')!r}, user={cfg.get('user')!r}, households={self.household_keys}"
                f", {figs}{where})")


def read_results(path: str | os.PathLike) -> Results:
    """Read a run's results.json (the file, or the run directory holding it), checked as untrusted input.

    A missing file or a malformed field is an error naming the file and the field (store.validate).
    """
    res, folder = store.load(path)
    return Results(res, path=folder)


def as_results(obj: Any) -> Results:
    """A Results from a Results, a plain results dict (as ``experiments.runner.run`` returns) or a path."""
    if isinstance(obj, Results):
        return obj
    if isinstance(obj, Mapping):
        return Results(obj)
    return read_results(obj)
