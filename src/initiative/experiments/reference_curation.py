"""The reference's gpt-4o curation of its GAP cell, as stored in ``data/reference_curation.json``.

No run here can call gpt-4o, but the reference published what its curator kept (``results_final/hybrid_scripted/
memory_X/``): how many goals and segments, and for household A every curated day's segments. The file keeps the
counts and, for A, the minutes between a segment's consecutive moves, which is all its particle filter derives
its timescales from (``derive_priors``); ``filter_rules=reference`` derives ours the same way from our curation.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Mapping, Sequence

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


def offline_curation_counts(days: Mapping[str, tuple[Any, Sequence[Any]]],
                            settings: Mapping[str, Any]) -> dict[str, tuple[int, int, float]]:
    """household -> (goals, segments, stale minutes) of the offline curator with the GAP options ``settings``, run
    on ``days`` (household -> (its info, its ObservedDays)) in batches of 5 days, growing, as GAP curates."""
    from ..robots.gap.config import GapConfig
    from ..robots.gap.curators import OfflineCurator
    from ..robots.gap.robot import segment_gaps

    out = {}
    for key, (info, ods) in days.items():
        cur = OfflineCurator.from_config(info, GapConfig(**settings))
        for end in range(5, len(ods) + 5, 5):
            cur.update(ods[:end])
        c = cur.curation
        segments = sum(len(c.segments(od.index)) for od in ods)
        stale, _tau = derived_timescales(segment_gaps(c, {od.index: od for od in ods}))
        out[key] = (len(c.goals), segments, stale)
    return out


def fit_objective(counts: Mapping[str, tuple[int, int, float]]) -> float:
    """How far a curation's counts are from the reference's: the relative errors of goals and segments summed over
    the households, plus that of household A's stale gap (the one the file holds the gaps of)."""
    ref = reference_curation()["activities"]
    j = sum(abs(counts[k][0] - r["goals"]) / r["goals"] + abs(counts[k][1] - r["segments"]) / r["segments"]
            for k, r in ref.items() if k in counts)
    if "A" in counts:
        stale = reference_timescales("A")[0]
        j += abs(counts["A"][2] - stale) / stale
    return j


__all__ = ["reference_curation", "reference_gaps", "reference_timescales", "offline_curation_counts", "fit_objective",
           "FILE"]
