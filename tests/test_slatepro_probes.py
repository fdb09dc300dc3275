"""SLaTe-PRO's diagnostic variant (robots/slatepro_probes.py): the reference's Lightning training schedule."""

from __future__ import annotations

import pytest

from initiative.data.toy import periodic_household
from initiative.errors import UsageError
from initiative.experiments import chain
from initiative.robots import robot_factory, slatepro
from initiative.robots.base import RobotContext
from initiative.robots.graphnet import early_stopping_fit
from initiative.robots.slatepro_probes import VALIDATE_EVERY, reference_schedule_fit
from initiative.sim.loop import LoopConfig, run_stream
from initiative.sim.users import ScriptedUser


def _fit(scores, max_epochs=100, patience=3):
    """Run the schedule on a scripted validation curve; returns (log, epochs trained, validations, loads)."""
    trained, asked, loads = [], [], []
    curve = iter(scores)

    def evaluate():
        asked.append(len(trained))
        return (next(curve), 0.0)

    log = reference_schedule_fit(lambda: trained.append(1) or 1.0, evaluate, lambda: {}, loads.append,
                                 max_epochs, patience)
    return log, len(trained), asked, loads


def test_validation_every_fifth_epoch_patience_in_validations_and_the_last_weights_kept():
    log, epochs, asked, loads = _fit([0.1, 0.3, 0.3, 0.2, 0.3, 0.9])
    assert asked == [5, 10, 15, 20, 25] and epochs == 25  # 3 validations without a strictly larger score after 10
    assert log["best_epoch"] == 10 and log["best_val"] == 0.3 and log["weights"] == "last epoch"
    assert loads == []  # the best epoch's weights are never restored
    log, epochs, asked, _ = _fit([0.1, 0.2, 0.3], max_epochs=12)
    assert epochs == 12 and asked == [5, 10]  # max_epochs ends it between validations
    with pytest.raises(UsageError, match="constant learning rate"):
        reference_schedule_fit(lambda: 1.0, lambda: 0.0, dict, print, 10, 2, lr_patience=8)


def test_ours_restores_the_best_epoch_where_the_reference_keeps_the_last():
    import torch

    loads, w = [], {"w": torch.zeros(1)}
    curve = iter([0.5, 0.1, 0.1])

    def step():
        w["w"] += 1.0
        return 1.0

    early_stopping_fit(step, lambda: next(curve), lambda: w, loads.append, 3, 5)
    assert [float(s["w"]) for s in loads] == [1.0]  # the first epoch's, the best


def test_the_probe_trains_with_the_reference_schedule_in_the_closed_loop_and_restores_the_module():
    h = periodic_household(12)
    make = robot_factory("initiative.robots.slatepro_probes:reference_schedule")
    opts = {"preset": "harness", "activity_input": False, "max_epochs": 12, "patience": 1, "lr_patience": 0,
            "es_metric": "moved_accuracy", "batch_days": 4}
    loop = LoopConfig(protocol="net", warmup_days=4, n_retrain=4)
    robot = make(RobotContext(h.info, options=opts, seed=0, loop=loop))
    run_stream(h, robot, ScriptedUser(), loop)
    assert robot.train_log and all(t["validated_every"] == VALIDATE_EVERY for t in robot.train_log)
    assert all(t["epochs"] in (10, 12) and not t["warm"] for t in robot.train_log)  # a fresh model each round
    assert slatepro.early_stopping_fit is early_stopping_fit  # the swap lasts the fit only
    with pytest.raises(UsageError, match="fresh=true"):
        make(RobotContext(h.info, options={}, seed=0, loop=LoopConfig(protocol="net")))


def test_the_chain_runs_the_probe_after_the_fresh_step_only_with_chain_full():
    (probe,) = chain.probe_steps("slatepro")
    assert probe.robot == "initiative.robots.slatepro_probes:reference_schedule"
    assert probe.options == {"preset": "harness", "es_metric": "moved_accuracy", "lr": 1e-3, "lr_patience": 0}
    name = chain.sweep_name("slatepro", probe)
    assert name not in chain.chain_sweeps(["A"], None, {}, ["slatepro"])
    full = chain.chain_sweeps(["A"], None, {}, ["slatepro"], include_expensive=True)
    assert full[name].robots == [probe.robot] and full[name].users == ["scripted"]
