"""Diagnostic variants of GAP that measure what the reference harness does differently and no knob covers.

Each is GAP under ``preset=harness`` with one component replaced by the reference's (``Maithili/GAP`` at commit
``1e223a6``); the measured chain (``experiments/chain.py``) runs them as its steps after ``preset=harness``, so that
what is left between our preset and the reference's cell is measured, not guessed. They are not options of the shipped robot: a robot option would change ``robot.py``, whose
fingerprint every published GAP cell carries, and these variants are diagnostics, not methods. Load one with
``--robot initiative.robots.gap.probes:heaviest_particle`` (or ``:reference_transformer``, ``:reference_stamps``,
``:reference_rows``, ``:reference_clock``).

- ``heaviest_particle``: the transformer's history of today is the goal segments of the single heaviest
  particle (the lowest index among equal weights, as the reference's ``map_segments`` takes it: after a
  resample every weight is equal, so that is particle 0), open goals in, ended at their last step. Ours pools
  the particles by their goal sequence and times the heaviest pooled sequence by its heaviest particle.
- ``reference_transformer``: the same, and the transformer trained as the reference trains its activity
  transformer (``model/activity_transformer.py``): no end-of-day class (only positions with a next activity are
  targets), duration scaled by a day (1,440 min, ours 180), two noisy copies of every training day (about 10 %
  of its segments dropped when it has more than two, about 10 % relabelled at random, every segment's times
  jittered by up to ±10 min), pre-LN encoder layers (``norm_first=True``, no final norm; ours are post-LN), the
  last ``min(7, max(1, n // 3))`` days for validation, recency weights floored at
  0.1, the start-time loss an unweighted mean, Adam with cosine annealing over ``max_epochs`` and early stopping
  after ``patience`` epochs without a gain of 1e-5 (warm-started retrainings too). The chain runs it with the
  reference's 400 epochs, full batch and patience 50 (``max_epochs``, ``batch_days``, ``warm_patience``).
- ``reference_stamps``: the same, and the particle filter compares its stale closing in the reference's time
  stamps (:class:`ReferenceStampsFilter`): a person's move one tick late, a robot move at its own tick.
- ``reference_rows``: the same, and the days it learns from keep no robot placement that the person answered in
  the placement's own tick (:func:`one_move_per_tick`): the reference's per-tick frames hold one net move per object
  and tick, so an intermediate placement the person moved on in its tick is never a training row there, where ours
  (``train_on=helpful``) keeps it as built upon, and learns the placement's node and its edge to the person's.
- ``reference_clock`` (outside the reproduce's chain): the same, and a new goal opens with the reference's clock
  prior (:class:`ReferenceClockFilter`) instead of our rate-weighted start-time density.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Sequence

import numpy as np

from ...errors import UsageError
from . import robot as _robot
from .anticipation import AnticipationModel, SegmentToken, TrainReport, _torch
from .observations import SUPERSEDED, helpful_only
from .particle_filter import ParticleFilter


def heaviest_particle_segments(pf) -> list[tuple[int, int, int]]:
    """Today's goals (goal, start, end) of the filter's heaviest particle, in order of start."""
    n = int(np.argmax(pf.logw))  # the first of equal weights
    k = int(pf.hlen[n])
    if k == 0:
        return []
    ends = pf.hist_end[n].copy()
    for s in range(pf.K):
        if pf.goal[s, n] != pf.EMPTY:
            ends[pf.hslot[s, n]] = pf.last_t[s, n]
    out = [(int(pf.hist_goal[n, i]), int(pf.hist_start[n, i]), int(ends[i])) for i in range(k)]
    return sorted(out, key=lambda x: x[1])


class HeaviestParticleGap(_robot.GapRobot):
    """GAP whose transformer reads the heaviest particle's segments (the reference's ``map_segments``)."""

    name = "gap-probe-heaviest-particle"

    def __init__(self, ctx):
        super().__init__(ctx)
        if self.cfg.history_prepared:
            raise UsageError("the GAP probes stand for the reference harness: run them with preset=harness "
                             "(history_prepared=false)")

    def _history(self) -> list[tuple[int, int, int]]:
        return heaviest_particle_segments(self.pf) if self.pf is not None else []


class ReferenceTrainedAnticipation(AnticipationModel):
    """The transformer trained as the reference trains its own (see the module docstring)."""

    DURATION_SCALE = 1440.0
    AUG_COPIES, AUG_DROP, AUG_RELABEL, AUG_JITTER = 2, 0.1, 0.1, 10.0
    WEIGHT_FLOOR = 0.1

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._pre_ln()

    def _pre_ln(self) -> None:
        # the reference's encoder layers normalise before attention and feed-forward (norm_first=True), with no
        # final norm; ours after (PyTorch's default). The weights are the same tensors either way, so a warm
        # start from the previous model and its state dict carry over; only the forward order changes.
        for layer in self.net.encoder.layers:
            layer.norm_first = True

    def __setstate__(self, state: dict) -> None:
        # the network pickles as its builder's arguments and weights (post-LN): unpickled, it is made pre-LN again
        self.__dict__.update(state)
        self._pre_ln()

    def _tokens(self, seq: Sequence[SegmentToken]) -> tuple[np.ndarray, np.ndarray]:
        goals, feats = super()._tokens(seq)
        st = np.array([s for _, s, _ in seq], dtype=np.float64)
        en = np.array([e for _, _, e in seq], dtype=np.float64)
        feats[:, -1] = ((en - st) / self.DURATION_SCALE).astype(np.float32)
        return goals, feats

    def _batch(self, seqs, tokens=None):
        tok_goal, tok_time, pad, tgt_goal, tgt_tick = super()._batch(seqs, tokens)
        tgt_goal[tgt_goal == self.G] = -1  # no end-of-day target: the reference has no such class
        return tok_goal, tok_time, pad, tgt_goal, tgt_tick

    def _loss(self, batch, weights):
        torch = _torch()
        F = torch.nn.functional
        tok_goal, tok_time, pad, tgt_goal, tgt_tick = batch
        h, names, goal_logits = self.net(self.emb, tok_goal, tok_time, pad)
        mask = tgt_goal >= 0
        w = weights[:, None].expand_as(mask)[mask]
        tg = tgt_goal[mask]
        ce_goal = F.cross_entropy(goal_logits[mask], tg, reduction="none")
        z = self.net.time_head(torch.cat([h[mask], names[tg]], dim=-1))
        ce_time = F.cross_entropy(z @ self.tick_feats.T, tgt_tick[mask])  # unweighted mean
        return (ce_goal * w).sum() / w.sum().clamp(min=1e-9) + self.clock_w * ce_time

    def _augmented(self, seq: Sequence[SegmentToken], rng: np.random.Generator) -> list[SegmentToken]:
        out = []
        for g, s, e in seq:
            if len(seq) > 2 and rng.random() < self.AUG_DROP:
                continue
            if rng.random() < self.AUG_RELABEL:
                g = int(rng.integers(self.G))
            j = float(rng.uniform(-self.AUG_JITTER, self.AUG_JITTER))
            out.append((g, int(round(s + j)), int(round(e + j))))  # not re-sorted, as the reference's
        return out or list(seq)

    def fit(self, days: Sequence[Sequence[SegmentToken]], weights: Sequence[float]) -> TrainReport:
        torch = _torch()
        t_start = time.perf_counter()
        pairs = [(list(s), max(float(w), self.WEIGHT_FLOOR)) for s, w in zip(days, weights) if len(s)]
        self._cache.clear()
        if not pairs:
            self.report = TrainReport(0, 0, float("nan"), None, 0.0, 0)
            return self.report
        n_val = min(7, max(1, len(pairs) // 3)) if len(pairs) > 1 else 0
        train, val = pairs[: len(pairs) - n_val], pairs[len(pairs) - n_val:]
        rng = np.random.default_rng(self.seed)
        train = train + [(self._augmented(s, rng), w) for s, w in train for _ in range(self.AUG_COPIES)]
        torch.manual_seed(self.seed)
        gen = torch.Generator().manual_seed(self.seed)
        opt = torch.optim.Adam(self.net.parameters(), lr=self.lr)
        sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=max(1, self.max_epochs))
        val_batch = self._batch([s for s, _ in val]) if val else None
        val_w = torch.tensor([w for _, w in val], dtype=torch.float32) if val else None
        tokens = [self._day_tokens(s) for s, _ in train]
        patience = self.warm_patience if self.warm else self.patience
        best_state, best_val, best_epoch, bad, epochs, train_loss = None, math.inf, 0, 0, 0, math.nan
        for epoch in range(self.max_epochs):
            epochs = epoch + 1
            self.net.train()
            order = torch.randperm(len(train), generator=gen).tolist()
            tot = 0.0
            for i in range(0, len(order), self.batch_days):
                idx = order[i: i + self.batch_days]
                batch = self._batch([train[j][0] for j in idx], [tokens[j] for j in idx])
                w = torch.tensor([train[j][1] for j in idx], dtype=torch.float32)
                opt.zero_grad()
                loss = self._loss(batch, w)
                loss.backward()
                torch.nn.utils.clip_grad_norm_(self.net.parameters(), 1.0)
                opt.step()
                tot += loss.item() * len(idx)
            sched.step()
            train_loss = tot / len(train)
            if val_batch is None:
                continue
            self.net.eval()
            with torch.no_grad():
                vl = self._loss(val_batch, val_w).item()
            if vl < best_val - 1e-5:
                best_val, best_epoch, bad = vl, epochs, 0
                best_state = {k: v.detach().clone() for k, v in self.net.state_dict().items()}
            else:
                bad += 1
                if bad >= patience:
                    break
        if best_state is not None:
            self.net.load_state_dict(best_state)
        else:
            best_epoch = epochs
        self.net.eval()
        self.report = TrainReport(epochs, best_epoch, train_loss, None if val_batch is None else best_val,
                                  time.perf_counter() - t_start, len(pairs))
        return self.report


class ReferenceTransformerGap(HeaviestParticleGap):
    """The heaviest-particle history, and the transformer trained as the reference trains it."""

    name = "gap-probe-reference-transformer"

    def retrain(self, day: int) -> None:
        # GapRobot.retrain builds its model from robot.py's AnticipationModel; the swap lasts this call only
        # (one robot per process at a time: a worker runs its cells one after another)
        _robot.AnticipationModel = ReferenceTrainedAnticipation
        try:
            super().retrain(day)
        finally:
            _robot.AnticipationModel = AnticipationModel


class ReferenceStampsFilter(ParticleFilter):
    """The filter with the reference's time stamps (``filter_rules="reference"`` only): the reference's robot
    sees a person's move in the next tick's frames and stamps it then, one tick after the move, while its own moves
    carry the tick it makes them in. So a robot move never shields a goal from the stale closing charged at the
    person's next move (``oa.last_t < t`` in its ``observe`` always holds), where ours, stamping both with the
    tick, leaves a goal the robot advanced in a tick open through the person's moves of that tick."""

    def _step_done(self, flat_slots: np.ndarray, v: int, t: int) -> None:
        super()._step_done(flat_slots, v, t + self.dt)  # touch_t holds the reference's stamps

    def _charge_time(self, t: int) -> None:
        # compare in the reference's stamps: this move is seen at t + dt, a robot touch at its own tick
        self.touch_t -= self.dt
        try:
            super()._charge_time(t)
        finally:
            self.touch_t += self.dt


