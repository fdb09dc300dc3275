"""Run one method against one user model on several households and collect ``results.json``.

The names in the results file are a stable interface (other tools and leaderboards parse it)::

    {"config": {...}, "code_version": "...", "data_version": "...",
     "households": {"A": {"net_saved_pct", "perturbed_pct", "precision", "recall", "f1",
                          "counts": {...}, "days": [...], ...}, ...},
     "summary": {"net_saved_pct": {"mean", "std"}, ...},
     "valid": true, "invalid_reasons": [], "llm_fallbacks": {...}}

``valid`` is false when an LLM role fell back on more than ``--llm-max-fallback`` of its queries
without being asked to (see :mod:`initiative.llm.validity`); the file is written all the same.
"""

from __future__ import annotations

import hashlib
import os
import platform
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

from .._version import __version__
from ..data.model import Household
from ..errors import UsageError
from ..data.paths import load_households, parse_households, resolve_data_root
from ..report.store import SCHEMA_VERSION as RESULTS_SCHEMA_VERSION
from ..report.store import strip_private, write_results  # noqa: F401 - their old home; the store owns them
from ..metrics import aggregate, day_record, spread_ddof, summarize
from ..robots import RobotContext, canonical, make_robot, needs_model, privileged_days, robot_factory
from ..sim.loop import LoopConfig, run_stream
from ..sim.protocols import get_protocol
from ..sim.users import USERS, make_user, user_spec



def code_version() -> str:
    """Package version plus the last git commit that changed the package source, when run from a checkout.

    Only ``src/`` counts, so a documentation commit does not change the version of results; ``.dirty.HASH``
    marks uncommitted changes to the source itself (HASH of the diff, so two different edits differ).
    """
    here = Path(__file__).resolve().parent.parent  # the package directory
    try:
        run = lambda *a: subprocess.run(["git", "-C", str(here), *a], capture_output=True, text=True,  # noqa: E731
                                        timeout=5).stdout.strip()
        sha = run("log", "-1", "--format=%h", "--abbrev=12", "--", ".")
        if not sha:
            return __version__
        dirty = run("status", "--porcelain", "--untracked-files=no", "--", ".")
        if not dirty:
            return f"{__version__}+g{sha}"
        # which uncommitted change: two different edits must not look like the same code to a resumed sweep
        diff = hashlib.sha256(run("diff", "HEAD", "--", ".").encode()).hexdigest()[:8]
        return f"{__version__}+g{sha}.dirty.{diff}"
    except (OSError, subprocess.SubprocessError):
        return __version__


def combined_data_version(households: Sequence[Household]) -> str:
    if len(households) == 1:
        return households[0].data_version
    h = hashlib.sha256("|".join(f"{x.key}:{x.data_version}" for x in households).encode()).hexdigest()[:16]
    fmt = households[0].data_version.split("+")[0] if households else "unknown"
    return f"{fmt}+sha256:{h}"


@dataclass
class RunSpec:
    """One closed-loop experiment: a robot, a user model, households and shared loop settings."""

    robot: str = "oracle"
    user: str = "scripted"
    households: Sequence[str] | str | None = ("A", "B", "C")
    robot_options: dict[str, Any] = field(default_factory=dict)
    user_options: dict[str, Any] = field(default_factory=dict)
    loop: LoopConfig = field(default_factory=LoopConfig)
    data: str | os.PathLike | None = None
    days: int | None = None  # run only the first N days of each stream (quick runs)
    llm: dict[str, Any] = field(default_factory=dict)  # LLM client settings (model, cache, ...)

    def __post_init__(self) -> None:
        if self.days is not None and (not isinstance(self.days, int) or isinstance(self.days, bool) or self.days < 1):
            raise UsageError(f"--days {self.days!r}: must be an integer >= 1")
        if self.days is not None and self.loop.warmup_for(self.days) >= self.days:
            raise UsageError(f"--warmup-days {self.loop.warmup_days} leaves none of --days {self.days} evaluated "
                             "(warm-up days must be fewer than days)")

    def config(self, root: Path, keys: Sequence[str]) -> dict:
        return {
            "robot": canonical(self.robot),
            "robot_options": dict(self.robot_options),
            "user": self.user,
            "user_options": dict(self.user_options),
            "households": list(keys),
            "loop": self.loop.to_dict(),
            "days": self.days,
            "data": str(root),
            "llm": public_llm_settings(self.llm),
        }


