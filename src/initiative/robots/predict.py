"""Prediction interface for robots that forecast the person's relocations, and shared machinery.

``act()`` is all the closed loop needs. Offline (open-loop) evaluation needs more: what the
robot *believes* will happen over the next ticks, whether or not it would act on it. A robot
that can say so implements the optional :class:`Predictor` protocol::

    def predict(self, t: int, view: View, horizon: int) -> Rollout: ...

called at the same moment as ``act(t, view)`` (before the person acts at ``t``). Step ``s`` of
the returned :class:`Rollout` is the predicted arrangement *after the person's moves at tick
t + s*dt*, so step 0 is the very next moves. Each step gives, per movable object, its most
likely parent and that parent's probability; that is enough for SLaTe-PRO's relocation rule
(:meth:`Rollout.relocations`) and for its sliding-window metric
(:mod:`initiative.experiments.offline`).

:class:`PredictiveRobot` is a base class for learned baselines: it records each day's
arrangement at every tick from ``observe``/``end_of_day`` (user *and* robot moves: in the
closed loop the robot learns from the joint sequence), retrains when the loop says so (the
work is deferred to the next ``start_day``, so the retraining due after the last day of a
stream is never paid for), and turns a rollout into robot moves: every object predicted to be
relocated within ``horizon`` ticks with confidence above ``threshold`` is moved now.
"""

from __future__ import annotations

import hashlib
import math
import os
import zipfile
import time
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Mapping, Protocol, Sequence, runtime_checkable

import numpy as np

from ..data.errors import DataError
from ..data.model import HouseholdInfo, Move
from ..errors import UsageError
from ..options import config_from_options
from ..sim.events import DayLog, Event, View
from ..sim.protocols import tick_cap
from .base import BaseRobot, RobotContext


@dataclass(frozen=True)
class PredictedMove:
    """One object the rollout says will be relocated, by SLaTe-PRO's rule (see Rollout.relocations)."""

    obj: int
    dst: int
    step: int  # first roll-out step at which the most likely parent differs from the current one
    confidence: float  # the highest probability of ``dst`` from ``step`` on, while it stays the most likely
    best_step: int  # the step with that probability


@dataclass(frozen=True)
class Rollout:
    """Predicted parents of the movable objects over the next ``horizon`` ticks.

    ``parent[s, i]`` is the most likely parent of ``objects[i]`` after the person's moves at
    tick ``t + s*dt``, ``confidence[s, i]`` its probability; ``current[i]`` is where the object
    is when the prediction is made.
    """

    t: int
    dt: int
    objects: tuple[int, ...]
    current: np.ndarray  # [O] node ids
    parent: np.ndarray  # [H, O] node ids
    confidence: np.ndarray  # [H, O] in [0, 1]

    @property
    def horizon(self) -> int:
        return int(self.parent.shape[0])

    @staticmethod
    def stay(t: int, dt: int, objects: Sequence[int], current: np.ndarray, horizon: int) -> "Rollout":
        """The no-change prediction (for ticks where a model has nothing to go on)."""
        cur = np.asarray(current, dtype=np.int64)
        return Rollout(t, dt, tuple(objects), cur, np.tile(cur, (horizon, 1)), np.ones((horizon, len(cur))))

    def relocations(self, horizon: int | None = None) -> list[PredictedMove]:
        """SLaTe-PRO's rule: the destination is frozen at the *first* step whose most likely parent
        differs from the current one; the confidence is the largest probability of that destination
        over the following steps while it remains the most likely parent (a contiguous run)."""
        h = self.horizon if horizon is None else min(horizon, self.horizon)
        out = []
        changed = self.parent[:h] != self.current[None, :]
        for i in np.flatnonzero(changed.any(axis=0)):
            s0 = int(np.argmax(changed[:, i]))
            dst = int(self.parent[s0, i])
            best, best_s = float(self.confidence[s0, i]), s0
            for s in range(s0 + 1, h):
                if self.parent[s, i] != dst:
                    break
                if self.confidence[s, i] > best:
                    best, best_s = float(self.confidence[s, i]), s
            out.append(PredictedMove(self.objects[i], dst, s0, best, best_s))
        return out