class ReferenceClockFilter(ReferenceStampsFilter):
    """The reference's stamps, and its opening credit: a new goal's path credit from START times the reference's
    clock prior (``derive_priors``, ``_clock``), exp(-z²/2) around the mean of the goal's start times with their
    sample sd floored at 20 minutes: 1 at the mean whatever the goal's daily rate. Ours multiplies by the goal's
    rate times a kernel density of its starts times the tick (about 0.06-0.2 at the peak of a once-a-day goal), so
    a person's move that could open a goal more often continues one already open."""

    def __init__(self, graphs, ticks, *args, **kwargs):
        super().__init__(graphs, ticks, *args, **kwargs)
        self.prior[: len(graphs.starts)] = reference_clock_prior(graphs.starts, ticks)


def reference_clock_prior(starts: Sequence[Sequence[tuple[float, float]]], ticks: Sequence[int],
                          std_floor: float = 20.0) -> np.ndarray:
    """[goal, tick]: the reference's clock prior of each goal from its (start, weight) segments, unweighted as its
    ``derive_priors`` takes them (sample sd, floored at its ``STD_FLOOR_MIN`` of 20 minutes); 0 for a goal with
    no segment."""
    grid = np.asarray(list(ticks), dtype=float)
    out = np.zeros((len(starts), len(grid)))
    for g, st in enumerate(starts):
        s = np.array([a for a, _ in st], dtype=float)
        if len(s):
            sd = max(float(s.std(ddof=1)) if len(s) > 1 else 0.0, std_floor)
            out[g] = np.exp(-0.5 * ((grid - s.mean()) / sd) ** 2)
    return out