def public_llm_settings(settings: dict[str, Any]) -> dict[str, Any]:
    """LLM settings as they may be written to results: no API key, no credentials or query in the URL."""
    out = {k: v for k, v in settings.items() if k not in ("api_key",)}
    if out.get("base_url"):
        try:
            from ..llm import public_endpoint
        except ImportError:  # pragma: no cover - the LLM layer is part of the package
            out["base_url"] = "<set>"
        else:
            out["base_url"] = public_endpoint(out["base_url"])
    return out


def make_llm_client(settings: dict[str, Any]) -> Any:
    """The LLM client for this run, or None when no endpoint or cache is configured."""
    try:
        from ..llm import client_from_settings  # provided by the LLM layer
    except ImportError:
        return None
    return client_from_settings(settings)


def run_household(spec: RunSpec, household: Household, progress: Callable[[Iterable], Iterable] | None = None,
                  on_day: Callable | None = None, llm: Any = None, llm_policy_out: dict | None = None,
                  horizon_ticks: int | None = None, checkpoint: "Checkpoint | None" = None) -> dict:
    """Run one household's stream and return its section of ``results.json``.

    ``llm_policy_out``, when given, receives the robot's and the user's ``llm_policy()`` (for the validity check).
    ``horizon_ticks``: the acting ticks of the whole run ``llm`` serves (default: this household's), which
    bounds the LLM roles' queries (:func:`bound_llm_queries`).
    ``checkpoint`` (``initiative run --resume``) is written after every day and, when it holds this household's
    state, the stream goes on from there.
    """
    if spec.days is not None:
        household = household.subset(range(min(spec.days, len(household.days))))
    if spec.loop.warmup_for(len(household.days)) >= len(household.days):
        raise UsageError(f"--warmup-days {spec.loop.warmup_days} leaves none of the {len(household.days)} days of "
                         f"household {household.key} evaluated (warm-up days must be fewer than days)")
    name = canonical(spec.robot)
    ctx = RobotContext(
        household=household.info,
        options=dict(spec.robot_options),
        seed=spec.loop.seed,
        loop=spec.loop,
        llm=llm,
        privileged_days=privileged_days(name, spec.robot_options, household.days),
        privileged_source=household.path if needs_model(name) else None,
    )
    robot = make_robot(spec.robot, ctx)
    from .fingerprint import deterministic_torch
    from .seeds import is_learned

    deterministic_torch(load=is_learned(name))  # learned robots: deterministic kernels (docs/howto/reproduce-a-figure.md)
    user_opts = dict(spec.user_options)
    if llm is not None and _user_needs_llm(spec.user):
        user_opts.setdefault("client", llm)
    user = make_user(spec.user, **user_opts)
    resumed = checkpoint.household_state(household.key) if checkpoint is not None else None
    if resumed is not None:
        robot, user = resumed["robot"], resumed["user"]
    if llm is not None:
        bound_llm_queries(llm, llm_policy(robot, user), spec.loop,
                          acting_ticks(household, spec.loop) if horizon_ticks is None else horizon_ticks)
    t0 = time.perf_counter()
    ledgers = run_stream(household, robot, user, spec.loop, progress=progress, on_day=on_day,
                         resume_from=(resumed["world"], resumed["ledgers"]) if resumed is not None else None,
                         after_day=checkpoint.saver(household.key, robot, user) if checkpoint is not None else None)
    wall = time.perf_counter() - t0 + (resumed["wall"] if resumed is not None else 0.0)
    res = summarize(ledgers)
    res["days"] = [day_record(led) for led in ledgers]
    res["data_version"] = household.data_version
    if get_protocol(spec.loop.protocol).needs_plan_file:  # the person's fine plan is part of the data this result depends on
        from ..data.script_lines import script_lines_path

        res["script_lines_sha256"] = hashlib.sha256(script_lines_path(household).read_bytes()).hexdigest()
    res["wall_seconds"] = wall
    report = getattr(robot, "report", None)
    res["robot_report"] = report() if callable(report) else {}
    ureport = getattr(user, "report", None)
    res["user_report"] = ureport() if callable(ureport) else {}
    if llm_policy_out is not None:
        llm_policy_out.update(llm_policy(robot, user))
    res["_ledgers"] = ledgers  # dropped before writing; kept for figures
    return res


def _user_needs_llm(name: str) -> bool:
    spec = user_spec(name)
    return spec is not None and spec.needs_llm