@runtime_checkable
class Predictor(Protocol):
    """Optional: robots that can forecast relocations implement this (used by offline evaluation)."""

    def predict(self, t: int, view: View, horizon: int) -> Rollout: ...


def supports_prediction(robot: Any) -> bool:
    return callable(getattr(robot, "predict", None))


# --------------------------------------------------------------------------------------------
# Day traces: what a learned model trains on


@dataclass
class DayTrace:
    """The parent of every movable object at every tick of one day, as the robot saw it.

    ``parents[k, i]`` is the parent of ``objects[i]`` after everything that happened at tick
    ``day_start + k*dt`` (robot moves first, then the person's). ``activity`` is only set on the
    privileged offline path (``--privileged-activity``); the closed loop never provides it.
    """

    day: int
    parents: np.ndarray  # [K, O] int64 node ids
    activity: tuple[str, ...] | None = None
    robot_moves: int = 0


class TraceBuilder:
    """Builds a DayTrace from tick-by-tick observations (or from a whole DayLog)."""

    def __init__(self, info: HouseholdInfo):
        self.info = info
        self.objects = info.objects
        self.index = {o: i for i, o in enumerate(self.objects)}
        self.initial = np.array([info.initial_arrangement[o] for o in self.objects], dtype=np.int64)
        self.n_ticks = len(info.ticks)

    def tick_index(self, t: int) -> int:
        return (t - self.info.day_start) // self.info.dt

    def from_events(self, day: int, events: Sequence[Event], start: np.ndarray | None = None) -> DayTrace:
        state = (self.initial if start is None else start).copy()
        parents = np.empty((self.n_ticks, len(self.objects)), dtype=np.int64)
        ev = sorted(events, key=lambda e: e.t)  # stable: keeps the order within a tick
        j = 0
        robot = 0
        for k, t in enumerate(self.info.ticks):
            while j < len(ev) and ev[j].t <= t:
                e = ev[j]
                i = self.index.get(e.obj)
                if i is not None:
                    state[i] = e.dst
                robot += e.actor == "robot"
                j += 1
            parents[k] = state
        return DayTrace(day, parents, robot_moves=robot)

    def state_of(self, arrangement: Mapping[int, int | None]) -> np.ndarray:
        return np.array([arrangement[o] for o in self.objects], dtype=np.int64)


# --------------------------------------------------------------------------------------------
# Options


def with_preset(cls: type, options: Mapping[str, Any] | None, robot: str) -> dict[str, Any]:
    """``options`` on top of the preset they name (``preset=NAME``, default ``shipped``), as GAP's
    ``GapConfig.from_options`` does: a config class declares its presets as ``cls.PRESETS`` (name ->
    the values that preset changes from the dataclass defaults); explicit options win over the preset.
    The result names the preset, so a report says which one a run started from."""
    options = dict(options or {})
    presets: Mapping[str, Mapping[str, Any]] = getattr(cls, "PRESETS", None) or {}
    if not presets:
        return options
    name = options.pop("preset", "shipped")
    if name not in presets:
        raise UsageError(f"robot {robot!r} option preset={name!r}: choose one of {', '.join(presets)}")
    return {**presets[name], **options, "preset": name}


def parse_options(cls: type, options: Mapping[str, Any], robot: str) -> Any:
    """The robot's typed config from ``--robot-opt`` values on top of its preset (:func:`with_preset`;
    unknown keys and wrong types are UsageErrors, see :func:`initiative.options.config_from_options`),
    then its own ``check()``."""
    cfg = config_from_options(cls, with_preset(cls, options, robot), f"robot {robot!r}")
    if isinstance(cfg, ActConfig):
        check_act_config(cfg, robot)
    check = getattr(cfg, "check", None)
    if callable(check):
        check()
    return cfg


