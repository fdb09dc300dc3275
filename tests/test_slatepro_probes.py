"""The SLaTe-PRO probe that trains ``preset=harness`` on the reference harness's Lightning schedule
(robots/slatepro_probes.py): validate every 5th epoch, stop after ``patience`` validations without a strictly
larger score, keep the last weights."""

from __future__ import annotations

import pytest

from initiative.data.toy import PERIODIC_DAY, PERIODIC_LOCATIONS, PERIODIC_OBJECTS, periodic_household, toy_household
from initiative.errors import UsageError
from initiative.experiments.offline import feed_training_days
from initiative.robots import make_robot, privileged_days
from initiative.robots import slatepro as sp
from initiative.robots.base import RobotContext
from initiative.robots.slatepro_probes import lightning_schedule_fit, reference_data, reference_data_literal, reference_schedule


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
    first = reference_data(_ctx(h, lr_patience=8))  # refused on a first round that trains nothing, too
    feed_training_days(first, h, h.days[:5])
    with pytest.raises(UsageError, match="lr_patience=0"):
        first.train_pending()
    with pytest.raises(UsageError, match="preset=harness"):
        reference_schedule(RobotContext(h.info, options={}, seed=0))


def _recording(robot):
    """Record the parent indices of every day in every training batch the robot steps on."""
    seen = []
    forward = robot._forward_losses

    def wrapped(idx, acts):
        if robot.net.training:
            seen.append([tuple(day.flatten().tolist()) for day in idx])
        return forward(idx, acts)

    robot._forward_losses = wrapped
    return seen


def test_the_data_probe_trains_in_day_order_on_all_but_the_last_five_days_and_not_at_all_on_five():
    # breakfast 10 minutes later every day, so that every day's arrangements differ
    shifted = [[(7 * 60 + 10 * k, "bowl", "table"), (8 * 60 + 10 * k, "bowl", "sink")] + list(PERIODIC_DAY[2:])
               for k in range(7)]
    h = toy_household(PERIODIC_LOCATIONS, PERIODIC_OBJECTS, shifted)
    robot = reference_data(_ctx(h, max_epochs=10, patience=1))
    seen = _recording(robot)
    feed_training_days(robot, h, h.days[:7])
    assert robot.train_pending()
    fit = robot.train_log[-1]
    assert fit["train_days"] == 2 and fit["val_days_reference"] == 5 and fit["kept"] == "last"
    days = [tuple(t.flatten().tolist()) for t in robot._tensors(robot.traces)[0]]
    assert len(set(days)) == len(days)
    assert seen and all(len(batch) == 1 for batch in seen)  # one day per step
    assert [b[0] for b in seen] == [days[0], days[1]] * fit["epochs"]  # day 0, then day 1, every epoch
    assert sp.early_stopping_fit is not lightning_schedule_fit and sp.early_stopping_fit.__name__ == "early_stopping_fit"

    five = reference_data(_ctx(h, max_epochs=10, patience=1))
    before = {k: v.clone() for k, v in five.net.state_dict().items()}
    feed_training_days(five, h, h.days[:5])
    assert five.train_pending()
    assert five.train_log[-1]["epochs"] == 0 and five.train_log[-1]["kept"] == "initial"
    assert all((v == before[k]).all() for k, v in five.net.state_dict().items())  # the initial weights stay


def test_the_data_probe_makes_no_move_before_a_round_trained_and_the_literal_one_acts_untrained():
    from initiative.sim.events import View
    from initiative.sim.world import World

    h = periodic_household(7)
    quiet, literal = (make(_ctx(h, max_epochs=10, patience=1)) for make in (reference_data, reference_data_literal))
    for robot in (quiet, literal):
        feed_training_days(robot, h, h.days[:5])
        assert robot.train_pending() and robot.train_log[-1]["kept"] == "initial" and robot.trained
    world = World(h)
    view = View(h.ticks[3], 5, world.arrangement, h.info, ())
    calls = []
    sp.SlateProRobot.act, plain_act = (lambda self, t, view: calls.append(self) or ()), sp.SlateProRobot.act
    try:
        assert quiet.act(view.t, view) == () and calls == []  # held back before the act rule
        literal.act(view.t, view)
        assert calls == [literal]  # the act rule runs on the initial weights
    finally:
        sp.SlateProRobot.act = plain_act
