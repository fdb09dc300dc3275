"""A diagnostic variant of SLaTe-PRO: ``preset=harness`` trained on the reference harness's schedule.

The reference trains a fresh SLaTe-PRO every round with PyTorch Lightning (``agents/robot_policy_slatepro.py``,
``train``, in ``Maithili/GAP`` at commit ``1e223a6``): ``check_val_every_n_epoch=5``,
``EarlyStopping(monitor="Val_ES_accuracy", patience=40, mode="max")`` and ``max_epochs=450``, and it saves the
model as training left it. Lightning's patience counts validations, so a round lasts at least 5 + 40 x 5 = 205
epochs, and the weights kept are the last epoch's, not the best validation's. Our ``early_stopping_fit``
validates every epoch and restores the best, which with the moved-object accuracy stops within a few epochs of
the first (docs/baselines-harness.md, *Cost*).

It is a probe, not an option of the shipped robot: an option would change ``slatepro.py``, whose fingerprint
every published SLaTe-PRO cell carries. Its factory is ``initiative.robots.slatepro_probes:reference_schedule``,
run with the harness knobs it completes: ``preset=harness lr=0.001 es_metric=moved_accuracy lr_patience=0``.
``preset=harness`` reads the data set's activity labels, which the runner hands only to a registered robot whose
spec says so, so a bare ``--robot module:factory`` run stops with that error; ``benchmarks/slatepro_schedule.py``
registers it as a plugin robot (``initiative.robots.spec.register``) and runs it beside ``preset=harness``.

The second probe, ``reference_data``, also feeds the schedule the reference's days. Its ``RoutinesDataset``
(``external/SLaTe-PRO/helpers/loader_sequential.py`` in ``Maithili/SLaTe-PRO``) sorts the round's day files,
validates on the last 5 (``filerange=(-5, None)``), trains on the rest (``(None, -5)``), and its training
``DataLoader`` does not shuffle (batch 1). So the 5 most recent days never enter training, and the first round
(5 days) has no day to train on: Lightning fits nothing and the model keeps its initial weights. The reference's
first round made 63 moves on A in days 5-9; ours at its initial weights floods (every object's most likely
parent is a guess), so ``reference_data`` makes no move until a round had a day to train on, and
``reference_data_literal`` acts on the initial weights as the reference's loop does.
"""

from __future__ import annotations

from ..errors import UsageError
from . import slatepro as _slatepro

VALIDATE_EVERY = 5  # check_val_every_n_epoch


def _refuse_what_the_reference_loop_lacks(lr_patience: int, monitor) -> None:
    if lr_patience > 0 or monitor is not None:
        raise UsageError("slatepro reference_schedule: the reference's loop has no learning-rate plateau and no "
                         "monitor; add lr_patience=0 and leave compare_raw off")


def lightning_schedule_fit(step_epoch, evaluate, state_dict, load_state_dict, max_epochs: int, patience: int,
                           min_epochs: int = 1, optimizer=None, lr_patience: int = 0, lr_factor: float = 0.5,
                           monitor=None, every: int = VALIDATE_EVERY) -> dict:
    """Lightning's loop with ``EarlyStopping(mode="max")``: validate after every ``every``-th epoch, stop once
    ``patience`` validations in a row brought no strictly larger score, keep the last epoch's weights.

    Takes the arguments of :func:`initiative.robots.graphnet.early_stopping_fit` so that it can stand in for it.
    Only the score's first element is compared (Lightning monitors one metric); ``state_dict``,
    ``load_state_dict``, ``lr_factor`` and ``min_epochs`` go unused (the last weights are kept as they are), and a
    learning-rate plateau or a monitor, which the reference's loop has neither of, is an error."""
    _refuse_what_the_reference_loop_lacks(lr_patience, monitor)
    best, best_epoch, waited, history, epochs = None, 0, 0, [], 0
    for epoch in range(1, max_epochs + 1):
        loss = step_epoch()
        epochs = epoch
        if epoch % every:
            continue
        raw = evaluate()
        score = float(raw[0] if isinstance(raw, tuple) else raw)
        history.append((round(float(loss), 5), round(score, 6)))
        if best is None or score > best:
            best, best_epoch, waited = score, epoch, 0
        else:
            waited += 1
            if waited >= patience:
                break
    return {"epochs": epochs, "best_epoch": best_epoch, "best_val": best, "lr_decays": 0, "history": history,
            "kept": "last", "validate_every": every}


