"""A2 online goal inference: a particle filter over task graphs, vectorised with numpy.

Each particle holds up to ``MAX_OPEN`` open goals, for each the last completed step
(its *marker*), when it opened and when it last advanced, plus the day's goal history.
All particles live in arrays (``goal[K, N]``, ``marker[K, N]``, ...; slot-major, because
numpy reduces a short axis slowly), so one observation is a few dozen array operations
whatever ``N`` is (benchmarks/particle_filter.py).

A **user action** ``(obj, dst)`` is scored by each particle as the sum of three
possibilities, and the particle then samples one of them:

1. *continue* open goal ``g``: the highest-probability path of at most ``CONT_HOPS`` hops
   from its marker to the observed node, ``best[g, marker, v]``;
2. *open* a goal ``g`` not open yet: its time prior at this tick (a Gaussian density of its
   start times, std floor 20 min, times its daily rate) times ``best[g, START, v]``; a full
   particle replaces its least recently active goal;
3. *unclear*: ``ε``.

A goal closes when the step reaches its end (``P(END | v) >= end_close_p``). A **robot
action** advances a matching marker (the open goal that contains the node and reaches it
most probably) with probability 0.5 and remembers the node as robot-satisfied; if the
user then exactly undoes that placement, those particles are down-weighted by
``ε / (ε + p_node)``. Every tick without a user action, particles decay by the idle hazard
``exp(-dt |open| / τ)``, and each open goal that did not advance closes as stale with
probability ``1 - exp(-dt / stale)``. The filter resamples (systematically) when the
effective sample size drops below ``N / 2``.

``filter_rules="reference"`` keeps the books as the reference's ``GraphParticleFilter`` does
(``agents/activity_particle_filter.py``): each open goal remembers the nodes done in it (by the person or
the robot) and a person's move onto a done node continues it with the node's re-observation credit
``max(m - 1, 0) / max(m, 1)``, ``m`` its count per segment, floored at ``ε``; the idle hazard and the stale
closing are charged at each person's move for the time since the previous one (not once per tick); a particle
with ``MAX_OPEN`` open goals opens none; a goal closes at a node with probability ``P(END | v)``; a robot
advance refreshes the goal's stale clock (not its pace, which stays the person's); an undo down-weights a
particle once per open goal the robot's move was done in. Its timescales come from the curation
(:func:`derived_timescales`, the robot's job).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .taskgraph import TaskGraphs

HISTORY = 32  # goal openings remembered per particle and day
ROBOT_MARKS = 4  # robot-satisfied nodes remembered per particle (the most recent)


@dataclass(frozen=True)
class OpenGoal:
    """A (goal, marker) hypothesis with its posterior weight, pooled over particles."""

    goal: int
    marker: int
    weight: float
    last_t: float  # mean time of the last user step in this goal
    open_t: float


def derived_timescales(gaps: list[float]) -> tuple[float, float]:
    """(stale minutes, idle tau) from the gaps between a curated segment's consecutive moves, as the reference's
    ``derive_priors`` computes them: the 95th percentile of the gaps, and the larger of it and their mean (120 and
    30 minutes when there are none)."""
    g = sorted(gaps)
    stale = float(g[int(0.95 * (len(g) - 1))]) if g else 120.0
    mean = sum(g) / len(g) if g else 30.0
    return stale, max(stale, mean, 1.0)


class ParticleFilter:
    def __init__(self, graphs: TaskGraphs, ticks: range, dt: int, n_particles: int = 1000, max_open: int = 3,
                 epsilon: float = 1e-3, robot_advance_p: float = 0.5, std_floor: float = 20.0,
                 idle_tau: float = 240.0, stale_minutes: float = 60.0, end_close_p: float = 0.5,
                 resample_frac: float = 0.5, seed: int = 0, robot_filter: str = "ours", filter_rules: str = "ours"):
        if robot_filter not in ("ours", "reference"):
            raise ValueError(f"robot_filter must be ours or reference, not {robot_filter!r}")
        if filter_rules not in ("ours", "reference"):
            raise ValueError(f"filter_rules must be ours or reference, not {filter_rules!r}")
        self.robot_filter = robot_filter
        self.ref_rules = filter_rules == "reference"
        self.g = graphs
        self.N, self.K = n_particles, max_open
        self.G = len(graphs.goals)
        self.eps, self.robot_p = epsilon, robot_advance_p
        self.dt, self.tau, self.stale = dt, idle_tau, stale_minutes
        self.end_close_p, self.resample_frac = end_close_p, resample_frac
        self.t0 = ticks.start
        self.n_ticks = len(ticks)
        # An empty slot holds the dummy goal G, whose rows are all zero: no masks on the hot path.
        G, S, V = self.G, graphs.S, graphs.V
        self.S = S
        self.EMPTY = G
        best = np.zeros((G + 1, S, S))
        best[:G] = graphs.best
        self.best_col = np.ascontiguousarray(best.transpose(2, 0, 1).reshape(S, (G + 1) * S))  # [v, g*S + m]
        self.start_best = np.zeros((G + 1, S))
        self.start_best[:G] = graphs.best[:, graphs.START, :]
        self.p_end = np.zeros((G + 1, S))
        self.p_end[:G] = graphs.P[:, :, graphs.END]
        self.p_node = np.zeros((G + 1, V))
        self.p_node[:G] = graphs.p_node
        if self.ref_rules:  # the re-observation credit of each goal's nodes (0 for the empty slot's goal)
            mult = graphs.count / np.maximum(graphs.seg_weight[:, None], 1e-12)
            self.reobs = np.zeros((G + 1, S))
            self.reobs[:G, :V] = np.maximum(mult - 1.0, 0.0) / np.maximum(mult, 1.0)
        self.member = np.zeros((G + 1, V), dtype=bool)
        self.member[:G] = graphs.count > 0
        self.end_ok = self.p_end >= end_close_p  # [G + 1, S]: reaching v ends goal g
        self.prior = np.zeros((G + 1, self.n_ticks))
        self.prior[:G] = graphs.time_prior(ticks, std_floor, dt)  # [G, T]
        self.rng = np.random.default_rng(seed)
        self._hist_hash = np.random.default_rng(12345).integers(1, 2**62, size=HISTORY, dtype=np.int64)
        self.stats = {"user_updates": 0, "robot_updates": 0, "undos": 0, "unknown_nodes": 0, "resamples": 0}
        self.reset()

    # -- state -----------------------------------------------------------------------------
    def reset(self) -> None:
        """Start of a day: no goal open anywhere, equal weights."""
        N, K = self.N, self.K
        ix, i32 = np.intp, np.int32  # index arrays are intp: numpy converts any other on every gather
        self.goal = np.full((K, N), self.EMPTY, dtype=ix)
        self.marker = np.zeros((K, N), dtype=ix)
        self.open_t = np.zeros((K, N), dtype=i32)
        self.last_t = np.zeros((K, N), dtype=i32)
        self.hslot = np.zeros((K, N), dtype=ix)
        self.hist_goal = np.full((N, HISTORY), -1, dtype=ix)
        self.hist_start = np.zeros((N, HISTORY), dtype=i32)
        self.hist_end = np.zeros((N, HISTORY), dtype=i32)
        self.hlen = np.zeros(N, dtype=ix)
        self.rmark_node = np.full((ROBOT_MARKS, N), -1, dtype=ix)  # robot-satisfied nodes (ring buffer)
        self.rmark_p = np.zeros((ROBOT_MARKS, N))  # their p_node when marked
        self.rmark_pos = np.zeros(N, dtype=ix)
        self.logw = np.zeros(N)
        self._w = np.ones(N)  # exp(logw), kept up to date by _normalise
        self._robot_nodes: list[int] = []  # robot_filter="reference": the nodes the robot placed today
        if self.ref_rules:  # filter_rules="reference": done nodes per slot, the robot's among them, stale clocks
            self.done = np.zeros((K, N, self.S), dtype=bool)
            self.robot_done = np.zeros((K, N, self.S), dtype=bool)
            self.touch_t = np.zeros((K, N), dtype=i32)
            self._t_last_obs: int | None = None
        self._rows = np.arange(N)
        self.last_loglik = 0.0  # log P(last user action | past), the filter's evidence
        self._hist_version: tuple | None = None
        self._hist_members: np.ndarray | None = None

    def _tick(self, t: int) -> int:
        return min(max((t - self.t0) // self.dt, 0), self.n_ticks - 1)

    # -- user actions ----------------------------------------------------------------------
    def observe_user(self, t: int, obj: int, dst: int) -> bool:
        """Score and propagate one user move. False when the node is unknown (then only ε explains it)."""
        if self.ref_rules:
            self._charge_time(t)
        v = self.g.node(obj, dst)
        if v is None:
            self.stats["unknown_nodes"] += 1
            return False
        self.stats["user_updates"] += 1
        goal, N, S, K = self.goal, self.N, self.S, self.K
        scores = self.best_col[v].take(goal * S + self.marker)  # [K, N]; empty slots give 0
        if self.ref_rules:  # a done node continues its goal with the re-observation credit, not a path
            again = self.done[:, :, v]
            if again.any():
                scores = np.where(again, np.maximum(self.reobs.take(goal * S + v), self.eps), scores)
        entry = self.start_best[:, v]  # [G + 1]: the path credit of opening each goal at v
        if self._robot_nodes:  # robot_filter="reference": or from a node the robot placed today, the better
            entry = np.maximum(entry, self.best_col[v].reshape(self.G + 1, S)[:, self._robot_nodes].max(axis=1))
        newg = self.prior[:, self._tick(t)] * entry
        cum = [scores[0]]  # running sums over slots (numpy reduces a short axis slowly)
        for k in range(1, K):
            cum.append(cum[-1] + scores[k])
        cs = cum[-1]
        taken = newg.take(goal)
        ns = newg.sum() - taken[0]  # an open goal cannot open again
        for k in range(1, K):
            ns -= taken[k]
        np.maximum(ns, 0.0, out=ns)
        if self.ref_rules:  # a full particle opens nothing (the reference: only while fewer than MAX_OPEN)
            ns[(goal != self.EMPTY).all(axis=0)] = 0.0
        tot = cs + ns
        tot += self.eps
        self.last_loglik = float(np.log(np.dot(self._w, tot) / self._w.sum()))
        self.logw += np.log(tot)
        u = self.rng.random(N) * tot
        pick_cont = u < cs
        pick_new = (u < cs + ns) & ~pick_cont
        end_ok = self.end_ok[:, v]

        if pick_cont.any():  # continue the sampled open goal
            slot = (cum[0] <= u).astype(np.intp)
            for k in range(1, K - 1):
                slot += cum[k] <= u
            f = (slot * N + self._rows)[pick_cont]
            self.marker.reshape(-1)[f] = v
            self.last_t.reshape(-1)[f] = t
            if self.ref_rules:
                self._step_done(f, v, t)
            done = self._ends(goal.take(f), v, end_ok)
            if done.any():
                self._close(f[done])

        n_new = np.flatnonzero(pick_new)
        if len(n_new):  # open the sampled goal in a free (or the least recently active) slot
            gnew = self._sample_new(newg, n_new)
            key = np.where(goal[:, n_new] == self.EMPTY, -1, self.last_t[:, n_new])
            slot = np.argmin(key, axis=0)
            f = slot * N + n_new
            busy = goal.take(f) != self.EMPTY
            if busy.any():
                self._close(f[busy])
            goal.reshape(-1)[f] = gnew
            self.marker.reshape(-1)[f] = v
            self.open_t.reshape(-1)[f] = t
            self.last_t.reshape(-1)[f] = t
            h = np.minimum(self.hlen[n_new], HISTORY - 1)
            hf = n_new * HISTORY + h
            self.hist_goal.reshape(-1)[hf] = gnew
            self.hist_start.reshape(-1)[hf] = t
            self.hist_end.reshape(-1)[hf] = t
            self.hslot.reshape(-1)[f] = h
            self.hlen[n_new] = h + 1
            if self.ref_rules:
                self.done.reshape(K * N, S)[f] = False
                self.robot_done.reshape(K * N, S)[f] = False
                self._step_done(f, v, t)
            done = self._ends(gnew, v, end_ok)
            if done.any():
                self._close(f[done])
        self._normalise()
        return True

    def _ends(self, goals: np.ndarray, v: int, end_ok: np.ndarray) -> np.ndarray:
        """Which of ``goals`` end at ``v``: ours when P(END | v) reaches ``end_close_p``; the reference's
        ``_maybe_close`` with probability P(END | v)."""
        if self.ref_rules:
            return self.rng.random(len(goals)) < self.p_end[goals, v]
        return end_ok.take(goals)

    def _step_done(self, flat_slots: np.ndarray, v: int, t: int) -> None:
        """``filter_rules="reference"``: ``v`` is done in these slots' goals, which advanced at ``t``."""
        self.done.reshape(-1, self.S)[flat_slots, v] = True
        self.touch_t.reshape(-1)[flat_slots] = t

    def _charge_time(self, t: int) -> None:
        """``filter_rules="reference"``: the idle hazard and the stale closing for the time since the person's
        previous move (the reference's ``observe``), before this move is scored."""
        last, self._t_last_obs = self._t_last_obs, t
        dt = 0 if last is None else t - last
        if dt <= 0:
            return
        valid = self.goal != self.EMPTY
        if not valid.any():
            return
        self.logw -= dt / self.tau * valid.sum(axis=0)
        p_close = 1.0 - math.exp(-dt / self.stale)
        close = valid & (self.touch_t < t) & (self.rng.random(valid.shape) < p_close)
        if close.any():
            self._close(np.flatnonzero(close))
        self.logw -= self.logw.max()  # no resampling here: the reference checks the ESS after the move only
        np.exp(self.logw, out=self._w)

    def _sample_new(self, newg: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """A goal for each of ``rows``, drawn from ``newg`` without the goals already open there.

        Rejection sampling on the shared distribution (exact: the option itself was chosen
        with the mass of the allowed goals); the few rows that keep drawing an open goal fall
        back to an explicit masked draw.
        """
        cdf = np.cumsum(newg[: self.G])
        total = cdf[-1]
        out = np.empty(len(rows), dtype=np.intp)
        todo = np.arange(len(rows))
        draw = np.minimum(np.searchsorted(cdf, self.rng.random(len(rows)) * total, side="right"), self.G - 1)
        for _ in range(4):
            open_here = np.zeros(len(todo), dtype=bool)
            for k in range(self.K):
                open_here |= self.goal[k, rows[todo]] == draw
            out[todo[~open_here]] = draw[~open_here]
            todo = todo[open_here]
            if not len(todo):
                return out
            draw = np.minimum(np.searchsorted(cdf, self.rng.random(len(todo)) * total, side="right"), self.G - 1)
        for i in todo:  # explicit masked draw
            p = newg[: self.G].copy()
            p[[g for g in self.goal[:, rows[i]] if g < self.G]] = 0.0
            c = np.cumsum(p)
            out[i] = (min(int(np.searchsorted(c, self.rng.random() * c[-1], side="right")), self.G - 1)
                      if c[-1] > 0 else int(np.argmax(newg[: self.G])))
        return out

    def _close(self, flat_slots: np.ndarray) -> None:
        """Close slots (flat indices into [K, N]), writing the goal's end into the history."""
        n = flat_slots % self.N
        self.hist_end.reshape(-1)[n * HISTORY + self.hslot.take(flat_slots)] = self.last_t.take(flat_slots)
        self.goal.reshape(-1)[flat_slots] = self.EMPTY
        if self.ref_rules:
            self.done.reshape(-1, self.S)[flat_slots] = False
            self.robot_done.reshape(-1, self.S)[flat_slots] = False

    # -- robot actions ---------------------------------------------------------------------
    def observe_robot(self, t: int, obj: int, dst: int) -> None:
        """A robot move advances a matching marker with probability ``robot_advance_p``.

        ``ours``: each particle's open goal that holds the node and reaches it best, wherever its marker is (a
        marker may jump back). ``reference`` (the reference's ``observe_robot``): every open goal whose marker has
        a path to the node within ``cont_hops``, each with its own draw, and the node is remembered for the day
        (a person's later move may open a goal from it: :meth:`observe_user`). A marker that can jump back keeps
        offering the step it jumped over: the robot then moves an object there and back, tick after tick."""
        v = self.g.node(obj, dst)
        if v is None:
            return
        self.stats["robot_updates"] += 1
        if self.robot_filter == "reference" and v not in self._robot_nodes:
            self._robot_nodes.append(v)
        match = self.member[self.goal, v]  # [K, N]
        if not match.any():
            return
        if self.ref_rules:  # done in every open goal that holds it, advanced or not (the reference's observe_robot)
            self.done[:, :, v] |= match
            self.robot_done[:, :, v] |= match
        if self.robot_filter == "reference":
            self._advance_reachable(v, match, t)
            return
        score = np.where(match, self.best_col[v][self.goal * self.S + self.marker], -1.0)
        slot = np.argmax(score, axis=0)
        has = match[slot, self._rows]
        adv = has & (self.rng.random(self.N) < self.robot_p)
        n = np.flatnonzero(adv)
        if len(n):
            s = slot[n]
            self.marker[s, n] = v
            if self.ref_rules:
                self.touch_t[s, n] = t
            r = self.rmark_pos[n]
            self.rmark_node[r, n] = v
            self.rmark_p[r, n] = np.maximum(self.p_node[self.goal[s, n], v], 1e-6)
            self.rmark_pos[n] = (r + 1) % ROBOT_MARKS

    def _advance_reachable(self, v: int, match: np.ndarray, t: int) -> None:
        """``robot_filter="reference"``: each open goal with a path from its marker to ``v`` advances by its
        own draw; the particle remembers ``v`` once (with the largest p_node among the goals that advanced)."""
        credit = np.where(match, self.best_col[v].take(self.goal * self.S + self.marker), 0.0)  # [K, N]
        adv = (credit > 0) & (self.rng.random(credit.shape) < self.robot_p)
        moved = adv.any(axis=0)
        if not moved.any():
            return
        self.marker[adv] = v
        if self.ref_rules:
            self.touch_t[adv] = t
        n = np.flatnonzero(moved)
        pn = np.where(adv, self.p_node[self.goal, v], 0.0).max(axis=0)[n]
        r = self.rmark_pos[n]
        self.rmark_node[r, n] = v
        self.rmark_p[r, n] = np.maximum(pn, 1e-6)
        self.rmark_pos[n] = (r + 1) % ROBOT_MARKS

    def observe_undo(self, t: int, obj: int, robot_dst: int) -> None:
        """The user returned an object the robot had placed: down-weight particles that counted on it."""
        v = self.g.node(obj, robot_dst)
        if v is None:
            return
        self.stats["undos"] += 1
        if self.ref_rules:  # the reference's observe_reaction: re-arm the node, once per goal the robot did it in
            rd = self.robot_done[:, :, v]
            if rd.any():
                pen = np.log(self.eps / (self.eps + self.p_node[self.goal, v]))  # [K, N]
                self.logw += np.where(rd, pen, 0.0).sum(axis=0)
                self.done[:, :, v] &= ~rd
                self.robot_done[:, :, v] = False
                self._normalise()
            return
        marked = self.rmark_node == v  # [R, N]
        if marked.any():
            p = np.where(marked, self.rmark_p, 0.0).max(axis=0)
            hit = p > 0
            self.logw[hit] += np.log(self.eps / (self.eps + p[hit]))
            self.rmark_node[marked] = -1
            self._normalise()

    # -- time ------------------------------------------------------------------------------
    def end_tick(self, t: int, user_acted: bool) -> None:
        """Idle hazard and stale closing, once per tick after its events (``filter_rules="reference"``: at each
        person's move instead, :meth:`_charge_time`)."""
        if self.ref_rules:
            return
        valid = self.goal != self.EMPTY
        if not valid.any():
            return
        if not user_acted:
            n_open = valid[0].astype(float)
            for k in range(1, self.K):
                n_open += valid[k]
            self.logw -= self.dt / self.tau * n_open
        idle = valid & (self.last_t < t)
        p_close = 1.0 - math.exp(-self.dt / self.stale)
        close = idle & (self.rng.random(idle.shape) < p_close)
        if close.any():
            self._close(np.flatnonzero(close))
        self._normalise()

    # -- weights ---------------------------------------------------------------------------
    def weights(self) -> np.ndarray:
        w = np.exp(self.logw - self.logw.max())
        return w / w.sum()

    def done_share(self, goal: int) -> np.ndarray:
        """P(node done | ``goal`` open) for every node (``filter_rules="reference"``): the weight of the particles in
        which ``goal`` is open with the node in that slot's done set, over the weight of those in which it is open
        (the reference's ``actuation_view`` done mass); zeros where it is open nowhere."""
        slot_w = np.where(self.goal == goal, self.weights()[None, :], 0.0)  # [K, N]
        p_open = float(slot_w.sum())
        if p_open <= 0.0:
            return np.zeros(self.S)
        return np.einsum("kn,kns->s", slot_w, self.done) / p_open

    def ess(self) -> float:
        w = self.weights()
        return float(1.0 / np.sum(w * w))

    def _normalise(self) -> None:
        self.logw -= self.logw.max()
        w = np.exp(self.logw, out=self._w)
        if w.sum() ** 2 < self.resample_frac * self.N * np.dot(w, w):  # ESS < frac * N
            self.resample()

    def resample(self) -> None:
        """Systematic resampling; weights become equal."""
        w = self.weights()
        pos = (self.rng.random() + np.arange(self.N)) / self.N
        idx = np.minimum(np.searchsorted(np.cumsum(w), pos), self.N - 1)
        names = ("goal", "marker", "open_t", "last_t", "hslot", "rmark_node", "rmark_p")
        for name in names + (("done", "robot_done", "touch_t") if self.ref_rules else ()):
            setattr(self, name, getattr(self, name).take(idx, axis=1))  # stays C-contiguous
        for name in ("hist_goal", "hist_start", "hist_end", "hlen", "rmark_pos"):
            setattr(self, name, getattr(self, name).take(idx, axis=0))
        self.logw = np.zeros(self.N)
        self._w = np.ones(self.N)
        self.stats["resamples"] += 1

    # -- beliefs for the planner and the transformer ---------------------------------------
    def open_goals(self, min_weight: float = 0.0) -> list[OpenGoal]:
        """The posterior over (goal, marker) pairs, pooled over particles, heaviest first."""
        valid = self.goal != self.EMPTY
        if not valid.any():
            return []
        w = np.broadcast_to(self.weights()[None, :], valid.shape)[valid]
        key = self.goal[valid] * self.S + self.marker[valid]
        uk, inv = np.unique(key, return_inverse=True)
        tot = np.bincount(inv, weights=w)
        lt = np.bincount(inv, weights=w * self.last_t[valid]) / np.maximum(tot, 1e-300)
        ot = np.bincount(inv, weights=w * self.open_t[valid]) / np.maximum(tot, 1e-300)
        order = np.argsort(-tot)
        return [OpenGoal(int(uk[i] // self.S), int(uk[i] % self.S), float(tot[i]), float(lt[i]), float(ot[i]))
                for i in order if tot[i] >= min_weight]

    def goal_marginals(self) -> np.ndarray:
        """P(goal g is open) for every goal."""
        out = np.zeros(self.G + 1)
        w = self.weights()
        for k in range(self.K):
            np.add.at(out, self.goal[k], w)
        return np.minimum(out[: self.G], 1.0)

    def map_history(self) -> list[tuple[int, int, int]]:
        """Today's goals (goal, start, end), in order of start: the goal sequence with the most
        posterior weight (particles pooled by their sequence), timed by its heaviest particle."""
        version = (self.stats["user_updates"], self.stats["resamples"])
        if self._hist_version != version:
            self._hist_version = version
            H = int(self.hlen.max())
            if H == 0:
                self._hist_members = None
            else:
                # hash each particle's goal sequence to one integer (wrap-around is fine), pool weights
                key = (self.hist_goal[:, :H] + 1) @ self._hist_hash[:H]
                uk, inv = np.unique(key, return_inverse=True)
                tot = np.bincount(inv, weights=self.weights())
                self._hist_members = np.flatnonzero(inv == int(np.argmax(tot)))
        if self._hist_members is None:
            return []
        m = self._hist_members
        n = int(m[np.argmax(self.logw[m])])
        k = int(self.hlen[n])
        hist_end = self.hist_end[n].copy()
        for s in range(self.K):
            if self.goal[s, n] != self.EMPTY:
                hist_end[self.hslot[s, n]] = self.last_t[s, n]
        out = [(int(self.hist_goal[n, i]), int(self.hist_start[n, i]), int(hist_end[i])) for i in range(k)]
        return sorted(out, key=lambda x: x[1])
