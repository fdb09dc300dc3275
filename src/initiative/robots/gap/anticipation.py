"""A3 anticipation: a causal transformer over the day's goal segments.

Each segment is a token: a learned projection (``name_dim``) of the embedding of its goal
name, with its start and end times as sinusoids over periods of 24, 18, 12, 8, 4, 2 and
1 h (14 numbers each) and its duration. A learned start-of-day token comes first. The
output at the last position feeds two heads:

- **next goal**: a linear projection compared by dot product with every goal's projected
  name embedding (so goals with similar names get similar scores), plus a learned
  *end-of-day* vector: after the day's last segment the target is "no more goals today",
  so that the model does not invent a next goal at 23:50;
- **start time**: the output concatenated with each goal's projected embedding, projected
  to 14 numbers and compared by dot product with the sinusoid embedding of every 10-minute
  tick from 06:00 to 24:00.

Loss: cross-entropy of the next goal plus ``clock_loss_weight`` (0.5) times the
cross-entropy of its start tick; each day is weighted by ``γ**age``. Training uses Adam
(lr 1e-3), the most recent ``val_days`` days as validation and early stopping with
``patience`` epochs; the weights of the best validation epoch are kept. CPU only, one
torch thread unless configured otherwise.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Sequence

import numpy as np

SegmentToken = tuple[int, int, int]  # (goal index, start, end) in minutes


@dataclass
class TrainReport:
    epochs: int
    best_epoch: int
    train_loss: float
    val_loss: float | None
    seconds: float
    sequences: int


@dataclass(frozen=True)
class FutureGoal:
    """An upcoming goal the transformer expects within the horizon."""

    goal: int
    prob: float  # P(it is the next goal and starts within the horizon), discounted along the chain
    start: float  # expected start, minutes
    rank: int  # 0 for the next goal, 1 for the one after, ...


def time_features(minutes: np.ndarray, periods_h: Sequence[float]) -> np.ndarray:
    """[sin(2πt/P)..., cos(2πt/P)...] for each period P (in hours)."""
    m = np.asarray(minutes, dtype=np.float64)[..., None]
    ang = 2.0 * math.pi * m / (np.asarray(periods_h, dtype=np.float64) * 60.0)
    return np.concatenate([np.sin(ang), np.cos(ang)], axis=-1).astype(np.float32)


def _torch():
    import torch

    return torch


def _rebuild_net(args: tuple, state: dict, training: bool):
    """A pickled ``Net`` (see ``Net.__reduce__``): the same architecture with the same weights."""
    net = _Net.build(*args)
    net.load_state_dict(state)
    net.train(training)
    return net


class _Net:
    """Built lazily so that importing GAP does not import torch."""

    @staticmethod
    def build(emb_dim: int, n_time: int, d_model: int, n_layers: int, n_heads: int, d_ff: int, name_dim: int,
              dropout: float):
        torch = _torch()
        nn = torch.nn

        args = (emb_dim, n_time, d_model, n_layers, n_heads, d_ff, name_dim, dropout)

        class Net(nn.Module):
            def __reduce__(self):
                """A class made here cannot be pickled by name: rebuild it from its arguments and weights (the
                checkpoints of `initiative run --resume`)."""
                return _rebuild_net, (args, self.state_dict(), self.training)

            def __init__(self):
                super().__init__()
                self.name_proj = nn.Linear(emb_dim, name_dim)
                self.inp = nn.Linear(name_dim + 2 * n_time + 1, d_model)
                self.bos = nn.Parameter(torch.zeros(d_model))
                self.eos = nn.Parameter(torch.zeros(name_dim))  # "no more goals today"
                layer = nn.TransformerEncoderLayer(d_model, n_heads, d_ff, dropout, batch_first=True)
                self.encoder = nn.TransformerEncoder(layer, n_layers, enable_nested_tensor=False)
                self.goal_head = nn.Linear(d_model, name_dim)
                self.time_head = nn.Linear(d_model + name_dim, n_time)
                nn.init.normal_(self.bos, std=0.02)
                nn.init.normal_(self.eos, std=0.02)

            def forward(self, goal_emb, tok_goal, tok_time, pad_mask):
                """goal_emb [G, E]; tok_goal [B, L] (-1 = BOS/pad); tok_time [B, L, 2T+1]; pad_mask [B, L+1]."""
                names = self.name_proj(goal_emb)  # [G, name_dim]
                B, L = tok_goal.shape
                g = names[tok_goal.clamp(min=0)]  # [B, L, name_dim]
                x = self.inp(torch.cat([g, tok_time], dim=-1))  # [B, L, d]
                x = torch.cat([self.bos.expand(B, 1, -1), x], dim=1)  # [B, L+1, d]
                n = L + 1
                causal = torch.triu(torch.ones(n, n, dtype=torch.bool), diagonal=1)
                h = self.encoder(x, mask=causal, src_key_padding_mask=pad_mask)  # [B, L+1, d]
                targets = torch.cat([names, self.eos[None]], dim=0)  # [G+1, name_dim]
                goal_logits = self.goal_head(h) @ targets.T  # [B, L+1, G+1]; index G: end of day
                return h, names, goal_logits

            def time_logits(self, h, names, tick_feats):
                """h [M, d]; names [G, name_dim] -> [M, G, T] logits over ticks for every goal."""
                M, G = h.shape[0], names.shape[0]
                z = self.time_head(torch.cat([h[:, None, :].expand(M, G, -1), names[None].expand(M, G, -1)], -1))
                return z @ tick_feats.T  # [M, G, T]

        return Net()


class AnticipationModel:
    """Trains on days of goal segments; predicts the next goal and when it starts."""

    def __init__(self, goal_embeddings: np.ndarray, ticks: Sequence[int], *, d_model: int = 96, n_layers: int = 2,
                 n_heads: int = 4, d_ff: int = 192, name_dim: int = 64, dropout: float = 0.2, lr: float = 1e-3,
                 val_days: int = 7, patience: int = 50, clock_loss_weight: float = 0.5,
                 periods_h: Sequence[float] = (24, 18, 12, 8, 4, 2, 1), max_epochs: int = 300, batch_days: int = 16,
                 seed: int = 0, threads: int = 1, init_from: "AnticipationModel | None" = None,
                 warm_patience: int | None = None):
        torch = _torch()
        if threads:
            torch.set_num_threads(threads)
        self.G = int(goal_embeddings.shape[0])
        self.ticks = np.asarray(list(ticks))
        self.t0, self.dt = int(self.ticks[0]), int(self.ticks[1] - self.ticks[0]) if len(self.ticks) > 1 else 10
        self.periods = tuple(periods_h)
        self.n_time = 2 * len(self.periods)
        self.lr, self.val_days, self.patience = lr, val_days, patience
        self.clock_w, self.max_epochs, self.batch_days = clock_loss_weight, max_epochs, batch_days
        self.seed = seed
        torch.manual_seed(seed)
        self.net = _Net.build(goal_embeddings.shape[1], self.n_time, d_model, n_layers, n_heads, d_ff, name_dim,
                              dropout)
        # Warm start: the network never indexes goals (it scores them through their name embeddings), so
        # the previous retraining's weights fit a new vocabulary; training then stops after warm_patience.
        self.warm = False
        if init_from is not None:
            try:
                self.net.load_state_dict(init_from.net.state_dict())
                self.warm = True
            except (RuntimeError, KeyError):  # another architecture: train from scratch
                self.warm = False
        self.warm_patience = warm_patience if warm_patience is not None else patience
        self.emb = torch.tensor(np.asarray(goal_embeddings, dtype=np.float32))
        self.tick_feats = torch.tensor(time_features(self.ticks, self.periods))
        self._cache: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}
        self.report: TrainReport | None = None

    # -- data ------------------------------------------------------------------------------
    def _tick_index(self, t: float) -> int:
        return int(min(max(round((t - self.t0) / self.dt), 0), len(self.ticks) - 1))

    def _tokens(self, seq: Sequence[SegmentToken]) -> tuple[np.ndarray, np.ndarray]:
        goals = np.array([g for g, _, _ in seq], dtype=np.int64)
        st = np.array([s for _, s, _ in seq], dtype=np.float64)
        en = np.array([e for _, _, e in seq], dtype=np.float64)
        feats = np.concatenate([time_features(st, self.periods), time_features(en, self.periods),
                                ((en - st) / 180.0)[:, None].astype(np.float32)], axis=1)
        return goals, feats

    def _day_tokens(self, seq: Sequence[SegmentToken]) -> tuple[np.ndarray, np.ndarray, list[int]]:
        g, f = self._tokens(seq)
        return g, f, [self._tick_index(st) for _, st, _ in seq]

    def _batch(self, seqs: Sequence[Sequence[SegmentToken]], tokens: Sequence[tuple] | None = None):
        """Inputs are all tokens of each day; position i predicts token i (BOS predicts the first).
        ``tokens``: the days' (goals, features, start ticks), when already computed (fit computes them once)."""
        torch = _torch()
        L = max(len(s) for s in seqs)
        B = len(seqs)
        tok_goal = np.full((B, L), -1, dtype=np.int64)
        tok_time = np.zeros((B, L, self.n_time * 2 + 1), dtype=np.float32)
        pad = np.ones((B, L + 1), dtype=bool)
        tgt_goal = np.full((B, L + 1), -1, dtype=np.int64)
        tgt_tick = np.zeros((B, L + 1), dtype=np.int64)
        for b, s in enumerate(seqs):
            g, f, ticks = tokens[b] if tokens is not None else self._day_tokens(s)
            n = len(s)
            tok_goal[b, :n], tok_time[b, :n] = g, f
            pad[b, : n + 1] = False
            tgt_goal[b, :n] = g  # position i (BOS = 0) predicts token i
            tgt_goal[b, n] = self.G  # after the last token: end of day
            tgt_tick[b, :n] = ticks
        return (torch.tensor(tok_goal), torch.tensor(tok_time), torch.tensor(pad), torch.tensor(tgt_goal),
                torch.tensor(tgt_tick))

    def _loss(self, batch, weights):
        torch = _torch()
        F = torch.nn.functional
        tok_goal, tok_time, pad, tgt_goal, tgt_tick = batch
        # the last input token has no target; feed tokens 0..L-1 and score positions 0..L-1
        h, names, goal_logits = self.net(self.emb, tok_goal, tok_time, pad)
        mask = tgt_goal >= 0  # [B, L+1]
        w = weights[:, None].expand_as(mask)[mask]
        logits = goal_logits[mask]  # [M, G]
        tg = tgt_goal[mask]
        ce_goal = F.cross_entropy(logits, tg, reduction="none")
        hm = h[mask]  # [M, d]
        # start-time head, evaluated for the true goal only (none for the end of day)
        real = tg < self.G
        z = self.net.time_head(torch.cat([hm, names[tg.clamp(max=self.G - 1)]], dim=-1))  # [M, T_feat]
        tl = z @ self.tick_feats.T  # [M, ticks]
        ce_time = F.cross_entropy(tl, tgt_tick[mask], reduction="none") * real
        loss = ((ce_goal + self.clock_w * ce_time) * w).sum() / w.sum().clamp(min=1e-9)
        return loss

    # -- training --------------------------------------------------------------------------
    def fit(self, days: Sequence[Sequence[SegmentToken]], weights: Sequence[float]) -> TrainReport:
        """Train on one token sequence per day (in day order) with per-day weights."""
        torch = _torch()
        t_start = time.perf_counter()
        pairs = [(s, float(w)) for s, w in zip(days, weights) if len(s)]
        self._cache.clear()
        if not pairs:
            self.report = TrainReport(0, 0, float("nan"), None, 0.0, 0)
            return self.report
        n_val = self.val_days if len(pairs) >= self.val_days + 3 else 0
        train, val = pairs[: len(pairs) - n_val], pairs[len(pairs) - n_val:]
        gen = torch.Generator().manual_seed(self.seed)
        torch.manual_seed(self.seed)
        opt = torch.optim.Adam(self.net.parameters(), lr=self.lr)
        val_batch = self._batch([s for s, _ in val]) if val else None
        val_w = torch.tensor([w for _, w in val], dtype=torch.float32) if val else None
        best_state, best_val, best_epoch, bad = None, math.inf, 0, 0
        train_loss = math.nan
        epochs = 0
        patience = self.warm_patience if self.warm else self.patience
        fixed_epochs = max(1, min(self.max_epochs, 2 * patience)) if not val else self.max_epochs
        train_tokens = [self._day_tokens(s) for s, _ in train]  # once, not every epoch
        for epoch in range(fixed_epochs):
            epochs = epoch + 1
            self.net.train()
            order = torch.randperm(len(train), generator=gen).tolist()
            tot, cnt = 0.0, 0
            for i in range(0, len(order), self.batch_days):
                idx = order[i: i + self.batch_days]
                chunk = [train[j] for j in idx]
                batch = self._batch([s for s, _ in chunk], [train_tokens[j] for j in idx])
                w = torch.tensor([wt for _, wt in chunk], dtype=torch.float32)
                opt.zero_grad()
                loss = self._loss(batch, w)
                loss.backward()
                torch.nn.utils.clip_grad_norm_(self.net.parameters(), 1.0)
                opt.step()
                tot += loss.item() * len(chunk)
                cnt += len(chunk)
            train_loss = tot / max(cnt, 1)
            if val_batch is None:
                continue
            self.net.eval()
            with torch.no_grad():
                vl = self._loss(val_batch, val_w).item()
            if vl < best_val - 1e-6:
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

    # -- prediction ------------------------------------------------------------------------
    def predict(self, history: Sequence[SegmentToken]) -> tuple[np.ndarray, np.ndarray, float]:
        """P(next goal) [G], P(start tick | goal) [G, ticks] and P(no more goals today) after ``history``."""
        key = tuple(history)
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        torch = _torch()
        with torch.no_grad():
            if history:
                g, f = self._tokens(history)
                tok_goal = torch.tensor(g[None])
                tok_time = torch.tensor(f[None])
            else:
                tok_goal = torch.zeros((1, 0), dtype=torch.int64)
                tok_time = torch.zeros((1, 0, self.n_time * 2 + 1))
            pad = torch.zeros((1, len(history) + 1), dtype=torch.bool)
            h, names, goal_logits = self.net(self.emb, tok_goal, tok_time, pad)
            last = h[:, -1]  # [1, d]
            p_all = torch.softmax(goal_logits[0, -1], dim=-1).numpy().astype(np.float64)
            p_tick = torch.softmax(self.net.time_logits(last, names, self.tick_feats)[0], dim=-1).numpy()
        out = (p_all[: self.G], p_tick.astype(np.float64), float(p_all[self.G]))
        if len(self._cache) > 4096:
            self._cache.clear()
        self._cache[key] = out
        return out

    def upcoming(self, history: Sequence[SegmentToken], t: int, horizon: int, min_conf: float, discount: float,
                 max_goals: int, durations: np.ndarray, exclude: set[int] = frozenset()) -> list[FutureGoal]:
        """Goals expected to start in ``[t, t + horizon]``, chained greedily.

        The prediction is conditioned on the next goal not having started before ``t``:
        ``P(g | not yet) ∝ P(g) P(start >= t | g)`` (the end of the day is always "not yet");
        the most probable goal to start within the horizon is kept when ``P(g | not yet)``
        reaches ``min_conf``, with probability ``P(g | not yet) P(start <= t + horizon | ...)``.
        """
        out: list[FutureGoal] = []
        hist = list(history)
        now, end = float(t), float(t + horizon)
        scale = 1.0
        for rank in range(max_goals):
            p_goal, p_tick, p_end = self.predict(hist)
            k_now = self._tick_index(now)
            k_end = self._tick_index(end)
            after = p_tick[:, k_now:].sum(axis=1)  # P(start >= now | g)
            within = p_tick[:, k_now: k_end + 1].sum(axis=1)
            p_not_yet = p_goal * after
            z = p_not_yet.sum() + p_end
            if z <= 0:
                break
            p_cond = p_not_yet / z
            in_h = np.where(after > 0, within / np.maximum(after, 1e-12), 0.0)
            score = p_cond * in_h
            for g in exclude:
                if 0 <= g < len(score):
                    score[g] = 0.0
            g = int(np.argmax(score))
            if p_cond[g] < min_conf or score[g] <= 0:
                break
            dist = p_tick[g, k_now: k_end + 1]
            start = float(np.dot(self.ticks[k_now: k_end + 1], dist) / max(dist.sum(), 1e-12))
            out.append(FutureGoal(g, float(scale * score[g]), start, rank))
            scale *= discount
            dur = float(durations[g]) if g < len(durations) else 0.0
            hist.append((g, int(round(start)), int(round(start + dur))))
            now = start + max(dur, self.dt)
            if now > end:
                break
        return out

    def next_goals(self, history: Sequence[SegmentToken], t: int, horizon: int, min_conf: float,
                   exclude: set[int] = frozenset()) -> list[FutureGoal]:
        """Goals to prepare by the reference harness's rule (``upcoming=reference``): one step ahead only.

        ``P(g)`` is the transformer's probability that the next goal is ``g`` given that there is one (its
        end-of-day mass left out: the reference's model has no end class, it is trained only on positions
        that have a next activity). Every goal with ``P(g) >= min_conf`` whose expected start
        ``E[start | start >= t, g]`` (over every tick of the day from ``t`` on, not only the horizon's) is
        at most ``horizon`` minutes away is kept, with weight ``P(g)`` (the reference's ``prep_discount`` is 1),
        starting then; past the
        day's last tick the start is ``t``. In order of ``P(g)``, all of rank 0.
        """
        p_goal, p_tick, _ = self.predict(list(history))
        tot = float(p_goal.sum())
        if tot <= 0:
            return []
        p = p_goal / tot
        future = self.ticks >= t
        out: list[FutureGoal] = []
        for g in np.argsort(-p, kind="stable"):
            g = int(g)
            if p[g] < min_conf:
                break
            if g in exclude:
                continue
            if future.any():
                w = p_tick[g, future]
                start = float(np.dot(self.ticks[future], w) / max(float(w.sum()), 1e-9))
            else:
                start = float(t)
            if start - t > horizon:
                continue
            out.append(FutureGoal(g, float(p[g]), max(start, float(t)), 0))
        return out