class ReferenceStampsGap(ReferenceTransformerGap):
    """The reference transformer's robot, and its filter stamps the person's moves as the reference's does."""

    name = "gap-probe-reference-stamps"
    FILTER: type = ReferenceStampsFilter

    def __init__(self, ctx):
        super().__init__(ctx)
        if self.cfg.filter_rules != "reference":
            raise UsageError("the reference_stamps probe changes filter_rules=reference's stale closing: run it "
                             "with preset=harness")

    def retrain(self, day: int) -> None:
        _robot.ParticleFilter = self.FILTER  # as the transformer swap: this call only
        try:
            super().retrain(day)
        finally:
            _robot.ParticleFilter = ParticleFilter


def one_move_per_tick(day, fates, habits, dropped: list | None = None):
    """``helpful_only`` with every placement the person answered in its own tick counted as not helpful: the
    reference's training frame of a tick holds one move per object (``extract_events_from_pt``: each object's
    argmax row), so the robot's intermediate placement and the person's move on from it are never a chain there.
    The person's move then starts where the robot took the object from (``helpful_only``'s re-chaining).
    ``dropped`` collects the placements so judged."""
    own = [p for p in fates if p.answered_at is not None and p.answered_at == p.t and p.fate != SUPERSEDED]
    if dropped is not None:
        dropped.extend(own)
    ids = {id(p) for p in own}
    return helpful_only(day, [replace(p, fate=SUPERSEDED) if id(p) in ids else p for p in fates], habits)