def run(spec: RunSpec, progress: bool = True, checkpoint_dir: str | os.PathLike | None = None,
        resume: bool = False) -> dict:
    """Run the experiment on every household of the spec; return the results dict.

    With ``checkpoint_dir`` the run's state is saved there after every day (:class:`Checkpoint`); with
    ``resume`` too, a run interrupted there goes on from its last finished day.
    """
    from tqdm import tqdm

    robot_factory(spec.robot)  # fail on a bad name before loading anything
    if spec.user not in USERS:
        make_user(spec.user)  # raises the unknown-user error
    root = resolve_data_root(spec.data, allow_embedded=True).resolve()
    keys = parse_households(spec.households, root)
    households = load_households(keys, root)
    if get_protocol(spec.loop.protocol).needs_plan_file:  # every plan checked before any robot runs, not after A's run
        from ..data.script_lines import load_script_lines

        for h in households:
            load_script_lines(h)
    for h in households:
        for note in h.notes:
            print(f"initiative: note: accepted {note}", file=sys.stderr)
    llm = make_llm_client(spec.llm)
    ckpt = (Checkpoint.open(checkpoint_dir, checkpoint_fingerprint(spec, root, keys, households), resume)
            if checkpoint_dir is not None else None)
    t0 = time.perf_counter() - (ckpt.previous_wall() if ckpt is not None else 0.0)
    per: dict[str, dict] = {}
    policy: dict = {}
    total = sum(min(spec.days or len(h.days), len(h.days)) for h in households)
    ticks = sum(acting_ticks(h, spec.loop, spec.days) for h in households)  # one client serves every household
    with tqdm(total=total, desc=f"{canonical(spec.robot)} / {spec.user}", unit="day",
              disable=None if progress else True,
              dynamic_ncols=True) as bar:
        for h in households:
            bar.set_postfix_str(f"household {h.key}")
            if ckpt is not None:
                bar.update(ckpt.days_done(h.key))
                if ckpt.finished(h.key) is not None:  # finished before the interruption
                    per[h.key] = ckpt.finished(h.key)
                    per[h.key]["_household"] = h
                    continue
            per[h.key] = run_household(spec, h, on_day=lambda _l: bar.update(1), llm=llm, llm_policy_out=policy,
                                       horizon_ticks=ticks, checkpoint=ckpt)
            per[h.key]["_household"] = h  # dropped before writing; names the nodes in ledgers/ (report/ledgers.py)
            if ckpt is not None:
                ckpt.finish(h.key, per[h.key], policy)
    if ckpt is not None:
        policy = {**ckpt.policy(), **policy}
    results = {
        "schema_version": RESULTS_SCHEMA_VERSION,
        "config": spec.config(root, keys),
        "code_version": code_version(),
        "data_version": combined_data_version(households),
        "protocol": spec.loop.protocol,
        "shape": spec.loop.shape if get_protocol(spec.loop.protocol).has_shapes else None,
        "households": per,
        # the paper protocol's tables give the sample sd across households, as the reference's do
        "summary": aggregate(per, ddof=spread_ddof(spec.loop.protocol)),
        "summary_std": "sample" if spread_ddof(spec.loop.protocol) else "population",
        "environment": run_environment(),
        "wall_seconds": time.perf_counter() - t0,
    }
    results.update(run_provenance(spec))
    if llm is not None and hasattr(llm, "stats"):
        results["llm"] = llm.stats()
    results.update(run_validity(results.get("llm"), llm, policy))
    return results


def run_environment() -> dict:
    """The libraries and machine facts a learned robot's floating point depends on (experiments/fingerprint.py)."""
    from .fingerprint import environment

    return {"python": platform.python_version(), "platform": platform.platform(), **environment()}


def run_provenance(spec: RunSpec) -> dict:
    """The seeds a run used (the robot's; the user's where it draws) and a ``module:factory`` robot's source hash."""
    from .fingerprint import factory_source_sha256
    from .seeds import seed_record

    out: dict = {"seeds": seed_record(spec.robot, spec.user, spec.user_options, spec.loop.seed)}
    src = factory_source_sha256(spec.robot)
    if src is not None:
        out["robot_source"] = src
    return out


def acting_ticks(household: Household, loop: LoopConfig, days: int | None = None) -> int:
    """Ticks at which the robot acts in the household's stream (its first ``days`` days) under ``loop``."""
    n = len(household.days) if days is None else min(days, len(household.days))
    per_day = len(get_protocol(loop.protocol).ticks(household))  # as sim.loop.DaySim
    return per_day * sum(1 for act, _retrain, _reset in loop.schedule(n) if act)


