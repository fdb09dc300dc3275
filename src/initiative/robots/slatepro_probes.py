"""A diagnostic variant of SLaTe-PRO: the reference harness's training schedule, which no knob of ours covers.

The reference's SLaTe-PRO round (``Maithili/GAP`` at commit ``1e223a6``, ``agents/robot_policy_slatepro.py``
``train()``) is a PyTorch Lightning fit of a fresh model with ``EarlyStopping(monitor="Val_ES_accuracy",
patience=40, mode="max")`` and ``Trainer(max_epochs=450, check_val_every_n_epoch=5)``, and it saves the model as it
stands when the fit ends. So it validates after every 5th epoch, stops after 40 validations (200 epochs) without
a strictly larger score, monitors SLaTe-PRO's accuracy on the objects that really moved (our
``es_metric=moved_accuracy``), and keeps the **last** epoch's weights. Its optimizer is SLaTe-PRO's
(``MultiModalUserTracking.configure_optimizers``): Adam at 1e-3 with no learning-rate schedule, one day per batch.
Ours (``preset=harness``, ``fresh=true``) validates every epoch, stops after 40 epochs without a gain, restores the
best epoch's weights, and with activity input starts at 1e-2 and halves the rate after 8 epochs without a gain.

``reference_schedule`` is SLaTe-PRO under ``preset=harness`` trained that way. It is a diagnostic, not an option:
an option would change ``robots/slatepro.py``, whose fingerprint every published SLaTe-PRO cell carries. The
measured chain (``experiments/chain.py``) runs it as a step after ``preset=harness``, with the other expensive
SLaTe-PRO step (``reproduce --chain-full``), with the options ``es_metric=moved_accuracy lr=0.001 lr_patience=0``
(knobs of ours that ``preset=harness`` leaves at our values). Load it with ``--robot
initiative.robots.slatepro_probes:reference_schedule --robot-opt preset=harness --robot-opt es_metric=moved_accuracy
--robot-opt lr=0.001 --robot-opt lr_patience=0``. One difference stays: our epochs visit the days in a random
order, the reference's loader does not shuffle.
"""

from __future__ import annotations

from typing import Any, Callable

from ..errors import UsageError
from . import slatepro as _slatepro

VALIDATE_EVERY = 5  # Trainer(check_val_every_n_epoch=5)


def reference_schedule_fit(step_epoch: Callable[[], float], evaluate: Callable[[], Any], state_dict, load_state_dict,
                           max_epochs: int, patience: int, min_epochs: int = 1, optimizer=None, lr_patience: int = 0,
                           lr_factor: float = 0.5, monitor=None) -> dict:
    """Lightning's early stopping as the reference's round runs it, with ``early_stopping_fit``'s signature.

    Validation after every ``VALIDATE_EVERY``-th epoch; ``patience`` counts validations without a strictly
    larger score (the first element where ``evaluate`` gives a tuple); the weights are left as the last epoch
    made them (``state_dict`` and ``load_state_dict`` are not used)."""
    if monitor is not None or lr_patience > 0:
        raise UsageError("the SLaTe-PRO reference-schedule probe runs at a constant learning rate without "
                         "compare_raw (Lightning's schedule has neither)")
    best, best_epoch, since, history, epochs = None, 0, 0, [], 0
    for epoch in range(1, max_epochs + 1):
        loss = step_epoch()
        epochs = epoch
        if epoch % VALIDATE_EVERY:
            continue
        raw = evaluate()
        score = float(raw[0] if isinstance(raw, tuple) else raw)
        history.append((round(float(loss), 5), round(score, 6)))
        if best is None or score > best:
            best, best_epoch, since = score, epoch, 0
        else:
            since += 1
            if since >= patience:
                break
    return {"epochs": epochs, "best_epoch": best_epoch, "best_val": best, "lr_decays": 0, "history": history,
            "validated_every": VALIDATE_EVERY, "weights": "last epoch"}


class ReferenceScheduleSlatePro(_slatepro.SlateProRobot):
    """SLaTe-PRO under ``preset=harness`` fitted with the reference's Lightning schedule."""

    name = "slatepro-probe-reference-schedule"

    def __init__(self, ctx):
        super().__init__(ctx)
        c = self.cfg
        if not c.fresh:
            raise UsageError("the SLaTe-PRO reference-schedule probe stands for the reference's fresh model each "
                             "round: run it with preset=harness (fresh=true)")
        if c.ema > 0 or c.refit or c.compare_raw:
            raise UsageError("the SLaTe-PRO reference-schedule probe keeps the last epoch's raw weights: no ema, "
                             "refit or compare_raw")

    def fit(self, traces, warm: bool) -> None:
        plain = _slatepro.early_stopping_fit
        _slatepro.early_stopping_fit = reference_schedule_fit
        try:
            super().fit(traces, warm)
        finally:
            _slatepro.early_stopping_fit = plain


def reference_schedule(ctx) -> ReferenceScheduleSlatePro:
    return ReferenceScheduleSlatePro(ctx)


__all__ = ["VALIDATE_EVERY", "reference_schedule_fit", "ReferenceScheduleSlatePro", "reference_schedule"]
