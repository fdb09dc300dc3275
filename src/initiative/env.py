"""A Gymnasium view of the closed loop, for learners that want ``reset``/``step``.

One episode is one day of one household. At each step the agent gives the robot moves
for the current tick (a tuple of ``(object_index, destination_index)`` pairs, at most
``max_moves_per_tick`` applied), the simulated person reacts and follows the plan, and
the observation is the state at the next tick. Indices refer to ``env.node_ids``.

The reward of a tick is ``skipped - undo - corrected`` (the net moves the robot saved the
person minus the perturbations it caused), so the return of a day is
``baseline x (net saved % - perturbed %) / 100``. ``info`` is empty while the episode runs
and carries the day's raw evaluation counts (plan length, skipped, as-is, corrected, undo,
rejections) only on the step that ends it, so that any other weighting can be computed
afterwards without handing the agent the plan or the outcome categories as it acts. The
observation holds exactly what a robot may see: the time, the arrangement and the events
(with their actor), never the plan.

Registered ids (``import initiative`` registers them; docs/env.md)::

    gym.make("initiative/HomerPlus-v0", household="A", data=None)   # HOMER+ (--data, $INITIATIVE_DATA, fetch cache)
    gym.make("initiative/Generated-v0", seed=0, index=0, days=75)   # a generated household, made on the fly
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .data.model import Household, Move
from .metrics import effort_balance
from .sim.events import ROBOT
from .sim.loop import DaySim, LoopConfig
from .sim.protocols import get_protocol
from .sim.users import make_user
from .sim.world import World


class ProactiveHomeEnv(gym.Env):
    metadata = {"render_modes": ["ansi"]}

    def __init__(self, household: Household, user: str = "scripted", user_options: dict | None = None,
                 loop: LoopConfig = LoopConfig(), render_mode: str | None = None, protocol: str | None = None,
                 **_future: Any):
        if _future:
            from .errors import UsageError

            raise UsageError(f"ProactiveHomeEnv: unknown keyword {', '.join(sorted(_future))}")
        from dataclasses import replace

        self.household = household
        self.user = make_user(user, **(user_options or {}))
        self.cfg = replace(loop, protocol=protocol) if protocol is not None else loop  # "net" or "paper"
        self.render_mode = render_mode
        self.node_ids = list(household.nodes)
        self.index = {nid: i for i, nid in enumerate(self.node_ids)}
        n = len(self.node_ids)
        proto = get_protocol(self.cfg.protocol)  # its ticks, and what it prepares once (the paper protocol's script lines)
        self.ticks = list(proto.ticks(household))
        self._prepared = proto.prepare(household)
        event = spaces.Dict({"obj": spaces.Discrete(n), "src": spaces.Discrete(n), "dst": spaces.Discrete(n),
                             "actor": spaces.Discrete(2)})  # actor 0 = user, 1 = robot
        self.observation_space = spaces.Dict({
            "t": spaces.Box(0, 24 * 60, shape=(), dtype=np.int64),
            "day": spaces.Discrete(len(household.days)),
            "arrangement": spaces.MultiDiscrete(np.full(n, n)),  # parent index of every node (home: itself)
            "events": spaces.Sequence(event, stack=False),  # what happened during the previous tick
        })
        self.action_space = spaces.Sequence(spaces.Tuple((spaces.Discrete(n), spaces.Discrete(n))), stack=False)
        self._world = World(household)
        self._prepared.apply(self._world)
        self._sim: DaySim | None = None
        self._k = 0

    def _obs(self, events) -> dict[str, Any]:
        arr = np.array([self.index[p] if p is not None else i
                        for i, p in enumerate(self._world.arrangement[nid] for nid in self.node_ids)], dtype=np.int64)
        evs = tuple({"obj": self.index[e.obj], "src": self.index[e.src], "dst": self.index[e.dst],
                     "actor": int(e.actor == ROBOT)} for e in events)
        t = self.ticks[min(self._k, len(self.ticks) - 1)]
        return {"t": np.array(t, dtype=np.int64), "day": self._sim.day.index if self._sim else 0,
                "arrangement": arr, "events": evs}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """``options={"day": k}`` picks the day; otherwise a day is drawn with the env's seeded generator."""
        super().reset(seed=seed)
        day_index = (options or {}).get("day")
        if day_index is None:
            day_index = int(self.np_random.integers(len(self.household.days)))
        day = self.household.days[int(day_index)]
        self._world.reset()
        self._sim = DaySim(self.household, day, None, self.user, self.cfg, self._world, evaluated=True,
                           rng=np.random.default_rng(self.np_random.integers(2**63)),
                           lines=self._prepared.day_input(day))
        self._sim.begin()
        self._k = 0
        return self._obs(()), {}

    def _info(self) -> dict[str, Any]:
        """The day's evaluation counts: only for the step that ends the episode."""
        assert self._sim is not None
        c = self._sim.ledger.counts()
        c["rejected_by_reason"] = {}
        for r in self._sim.ledger.rejections:
            c["rejected_by_reason"][r.reason] = c["rejected_by_reason"].get(r.reason, 0) + 1
        return c

    def step(self, action):
        if self._sim is None:
            raise RuntimeError("call reset() before step()")
        t = self.ticks[self._k]
        moves = []
        for pair in action or ():
            oi, di = int(pair[0]), int(pair[1])
            obj, dst = self.node_ids[oi], self.node_ids[di]
            moves.append(Move(t, obj, self._world.arrangement[obj], dst))  # type: ignore[arg-type]
        before = self._sim.ledger.counts()
        events = self._sim.tick(t, act=True, moves=moves)
        after = self._sim.ledger.counts()
        reward = float(effort_balance(after) - effort_balance(before))
        self._k += 1
        terminated = self._k >= len(self.ticks)
        if terminated:
            self._sim.finish(retrain_due=False)
        return self._obs(events), reward, terminated, False, self._info() if terminated else {}

    def render(self):
        if self.render_mode != "ansi" or self._sim is None:
            return None
        c = self._sim.ledger.counts()
        t = self.ticks[min(self._k, len(self.ticks) - 1)]
        return (f"day {self._sim.day.name} {t // 60:02d}:{t % 60:02d}  skipped {c['skipped']}  as-is {c['as_is']}  "
                f"corrected {c['corrected']}  undo {c['undo']}  robot moves {c['robot_moves']}")