class ReferenceScheduleSlatePro(_slatepro.SlateProRobot):
    """SLaTe-PRO whose every training runs :func:`lightning_schedule_fit` in place of our early stopping."""

    name = "slatepro-probe-reference-schedule"

    def __init__(self, ctx):
        super().__init__(ctx)
        if not self.cfg.fresh:
            raise UsageError("the slatepro reference_schedule probe completes the reference harness's knobs: run it "
                             "with preset=harness (a fresh model every round)")

    def training_loop(self, traces):
        """What stands in for ``early_stopping_fit`` in this probe's fits of ``traces``."""
        return lightning_schedule_fit

    def fit(self, traces, warm: bool) -> None:
        # slatepro.fit calls its module's early_stopping_fit; this probe's fits call the reference's loop instead
        ours = _slatepro.early_stopping_fit
        _slatepro.early_stopping_fit = self.training_loop(traces)
        try:
            super().fit(traces, warm)
        finally:
            _slatepro.early_stopping_fit = ours


REFERENCE_VAL_DAYS = 5  # RoutinesDataset: the last 5 day files of train/ validate, the rest train


class ReferenceDataSlatePro(ReferenceScheduleSlatePro):
    """:class:`ReferenceScheduleSlatePro` on the reference's split and order: validation on the round's last 5
    days only, training on the days before them, one day per step in day order; no training without such a day."""

    name = "slatepro-probe-reference-data"
    act_untrained = False  # act on the initial weights of a round that trained nothing (reference_data_literal)

    def act(self, t, view):
        last = self.train_log[-1] if self.train_log else None
        if last is not None and last.get("kept") == "initial" and not self.act_untrained:
            return ()
        return super().act(t, view)

    def training_loop(self, traces):
        probe = self

        def on_reference_days(step_epoch, evaluate, state_dict, load_state_dict, max_epochs, patience, **kw):
            # slatepro.fit has split the days its own way; the closures it hands over take other days as
            # arguments (step_epoch) or are replaced (evaluate): the reference's split, unshuffled
            _refuse_what_the_reference_loop_lacks(kw.get("lr_patience", 0), kw.get("monitor"))  # first round too
            if probe.batch_days != 1:
                raise UsageError("slatepro reference_data: the reference trains one day per step; run it with "
                                 "preset=harness (activity input, batch_days 1)")
            idx, acts = probe._tensors(traces)
            n = max(idx.shape[0] - REFERENCE_VAL_DAYS, 0)
            va_idx, va_act = idx[n:], acts[n:]
            if n == 0:  # Lightning with an empty training loader fits nothing: the initial weights stay
                return {"epochs": 0, "best_epoch": 0, "best_val": None, "lr_decays": 0, "history": [],
                        "kept": "initial", "validate_every": VALIDATE_EVERY, "train_days": 0,
                        "val_days_reference": int(idx.shape[0])}

            def in_day_order() -> float:
                return sum(step_epoch(idx[d:d + 1], acts[d:d + 1]) for d in range(n)) / n

            log = lightning_schedule_fit(in_day_order, lambda: probe._validation_score(va_idx, va_act),
                                         state_dict, load_state_dict, max_epochs, patience, **kw)
            log.update({"train_days": n, "val_days_reference": int(idx.shape[0] - n)})
            return log

        return on_reference_days


def reference_schedule(ctx) -> ReferenceScheduleSlatePro:
    return ReferenceScheduleSlatePro(ctx)


def reference_data(ctx) -> ReferenceDataSlatePro:
    return ReferenceDataSlatePro(ctx)


def reference_data_literal(ctx) -> ReferenceDataSlatePro:
    robot = ReferenceDataSlatePro(ctx)
    robot.act_untrained = True
    return robot


__all__ = ["lightning_schedule_fit", "reference_schedule", "reference_data", "reference_data_literal",
           "ReferenceScheduleSlatePro", "ReferenceDataSlatePro"]