def bound_llm_queries(llm: Any, policy: dict, loop: LoopConfig, ticks: int) -> None:
    """Tell the client the most queries each LLM role makes in a run of ``ticks`` acting ticks, so that it stops
    calling a failing endpoint once the fallback share can no longer come back under ``--llm-max-fallback``
    (:meth:`LLMClient.bound_queries`). Roles whose fallback was asked for, or whose queries are not bounded
    (GAP's curator, the LLM user under the paper protocol, which has no per-tick move cap), are left alone."""
    bound = getattr(llm, "bound_queries", None)
    if not callable(bound):
        return
    for purpose, decl in policy.items():
        if decl.get("accepted"):
            continue
        per_tick = decl.get("per_tick")
        if per_tick is None and decl.get("per_move"):
            per_tick = loop.harness_cap
        if isinstance(per_tick, int) and not isinstance(per_tick, bool) and per_tick >= 0:
            bound(purpose, per_tick * ticks)


def llm_policy(*parts: Any) -> dict:
    """Purpose -> {"role", "accepted"} as the robot and the user declare them (``llm_policy()``)."""
    out: dict = {}
    for part in parts:
        declare = getattr(part, "llm_policy", None)
        if callable(declare):
            out.update(declare())
    return out


def run_validity(stats: dict | None, llm: Any, policy: dict) -> dict:
    """``valid``, ``invalid_reasons`` and ``llm_fallbacks`` for a run from its client's ``stats()`` (valid when no
    LLM was configured)."""
    try:
        from ..llm.validity import assess
    except ImportError:  # pragma: no cover - the LLM layer is part of the package
        return {"valid": True, "invalid_reasons": []}
    return assess(stats, float(getattr(llm, "max_fallback", 0.01)), policy)


# ----------------------------------------------------------------------------------------------
# Checkpoints: `initiative run` saves its state in the run folder after every day, `--resume` goes on from there.


CHECKPOINT_FILE = "checkpoint.pkl"


def checkpoint_fingerprint(spec: RunSpec, root: Path, keys: Sequence[str], households: Sequence[Household]) -> dict:
    """What a checkpoint must match to be resumed: the run's settings, the code and the data."""
    import json

    return {"config": json.loads(json.dumps(spec.config(root, keys), default=str)), "code_version": code_version(),
            "data_version": combined_data_version(households)}


