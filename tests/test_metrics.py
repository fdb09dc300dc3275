"""Metric definitions on raw counts where the answer is known."""

from __future__ import annotations

import pytest

from initiative.metrics import aggregate, figures


def test_figures_from_counts():
    c = {"baseline": 100, "skipped": 40, "as_is": 50, "corrected": 10, "undo": 5}
    f = figures(c)
    assert f["net_saved_pct"] == pytest.approx(35.0)
    assert f["perturbed_pct"] == pytest.approx(10.0)
    p, r = 40 / 55, 40 / 90
    assert f["precision"] == pytest.approx(p) and f["recall"] == pytest.approx(r)
    assert f["f1"] == pytest.approx(2 * p * r / (p + r))


def test_undefined_ratios_are_zero():
    f = figures({"baseline": 0, "skipped": 0, "as_is": 0, "corrected": 0, "undo": 0})
    assert f == {"net_saved_pct": 0.0, "perturbed_pct": 0.0, "precision": 0.0, "recall": 0.0, "f1": 0.0}


def test_net_saved_can_be_negative():
    assert figures({"baseline": 10, "skipped": 1, "as_is": 9, "corrected": 0, "undo": 6})["net_saved_pct"] == -50.0


def test_aggregate_mean_and_population_std():
    s = aggregate({"A": {"f1": 0.2}, "B": {"f1": 0.4}}, keys=("f1",))
    assert s["f1"]["mean"] == pytest.approx(0.3) and s["f1"]["std"] == pytest.approx(0.1)
