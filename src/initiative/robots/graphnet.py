"""Torch building blocks shared by the learned baselines (SLaTe-PRO, STREAK).

* :func:`sine_time` — SLaTe-PRO's ``sine_informed`` time vector (periods 10 min .. 1 day, sines
  then cosines, zero-padded to the latent width).
* :class:`GraphSpace` — indexes a household's scene graph for the models: node features, the
  fixed edges of static nodes, and for every movable object its *candidate destinations*.
  SLaTe-PRO scores every node as a possible parent (``candidates="all"``); by default we score
  only the locations each object has been seen at (plus where it is now), which gives the same
  argmax whenever the model has learned that unseen destinations are unlikely and makes the
  decoder about 30x cheaper. The candidate sets grow as new placements are observed.
* :class:`GraphTranslator` — STOT's graph translator conditioned on a context vector (notes §2.4),
  computed over the sparse pair list instead of all N×N node pairs: edge features from the two
  node classes and the current edge weight, four aggregated neighbourhood messages, a learned
  edge importance pass, then an edge logit pass; probabilities are a softmax over each object's
  candidates, static nodes keep their parent, so no object can be given a non-candidate (or
  non-allowed) destination by construction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from ..data.model import HOME_ID, HouseholdInfo

PERIODS = (10, 30, 60, 180, 360, 720, 1440)


def set_torch_threads(n: int) -> None:
    """One thread by default: on a shared 2-core machine more threads spin and run slower."""
    if n > 0 and torch.get_num_threads() != n:
        torch.set_num_threads(n)


def sine_time(minutes: np.ndarray | Sequence[float], width: int = 16) -> torch.Tensor:
    m = torch.as_tensor(np.asarray(minutes, dtype=np.float32))
    ang = 2 * math.pi * m[..., None] / torch.tensor(PERIODS, dtype=torch.float32)
    v = torch.cat([torch.sin(ang), torch.cos(ang)], dim=-1)
    if width > v.shape[-1]:
        v = torch.cat([v, torch.zeros(*v.shape[:-1], width - v.shape[-1])], dim=-1)
    return v[..., :width]


def unit(x: torch.Tensor, eps: float = 1e-8) -> torch.Tensor:
    return x / x.norm(dim=-1, keepdim=True).clamp_min(eps)


@dataclass
class Pairs:
    """The sparse scene-graph pair list the decoder works on (tensors, rebuilt when candidates grow)."""

    rows: torch.Tensor  # [P] child node index of each pair
    locs: torch.Tensor  # [P] parent (candidate) node index
    n_static: int  # pairs [0, n_static) are the fixed static edges
    obj_of_pair: torch.Tensor  # [Po] object index of each object pair (Po = P - n_static)
    table: torch.Tensor  # [O, N] pair index (into the object pairs) of object o at node n, or -1
    pad: torch.Tensor  # [O, M] object-pair index of each object's m-th candidate, -1 padded
    cand_nodes: torch.Tensor  # [O, M] node index of that candidate (0 where padded)


class GraphSpace:
    """Node indexing and candidate destinations of one household."""

    def __init__(self, info: HouseholdInfo, candidates: str = "observed", features: str = "class"):
        if candidates not in ("observed", "all"):
            raise ValueError(candidates)
        self.info = info
        self.node_ids = list(info.nodes)
        self.index = {n: i for i, n in enumerate(self.node_ids)}
        self._sorted_ids = np.array(sorted(self.node_ids), dtype=np.int64)
        self._sorted_pos = np.array([self.index[int(n)] for n in self._sorted_ids], dtype=np.int64)
        self.N = len(self.node_ids)
        self.objects = info.objects
        self.obj_node = torch.tensor([self.index[o] for o in self.objects])
        self.O = len(self.objects)
        if features == "class":
            classes = sorted({n.cls for n in info.nodes.values()})
            cid = {c: i for i, c in enumerate(classes)}
            self.feat = torch.tensor([cid[info.nodes[n].cls] for n in self.node_ids])
        elif features == "node":
            self.feat = torch.arange(self.N)
        else:
            raise ValueError(features)
        self.n_feat = int(self.feat.max()) + 1
        self.mode = candidates
        self.static = [(self.index[n], self.index[p]) for n, p in info.static_parent.items()
                       if p is not None and n != HOME_ID]
        home = self.index.get(HOME_ID)
        self.allowed = [[j for j in range(self.N) if j != self.obj_node[i].item() and j != home] for i in range(self.O)]
        self.cands: list[set[int]] = [set() for _ in range(self.O)]
        self._member = np.zeros((self.O, self.N), dtype=bool)  # _member[i, j]: j in cands[i]
        self.add(np.array([[info.initial_arrangement[o] for o in self.objects]]))
        self._pairs: Pairs | None = None

    def to_index(self, parents: np.ndarray) -> torch.Tensor:
        """Node ids -> node indices (same shape)."""
        arr = np.asarray(parents, dtype=np.int64)
        pos = np.minimum(np.searchsorted(self._sorted_ids, arr), len(self._sorted_ids) - 1)
        if (self._sorted_ids[pos] != arr).any():
            raise ValueError("unknown node id in parents")
        return torch.from_numpy(self._sorted_pos[pos])

    def add(self, parents: np.ndarray) -> bool:
        """Make every parent seen in ``parents`` [..., O] (node ids) a candidate; True when the set grew."""
        if self.mode == "all":
            grew = not any(self.cands)
            if grew:
                self.cands = [set(a) for a in self.allowed]
                for i, c in enumerate(self.allowed):
                    self._member[i, c] = True
            return grew
        # called at every tick of the closed loop: test membership in one array operation and
        # touch the Python sets only for what is new (rarely anything)
        j = self.to_index(np.asarray(parents).reshape(-1, self.O)).numpy()
        new = ~self._member[np.arange(self.O), j]
        if not new.any():
            return False
        for r, i in zip(*np.nonzero(new)):
            self.cands[i].add(int(j[r, i]))
            self._member[i, j[r, i]] = True
        self._pairs = None
        return True

    def keep_only(self, parents: Sequence[np.ndarray]) -> None:
        """Make the candidates exactly the parents seen in ``parents`` (arrays [..., O] of node ids) plus the
        initial arrangement: a windowed retraining forgets the pairs only older days used ("all": no change)."""
        if self.mode == "all":
            return
        self.cands = [set() for _ in range(self.O)]
        self._member[:] = False
        self._pairs = None
        self.add(np.array([[self.info.initial_arrangement[o] for o in self.objects]]))
        for p in parents:
            self.add(p)

    def restore(self, cands: Sequence[Sequence[int]]) -> None:
        """Add a checkpoint's candidate destinations (what the saved model was trained to score)."""
        if len(cands) != self.O:
            raise ValueError("candidate sets for another number of objects")
        if any(not 0 <= int(j) < self.N for c in cands for j in c):
            raise ValueError(f"a candidate destination outside this household's {self.N} nodes")
        self.cands = [set(self.cands[i]) | {int(j) for j in c} for i, c in enumerate(cands)]
        for i, c in enumerate(self.cands):
            self._member[i, sorted(c)] = True
        self._pairs = None

    @property
    def pairs(self) -> Pairs:
        if self._pairs is None:
            with torch.inference_mode(False):  # built during a roll-out, used by training too
                self._pairs = self._build_pairs()
        return self._pairs

    def _build_pairs(self) -> Pairs:
        rows, locs, owner = [], [], []
        for r, l in self.static:
            rows.append(r)
            locs.append(l)
        n_static = len(rows)
        table = torch.full((self.O, self.N), -1, dtype=torch.long)
        per = [sorted(c) for c in self.cands]
        M = max(len(c) for c in per)
        pad = torch.full((self.O, M), -1, dtype=torch.long)
        cand_nodes = torch.zeros((self.O, M), dtype=torch.long)
        k = 0
        for i, cs in enumerate(per):
            for m, j in enumerate(cs):
                rows.append(int(self.obj_node[i]))
                locs.append(j)
                owner.append(i)
                table[i, j] = k
                pad[i, m] = k
                cand_nodes[i, m] = j
                k += 1
        return Pairs(torch.tensor(rows), torch.tensor(locs), n_static, torch.tensor(owner), table, pad, cand_nodes)

    def one_hot(self, parent_idx: torch.Tensor) -> torch.Tensor:
        """[..., O] parent node indices -> [..., Po] one-hot weights over the object pairs."""
        pr = self.pairs
        pos = pr.table[torch.arange(self.O), parent_idx]  # [..., O]
        if (pos < 0).any():
            raise ValueError("a parent is not among the candidates; call GraphSpace.add first")
        out = torch.zeros(*parent_idx.shape[:-1], len(pr.obj_of_pair))
        return out.scatter_(-1, pos, 1.0)

    def target_pairs(self, parent_idx: torch.Tensor) -> torch.Tensor:
        """[..., O] parent node indices -> [..., O] object-pair index of that parent."""
        return self.pairs.table[torch.arange(self.O), parent_idx]


