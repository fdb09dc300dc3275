"""Per-household statistics of a day stream: the figures that say whether generated routines look like HOMER+.

Every figure is computed from the recorded moves alone (what a robot could see), so HOMER+ and generated
households are measured the same way.
"""

from __future__ import annotations

import statistics
from collections import defaultdict
from typing import Any

from .model import Household

RECURRING_SHARE = 0.5  # an (object, destination) pair "recurs" when it occurs on at least this share of days


def household_stats(h: Household) -> dict[str, Any]:
    """Nodes, objects, moves per day, first-move share and day-to-day regularity of one household."""
    per_day = [len(d.moves) for d in h.days]
    moved_per_day = []
    first_moves = 0
    total = 0
    pair_sets = []
    first_time: dict[tuple[int, int], list[int]] = defaultdict(list)
    moved_ever: set[int] = set()
    for d in h.days:
        seen: set[int] = set()
        pairs: set[tuple[int, int]] = set()
        for m in d.moves:
            total += 1
            if m.obj not in seen:
                first_moves += 1
                seen.add(m.obj)
            pair = (m.obj, m.dst)
            if pair not in pairs:
                pairs.add(pair)
                first_time[pair].append(m.t)
        moved_per_day.append(len(seen))
        moved_ever |= seen
        pair_sets.append(pairs)
    jaccard = [len(a & b) / len(a | b) for a, b in zip(pair_sets, pair_sets[1:]) if a or b]
    active_days = sum(1 for s in pair_sets if s)
    # median absolute deviation of a recurring move's first time of day: robust to the odd day on which
    # the move happens at another activity (an sd would be dominated by those)
    spreads = []
    for ts in first_time.values():
        if len(ts) >= max(2, RECURRING_SHARE * active_days):
            med = statistics.median(ts)
            spreads.append(statistics.median(abs(t - med) for t in ts))
    return {
        "household": h.key,
        "nodes": len(h.nodes),
        "movable": sum(n.movable for n in h.nodes.values()),
        "days": len(h.days),
        "moves_per_day_mean": statistics.fmean(per_day) if per_day else 0.0,
        "moves_per_day_sd": statistics.pstdev(per_day) if per_day else 0.0,
        "objects_moved": len(moved_ever),
        "objects_moved_per_day": statistics.fmean(moved_per_day) if moved_per_day else 0.0,
        "first_move_share": first_moves / total if total else 0.0,
        "jaccard_consecutive": statistics.fmean(jaccard) if jaccard else 0.0,
        "recurring_pairs": len(spreads),
        "start_time_spread_min": statistics.median(spreads) if spreads else 0.0,
    }


STATS_COLUMNS = (
    ("household", "household", "{}"),
    ("nodes", "nodes", "{}"),
    ("movable", "movable objects", "{}"),
    ("days", "days", "{}"),
    ("moves_per_day_mean", "moves/day mean", "{:.1f}"),
    ("moves_per_day_sd", "moves/day sd", "{:.1f}"),
    ("objects_moved", "objects moved (all days)", "{}"),
    ("objects_moved_per_day", "objects moved/day", "{:.1f}"),
    ("first_move_share", "first-move share %", "{:.1%}"),
    ("jaccard_consecutive", "Jaccard consecutive days", "{:.2f}"),
    ("start_time_spread_min", "start-time spread, MAD (min)", "{:.0f}"),
)


def format_cell(key: str, value: Any) -> str:
    for k, _title, fmt in STATS_COLUMNS:
        if k == key:
            if fmt == "{:.1%}":
                return f"{100 * value:.1f}"
            return fmt.format(value)
    if isinstance(value, float):
        return f"{value:.3f}"
    return str(value)
