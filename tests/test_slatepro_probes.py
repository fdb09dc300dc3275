"""The SLaTe-PRO probe that trains ``preset=harness`` on the reference harness's Lightning schedule
(robots/slatepro_probes.py): validate every 5th epoch, stop after ``patience`` validations without a strictly
larger score, keep the last weights."""

from __future__ import annotations

import pytest

from initiative.data.toy import periodic_household
from initiative.errors import UsageError
from initiative.experiments.offline import feed_training_days
from initiative.robots import make_robot, privileged_days
from initiative.robots import slatepro as sp
from initiative.robots.base import RobotContext
from initiative.robots.slatepro_probes import lightning_schedule_fit, reference_schedule


def _loop(scores, max_epochs=100, patience=3, every=5):
    """Run the schedule on a scripted validation curve; returns (log, epochs trained, epochs validated)."""
    trained, validated, loaded = [], [], []

    def step():
        trained.append(len(trained) + 1)
        return 1.0 / len(trained)

    def evaluate():
        validated.append(trained[-1])
        return (scores[len(validated) - 1], -1.0)  # the tie-breaker is not Lightning's: ignored

    log = lightning_schedule_fit(step, evaluate, lambda: {}, loaded.append, max_epochs, patience, every=every)
    assert loaded == []  # the last weights are kept: nothing is restored
    return log, trained, validated


def test_validates_every_fifth_epoch_and_stops_after_patience_validations_without_a_strict_gain():
    log, trained, validated = _loop([0.1, 0.3, 0.3, 0.2, 0.3, 0.9], patience=3)
    assert validated == [5, 10, 15, 20, 25]  # best at 10; 15 (a tie), 20 and 25 bring no strictly larger score
    assert trained[-1] == 25 and log["epochs"] == 25
    assert log["best_epoch"] == 10 and log["best_val"] == 0.3 and log["kept"] == "last"
    log, trained, _ = _loop([0.1, 0.2, 0.3, 0.4], max_epochs=17, patience=3)
    assert trained[-1] == 17 and log["best_epoch"] == 15  # the epoch cap ends it between validations
    # the reference's numbers: best at the first validation, 40 more, so 205 epochs
    log, trained, _ = _loop([0.5] + [0.4] * 60, max_epochs=450, patience=40)
    assert trained[-1] == 205 and log["best_epoch"] == 5


def test_the_reference_loop_has_no_plateau_and_no_monitor():
    for kw in ({"lr_patience": 8}, {"monitor": lambda: 0.0}):
        with pytest.raises(UsageError, match="lr_patience=0"):
            lightning_schedule_fit(lambda: 0.0, lambda: 0.0, dict, print, 10, 2, **kw)


def _ctx(h, **options):
    opts = {"preset": "harness", "lr": 0.001, "es_metric": "moved_accuracy", "lr_patience": 0, **options}
    return RobotContext(h.info, options=opts, seed=0,
                        privileged_days=privileged_days("slatepro", {"activity_input": True}, h.days))


def test_the_probe_trains_every_round_on_the_reference_schedule_and_leaves_slatepro_as_it_was():
    h = periodic_household(7)
    robot = reference_schedule(_ctx(h, max_epochs=12, patience=1))
    feed_training_days(robot, h, h.days[:6])
    assert robot.train_pending()
    fit = robot.train_log[-1]
    assert fit["kept"] == "last" and fit["validate_every"] == 5 and fit["epochs"] in (10, 12)
    assert sp.early_stopping_fit is not lightning_schedule_fit  # swapped back after the fit
    plain = make_robot("slatepro", _ctx(h, max_epochs=12, patience=1))
    feed_training_days(plain, h, h.days[:6])
    assert plain.train_pending() and "kept" not in plain.train_log[-1]  # the shipped robot: our early stopping


def test_the_probe_swaps_the_loop_back_when_a_fit_fails_and_needs_the_harness_preset():
    h = periodic_household(7)
    robot = reference_schedule(_ctx(h, lr_patience=8))  # the plateau schedule the reference's loop does not have
    feed_training_days(robot, h, h.days[:6])
    with pytest.raises(UsageError, match="lr_patience=0"):
        robot.train_pending()
    assert sp.early_stopping_fit is not lightning_schedule_fit
    with pytest.raises(UsageError, match="preset=harness"):
        reference_schedule(RobotContext(h.info, options={}, seed=0))
