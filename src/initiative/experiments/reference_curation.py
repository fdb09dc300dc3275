"""The reference's gpt-4o curation of its GAP cell, as stored in ``data/reference_curation.json``.

No run here can call gpt-4o, but the reference published what its curator kept (``results_final/hybrid_scripted/
memory_X/``): how many goals and segments, and for household A every curated day's segments. The file keeps the
counts and, for A, the minutes between a segment's consecutive moves, which is all its particle filter derives
its timescales from (``derive_priors``); ``filter_rules=reference`` derives ours the same way from our curation.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ..robots.gap.particle_filter import derived_timescales

FILE = Path(__file__).with_name("data") / "reference_curation.json"


def reference_curation() -> dict[str, Any]:
    return json.loads(FILE.read_text(encoding="utf-8"))


def reference_gaps(household: str = "A") -> list[float]:
    """Every within-segment gap (minutes) of the household's curated days, in day order."""
    days = reference_curation()["tagged_days"][household]
    return [float(g) for d in sorted(days) for g, n in days[d]["gaps"].items() for _ in range(n)]


def reference_timescales(household: str = "A") -> tuple[float, float]:
    """(stale minutes, idle tau) as the reference's filter derives them from its whole curation."""
    return derived_timescales(reference_gaps(household))


__all__ = ["reference_curation", "reference_gaps", "reference_timescales", "FILE"]