class Checkpoint:
    """A run's state after its last finished day, pickled into ``RUN_DIR/checkpoint.pkl`` (written atomically,
    so a kill at any moment leaves the previous day's checkpoint whole).

    It holds the finished households' results and, for the household in progress, the robot, the user, the
    world and the ledgers of the days done, with the global random states (Python's, NumPy's and torch's): a
    day's own random numbers come from ``default_rng([seed, day])``, so resuming gives the results of an
    uninterrupted run, timings apart. A robot that cannot be pickled (one holding an open connection) runs on
    without checkpoints, with one warning line.
    """

    def __init__(self, path: Path, fingerprint: dict, state: dict | None = None):
        self.path = path
        self.fingerprint = fingerprint
        self.state = state or {"fingerprint": fingerprint, "finished": {}, "policy": {}, "current": None,
                               "wall": 0.0}
        self.enabled = True
        self._restored_rng = False
        self._base, self._t_start = float(self.state.get("wall", 0.0)), time.perf_counter()

    @classmethod
    def open(cls, folder: str | os.PathLike, fingerprint: dict, resume: bool) -> "Checkpoint":
        """A new checkpoint in ``folder``, or (``resume``) the one there, checked against this run's settings."""
        import pickle

        from ..errors import InitiativeError

        path = Path(folder) / CHECKPOINT_FILE
        if not resume:
            return cls(path, fingerprint)
        if not path.is_file():
            done = (Path(folder) / "results.json").is_file()
            raise UsageError(f"--resume: {folder} holds no {CHECKPOINT_FILE}: "
                             + ("the run there finished (results.json)" if done else "nothing to resume"))
        try:
            state = pickle.loads(path.read_bytes())
        except Exception as exc:  # noqa: BLE001 - a damaged or foreign pickle: say so in one line
            raise InitiativeError(f"{path}: cannot be read as a checkpoint ({type(exc).__name__}: {exc})") from exc
        old = state.get("fingerprint", {}) if isinstance(state, dict) else {}
        if old != fingerprint:
            diff = sorted(k for k in set(old.get("config", {})) | set(fingerprint["config"])
                          if old.get("config", {}).get(k) != fingerprint["config"].get(k))
            diff += [k for k in ("code_version", "data_version") if old.get(k) != fingerprint[k]]
            raise UsageError(f"--resume: {path} was made by a run with other settings ({', '.join(diff) or '?'} "
                             "differ): resume with the interrupted run's arguments")
        return cls(path, fingerprint, state)

    def previous_wall(self) -> float:
        """Seconds the interrupted sessions ran (so that the run's wall time counts them)."""
        return float(self.state.get("wall", 0.0))

    def finished(self, key: str) -> dict | None:
        return self.state["finished"].get(key)

    def policy(self) -> dict:
        return dict(self.state.get("policy", {}))

    def days_done(self, key: str) -> int:
        if key in self.state["finished"]:
            return len(self.state["finished"][key]["_ledgers"])
        cur = self.state.get("current")
        return len(cur["ledgers"]) if cur and cur["key"] == key else 0

    def household_state(self, key: str) -> dict | None:
        """The household in progress at the interruption (robot, user, world, ledgers), with the global random
        states put back as they were after its last day; None when it was not in progress."""
        cur = self.state.get("current")
        if not cur or cur["key"] != key or self._restored_rng:
            return None
        self._restored_rng = True
        _set_random_states(cur["rng"])
        return cur

    def saver(self, key: str, robot: Any, user: Any) -> Callable:
        """The ``after_day`` callback of ``run_stream`` for household ``key``."""
        base = float(self.state["current"]["wall"]) if (self.state.get("current") or {}).get("key") == key else 0.0
        start = time.perf_counter()

        def after_day(world: Any, ledgers: list) -> None:
            now = time.perf_counter()
            self.state["current"] = {"key": key, "robot": robot, "user": user, "world": world,
                                     "ledgers": list(ledgers), "rng": _random_states(),
                                     "wall": base + now - start}
            self._write(now)

        return after_day

    def finish(self, key: str, result: dict, policy: dict) -> None:
        """Household ``key`` is done: keep its result, drop its in-progress state."""
        self.state["finished"][key] = {k: v for k, v in result.items() if k != "_household"}
        self.state["policy"] = {**self.state.get("policy", {}), **policy}
        self.state["current"] = None
        self._write(time.perf_counter())

    def _write(self, now: float) -> None:
        if not self.enabled:
            return
        self.state["wall"] = self._base + now - self._t_start
        try:
            data = _dumps(self.state)
        except Exception as exc:  # noqa: BLE001 - any unpicklable part: run on, without checkpoints
            self.enabled = False
            print(f"initiative: warning: no checkpoints for this run (its state cannot be saved: "
                  f"{type(exc).__name__}: {' '.join(str(exc).split())[:200]}); --resume will not be possible",
                  file=sys.stderr)
            return
        from ..atomic import atomic_write

        self.path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(self.path, data)

    def remove(self) -> None:
        """The run's results are written: the checkpoint has served."""
        try:
            self.path.unlink()
        except FileNotFoundError:
            pass


def _reduce_mappingproxy(proxy):
    """A read-only view pickles as a view of its own dict, the very object the owner keeps changing (the world's
    ``arrangement`` over its ``_parent``), so that after loading the view still follows it."""
    import gc

    (mapping,) = gc.get_referents(proxy)
    return _mappingproxy, (mapping,)


def _mappingproxy(mapping: dict):
    from types import MappingProxyType

    return MappingProxyType(mapping)


def _dumps(state: dict) -> bytes:
    import copyreg
    import io
    import pickle
    from types import MappingProxyType

    buf = io.BytesIO()
    pickler = pickle.Pickler(buf, protocol=pickle.HIGHEST_PROTOCOL)
    pickler.dispatch_table = {**copyreg.dispatch_table, MappingProxyType: _reduce_mappingproxy}
    pickler.dump(state)
    return buf.getvalue()


def _random_states() -> dict:
    import random

    import numpy as np

    out = {"python": random.getstate(), "numpy": np.random.get_state()}
    if "torch" in sys.modules:
        out["torch"] = sys.modules["torch"].get_rng_state()
    return out


def _set_random_states(states: dict) -> None:
    import random

    import numpy as np

    random.setstate(states["python"])
    np.random.set_state(states["numpy"])
    if "torch" in states:
        import torch

        torch.set_rng_state(states["torch"])