def make_homer_plus(household: str = "A", data: str | None = None, **kwargs: Any) -> ProactiveHomeEnv:
    """``initiative/HomerPlus-v0``: one HOMER+ household; the data is found as by every command
    (``data``, else ``$INITIATIVE_DATA``, else the cache that ``initiative data fetch`` fills)."""
    from .data.paths import load_households, parse_households, resolve_data_root

    root = resolve_data_root(data)
    keys = parse_households(str(household), root)
    if len(keys) != 1:
        from .errors import UsageError

        raise UsageError(f"household={household!r}: give one household key (e.g. 'A')")
    return ProactiveHomeEnv(load_households(keys, root)[0], **kwargs)


def make_generated(seed: int = 0, index: int = 0, days: int = 75, scenarios: tuple = (),
                   **kwargs: Any) -> ProactiveHomeEnv:
    """``initiative/Generated-v0``: household ``index`` of generator seed ``seed`` (the files that
    ``initiative data generate --seed SEED`` writes for it), generated in a temporary folder."""
    import tempfile
    from pathlib import Path

    from .data.compact import load_household
    from .data.generator import generate_household, load_library, parse_scenario, write_generated
    from .errors import UsageError

    if days < 1 or index < 0:
        raise UsageError(f"initiative/Generated-v0: days={days} must be >= 1 and index={index} >= 0")
    parsed = [parse_scenario(s) if isinstance(s, str) else s for s in scenarios]
    g = generate_household(load_library(None), int(seed), int(index), int(days), parsed)
    with tempfile.TemporaryDirectory(prefix="initiative-env-") as tmp:
        path = write_generated(Path(tmp), g)  # written and read back: the loader's checks apply
        # built before the folder goes: the paper protocol (the default) reads the script lines here
        return ProactiveHomeEnv(load_household(path, key=g.key), **kwargs)


def register_envs() -> None:
    """Register the ids with Gymnasium (idempotent; ``import initiative`` already arranges it)."""
    from . import _register_gym_envs

    _register_gym_envs()


__all__ = ["ProactiveHomeEnv", "make_homer_plus", "make_generated", "register_envs"]
