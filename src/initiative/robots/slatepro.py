"""SLaTe-PRO (Patel, Prakash, Chernova, CoRL 2023), reimplemented from its description (notes/slatepro.md).

Model (one day = a sequence of 10-minute transitions; latents are 16-d unit vectors):

* **transition encoder**: a token per movable object [class, class of its parent before, after]
  -> MLP (3F -> 148 -> 16) -> set encoder conditioned on the time of the transition -> max-pool
  -> ``zg``. ``encoder=transformer`` is the paper's set encoder (1 self-attention layer, then 3
  decoder layers attending to the time vector); the default ``deepsets`` adds the time vector
  and applies a per-token MLP before the max-pool (see "simplifications" below).
* **activity encoder** (optional, ``activity``): linear one-hot -> 16, fused ``z = unit(zg + za)``;
  with an activity decoder 16 -> 16 -> A. Only on the privileged offline path: the closed loop
  never shows activity labels to a robot, so there ``z = zg``.
* **graph translator decoder** (:class:`~initiative.robots.graphnet.GraphTranslator`) decodes the
  next arrangement from the current one and a latent.
* **causal latent predictor**: a causal transformer (1 layer, 2 heads) over the day's latents,
  each with the time vector of its tick added; position u predicts the latent of u+1.
* **losses**: object auto-encoding (decode transition u from its own latent), latent prediction
  and a 6-deep latent overshoot (InfoNCE, temperature 1, weights 0.9^i), object prediction
  (decode the next arrangement from the predicted latent); with activities also the activity
  auto-encoding, the two cross terms and the activity prediction term.
* **roll-out**: from the observed day so far, predict latents 1..H steps ahead by re-feeding the
  whole predicted sequence, decode each step from the previous step's *soft* arrangement.
  Confidence and destination follow SLaTe-PRO's rule (:meth:`Rollout.relocations`).

Closed loop: "executes predicted user relocations over a predictive window above a confidence
threshold": every object whose first predicted relocation within ``horizon`` ticks (default 6
= 60 min) has confidence above ``threshold`` (default 0.5) is moved there now.

Simplifications, all for training speed on a CPU (SLaTe-PRO's own code needs ~16 s per training
day-step here and hundreds of epochs), each switchable back: the set encoder (``encoder``),
feed-forward width 64 instead of PyTorch's default 2048 (``ff``), tokens for movable objects
only (static nodes give the same token at every tick), candidate destinations = locations seen
(``candidates``), mini-batches of 4 days (SLaTe-PRO's 1 with activity input) with early stopping on a validation split
(``batch_days``, ``patience``); a start-of-day transition (no change, 06:00) is prepended so the
model can predict from the first tick; the inert latent-similarity loss is left out.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, Mapping, Sequence

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F
from torch.optim.swa_utils import AveragedModel, get_ema_multi_avg_fn

from ..errors import UsageError
from .base import RobotContext
from .graphnet import (GraphSpace, GraphTranslator, argmax_per_object, early_stopping_fit, pair_nll, set_torch_threads,
                       sine_time, unit)
from .predict import CheckpointConfig, DayTrace, PredictiveRobot, Rollout, check_training_ranges, parse_options

UNKNOWN = -1  # activity id of masked / unknown ticks (ignored by every activity loss)


# ``--robot-opt preset=NAME``: the values a preset changes from the dataclass defaults (as GAP's PRESETS).
# "harness" is the reference harness's scripted-user SLaTe-PRO cell (Maithili/GAP at commit
# 1e223a6e35be, agents/robot_policy_slatepro.py; docs/baselines-harness.md maps each value).
PRESETS: dict[str, dict[str, Any]] = {
    "shipped": {},
    "harness": {
        "fresh": True,  # train() builds a new model every round (_load_model_only_cfg: no weights are loaded)
        "max_epochs": 450,  # up to 450 epochs ...
        "patience": 40,  # ... with early-stopping patience 40
        "horizon": 1,  # look1
        "threshold": 0.0,  # confidence >= 0.0: every candidate (ours acts strictly above 0.0: the same moves)
        # "emit every valid relocation": max_moves stays unset (the loop's cap; the paper protocol's loop has none)
        "activity_input": True,  # world_state['activity'] in training and at act time: PRIVILEGED
    },
}


@dataclass
class SlateProConfig(CheckpointConfig):
    PRESETS: ClassVar[Mapping[str, Mapping[str, Any]]] = PRESETS
    preset: str = "shipped"  # which preset the other values started from (PRESETS)
    encoder: str = "deepsets"  # or "transformer" (the paper's: 1 encoder + 3 decoder layers)
    ff: int = 64  # feed-forward width of the transformer layers (PyTorch's default, used by SLaTe-PRO: 2048)
    token_hidden: int = 148
    latent: int = 16
    overshoot: int = 6
    candidates: str = "observed"  # or "all": every node but the object itself is a possible parent
    # the decoder's edge-importance pass sees the latent, as in SLaTe-PRO's decoder; off (ours, for speed):
    # everything but the decoder's last layer is computed once per arrangement, for all latents decoded from it
    importance_context: bool = False
    features: str = "class"  # node features: one-hot "class" (as SLaTe-PRO) or "node" identity
    activity: bool = True  # use activity labels when (and only when) the privileged offline path gives them
    activity_dropout: float = 0.2
    lr: float = 1e-2
    # days per optimizer step; 0 = auto: 4 without activity input (closed loop, and the speed budget), 1 with
    # it, SLaTe-PRO's own (chosen on held-out training days of A-C, docs/baselines.md "Seventh round")
    batch_days: int = 0
    # 0 = auto: 120 without activity input, 200 with (a cap: early stopping normally ends training first)
    max_epochs: int = 0
    patience: int = 0  # 0 = auto: 15 epochs without activity input, 30 with
    # >0: halve the learning rate after this many epochs without improvement; 0 = off; -1 = auto: off without
    # activity input, 8 with it (chosen on held-out training days, docs/baselines.md "Fourth round")
    lr_patience: int = -1
    warm_epochs: int = 5  # closed-loop retraining continues from the previous weights
    warm_patience: int = 2
    val_days: int = 5
    # early stopping: one-tick relocation F1 ("f1"), SLaTe-PRO's "moved_accuracy", or the 30-min sliding-window F1
    # of full roll-outs ("window"); "auto" = f1 without activity input, window with it
    es_metric: str = "auto"
    # >0: select (early-stop on and keep) an exponential moving average of the weights, updated after
    # every optimizer step with this decay, instead of the raw weights of one epoch (less of a noise peak)
    ema: float = 0.0
    compare_raw: bool = False  # with ema: also log the raw weights' validation score on the same run (diagnostic)
    # after early stopping, retrain from the initial weights on all days (the validation days too) for the
    # number of epochs early stopping selected: the newest days are then learnt from, not only used to select
    refit: bool = False
    # every retraining starts from fresh weights with the full schedule (max_epochs, patience), as the reference
    # harness's SLaTe-PRO does; false (ours): the first fit from scratch, then warm_epochs from the last weights
    fresh: bool = False
    # closed loop: feed the data set's activity label of every tick in training and at act time. PRIVILEGED
    # (no robot of ours sees labels in the closed loop); marked so in robot_report and every table
    activity_input: bool = False
    # a windowed retraining (train_window shorter than the days seen) keeps only the window's (object,
    # destination) pairs as candidates; inactive while the window holds every day (every run up to 75 days)
    window_candidates: bool = True
    threads: int = 1

    def check(self) -> None:
        if self.encoder not in ("deepsets", "transformer"):
            raise UsageError(f"slatepro: encoder must be deepsets or transformer, not {self.encoder!r}")
        if self.candidates not in ("observed", "all"):
            raise UsageError(f"slatepro: candidates must be observed or all, not {self.candidates!r}")
        if self.features not in ("class", "node"):
            raise UsageError(f"slatepro: features must be class or node, not {self.features!r}")
        if self.es_metric not in ("auto", "f1", "moved_accuracy", "window"):
            raise UsageError(f"slatepro: es_metric must be auto, f1, moved_accuracy or window, not {self.es_metric!r}")
        if self.horizon < 1 or self.latent < 4 or self.latent % 2:
            raise UsageError("slatepro: horizon must be >= 1 and latent an even number >= 4 "
                             "(the latent predictor has 2 attention heads)")
        check_training_ranges(self, "slatepro", ("token_hidden", "ff", "warm_epochs"),
                              ("val_days", "warm_patience", "overshoot", "threads"))
        if not 0.0 <= self.activity_dropout < 1.0:
            raise UsageError(f"slatepro option activity_dropout={self.activity_dropout!r}: must be in [0, 1)")
        for name, low in (("max_epochs", 0), ("patience", 0), ("lr_patience", -1)):
            if getattr(self, name) < low:
                raise UsageError(f"slatepro option {name}={getattr(self, name)!r}: must be >= {low} "
                                 f"({low} = auto, set by the activity input)")
        if self.batch_days < 0:
            raise UsageError(f"slatepro option batch_days={self.batch_days!r}: must be >= 1 day, or 0 = auto")
        if not 0.0 <= self.ema < 1.0:
            raise UsageError(f"slatepro option ema={self.ema!r}: must be a decay in [0, 1) (0 = off)")
        if self.compare_raw and self.ema == 0.0:
            raise UsageError("slatepro option compare_raw=true: needs ema > 0")
        if self.refit and self.ema > 0:
            raise UsageError("slatepro option refit=true: not with ema (the refit replays raw weights)")


class SlateProNet(nn.Module):
    def __init__(self, n_feat: int, n_obj: int, cfg: SlateProConfig, n_activities: int = 32):
        super().__init__()
        d, hdim = cfg.latent, cfg.token_hidden
        self.cfg = cfg
        self.tok_self = nn.Embedding(n_feat, hdim)
        self.tok_from = nn.Embedding(n_feat, hdim)
        self.tok_to = nn.Embedding(n_feat, hdim)
        self.tok_out = nn.Linear(hdim, d)
        if cfg.encoder == "transformer":
            self.set_enc = nn.TransformerEncoder(
                nn.TransformerEncoderLayer(d, 2, cfg.ff, 0.3, batch_first=True), 1, enable_nested_tensor=False)
            self.set_dec = nn.TransformerDecoder(nn.TransformerDecoderLayer(d, 2, cfg.ff, 0.3, batch_first=True), 3)
        else:
            self.set_time = nn.Linear(d, d)
            self.set_mlp = nn.Sequential(nn.ReLU(), nn.Linear(d, d))
        self.n_activities = n_activities
        self.act_enc = nn.Linear(n_activities, d, bias=False)
        self.act_dec = nn.Sequential(nn.Linear(d, d), nn.ReLU(), nn.Linear(d, n_activities))
        self.predictor = nn.TransformerEncoder(
            nn.TransformerEncoderLayer(d, 2, cfg.ff, 0.1, batch_first=True), 1, enable_nested_tensor=False)
        self.decoder = GraphTranslator(n_feat, context=d, importance_context=cfg.importance_context)
        self._masks: dict[int, torch.Tensor] = {}  # causal masks by length (constants, not state)

    def encode(self, space: GraphSpace, prev: torch.Tensor, cur: torch.Tensor, tvec: torch.Tensor) -> torch.Tensor:
        """Transition latents: [B, O] parent node indices before and after, [B, d] time -> [B, d].

        A token depends only on (object, parent before, parent after), and few such triples
        occur, so the token MLP runs once per distinct triple (same result, much less work)."""
        B, O = prev.shape
        N = space.N
        key = (torch.arange(O)[None, :] * N + prev) * N + cur
        uniq, inv = torch.unique(key, return_inverse=True)
        obj, frm, to = uniq // (N * N), (uniq // N) % N, uniq % N
        f = space.feat
        tok = self.tok_out(torch.relu(self.tok_self(f[space.obj_node[obj]]) + self.tok_from(f[frm]) + self.tok_to(f[to])))
        tok = tok[inv]  # [B, O, d]
        if self.cfg.encoder == "transformer":
            x = self.set_dec(self.set_enc(tok), tvec[:, None, :])
        else:
            x = self.set_mlp(tok + self.set_time(tvec)[:, None, :])
        return unit(x.max(dim=1).values)

    def encode_activity(self, ids: torch.Tensor, drop: float = 0.0) -> torch.Tensor:
        """[...] activity ids (UNKNOWN = none) -> [..., d]; masked ticks give the zero vector."""
        oh = F.one_hot(ids.clamp_min(0), self.n_activities).float() * (ids >= 0).float()[..., None]
        if drop > 0 and self.training:
            oh = oh * (torch.rand(ids.shape) >= drop).float()[..., None]
        return unit(self.act_enc(oh))

    def predict_next(self, z: torch.Tensor, tvec: torch.Tensor) -> torch.Tensor:
        """[B, L, d] latents (+ their ticks' time vectors) -> [B, L, d]: position u predicts u+1."""
        L = z.shape[1]
        mask = self._masks.get(L)
        if mask is None:
            with torch.inference_mode(False):  # a roll-out may build it; training uses it too
                mask = self._masks[L] = torch.triu(torch.full((L, L), float("-inf")), diagonal=1)
        # the layers called as nn.TransformerEncoder would call them (no nested tensors, no final
        # norm), without its per-call mask checks: the closed loop makes ~45,000 calls per run
        x = z + tvec
        for layer in self.predictor.layers:
            x = encoder_layer(layer, x, mask)
        return unit(x)


def encoder_layer(layer: nn.TransformerEncoderLayer, x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """``layer(x, src_mask=mask, is_causal=True)`` for a causal float ``mask`` [L, L].

    In eval mode without autograd that call ends in one fused kernel (the layer's "fast path"),
    after eligibility checks (a walk over the submodules for hooks, two mask conversions) that cost
    more than the kernel itself on 16-d latents; the roll-outs call it here directly, with the
    arguments the layer would pass (torch is pinned exactly; a test checks the two agree bit for
    bit). Training, anything with autograd on, and a user who switched PyTorch's fast path off
    (``torch.backends.mha.set_fastpath_enabled(False)``) go through the layer."""
    if layer.training or torch.is_grad_enabled() or not torch.backends.mha.get_fastpath_enabled():
        return layer(x, src_mask=mask, is_causal=True)
    sa = layer.self_attn
    B, L = x.shape[:2]
    return torch._transformer_encoder_layer_fwd(
        x, sa.embed_dim, sa.num_heads, sa.in_proj_weight, sa.in_proj_bias, sa.out_proj.weight, sa.out_proj.bias,
        layer.activation_relu_or_gelu == 2, layer.norm_first, layer.norm1.eps, layer.norm1.weight, layer.norm1.bias,
        layer.norm2.weight, layer.norm2.bias, layer.linear1.weight, layer.linear1.bias, layer.linear2.weight,
        layer.linear2.bias, mask.view(1, 1, L, L).expand(B, sa.num_heads, -1, -1), 2)


def info_nce(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Symmetric InfoNCE over the ticks of each day, temperature 1; [B, n, d] each."""
    n = pred.shape[1]
    if n < 2:
        return pred.new_zeros(())
    logits = pred @ target.transpose(1, 2)  # [B, n, n]
    labels = torch.arange(n).expand(pred.shape[0], n)
    return 0.5 * (F.cross_entropy(logits.transpose(1, 2), labels) + F.cross_entropy(logits, labels))


class SlateProRobot(PredictiveRobot):
    name = "slatepro"
    accepts_activity_labels = True
    architecture_fields = ("encoder", "ff", "token_hidden", "latent", "features", "importance_context")

    def __init__(self, ctx: RobotContext):
        super().__init__(ctx)
        self.cfg = self.act_cfg = parse_options(SlateProConfig, ctx.options, self.name)
        set_torch_threads(self.cfg.threads)
        self.space = GraphSpace(ctx.household, self.cfg.candidates, self.cfg.features)
        torch.manual_seed(ctx.seed)
        self.net = SlateProNet(self.space.n_feat, self.space.O, self.cfg)
        self.minutes = np.array(list(ctx.household.ticks), dtype=np.float32)
        self.K = len(self.minutes)
        extra = self.minutes[-1] + ctx.household.dt * np.arange(1, self.cfg.overshoot + self.cfg.horizon + 40)
        self.tv = sine_time(np.concatenate([self.minutes, extra]), self.cfg.latent)  # [K + extra, d]
        self.activity_ids: dict[str, int] = {}
        self.uses_activity = False
        self.train_log: list[dict] = []
        self._lat_day = None
        self._lat: list[torch.Tensor] = []
        self._lr: float | None = None
        if self.cfg.activity_input:
            if ctx.privileged_days is None:
                raise UsageError("slatepro option activity_input=true needs the data set's activity labels, which only "
                                 "the experiment runner provides (privileged_days); it is privileged")
            for d in ctx.privileged_days:
                self.give_privileged_activity(d.index, d.activity)
        if self.cfg.checkpoint:
            self.load_checkpoint(self.cfg.checkpoint)

    @property
    def privileged(self) -> bool:
        """True when the closed loop hands this robot the data set's activity labels (``activity_input``)."""
        return self.cfg.activity_input

    # -- checkpoints ------------------------------------------------------------------------
    def checkpoint_state(self) -> dict[str, Any]:
        return {"net": self.net.state_dict(), "candidates": [sorted(c) for c in self.space.cands],
                "activity_ids": dict(self.activity_ids), "uses_activity": self.uses_activity,
                "lr": self._lr or 0.0, "training": self.train_log}

    def load_checkpoint_state(self, state: Any) -> None:
        self.net.load_state_dict(state["net"])
        self.space.restore(state["candidates"])
        self.activity_ids = {str(k): int(v) for k, v in state["activity_ids"].items()}
        self.uses_activity = bool(state["uses_activity"])
        self.train_log = list(state.get("training", []))
        self._lr = float(state.get("lr") or 0.0) or None
        self.net.eval()

    # -- data -----------------------------------------------------------------------------
    def _act_ids(self, labels: Sequence[str] | None) -> torch.Tensor:
        if labels is None:
            return torch.full((self.K,), UNKNOWN, dtype=torch.long)
        out = []
        for a in labels[: self.K]:
            if a in ("", "unknown"):
                out.append(UNKNOWN)
                continue
            if a not in self.activity_ids:
                if len(self.activity_ids) >= self.net.n_activities:
                    raise UsageError(f"slatepro: more than {self.net.n_activities} activity labels")
                self.activity_ids[a] = len(self.activity_ids)
            out.append(self.activity_ids[a])
        out += [UNKNOWN] * (self.K - len(out))
        return torch.tensor(out, dtype=torch.long)

    def _tensors(self, traces: Sequence[DayTrace]) -> tuple[torch.Tensor, torch.Tensor]:
        for tr in traces:
            self.space.add(tr.parents)
        idx = torch.stack([self.space.to_index(tr.parents) for tr in traces])  # [D, K, O]
        acts = torch.stack([self._act_ids(tr.activity if self.uses_activity else None) for tr in traces])
        return idx, acts

    # -- training -------------------------------------------------------------------------
    def _forward_losses(self, idx: torch.Tensor, acts: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Losses of a batch of days. idx [B, K, O] parent node indices, acts [B, K] activity ids.

        Latent u encodes the transition into tick u (u = 0 is the start-of-day transition).
        The object terms all decode the arrangement at tick v+1 from the one at tick v: the
        auto-encoding term from latent v+1, the prediction term from the latent predicted at v
        (and, with activities, the cross and combined terms); so they share one decoder call.
        Returns (total loss, next-step probabilities [B, K-1, Po], next-step targets [B, K-1, O])."""
        net, sp, cfg = self.net, self.space, self.cfg
        B, K, O = idx.shape
        prev = torch.cat([idx[:, :1], idx[:, :-1]], dim=1)
        tv = self.tv[:K].expand(B, K, -1)
        zg = net.encode(sp, prev.reshape(B * K, O), idx.reshape(B * K, O), tv.reshape(B * K, -1)).view(B, K, -1)
        use_act = self.uses_activity and bool((acts >= 0).any())
        # the transition into tick u happens during the activity labelled at tick u-1
        act_prev = torch.cat([torch.full((B, 1), UNKNOWN, dtype=torch.long), acts[:, :-1]], dim=1)
        if use_act:
            za = net.encode_activity(act_prev, cfg.activity_dropout)
            z = unit(zg + za)
        else:
            z = zg
        # latent prediction and overshoot
        z1 = net.predict_next(z, tv)
        loss = info_nce(z1[:, :-1], z[:, 1:])
        zs = z1
        for i in range(cfg.overshoot):
            if K - i - 2 < 2:
                break
            zs = net.predict_next(zs, self.tv[1 + i:K + 1 + i].expand(B, K, -1))
            loss = loss + (0.9 ** i) * info_nce(zs[:, :K - i - 2], z[:, i + 2:])
        # object decoding, arrangement v -> v+1
        ctxs = [zg[:, 1:], z1[:, :-1]]
        if use_act:
            ctxs += [za[:, 1:], z[:, 1:]]
        G = len(ctxs)
        contexts = torch.stack(ctxs, dim=2).reshape(B * (K - 1), G, -1)
        e = sp.one_hot(idx[:, :-1]).reshape(B * (K - 1), -1)
        probs = net.decoder(sp, contexts, e, binary=True)  # [B(K-1), G, Po]
        tgt = sp.target_pairs(idx[:, 1:]).reshape(B * (K - 1), 1, O).expand(-1, G, -1)
        loss = loss + G * pair_nll(probs.reshape(B * (K - 1) * G, -1), tgt.reshape(B * (K - 1) * G, O))
        if use_act:
            a_tgt = act_prev.reshape(-1)
            for lat in (za, zg, z):  # activity auto-encoding, cross and combined terms
                loss = loss + _masked_ce(net.act_dec(lat.reshape(B * K, -1)), a_tgt)
            loss = loss + _masked_ce(net.act_dec(z1[:, :-1].reshape(B * (K - 1), -1)), acts[:, :-1].reshape(-1))
        return loss, probs[:, 1].reshape(B, K - 1, -1), idx[:, 1:]

    @property
    def es_metric(self) -> str:
        """The early-stopping metric in use. The activity-input variant stops on the 30-min window F1:
        its one-tick F1 says nothing about what the activity adds further ahead, which is where it helps."""
        if self.cfg.es_metric == "auto":
            return "window" if self.uses_activity else "f1"
        return self.cfg.es_metric

    @property
    def batch_days(self) -> int:
        """Days per optimizer step in use (``batch_days=0``: 1 with activity input, 4 without)."""
        return self.cfg.batch_days or (1 if self.uses_activity else 4)

    def schedule(self) -> tuple[int, int, int]:
        """(max_epochs, patience, lr_patience) of a training from scratch, the auto values resolved: with
        activity input a plateau schedule (halve the rate after 8 epochs without improvement, patience 30,
        cap 200), without it a constant rate (patience 15, cap 120, the 3-minute budget's setting)."""
        c, act = self.cfg, self.uses_activity
        lr_patience = c.lr_patience if c.lr_patience >= 0 else (8 if act else 0)
        schedule = (c.max_epochs or (200 if act else 120), c.patience or (30 if act else 15), lr_patience)
        if lr_patience and (c.compare_raw or c.refit):
            raise UsageError(f"slatepro option {'compare_raw' if c.compare_raw else 'refit'}=true needs a constant "
                             f"learning rate: add lr_patience=0 (the default with activity input is {lr_patience})")
        return schedule

    def _validation_score(self, idx: torch.Tensor, acts: torch.Tensor) -> tuple[float, float]:
        """Early-stopping score from the teacher-forced one-step predictions of the validation days.

        ``moved_accuracy`` is SLaTe-PRO's (destination accuracy on objects that really moved); it
        ignores false alarms, so with our short training it picks move-happy early epochs. The
        default ``f1`` is the one-tick relocation F1 (the sliding-window metric at w = 1); ``window``
        (the activity variant's default) scores full roll-outs at the 30-min window instead."""
        self.net.eval()
        hit = tot = tp = fp = fn = 0
        total_loss = 0.0
        bd = self.batch_days
        with torch.no_grad():
            for b in range(0, idx.shape[0], bd):
                loss, probs, nxt = self._forward_losses(idx[b:b + bd], acts[b:b + bd])
                total_loss += float(loss) * len(nxt)
                cur = idx[b:b + bd, :-1]
                B, T = probs.shape[:2]
                pred = argmax_per_object(self.space, probs.reshape(B * T, -1))[0].view(B, T, -1)
                moved, said = nxt != cur, pred != cur
                hit += int((pred[moved] == nxt[moved]).sum())
                tot += int(moved.sum())
                right = pred == nxt
                tp += int((said & moved & right).sum())
                fp += int((said & ~right).sum())
                fn += int((moved & ~right).sum())
        tie = -total_loss / max(idx.shape[0], 1)  # breaks ties (e.g. while nothing is predicted yet)
        if self.cfg.es_metric == "moved_accuracy":
            return (hit / tot if tot else 0.0, tie)
        if self.es_metric == "window":
            return (self._validation_window_f1(idx, acts), tie)
        return (2 * tp / (2 * tp + fp + fn) if tp else 0.0, tie)

    @torch.no_grad()
    def _validation_window_f1(self, idx: torch.Tensor, acts: torch.Tensor, window: int = 3) -> float:
        """SLaTe-PRO's sliding-window F1 (30-min window) of full roll-outs on the validation days.

        All anchors of a day are rolled out at once (the predictor is causal, so position c of
        the re-fed sequence is exactly the roll-out from tick c that :meth:`rollout` makes);
        anchors, horizon and counting are those of the offline evaluation."""
        from ..metrics import window_counts

        net, sp = self.net, self.space
        H = max(self.cfg.horizon, window)
        B, K, O = idx.shape
        if K - 1 - H < 1:
            return 0.0
        prev = torch.cat([idx[:, :1], idx[:, :-1]], dim=1)
        tv = self.tv[:K].expand(B, K, -1)
        z = net.encode(sp, prev.reshape(B * K, O), idx.reshape(B * K, O), tv.reshape(B * K, -1)).view(B, K, -1)
        if self.uses_activity and bool((acts >= 0).any()):
            act_prev = torch.cat([torch.full((B, 1), UNKNOWN, dtype=torch.long), acts[:, :-1]], dim=1)
            z = unit(z + net.encode_activity(act_prev))
        e = sp.one_hot(idx.reshape(B * K, O))
        steps = []
        for s in range(H):
            z = net.predict_next(z, self.tv[s:K + s].expand(B, K, -1))
            probs = net.decoder(sp, z.reshape(B * K, -1), e)
            steps.append(argmax_per_object(sp, probs)[0].view(B, K, O))
            e = probs
        pred = torch.stack(steps, dim=2)  # [B, K, H, O]: parents after ticks c+1..c+H, from anchor c
        tp = fp = fn = 0
        anchors = torch.arange(1, K - H)
        for b in range(B):
            truth = torch.stack([idx[b, anchors + 1 + s] for s in range(H)], dim=1)
            c = window_counts(idx[b, anchors].numpy(), pred[b, anchors].numpy(), truth.numpy())
            tp, fp, fn = tp + int(c["tp"][window - 1]), fp + int(c["fp"][window - 1]), fn + int(c["fn"][window - 1])
        return 2 * tp / (2 * tp + fp + fn) if tp else 0.0

    def fit(self, traces: Sequence[DayTrace], warm: bool) -> None:
        cfg = self.cfg
        set_torch_threads(cfg.threads)
        if cfg.window_candidates and len(traces) < len(self.traces):
            # a windowed retraining: the candidate space is the window's pairs only (and where every object is
            # now), not every pair ever seen, so the cost of a round stops growing with the whole history
            self.space.keep_only([tr.parents for tr in traces] + [self.traces[-1].parents[-1:]])
        if cfg.fresh and warm:
            torch.manual_seed(self.ctx.seed * 1000 + len(self.traces))
            self.net = SlateProNet(self.space.n_feat, self.space.O, self.cfg)
            self._lr = None
            warm = False
        self.uses_activity = cfg.activity and any(tr.activity is not None for tr in traces)
        max_epochs, patience, lr_patience = self.schedule()  # before any work: a conflict is a one-line error
        idx, acts = self._tensors(traces)
        D = idx.shape[0]
        n_val = min(cfg.val_days, max(1, D // 13)) if D > 1 else 0
        tr_idx, tr_act = idx[: D - n_val], acts[: D - n_val]
        va_idx, va_act = (idx[D - n_val:], acts[D - n_val:]) if n_val else (tr_idx, tr_act)
        gen = torch.Generator().manual_seed(self.ctx.seed * 1000 + len(traces))
        torch.manual_seed(self.ctx.seed * 1000 + len(traces))
        # a warm retraining continues at the learning rate the previous round settled at
        opt = torch.optim.Adam(self.net.parameters(), lr=self._lr if warm and self._lr else cfg.lr)

        ema = (AveragedModel(self.net, multi_avg_fn=get_ema_multi_avg_fn(cfg.ema)) if cfg.ema > 0 else None)

        def epoch(days_idx: torch.Tensor = tr_idx, days_act: torch.Tensor = tr_act) -> float:
            self.net.train()
            order = torch.randperm(days_idx.shape[0], generator=gen)
            total = 0.0
            for b in range(0, len(order), self.batch_days):
                sel = order[b:b + self.batch_days]
                loss, _, _ = self._forward_losses(days_idx[sel], days_act[sel])
                opt.zero_grad()
                loss.backward()
                opt.step()
                if ema is not None:
                    ema.update_parameters(self.net)
                total += float(loss.detach()) * len(sel)
            return total / max(len(order), 1)

        def raw_score() -> tuple[float, float]:
            return self._validation_score(va_idx, va_act)

        if ema is None:
            selected_score, selected_state = raw_score, self.net.state_dict
        else:
            def selected_state() -> dict[str, torch.Tensor]:
                return ema.module.state_dict()

            def selected_score() -> tuple[float, float]:
                """The averaged weights' score: swapped into the net for validation, then swapped back."""
                raw = {k: v.clone() for k, v in self.net.state_dict().items()}
                self.net.load_state_dict(ema.module.state_dict())
                try:
                    return raw_score()
                finally:
                    self.net.load_state_dict(raw)

        log = early_stopping_fit(epoch, selected_score, selected_state,
                                 self.net.load_state_dict, cfg.warm_epochs if warm else max_epochs,
                                 cfg.warm_patience if warm else patience,
                                 optimizer=opt, lr_patience=0 if warm else lr_patience,
                                 monitor=raw_score if cfg.compare_raw else None)
        if cfg.refit and not warm and n_val and log["best_epoch"]:
            torch.manual_seed(self.ctx.seed)  # the very initial weights of the constructor
            self.net = SlateProNet(self.space.n_feat, self.space.O, self.cfg)
            opt = torch.optim.Adam(self.net.parameters(), lr=cfg.lr)
            losses = [epoch(idx, acts) for _ in range(log["best_epoch"])]
            log["refit"] = {"epochs": log["best_epoch"], "days": D, "final_loss": round(losses[-1], 5)}
        self._lr = float(opt.param_groups[0]["lr"])
        log.update({"days": D, "val_days": n_val, "warm": warm, "final_lr": self._lr, "es_metric": self.es_metric,
                    "batch_days": self.batch_days, "ema": cfg.ema, "max_epochs": max_epochs, "patience": patience,
                    "lr_patience": lr_patience})
        self.train_log.append(log)
        self.net.eval()
        self._lat_day = None

    # -- inference ------------------------------------------------------------------------
    def _latents(self, today: np.ndarray) -> torch.Tensor:
        """Latents of the day's transitions so far (cached: only new ticks are encoded)."""
        if self._lat_day != self._day:
            self._lat_day, self._lat = self._day, []
        k = today.shape[0]
        if len(self._lat) > k:
            self._lat = self._lat[:k]
        if len(self._lat) < k:
            start = len(self._lat)
            self.space.add(today[start:k])  # the earlier ticks were added when they were encoded
            lo = max(start - 1, 0)
            idx = self.space.to_index(today[lo:k])  # ticks lo..k-1
            prev = torch.cat([idx[:1], idx[:-1]])[start - lo:]
            cur = idx[start - lo:]
            zg = self.net.encode(self.space, prev, cur, self.tv[start:k])
            if self.uses_activity:
                labels = self._privileged_activity.get(self._day)
                ids = self._act_ids(labels)
                ids = torch.cat([torch.full((1,), UNKNOWN, dtype=torch.long), ids[:-1]])[start:k]
                zg = unit(zg + self.net.encode_activity(ids))
            self._lat.extend(zg)
        return torch.stack(self._lat)

    @torch.inference_mode()  # as no_grad, the same kernels, without autograd's per-tensor bookkeeping
    def rollout(self, t: int, today: np.ndarray, current: np.ndarray, horizon: int) -> Rollout:
        if self.net.training:  # eval() walks every submodule: once per fit, not once per tick
            self.net.eval()
        k = today.shape[0]  # ticks 0..k-1 observed; the current state is today[k-1]
        self.space.add(current[None])
        z = self._latents(today)[None]  # [1, k, d]
        e = self.space.one_hot(self.space.to_index(current)[None])
        parents, confs = [], []
        for s in range(horizon):
            z = self.net.predict_next(z, self.tv[s:k + s][None])
            probs = self.net.decoder(self.space, z[:, -1], e)
            p, c = argmax_per_object(self.space, probs)
            parents.append(p[0])
            confs.append(c[0])
            e = probs
        node_ids = np.array(self.space.node_ids)
        return Rollout(t, self.household.dt, self.objects, current, node_ids[torch.stack(parents).numpy()],
                       torch.stack(confs).numpy().astype(float))

    def report(self) -> dict[str, Any]:
        rep = super().report()
        rep.update({"variant": "slatepro+activity(privileged)" if self.uses_activity else "slatepro (no activity input)",
                    "privileged": bool(self.cfg.activity_input),
                    "parameters": sum(p.numel() for p in self.net.parameters()),
                    "candidates": sum(len(c) for c in self.space.cands),
                    "config": {k: v for k, v in self.cfg.__dict__.items()},
                    "training": self.train_log})
        return rep


def _masked_ce(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    keep = target >= 0
    if not bool(keep.any()):
        return logits.new_zeros(())
    return F.cross_entropy(logits[keep], target[keep])


def make(ctx: RobotContext) -> SlateProRobot:
    return SlateProRobot(ctx)
