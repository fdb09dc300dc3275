"""Table I's drop and its bootstrap interval, and the one-sentence verdict, on hand-made counts."""

from __future__ import annotations

import pytest

from initiative.experiments.table1 import method_table1


def offline(days):
    """days: list of (tp, fp, fn) of the 30-minute window; event counts = window counts here."""
    recs = [{"window_counts": {"tp": [0, 0, tp, 0, 0, 0], "fp": [0, 0, fp, 0, 0, 0], "fn": [0, 0, fn, 0, 0, 0]},
             "event_counts": {"tp": tp, "fp": fp, "fn": fn}} for tp, fp, fn in days]
    return {"households": {"A": {"offline": {"days": recs}}, "B": {"offline": {"days": recs}}}}


def closed(days):
    recs = [{"evaluated": True, "counts": {"skipped": tp, "undo": 0, "corrected": fp, "as_is": fn}}
            for tp, fp, fn in days]
    recs.append({"evaluated": False, "counts": {"skipped": 0, "undo": 0, "corrected": 1000, "as_is": 0}})
    return {"households": {"A": {"days": recs}, "B": {"days": recs}}}


def test_collapse_is_found_under_the_user_where_it_happens():
    off = offline([(60, 20, 20), (55, 25, 20), (65, 15, 20)] * 4)  # F1 about 0.75
    t = method_table1(off, {"scripted": closed([(50, 30, 30), (45, 35, 30)] * 10),  # about 0.6: a drop
                            "adaptive": closed([(10, 60, 60), (12, 58, 60)] * 10)})  # about 0.15: a collapse
    assert t["offline"]["window"] == pytest.approx(0.75)
    d = t["drop"]["window"]
    assert d["scripted"]["ci"][0] > 0 and d["adaptive"]["drop"] > 0.5
    lo, hi = d["scripted"]["ci"]
    assert lo < d["scripted"]["drop"] < hi
    assert "reproduced under the adaptive" in t["verdict"] and "scripted (" not in t["verdict"]


def test_no_collapse_when_the_closed_loop_is_as_good():
    off = offline([(60, 20, 20), (40, 30, 30), (65, 15, 20)] * 3)
    t = method_table1(off, {"scripted": closed([(60, 20, 20), (62, 18, 20)] * 10)})
    assert "not reproduced" in t["verdict"]
    lo, hi = t["drop"]["event"]["scripted"]["ci"]
    assert lo < 0.05 and hi > -0.2


def test_old_results_without_per_day_window_counts():
    off = offline([(60, 20, 20)] * 5)
    for h in off["households"].values():
        for d in h["offline"]["days"]:
            d.pop("window_counts", None)  # the two households share the day records
    t = method_table1(off, {"scripted": closed([(30, 20, 20)] * 5)})
    assert "window" not in t["drop"] and "event" in t["drop"] and "not assessed" in t["verdict"]