class GraphTranslator(nn.Module):
    """P(parent of each movable object) at the next tick, from the current (possibly soft) edges and a context.

    Sizes follow SLaTe-PRO's decoder: edge features 8 -> 20 (``hidden``), message MLPs
    116 -> 20 -> 1 with a 16-d context. The first linear layer over the concatenated message
    [out-of-i, into-i, into-j, out-of-j, h_ij, c] is split into per-node, per-pair and context
    parts, the same function computed without materialising the 116-d vectors per pair.
    With ``importance_context=False`` (our default, for speed) the edge-importance pass does not
    see the context, so everything but the last layer depends on the arrangement only and is
    computed once for all contexts decoded from it.
    """

    def __init__(self, n_feat: int, context: int = 16, hidden: int = 8, edge: int = 20,
                 importance_context: bool = False):
        super().__init__()
        self.child = nn.Embedding(n_feat, hidden)
        self.parent = nn.Embedding(n_feat, hidden)
        self.w_edge = nn.Parameter(torch.zeros(hidden))
        self.b_in = nn.Parameter(torch.zeros(hidden))
        self.inf_out = nn.Linear(hidden, edge)
        self.importance_context = importance_context
        self.imp = _MessageMLP(edge, context)
        self.score = _MessageMLP(edge, context)
        nn.init.normal_(self.w_edge, std=0.5)
        self._pre_cache: tuple | None = None

    def _pre(self, space: GraphSpace, pr: Pairs) -> torch.Tensor:
        """[P, hidden]: the pairs' input features before the edge weight is added. They depend on the
        pair list and three weights only, so without autograd (roll-outs, validation) they are kept
        until one of those changes (an optimizer step or a loaded state bumps a weight's version)."""
        key = (self.child.weight._version, self.parent.weight._version, self.b_in._version)
        c = self._pre_cache
        if not torch.is_grad_enabled() and c is not None and c[0] is pr and c[1] is space.feat and c[2] == key:
            return c[3]
        feat = space.feat
        pre = F.embedding(feat[pr.rows], self.child.weight) + F.embedding(feat[pr.locs], self.parent.weight) + self.b_in
        self._pre_cache = None if torch.is_grad_enabled() else (pr, feat, key, pre)
        return pre

    def forward(self, space: GraphSpace, context: torch.Tensor, e_obj: torch.Tensor, binary: bool = False) -> torch.Tensor:
        """Parent probabilities of the object pairs.

        ``e_obj`` [B, Po]: current weights of the object pairs (one-hot or soft); ``context``
        [B, C], or [B, G, C] for G contexts decoded from the same arrangement. ``binary``
        declares ``e_obj`` one-hot (training), which lets the edge features be tabulated.
        Returns [B, Po] or [B, G, Po].
        """
        pr = space.pairs
        squeeze = context.dim() == 2
        if squeeze:
            context = context[:, None, :]
        B, G = context.shape[:2]
        inv = None
        if binary and not self.importance_context and B > 1:
            # everything before the last layer depends on the arrangement only, and arrangements
            # repeat (most ticks change nothing): compute it once per distinct arrangement
            e_obj, inv = torch.unique(e_obj, dim=0, return_inverse=True)
        Bu = e_obj.shape[0]
        e = torch.cat([torch.ones(Bu, pr.n_static), e_obj], dim=1)  # static edges are fixed
        pre = self._pre(space, pr)  # [P, hidden]
        # layers as functions (the same kernels): module calls cost more than these small products
        w_out, b_out = self.inf_out.weight, self.inf_out.bias
        if binary:  # h takes one of two values per pair: tabulate them
            h0 = F.linear(torch.relu(pre), w_out, b_out)
            h1 = F.linear(torch.relu(pre + self.w_edge), w_out, b_out)
            h = h0 + e[..., None] * (h1 - h0)
        else:
            h = F.linear(torch.relu(pre[None] + e[..., None] * self.w_edge), w_out, b_out)  # [B, P, edge]
        base = self.imp.base(space, h, e[:, None, :])  # [B, 1, P, hid]
        imp = torch.sigmoid(self.imp.head(base, context if self.importance_context else None))  # [B, G or 1, P]
        base = self.score.base(space, h, imp)[:, :, pr.n_static:]  # object pairs only
        if inv is not None:
            base = base[inv]
        logits = self.score.head(base, context)  # [B, G, Po]
        probs = segment_softmax(logits.reshape(B * G, -1), pr.obj_of_pair, space.O).view(B, G, -1)
        return probs[:, 0] if squeeze else probs