class ReferenceRowsGap(ReferenceStampsGap):
    """The reference stamps' robot, and it learns from days that keep no placement answered in its own tick."""

    name = "gap-probe-reference-rows"

    def __init__(self, ctx):
        super().__init__(ctx)
        if self.cfg.train_on != "helpful":
            raise UsageError("the reference_rows probe changes train_on=helpful's judgement: run it with "
                             "preset=harness")
        self.own_tick_dropped = 0

    def end_of_day(self, log) -> None:
        dropped: list = []

        def rows(day, fates, habits):
            return one_move_per_tick(day, fates, habits, dropped)

        _robot.helpful_only = rows  # this call only, as the filter and transformer swaps
        try:
            super().end_of_day(log)
        finally:
            _robot.helpful_only = helpful_only
            self.own_tick_dropped += len(dropped)

    def report(self):
        rep = super().report()
        rep["own_tick_placements_dropped"] = self.own_tick_dropped
        return rep


class ReferenceClockGap(ReferenceStampsGap):
    """The reference stamps' robot, and its filter opens goals with the reference's clock prior."""

    name = "gap-probe-reference-clock"
    FILTER = ReferenceClockFilter


def heaviest_particle(ctx) -> HeaviestParticleGap:
    return HeaviestParticleGap(ctx)


def reference_transformer(ctx) -> ReferenceTransformerGap:
    return ReferenceTransformerGap(ctx)


def reference_stamps(ctx) -> ReferenceStampsGap:
    return ReferenceStampsGap(ctx)


def reference_rows(ctx) -> ReferenceRowsGap:
    return ReferenceRowsGap(ctx)


def reference_clock(ctx) -> ReferenceClockGap:
    return ReferenceClockGap(ctx)


__all__ = ["heaviest_particle", "reference_transformer", "reference_stamps", "reference_rows", "reference_clock",
           "heaviest_particle_segments", "HeaviestParticleGap", "ReferenceTransformerGap", "ReferenceTrainedAnticipation",
           "ReferenceStampsGap", "ReferenceStampsFilter", "ReferenceClockGap", "ReferenceClockFilter",
           "reference_clock_prior", "ReferenceRowsGap", "one_move_per_tick"]
