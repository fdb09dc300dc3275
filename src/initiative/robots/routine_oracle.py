"""The routine oracle: a ceiling for robots that learn routines, on generated households only.

The one-tick Oracle knows the day's own draw (which no routine model can know), so it is no ceiling for a
learned robot. This robot knows instead what a perfect routine learner could know: the household's *person
model* (activity scripts, start-time distributions, weekly structure, habits, the scenario of change), rebuilt
from the generator's seed, but not the day's random draws. It samples ``samples`` other draws of every day
from that model and, at each tick, weighs them by how well they agree with what the person has done today
(a posterior over the day's draw: a draw that disagrees on an object's place is down-weighted by
``mismatch`` per object). For every object it then reads off the predictive distribution of the object's next
move within ``horizon`` minutes and moves it to the most likely destination when that probability reaches
``threshold`` (most probable first, at most the loop's cap per tick). Under the scripted user a wrong move
costs a correction (perturbed) but no net saved, so the net-optimal rule is a low threshold: the defaults
(highest net saved on generated *tuning* seeds, ``benchmarks/routine_ceiling.py``; never on held-out ones)
buy their net saved with more perturbation than the learned robots have; read the ceiling as one on net saved.

It is privileged (it reads the generator's metadata, which no other robot sees) and marked so in results.
"""

from __future__ import annotations

import json
import math
import random
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from ..data.model import Move
from ..errors import UsageError
from ..options import config_from_options
from ..sim.events import Event, View
from ..sim.protocols import tick_cap
from .base import BaseRobot, RobotContext

NEVER = np.iinfo(np.int32).max


@dataclass
class RoutineOracleConfig:
    # Defaults chosen on generated tuning seed 1 (3 households x 40 days, scripted user) by
    # benchmarks/routine_ceiling.py: highest mean net saved (docs/tuning/routine_oracle*.md, docs/ceiling.md).
    samples: int = 256  # other draws of each day from the person model
    threshold: float = 0.05  # act when P(the object's next move goes to d within the horizon) >= threshold
    horizon: int = 30  # minutes ahead that a next move may lie
    mismatch: float = 0.6  # weight factor of a draw per object whose place disagrees with today's observations

    def check(self) -> None:
        if self.samples < 1:
            raise UsageError(f"routine-oracle option samples={self.samples}: must be >= 1")
        if not 0.0 < self.threshold <= 1.0:
            raise UsageError(f"routine-oracle option threshold={self.threshold}: must be in (0, 1]")
        if not 0 <= self.horizon <= 1440:
            raise UsageError(f"routine-oracle option horizon={self.horizon}: must be 0..1440 minutes")
        if not 0.0 < self.mismatch <= 1.0:
            raise UsageError(f"routine-oracle option mismatch={self.mismatch}: must be in (0, 1]")


def household_model(source: str | Path):
    """Rebuild a generated household's person model from its folder (meta.json and the set's generated.json)."""
    from ..data.generator import GENERATED_INDEX, load_library
    from ..data.generator.household import build_model
    from ..data.generator.scenarios import parse_scenario

    folder = Path(source)
    meta_path = folder / "meta.json"
    index_path = folder.parent / GENERATED_INDEX
    try:
        meta = json.loads(meta_path.read_text())
    except (OSError, ValueError) as exc:
        raise UsageError(f"routine-oracle: cannot read {meta_path}: {exc}") from None
    gen = meta.get("generator") if isinstance(meta, dict) else None
    if not isinstance(gen, dict) or "seed" not in gen or "index" not in gen:
        raise UsageError(f"routine-oracle: {meta_path} has no generator block: the routine oracle runs on "
                         "generated households only (it needs the person model behind the days)")
    try:
        index = json.loads(index_path.read_text())
    except (OSError, ValueError) as exc:
        raise UsageError(f"routine-oracle: cannot read {index_path} (written by `initiative data generate` beside "
                         f"the households): {exc}") from None
    lib = load_library()
    if index.get("library_sha256") != lib.sha256:
        raise UsageError(f"routine-oracle: {index_path}: the households were generated from another library "
                         f"(sha256 {index.get('library_sha256')}, this package has {lib.sha256}): regenerate them")
    scenarios = [parse_scenario(s) for s in index.get("scenarios", [])]
    key = meta["household"].removeprefix("Household")
    model, _played = build_model(lib, gen["seed"], gen["index"], index["days"], scenarios,
                                 total=index.get("households"), key=key)
    return model


