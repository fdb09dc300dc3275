"""STREAK (Bartoli, Doğan, Leite, 2024/25), as far as its public description goes (notes §7).

"Predicts the next state using a Markovian model and uses continual learning to regularize
successive training rounds." We read that as (notes §7, [inferred]):

* **Markovian next-state predictor on the scene graph**: the graph translator of STOT
  (:class:`~initiative.robots.graphnet.GraphTranslator`) conditioned only on the time of the
  next tick: P(arrangement at t+1 | arrangement at t, time of t+1). Roll-outs feed the soft
  prediction back in, as STOT does.
* **continual learning**: each training round trains on the days observed since the previous
  round plus a *rehearsal buffer* (reservoir sample of ``buffer`` earlier transitions), with an
  EWC penalty ``lambda/2 * sum_i F_i (theta_i - theta*_i)^2`` anchoring the weights of the
  previous round by their (empirical, per-sample) Fisher information. Rounds warm-start from the
  previous weights (STREAK trains incrementally instead of retraining from scratch).

Closed loop: it acts on its next-state prediction (``horizon`` = 1 tick): every object predicted
to be elsewhere at the next tick with probability above ``threshold`` is moved there now.
The paper's safeguards for its LLM user (footnote): ``max_moves=2`` caps moves per tick and
``guard_children=true`` never places a node onto a node that has been seen inside/on it; no
robot ever proposes a move into the object's own current descendants. Both are off by default
(the paper used them for the LLM user only); reports say which were on.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any, ClassVar, Mapping, Sequence

import numpy as np
import torch

from ..errors import UsageError
from .base import RobotContext
from .graphnet import GraphSpace, GraphTranslator, argmax_per_object, early_stopping_fit, pair_nll, set_torch_threads, sine_time
from .predict import CheckpointConfig, DayTrace, PredictiveRobot, Rollout, check_training_ranges, parse_options


# ``--robot-opt preset=NAME``: the values a preset changes from the dataclass defaults (as GAP's PRESETS).
# "harness" is the reference harness's scripted-user STREAK cell (Maithili/GAP at commit
# 1e223a6e35be, folder `streak_noPrivilege_invban_cll2_warmup5_test0_every5_look3_threshold0.0_
# addedBad100`, agents/robot_policy_streak.py); docs/baselines-harness.md maps every value to its flag or file.
PRESETS: dict[str, dict[str, Any]] = {
    "shipped": {},
    "harness": {
        "threshold": 0.0,  # threshold0.0 (confidence_threshold; ours acts strictly above it, theirs at >=)
        "horizon": 3,  # look3 (lookahead_steps)
        # no per-tick cap (max_actions None): max_moves stays unset, i.e. the loop's cap, and the paper
        # protocol's loop has none (sim.protocols.tick_cap)
        "candidates": "all",  # any node is a destination (their softmax over every node but static rows)
        "guard_children": True,  # invban: the containment-ban mask (never X -> Y where Y was seen on/in X)
        "features": "node",  # node-identity features (nodes = eye(n))
        "hidden": 20,  # hidden_layer_size=20
        "cl": "l2",  # cll2: an L2 pull toward the previous round's weights
        "ewc_lambda": 200.0,  # the L2 variant's default lambda
        "buffer": 0,  # no rehearsal: each round trains on the new 5-day window only
        "round_days": 5,  # every5
        "early_stop": False,  # a fixed number of epochs, no validation split
        "max_epochs": 500,  # Lightning max_epochs=500 each round
        "warm_epochs": 500,
        "batch": 1,  # batch size 1
    },
}


@dataclass
class StreakConfig(CheckpointConfig):
    PRESETS: ClassVar[Mapping[str, Mapping[str, Any]]] = PRESETS
    preset: str = "shipped"  # which preset the other values started from (PRESETS)
    horizon: int = 1  # Markovian: act on the next state only
    ewc_lambda: float = 100.0
    fisher_samples: int = 256  # transitions used to estimate the Fisher information after each round
    buffer: int = 2000  # rehearsal buffer capacity, in transitions (about 18 days)
    candidates: str = "observed"
    features: str = "class"
    hidden: int = 8
    lr: float = 1e-2
    batch: int = 256  # transitions per step
    max_epochs: int = 200  # caps, not budgets: early stopping on the round's newest day ends each round
    patience: int = 5
    warm_epochs: int = 60
    warm_patience: int = 3
    round_days: int = 5  # new days per continual-learning round (0: all new days in one round)
    # continual learning: "ewc" (Fisher-weighted pull toward the previous round, ours) or "l2" (the same pull
    # with every weight counted alike, the reference's cll2): lambda/2 * sum (theta - theta*)^2
    cl: str = "ewc"
    # early stopping on the round's newest day (ours); false: train every round for its full epoch count on all
    # its days and keep the last weights (the reference's Lightning loop)
    early_stop: bool = True
    threads: int = 1

    def check(self) -> None:
        if self.candidates not in ("observed", "all") or self.features not in ("class", "node"):
            raise UsageError("streak: candidates must be observed|all and features class|node")
        if self.cl not in ("ewc", "l2"):
            raise UsageError(f"streak option cl={self.cl!r}: choose ewc or l2")
        if self.buffer < 0 or self.batch < 1 or self.max_epochs < 1 or self.ewc_lambda < 0:
            raise UsageError("streak: buffer >= 0, batch >= 1, max_epochs >= 1, ewc_lambda >= 0")
        check_training_ranges(self, "streak", ("hidden", "warm_epochs", "fisher_samples"),
                              ("round_days", "patience", "warm_patience", "threads"))


class StreakRobot(PredictiveRobot):
    name = "streak"
    architecture_fields = ("hidden", "features")

    def __init__(self, ctx: RobotContext):
        super().__init__(ctx)
        self.cfg = self.act_cfg = parse_options(StreakConfig, ctx.options, self.name)
        set_torch_threads(self.cfg.threads)
        self.space = GraphSpace(ctx.household, self.cfg.candidates, self.cfg.features)
        torch.manual_seed(ctx.seed)
        self.net = GraphTranslator(self.space.n_feat, context=16, hidden=self.cfg.hidden)
        minutes = np.array(list(ctx.household.ticks), dtype=np.float32)
        self.K = len(minutes)
        extra = minutes[-1] + ctx.household.dt * np.arange(1, self.cfg.horizon + 40)
        self.tv = sine_time(np.concatenate([minutes, extra]), 16)
        self.rng = np.random.default_rng(ctx.seed)
        self.n_seen_days = 0
        self.n_seen_transitions = 0
        self.buf_prev = torch.zeros((0, self.space.O), dtype=torch.long)
        self.buf_cur = torch.zeros((0, self.space.O), dtype=torch.long)
        self.buf_tick = torch.zeros((0,), dtype=torch.long)
        self.fisher: dict[str, torch.Tensor] | None = None
        self.anchor: dict[str, torch.Tensor] | None = None
        self.train_log: list[dict] = []
        if self.cfg.checkpoint:
            self.load_checkpoint(self.cfg.checkpoint)

    # -- checkpoints ------------------------------------------------------------------------
    def checkpoint_state(self) -> dict[str, Any]:
        return {"net": self.net.state_dict(), "candidates": [sorted(c) for c in self.space.cands],
                "fisher": self.fisher or {}, "anchor": self.anchor or {},
                "buffer": [self.buf_prev, self.buf_cur, self.buf_tick], "seen_transitions": self.n_seen_transitions,
                "rng": json.dumps(self.rng.bit_generator.state), "training": self.train_log}

    def load_checkpoint_state(self, state: Any) -> None:
        from .predict import CheckpointFieldError

        def checked_buffer(buf: Any) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
            """The rehearsal buffer as saved: [prev, cur, tick] transitions this model can train on."""
            def fail(message: str) -> None:
                raise CheckpointFieldError("buffer", message)

            if not isinstance(buf, (list, tuple)) or len(buf) != 3:
                fail("must be a list [prev, cur, tick] of three tensors")
            if not all(isinstance(b, torch.Tensor) and b.dtype == torch.long for b in buf):
                fail(f"must be three integer tensors, got {[type(b).__name__ for b in buf]}")
            prev, cur, tick = buf
            n, O = (len(tick) if tick.dim() == 1 else -1), self.space.O
            if n < 0 or prev.shape != (n, O) or cur.shape != (n, O):
                fail(f"must be prev and cur of shape [n, {O}] and tick of shape [n], got {[list(b.shape) for b in buf]}")
            if n and not bool(((tick >= 1) & (tick < self.K)).all()):
                fail(f"tick values must lie in 1..{self.K - 1}")
            for b in (prev, cur):
                if n and not (bool(((b >= 0) & (b < self.space.N)).all())
                              and self.space._member[np.arange(O), b.numpy()].all()):
                    fail("holds a parent that is not among the checkpoint's candidate destinations")
            return prev, cur, tick

        def checked_params(field: str, value: Any) -> dict[str, torch.Tensor] | None:
            """EWC's Fisher or anchor: empty, or one float tensor per parameter of the net, of its shape."""
            if not isinstance(value, dict):
                raise CheckpointFieldError(field, f"must be a mapping of parameter name to tensor, got "
                                                  f"{type(value).__name__}")
            if not value:
                return None
            params = dict(self.net.named_parameters())
            if set(value) != set(params):
                missing, extra = sorted(set(params) - set(value)), sorted(set(value) - set(params))
                raise CheckpointFieldError(field, f"must name every parameter of the model (missing {missing[:3]}, "
                                                  f"unknown {extra[:3]})")
            for name, t in value.items():
                if not isinstance(t, torch.Tensor) or not t.is_floating_point():
                    raise CheckpointFieldError(f"{field}.{name}", f"must be a float tensor, got {type(t).__name__}")
                if t.shape != params[name].shape:
                    raise CheckpointFieldError(f"{field}.{name}", f"has shape {list(t.shape)}, the model's "
                                                                  f"parameter has {list(params[name].shape)}")
            return dict(value)

        self.net.load_state_dict(state["net"])
        self.space.restore(state["candidates"])
        self.fisher = checked_params("fisher", state["fisher"])
        self.anchor = checked_params("anchor", state["anchor"])
        if self.cfg.cl == "ewc" and (self.fisher is None) != (self.anchor is None):
            raise CheckpointFieldError("fisher" if self.fisher is None else "anchor",
                                       "is empty while the other EWC field is not (both or neither)")
        self.buf_prev, self.buf_cur, self.buf_tick = checked_buffer(state["buffer"])
        self.n_seen_transitions = int(state["seen_transitions"])
        self.rng.bit_generator.state = json.loads(state["rng"])
        self.train_log = list(state.get("training", []))
        self.n_seen_days = 0  # every day of this stream is new to the loaded model
        self.net.eval()

    # -- data -----------------------------------------------------------------------------
    def _transitions(self, traces: Sequence[DayTrace]) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        for tr in traces:
            self.space.add(tr.parents)
        if not traces:
            e = torch.zeros((0, self.space.O), dtype=torch.long)
            return e, e, torch.zeros((0,), dtype=torch.long)
        idx = torch.stack([self.space.to_index(tr.parents) for tr in traces])  # [D, K, O]
        D, K, O = idx.shape
        prev = idx[:, :-1].reshape(-1, O)
        cur = idx[:, 1:].reshape(-1, O)
        tick = torch.arange(1, K).repeat(D)
        return prev, cur, tick

    def _nll(self, prev: torch.Tensor, cur: torch.Tensor, tick: torch.Tensor) -> torch.Tensor:
        probs = self.net(self.space, self.tv[tick], self.space.one_hot(prev), binary=True)
        return pair_nll(probs, self.space.target_pairs(cur))

    def _penalty(self) -> torch.Tensor:
        if self.anchor is None or self.cfg.ewc_lambda == 0:
            return torch.zeros(())
        if self.cfg.cl == "l2":
            total = torch.zeros(())
            for name, p in self.net.named_parameters():
                total = total + ((p - self.anchor[name]) ** 2).sum()
            return 0.5 * self.cfg.ewc_lambda * total
        if self.fisher is None:
            return torch.zeros(())
        total = torch.zeros(())
        for name, p in self.net.named_parameters():
            total = total + (self.fisher[name] * (p - self.anchor[name]) ** 2).sum()
        return 0.5 * self.cfg.ewc_lambda * total

    def _update_buffer(self, prev: torch.Tensor, cur: torch.Tensor, tick: torch.Tensor) -> None:
        """Reservoir sampling: every transition seen so far has the same chance to be in the buffer."""
        cap = self.cfg.buffer
        bp, bc, bt = list(self.buf_prev), list(self.buf_cur), list(self.buf_tick)
        for i in range(len(tick)):
            self.n_seen_transitions += 1
            if len(bt) < cap:
                bp.append(prev[i]), bc.append(cur[i]), bt.append(tick[i])
            else:
                j = int(self.rng.integers(self.n_seen_transitions))
                if j < cap:
                    bp[j], bc[j], bt[j] = prev[i], cur[i], tick[i]
        if bt:
            self.buf_prev, self.buf_cur, self.buf_tick = torch.stack(bp), torch.stack(bc), torch.stack(bt)

    def _fisher(self, prev: torch.Tensor, cur: torch.Tensor, tick: torch.Tensor) -> dict[str, torch.Tensor]:
        """Diagonal empirical Fisher information from per-transition gradients."""
        n = min(len(tick), self.cfg.fisher_samples)
        sel = torch.from_numpy(self.rng.choice(len(tick), size=n, replace=False)) if n else torch.zeros(0, dtype=torch.long)
        fisher = {k: torch.zeros_like(p) for k, p in self.net.named_parameters()}
        self.net.zero_grad()
        for i in sel.tolist():
            loss = self._nll(prev[i:i + 1], cur[i:i + 1], tick[i:i + 1])
            grads = torch.autograd.grad(loss, list(self.net.parameters()), allow_unused=True)
            for (k, _), g in zip(self.net.named_parameters(), grads):
                if g is not None:
                    fisher[k] += g.detach() ** 2
        return {k: v / max(n, 1) for k, v in fisher.items()}

    # -- training -------------------------------------------------------------------------
    def fit(self, traces: Sequence[DayTrace], warm: bool) -> None:
        """One continual-learning round per ``round_days`` new days (STREAK learns from a stream:
        given 65 days at once, as offline, it still sees them as 13 rounds of 5 days, each with
        rehearsal and the EWC penalty of the rounds before)."""
        set_torch_threads(self.cfg.threads)
        new = list(traces[self.n_seen_days:])
        self.n_seen_days = len(traces)
        if not new:
            return
        step = self.cfg.round_days if self.cfg.round_days > 0 else len(new)
        seen = len(traces) - len(new)
        for i in range(0, len(new), step):
            chunk = new[i:i + step]
            seen += len(chunk)
            self._round(chunk, warm or i > 0, seen)

    def _round(self, new: list[DayTrace], warm: bool, n_days: int) -> None:
        cfg = self.cfg
        seed = self.ctx.seed * 1000 + n_days
        torch.manual_seed(seed)
        gen = torch.Generator().manual_seed(seed)
        # validation: the newest day when the round has several, else a random tenth of the transitions;
        # none without early stopping (every day of the round is trained on)
        if not cfg.early_stop:
            tr_p, tr_c, tr_t = self._transitions(new)
            va_p, va_c, va_t = tr_p[:0], tr_c[:0], tr_t[:0]
        elif len(new) > 1:
            tr_p, tr_c, tr_t = self._transitions(new[:-1])
            va_p, va_c, va_t = self._transitions(new[-1:])
        else:
            p, c, t = self._transitions(new)
            perm = torch.randperm(len(t), generator=gen)
            nv = max(1, len(t) // 10)
            va, trn = perm[:nv], perm[nv:]
            tr_p, tr_c, tr_t, va_p, va_c, va_t = p[trn], c[trn], t[trn], p[va], c[va], t[va]
        if len(self.buf_tick):
            tr_p, tr_c, tr_t = (torch.cat([tr_p, self.buf_prev]), torch.cat([tr_c, self.buf_cur]),
                                torch.cat([tr_t, self.buf_tick]))
        opt = torch.optim.Adam(self.net.parameters(), lr=cfg.lr)

        def epoch() -> float:
            self.net.train()
            order = torch.randperm(len(tr_t), generator=gen)
            total = 0.0
            for b in range(0, len(order), cfg.batch):
                sel = order[b:b + cfg.batch]
                loss = self._nll(tr_p[sel], tr_c[sel], tr_t[sel]) + self._penalty()
                opt.zero_grad()
                loss.backward()
                opt.step()
                total += float(loss.detach()) * len(sel)
            return total / max(len(order), 1)

        @torch.no_grad()
        def evaluate() -> float:
            self.net.eval()
            return -float(self._nll(va_p, va_c, va_t))

        n_epochs = cfg.warm_epochs if warm else cfg.max_epochs
        if cfg.early_stop:
            log = early_stopping_fit(epoch, evaluate, self.net.state_dict, self.net.load_state_dict,
                                     n_epochs, cfg.warm_patience if warm else cfg.patience)
        else:
            losses = [epoch() for _ in range(n_epochs)]
            log = {"epochs": n_epochs, "best_epoch": n_epochs, "final_loss": round(losses[-1], 5) if losses else None}
        # consolidate: Fisher of this round's data (EWC only), anchor at the new weights, then rehearse it later
        all_p, all_c, all_t = self._transitions(new)
        if cfg.cl == "ewc":
            fisher = self._fisher(all_p, all_c, all_t)
            self.fisher = fisher if self.fisher is None else {k: self.fisher[k] + fisher[k] for k in fisher}
        self.anchor = {k: p.detach().clone() for k, p in self.net.named_parameters()}
        self._update_buffer(all_p, all_c, all_t)
        log.update({"new_days": len(new), "days": n_days, "rehearsal": int(len(self.buf_tick)), "warm": warm})
        self.train_log.append(log)
        self.net.eval()

    # -- inference ------------------------------------------------------------------------
    @torch.inference_mode()  # as no_grad, the same kernels, without autograd's per-tensor bookkeeping
    def rollout(self, t: int, today: np.ndarray, current: np.ndarray, horizon: int) -> Rollout:
        if self.net.training:  # eval() walks every submodule: once per fit, not once per tick
            self.net.eval()
        k = self.builder.tick_index(t)
        self.space.add(current[None])
        e = self.space.one_hot(self.space.to_index(current)[None])
        parents, confs = [], []
        for s in range(horizon):
            probs = self.net(self.space, self.tv[k + s][None], e)
            p, c = argmax_per_object(self.space, probs)
            parents.append(p[0])
            confs.append(c[0])
            e = probs
        node_ids = np.array(self.space.node_ids)
        return Rollout(t, self.household.dt, self.objects, current, node_ids[torch.stack(parents).numpy()],
                       torch.stack(confs).numpy().astype(float))

    def report(self) -> dict[str, Any]:
        rep = super().report()
        rep.update({"parameters": sum(p.numel() for p in self.net.parameters()),
                    "config": dict(self.cfg.__dict__),
                    "training": self.train_log})
        return rep


def make(ctx: RobotContext) -> StreakRobot:
    return StreakRobot(ctx)