@dataclass
class ActConfig:
    """How a predictive robot turns a rollout into moves (shared by every learned baseline)."""

    threshold: float = 0.5  # act on predicted relocations whose confidence exceeds this
    horizon: int = 6  # the predictive window, in ticks (6 = 60 min, SLaTe-PRO's lookahead_steps)
    max_moves: int | None = None  # per tick, at most the loop's cap; None: the loop's (sim.protocols.tick_cap)
    guard_children: bool = False  # never place X onto a node that has been seen inside/on X
    hold: bool = False  # leave objects the robot placed alone until the person moves them
    train_window: int = 75  # retrain on the newest this many days (0: all): a flat cost per day over a long
    # deployment, inactive up to 75 days (docs/long-run.md)


def check_act_config(cfg: ActConfig, robot: str) -> None:
    """Ranges of the options every predictive robot shares (a confidence, a window, a cap)."""
    if not 0.0 <= cfg.threshold <= 1.0:
        raise UsageError(f"robot {robot!r} option threshold={cfg.threshold!r}: must be a confidence in [0, 1]")
    if not 1 <= cfg.horizon <= 1440:  # no day has more ticks than minutes: a longer window is a typo, not a plan
        raise UsageError(f"robot {robot!r} option horizon={cfg.horizon!r}: must be 1..1440 ticks (at most a day)")
    if cfg.max_moves is not None and cfg.max_moves < 1:
        raise UsageError(f"robot {robot!r} option max_moves={cfg.max_moves!r}: must be >= 1 (leave it unset for the "
                         "loop's cap)")
    if cfg.train_window < 0:
        raise UsageError(f"robot {robot!r} option train_window={cfg.train_window!r}: must be >= 0 (0 = all days)")


def check_training_ranges(cfg: Any, robot: str, at_least_one: Sequence[str], non_negative: Sequence[str]) -> None:
    """Counts a learned robot's training needs (sizes, epochs, days) and a learning rate > 0, checked up front."""
    for names, low in ((at_least_one, 1), (non_negative, 0)):
        for name in names:
            if getattr(cfg, name) < low:
                raise UsageError(f"{robot} option {name}={getattr(cfg, name)!r}: must be >= {low}")
    if not (isinstance(cfg.lr, (int, float)) and math.isfinite(cfg.lr) and cfg.lr > 0):
        raise UsageError(f"{robot} option lr={cfg.lr!r}: must be a finite number > 0")
    save = getattr(cfg, "save", "")
    refuse = writable_checkpoint_target(Path(save)) if save else None
    if refuse:  # up front, not at the first retrain: a user's file at save= is never overwritten
        raise UsageError(f"robot {robot!r}: save={save}: {refuse}; choose a new file name")


@dataclass
class CheckpointConfig(ActConfig):
    """Act rule plus sharing a trained model between runs (learned baselines only)."""

    checkpoint: str = ""  # load a trained model from this file (written by save=)
    save: str = ""  # write the model to this file after every training round


CHECKPOINT_FORMAT = 1


class CheckpointFieldError(ValueError):
    """A malformed field of a checkpoint's model state; ``load_checkpoint`` names the file and ``model.FIELD``."""

    def __init__(self, field: str, message: str):
        super().__init__(f"{field}: {message}")
        self.field, self.message = field, message


def writable_checkpoint_target(path: Path) -> str | None:
    """Why ``save=`` must not write ``path`` (None: a new file, or a checkpoint this project wrote)."""
    if path.is_symlink():
        return "is a symbolic link (its target is not this project's to replace)"
    if not path.exists():
        return None
    if not path.is_file():
        return "exists and is not a regular file (a folder, a device, a pipe ...)"
    return None if is_project_checkpoint(path) else "exists and is not a checkpoint this project wrote"