class _MessageMLP(nn.Module):
    def __init__(self, edge: int, context: int, hidden: int = 20):
        super().__init__()
        self.node_row = nn.Linear(2 * edge, hidden, bias=False)  # [out-of-i, into-i]
        self.node_loc = nn.Linear(2 * edge, hidden, bias=False)  # [into-j, out-of-j]
        self.pair = nn.Linear(edge, hidden)
        self.ctx = nn.Linear(context, hidden, bias=False)
        self.out = nn.Linear(hidden, 1)

    def base(self, space: GraphSpace, h: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
        """h [B, P, E] edge features, w [B, G', P] edge weights -> [B, G', P, hidden] (before the context)."""
        pr = space.pairs
        B, P, E = h.shape
        Gw = w.shape[1]
        wh = w[..., None] * h[:, None]  # [B, G', P, E]
        out_of = torch.zeros(B, Gw, space.N, E).index_add_(2, pr.rows, wh)  # sum_k W_ik h_ik
        into = torch.zeros(B, Gw, space.N, E).index_add_(2, pr.locs, wh)  # sum_k W_ki h_ki
        u_row = F.linear(torch.cat([out_of, into], dim=-1), self.node_row.weight)
        u_loc = F.linear(torch.cat([into, out_of], dim=-1), self.node_loc.weight)
        return u_row[:, :, pr.rows] + u_loc[:, :, pr.locs] + F.linear(h, self.pair.weight, self.pair.bias)[:, None]

    def head(self, base: torch.Tensor, c: torch.Tensor | None) -> torch.Tensor:
        """[B, G', P, hidden] (+ context [B, G, C]) -> [B, G, P] scores."""
        x = base if c is None else base + F.linear(c, self.ctx.weight)[:, :, None, :]
        return F.linear(torch.relu(x), self.out.weight, self.out.bias)[..., 0]


def segment_softmax(logits: torch.Tensor, seg: torch.Tensor, n: int) -> torch.Tensor:
    """Softmax of ``logits`` [B, P] within the groups ``seg`` [P] (values 0..n-1)."""
    with torch.no_grad():
        mx = torch.full((logits.shape[0], n), -torch.inf).scatter_reduce(
            1, seg.expand(logits.shape[0], -1), logits, "amax", include_self=True)
    ex = torch.exp(logits - mx[:, seg])
    den = torch.zeros(logits.shape[0], n).index_add_(1, seg, ex)
    return ex / den[:, seg]


def pair_nll(probs: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean negative log-likelihood; ``probs`` [B, Po], ``target`` [B, O] object-pair indices."""
    return -torch.log(probs.gather(1, target).clamp_min(1e-8)).mean()


def argmax_per_object(space: GraphSpace, probs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """[B, Po] -> most likely parent node index [B, O] and its probability [B, O]."""
    pr = space.pairs
    padded = torch.cat([probs, torch.full((probs.shape[0], 1), -1.0)], dim=1)[:, pr.pad]  # -1 -> the pad column
    conf, m = padded.max(dim=-1)
    return pr.cand_nodes[torch.arange(space.O), m], conf


def early_stopping_fit(step_epoch, evaluate, state_dict, load_state_dict, max_epochs: int, patience: int,
                       min_epochs: int = 1, optimizer=None, lr_patience: int = 0, lr_factor: float = 0.5,
                       monitor=None) -> dict:
    """Train epoch by epoch, keep the best validation score, stop after ``patience`` epochs without improvement.

    ``evaluate`` returns a number or a tuple compared lexicographically (a tie-breaker, such as
    the negative validation loss while a relocation F1 is still 0); values are rounded to 6
    decimals so that noise-level changes do not count as improvements. With ``optimizer`` and
    ``lr_patience`` > 0 the learning rate is multiplied by ``lr_factor`` whenever ``lr_patience``
    epochs pass without improvement (reduce-on-plateau: a large rate to get going, smaller ones to
    settle, so convergence takes fewer epochs than one small constant rate).

    ``monitor`` (optional) is a second score of the same training run, tracked with the same
    patience but never kept: training goes on until both have run out of patience, and the primary
    score is no longer looked at once its own patience is over, so the weights kept are exactly
    those of a run without ``monitor``. It reports what another selection rule would have reached
    on the same trajectory (``monitor_best``, ``monitor_best_epoch``)."""
    if monitor is not None and lr_patience > 0:
        raise ValueError("early_stopping_fit: monitor and lr_patience together would change the trajectory")

    def as_score(raw) -> tuple:
        return tuple(round(float(x), 6) for x in raw) if isinstance(raw, tuple) else (round(float(raw), 6),)

    best, best_state, best_epoch, history = None, None, 0, []
    last_change = 0
    decays = 0
    done = False
    mon_best, mon_epoch, mon_history, mon_done = None, 0, [], monitor is None
    epochs = 0
    for epoch in range(1, max_epochs + 1):
        loss = step_epoch()
        epochs = epoch
        if not done:
            score = as_score(evaluate())
            history.append((round(float(loss), 5), *score))
            if best is None or score > best:
                best, best_state, best_epoch = score, {k: v.clone() for k, v in state_dict().items()}, epoch
                last_change = epoch
            elif epoch - best_epoch >= patience and epoch >= min_epochs:
                done = True
            elif optimizer is not None and lr_patience > 0 and epoch - last_change >= lr_patience:
                for g in optimizer.param_groups:
                    g["lr"] *= lr_factor
                last_change = epoch
                decays += 1
        if not mon_done:
            m = as_score(monitor())
            mon_history.append(m[0])
            if mon_best is None or m > mon_best:
                mon_best, mon_epoch = m, epoch
            elif epoch - mon_epoch >= patience and epoch >= min_epochs:
                mon_done = True
        if done and mon_done:
            break
    if best_state is not None:
        load_state_dict(best_state)
    out = {"epochs": len(history), "best_epoch": best_epoch, "best_val": best[0] if best else None,
           "lr_decays": decays, "history": history}
    if monitor is not None:
        out.update({"epochs_run": epochs, "monitor_best": mon_best[0] if mon_best else None,
                    "monitor_best_epoch": mon_epoch, "monitor_history": mon_history})
    return out