class RoutineOracle(BaseRobot):
    name = "routine-oracle"

    def __init__(self, ctx: RobotContext, cfg: RoutineOracleConfig):
        super().__init__(ctx)
        if not ctx.privileged_source:
            raise UsageError("routine-oracle needs the generated household's folder (privileged_source); the "
                             "experiment runner provides it")
        self.cfg = cfg
        self.cap = tick_cap(ctx.loop, own=True)
        model = household_model(ctx.privileged_source)
        rng = random.Random(f"routine-oracle/{ctx.seed}")
        self._draws = [model.sample(random.Random(rng.getrandbits(64))) for _ in range(cfg.samples)]
        self._n_test = len(self._draws[0]["test"])
        self._n_days = model.days
        info = ctx.household
        self.objects = sorted(info.initial_arrangement)
        self.col = {o: i for i, o in enumerate(self.objects)}
        self.k_of = {t: k for k, t in enumerate(info.ticks)}
        self._log_mis = math.log(cfg.mismatch)
        self.acted = 0

    # -- the day's draws, as arrays ------------------------------------------------------
    def _day_records(self, day: int) -> list[list[dict]]:
        n_train = self._n_days - self._n_test
        split, idx = ("train", day) if day < n_train else ("test", day - n_train)
        stem = f"{idx:03d}"
        return [d[split][stem]["events"] if stem in d[split] else [] for d in self._draws]

    def start_day(self, day: int, arrangement: Mapping[int, int | None]) -> None:
        ticks = list(self.household.ticks)
        K, O = len(ticks), len(self.objects)
        init = np.array([self.household.initial_arrangement[o] for o in self.objects], dtype=np.int64)
        recs = self._day_records(day)
        R = len(recs)
        loc = np.empty((R, K, O), dtype=np.int64)  # place of each object at the start of tick k, per draw
        nxt_t = np.full((R, K, O), NEVER, dtype=np.int32)  # tick of the object's first move at tick >= k
        nxt_d = np.full((R, K, O), -1, dtype=np.int64)  # its destination
        for r, events in enumerate(recs):
            by_k: dict[int, list[tuple[int, int]]] = {}
            for e in events:
                k = self.k_of.get(e["t"])
                c = self.col.get(e["obj"])
                if k is not None and c is not None:
                    by_k.setdefault(k, []).append((c, e["to"]))
            cur = init.copy()
            for k in range(K):
                loc[r, k] = cur
                for c, dst in by_k.get(k, ()):
                    cur[c] = dst
            t_next = np.full(O, NEVER, dtype=np.int32)
            d_next = np.full(O, -1, dtype=np.int64)
            for k in range(K - 1, -1, -1):
                for c, dst in by_k.get(k, ()):
                    t_next[c], d_next[c] = k, dst
                nxt_t[r, k], nxt_d[r, k] = t_next, d_next
        self._loc, self._nxt_t, self._nxt_d = loc, nxt_t, nxt_d
        # what the person has done today: the place each object has from their own moves
        self._user_place = init.copy()
        self._before_robot = np.full(O, -1, dtype=np.int64)  # where the object was when the robot moved it
        self._robot_place = np.full(O, -1, dtype=np.int64)

    def observe(self, t: int, events: Sequence[Event]) -> None:
        for e in events:
            c = self.col.get(e.obj)
            if c is None:
                continue
            if e.actor == "robot":
                if self._robot_place[c] < 0:
                    self._before_robot[c] = self._user_place[c]
                self._robot_place[c] = e.dst
            else:
                self._user_place[c] = e.dst
                self._robot_place[c] = -1
                self._before_robot[c] = -1

    def _weights(self, k: int) -> np.ndarray:
        loc = self._loc[:, k, :]
        touched = self._robot_place >= 0
        # a robot-moved object agrees with a draw that has it where it was or where the robot put it
        # (the person's own move there is then absorbed: skipped moves leave no event)
        agree = np.where(touched, (loc == self._before_robot) | (loc == self._robot_place), loc == self._user_place)
        mis = (~agree).sum(axis=1)
        logw = mis * self._log_mis
        w = np.exp(logw - logw.max())
        return w / w.sum()

    def act(self, t: int, view: View) -> Sequence[Move]:
        k = self.k_of.get(t)
        if k is None:
            return ()
        w = self._weights(k)
        limit = k + self.cfg.horizon // self.household.dt
        soon = self._nxt_t[:, k, :] <= limit  # (R, O)
        dst = self._nxt_d[:, k, :]
        cands: list[tuple[float, int, int]] = []
        # only objects whose total mass of a move soon reaches the threshold can have one destination that does
        cols = np.nonzero(w @ soon >= self.cfg.threshold)[0]
        for c in cols:
            rows = soon[:, c]
            dests, inv = np.unique(dst[rows, c], return_inverse=True)
            mass = np.bincount(inv, weights=w[rows])
            j = int(np.argmax(mass))  # ties: the smallest node id (np.unique sorts)
            d, p = int(dests[j]), float(mass[j])
            obj = self.objects[c]
            if p >= self.cfg.threshold and view.arrangement.get(obj) != d:
                cands.append((p, obj, d))
        cands.sort(key=lambda x: (-x[0], x[1]))
        moves = [view.move(obj, d, "routine") for _p, obj, d in cands[: self.cap]]
        self.acted += len(moves)
        return moves

    def report(self) -> dict:
        return {"privileged": "person model of the generated household", "samples": self.cfg.samples,
                "threshold": self.cfg.threshold, "horizon": self.cfg.horizon, "moves": self.acted}


def make(ctx: RobotContext) -> RoutineOracle:
    cfg = config_from_options(RoutineOracleConfig, ctx.options, "routine-oracle")
    cfg.check()
    return RoutineOracle(ctx, cfg)