def is_project_checkpoint(path: Path) -> bool:
    """A torch zip (CRC intact) whose state is a dict of CHECKPOINT_FORMAT naming a robot: what save= writes."""
    import torch

    try:
        with zipfile.ZipFile(path) as z:
            if z.testzip() is not None:
                return False
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception:  # noqa: BLE001 - anything unreadable is not ours
        return False
    return isinstance(state, dict) and state.get("format") == CHECKPOINT_FORMAT and isinstance(state.get("robot"), str) \
        and "model" in state


def check_checkpoint_archive(path: Path, robot: str) -> None:
    """The zip torch.save writes, every member's CRC checked (torch.load does not: a flipped bit loads)."""
    try:
        with zipfile.ZipFile(path) as z:
            bad = z.testzip()
    except (zipfile.BadZipFile, OSError, EOFError, ValueError, NotImplementedError) as e:
        raise DataError(path, None, f"not a {robot} checkpoint (not an intact torch zip: {e})") from None
    if bad is not None:
        raise DataError(path, None, f"corrupt: member {bad} fails its CRC check (the file changed after it was "
                        "written)")


def check_checkpoint_values(path: Path, state: Mapping[str, Any], net: Any = None) -> None:
    """Every float in the state finite; the net's tensors of the dtypes (and shapes) the robot's net has, or
    floating point when it has none yet; a stored learning rate finite and >= 0 (0: none recorded)."""
    import torch

    expected = net.state_dict() if net is not None and hasattr(net, "state_dict") else None
    stack: list[tuple[Any, str, int]] = [(state.get("model"), "model", 0)]
    while stack:
        v, field, depth = stack.pop()
        if field == "model.training":  # the training log (its val_nll may be inf with no validation days)
            continue
        if depth > 32:
            raise DataError(path, field, "nested too deeply")
        if isinstance(v, torch.Tensor):
            if v.is_floating_point() and v.numel() and not bool(torch.isfinite(v).all()):
                raise DataError(path, field, "holds NaN or infinite values (a diverged or damaged model)")
        elif isinstance(v, float):
            if not math.isfinite(v):
                raise DataError(path, field, f"must be finite, got {v}")
        elif isinstance(v, Mapping):
            stack.extend((x, f"{field}.{k}", depth + 1) for k, x in v.items())
        elif isinstance(v, (list, tuple)):
            stack.extend((x, f"{field}[{i}]", depth + 1) for i, x in enumerate(v))
    model = state.get("model")
    weights = model.get("net") if isinstance(model, Mapping) else None
    if isinstance(weights, Mapping):
        for k, t in weights.items():
            if not isinstance(t, torch.Tensor):
                raise DataError(path, f"model.net.{k}", f"must be a tensor, got {type(t).__name__}")
            want = expected.get(k) if expected is not None else None
            if want is not None and (t.dtype != want.dtype or t.shape != want.shape):
                raise DataError(path, f"model.net.{k}", f"is {str(t.dtype).replace('torch.', '')} "
                                f"{list(t.shape)}; this robot's net has {str(want.dtype).replace('torch.', '')} "
                                f"{list(want.shape)}")
            if want is None and not t.is_floating_point() and not k.endswith("num_batches_tracked"):
                raise DataError(path, f"model.net.{k}", f"must be floating point weights, got "
                                f"{str(t.dtype).replace('torch.', '')}")
    lr = model.get("lr") if isinstance(model, Mapping) else None
    if lr is not None and (isinstance(lr, bool) or not isinstance(lr, (int, float)) or not math.isfinite(lr) or lr < 0):
        raise DataError(path, "model.lr", f"must be a finite learning rate >= 0, got {lr!r}")
    for k, v in (state.get("architecture") or {}).items():
        if isinstance(v, float) and not math.isfinite(v):
            raise DataError(path, f"architecture.{k}", f"must be finite, got {v}")


def traces_fingerprint(traces: Sequence["DayTrace"]) -> str:
    """Identifies the exact days a model was fitted on (so a loaded model is not refitted on them)."""
    h = hashlib.sha256()
    for tr in traces:
        h.update(np.ascontiguousarray(tr.parents, dtype=np.int64).tobytes())
        h.update(repr(tr.activity).encode())
    return f"{len(traces)}:{h.hexdigest()[:32]}"


# --------------------------------------------------------------------------------------------
# Base class


class PredictiveRobot(BaseRobot):
    """Shared closed-loop behaviour of the learned baselines (see the module docstring).

    Subclasses implement ``fit(traces, warm)`` (train on the days seen so far: the newest
    ``train_window`` of them) and
    ``rollout(t, today, current, horizon) -> Rollout`` (``today`` holds the parents at the
    ticks already observed today), and set ``self.act_cfg``.
    """

    act_cfg: ActConfig
    accepts_activity_labels = False  # True for models with an activity input (the privileged offline path)

    def __init__(self, ctx: RobotContext):
        super().__init__(ctx)
        self.builder = TraceBuilder(ctx.household)
        self.objects = self.builder.objects
        self.traces: list[DayTrace] = []
        self.trained = False
        self.fits = 0
        self.fit_seconds: list[float] = []
        self._retrain_pending = False
        self._day = -1
        self._today: list[np.ndarray] = []
        self._today_events: list[Event] = []
        self._cache: tuple[tuple[int, int], Rollout] | None = None
        self._placed: dict[int, int] = {}  # obj -> where the robot put it (for ``hold``)
        self._children: dict[int, set[int]] = {}  # node -> nodes seen with it as their parent
        for o, parent in ctx.household.initial_arrangement.items():
            self._children.setdefault(parent, set()).add(o)
        self._privileged_activity: dict[int, tuple[str, ...]] = {}
        self._start_state = self.builder.initial.copy()
        self._fitted_on: str | None = None  # fingerprint of the days the current model was fitted on

    # -- checkpoints ------------------------------------------------------------------------
    #: config fields that must match between a checkpoint and the robot loading it (architecture)
    architecture_fields: tuple[str, ...] = ()

    def checkpoint_state(self) -> dict[str, Any]:  # pragma: no cover - subclasses
        raise NotImplementedError

    def load_checkpoint_state(self, state: Mapping[str, Any]) -> None:  # pragma: no cover - subclasses
        raise NotImplementedError

    def save_checkpoint(self, path: str | Path) -> None:
        """Write the trained model atomically (temporary file + rename): a killed run never leaves half a file.

        Only a new file, or a checkpoint this project wrote (its zip holds a state of CHECKPOINT_FORMAT), is
        written: a user's other file, a link, a device or a folder at ``path`` is refused with one line.
        """
        import torch

        path = Path(path)
        refuse = writable_checkpoint_target(path)
        if refuse:
            raise UsageError(f"robot {self.name!r}: save={path}: {refuse}; choose a new file name")
        cfg = self.act_cfg
        state = {"format": CHECKPOINT_FORMAT, "robot": self.name, "household": self.household.key,
                 "nodes": [int(n) for n in self.household.nodes], "objects": [int(o) for o in self.objects],
                 "architecture": {k: getattr(cfg, k) for k in self.architecture_fields},
                 "fitted_on": self._fitted_on or "", "fits": self.fits, "model": self.checkpoint_state()}
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
            torch.save(state, tmp)
            os.replace(tmp, path)
        except OSError as e:
            raise UsageError(f"robot {self.name!r}: save={path}: cannot write ({e.strerror or e})") from None

    def load_checkpoint(self, path: str | Path) -> None:
        """Load a model written by ``save=``; a missing, unreadable or mismatched file is one clear error."""
        import torch

        path = Path(path)
        if path.is_dir():
            raise UsageError(f"robot {self.name!r}: checkpoint={path}: is a directory, not a checkpoint file")
        if not path.is_file():
            raise UsageError(f"robot {self.name!r}: checkpoint={path}: no such file")
        check_checkpoint_archive(path, self.name)
        try:
            state = torch.load(path, map_location="cpu", weights_only=True)
        except Exception as e:  # noqa: BLE001 - any unpickling failure means "not a checkpoint"
            raise DataError(path, None, f"not a {self.name} checkpoint ({type(e).__name__})") from None
        if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT or "model" not in state:
            raise DataError(path, "format", f"not a {self.name} checkpoint (format {CHECKPOINT_FORMAT} expected)")
        if state.get("robot") != self.name:
            raise DataError(path, "robot", f"a {state.get('robot')!r} checkpoint, not {self.name!r}")
        if state.get("household") != self.household.key:
            raise DataError(path, "household", f"trained on household {state.get('household')!r}, not "
                            f"{self.household.key!r} (a model is tied to its household's routine)")
        if state.get("nodes") != [int(n) for n in self.household.nodes] or \
                state.get("objects") != [int(o) for o in self.objects]:
            raise DataError(path, "household", f"trained on a household {state.get('household')!r} whose scene "
                            "graph differs from this one")
        arch = state.get("architecture", {})
        if not isinstance(arch, dict):
            raise DataError(path, "architecture", f"must be a mapping of settings, got {type(arch).__name__}")
        if state.get("fitted_on") is not None and not isinstance(state["fitted_on"], str):
            raise DataError(path, "fitted_on", f"must be a fingerprint string, got {type(state['fitted_on']).__name__}")
        # a field a checkpoint lacks was added later: that model was trained with the field's default
        defaults = {f.name: f.default for f in fields(self.act_cfg)}
        for k in self.architecture_fields:
            saved = arch.get(k, defaults.get(k))
            if saved != getattr(self.act_cfg, k):
                raise UsageError(f"robot {self.name!r}: checkpoint={path} has {k}={saved!r}, this robot "
                                 f"{k}={getattr(self.act_cfg, k)!r} (pass --robot-opt {k}={saved})")
        check_checkpoint_values(path, state, getattr(self, "net", None))
        try:
            self.load_checkpoint_state(state["model"])
        except CheckpointFieldError as e:
            raise DataError(path, f"model.{e.field}", e.message) from None
        except (KeyError, RuntimeError, ValueError, TypeError) as e:
            raise DataError(path, "model", f"does not fit this robot ({type(e).__name__}: {str(e)[:120]})") from None
        self._fitted_on = state.get("fitted_on") or None
        self.trained = True

    # -- privileged path (offline evaluation of the activity-input variant only) -----------
    def give_privileged_activity(self, day: int, labels: Sequence[str]) -> None:
        """The data set's activity labels of a day. Only ``evaluate-offline --privileged-activity``
        calls this; the closed loop never does (robots do not see activity labels there)."""
        self._privileged_activity[day] = tuple(labels)

    # -- robot protocol --------------------------------------------------------------------
    def train_pending(self) -> bool:
        """Run the retraining the loop asked for (normally done at the next ``start_day``); True if it ran."""
        if not self._retrain_pending:
            return False
        self._retrain_pending = False
        traces = self.traces
        window = getattr(self.act_cfg, "train_window", 0)
        if window and len(traces) > window:
            traces = traces[-window:]
        fingerprint = traces_fingerprint(traces)
        if self.trained and fingerprint == self._fitted_on:
            return False  # a loaded checkpoint was fitted on exactly these days: nothing to learn
        t0 = time.perf_counter()
        self.fit(traces, warm=self.trained)
        self.fit_seconds.append(time.perf_counter() - t0)
        self.fits += 1
        self.trained = True
        self._fitted_on = fingerprint
        save = getattr(self.act_cfg, "save", "")
        if save:
            self.save_checkpoint(save)
        return True

    def start_day(self, day: int, arrangement: Mapping[int, int | None]) -> None:
        self.train_pending()
        self._day = day
        self._today = []
        self._today_events = []
        self._cache = None
        self._placed = {}
        self._start_state = self.builder.state_of(arrangement)

    def observe(self, t: int, events: Sequence[Event]) -> None:
        state = (self._today[-1] if self._today else self._start_state).copy()
        for e in events:
            i = self.builder.index.get(e.obj)
            if i is not None:
                state[i] = e.dst
            if e.actor == "user":
                self._placed.pop(e.obj, None)
            elif e.actor == "robot":
                self._placed[e.obj] = e.dst
            self._children.setdefault(e.dst, set()).add(e.obj)
        self._today_events.extend(events)
        self._today.append(state)

    def end_of_day(self, log: DayLog) -> None:
        trace = self.builder.from_events(log.day, log.events)
        trace.activity = self._privileged_activity.get(log.day)
        self.traces.append(trace)
        if log.retrain_due:
            self._retrain_pending = True

    def predict(self, t: int, view: View, horizon: int) -> Rollout:
        key = (view.day, t)
        if self._cache is not None and self._cache[0] == key and self._cache[1].horizon >= horizon:
            r = self._cache[1]
            return r if r.horizon == horizon else Rollout(r.t, r.dt, r.objects, r.current, r.parent[:horizon],
                                                          r.confidence[:horizon])
        current = self.builder.state_of(view.arrangement)
        k = self.builder.tick_index(t)
        if not self.trained or k <= 0:
            roll = Rollout.stay(t, self.household.dt, self.objects, current, horizon)
        else:
            seen = self._today[:k]
            seen = seen + [seen[-1] if seen else current] * (k - len(seen))  # robust to missed observe calls
            today = np.stack(seen)
            roll = self.rollout(t, today, current, horizon)
        self._cache = (key, roll)
        return roll

    def act(self, t: int, view: View) -> Sequence[Move]:
        if not self.trained:
            return ()
        cfg = self.act_cfg
        roll = self.predict(t, view, max(cfg.horizon, 1))
        cands = [p for p in roll.relocations(cfg.horizon) if p.confidence > cfg.threshold]
        cands.sort(key=lambda p: (-p.confidence, p.step, p.obj))
        # the loop's cap; none under the paper protocol, where these baselines emit every candidate
        cap = tick_cap(self.ctx.loop, cfg.max_moves)
        moves = []
        for p in cands:
            if cap is not None and len(moves) >= cap:
                break
            if cfg.hold and p.obj in self._placed:
                continue
            if self._is_inside(view.arrangement, p.dst, p.obj):
                continue  # the world would reject it: never place a node on its own descendant
            if cfg.guard_children and p.dst in self._seen_children(p.obj):
                continue
            moves.append(view.move(p.obj, p.dst, tag=self.name))
        return moves

    # -- helpers ---------------------------------------------------------------------------
    @staticmethod
    def _is_inside(arrangement: Mapping[int, int | None], node: int, of: int) -> bool:
        cur: int | None = node
        while cur is not None:
            if cur == of:
                return True
            cur = arrangement.get(cur)
        return False

    def _seen_children(self, node: int) -> set[int]:
        return self._children.get(node, set())

    def report(self) -> dict[str, Any]:
        return {"fits": self.fits, "fit_seconds": [round(s, 3) for s in self.fit_seconds],
                "act": {f.name: getattr(self.act_cfg, f.name) for f in fields(self.act_cfg)}}

    # -- subclass API ----------------------------------------------------------------------
    def fit(self, traces: Sequence[DayTrace], warm: bool) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def rollout(self, t: int, today: np.ndarray, current: np.ndarray, horizon: int) -> Rollout:  # pragma: no cover
        raise NotImplementedError
