"""Offline (open-loop) evaluation: train on the recorded training days, replay the test days
without applying any robot move, and score the robot's forecasts against the record.

Protocol (``initiative evaluate-offline``). The robot is fed the days exactly as the closed loop
would feed them: for every training day ``start_day``, ``observe(t, events)`` at every tick
(the person's recorded moves) and ``end_of_day(log)``, with ``log.retrain_due`` set on the last
training day (and, with ``n_retrain > 0``, also every ``n_retrain`` days before it). No ``act``
call happens on training days (they are the warm-up). On each test day, at every tick and
before the person's recorded moves of that tick, the evaluator asks for ``predict(t, view,
horizon)`` (robots implementing :class:`~initiative.robots.predict.Predictor`) and for
``act(t, view)``; the moves are checked like the closed loop checks them but never applied.

Two scores:

* **Sliding-window metric** (SLaTe-PRO's ``get_metrics``, reproduced exactly; see
  :func:`window_counts`). With T = ticks - 1 transitions and K = 6 roll-out steps, the anchors
  are the current ticks c = 1 .. T-K of every test day (the state after the moves at c), the
  prediction is the roll-out made before the moves at c+1, and for a window of w ticks
  (w = 1..6, i.e. 10..60 min) an object counts as

  - TP: predicted to move within w, really moved within w, and the predicted destination (the
    first predicted change) equals the destination of its *first* real move in the window;
  - FP: predicted to move within w and the predicted destination differs from the real one
    (it did not move, or it moved elsewhere);
  - FN: really moved within w and the predicted destination differs (missed, or wrong place).

  A wrong destination is therefore both an FP and an FN, and a real move is scored from every
  anchor whose window contains it. Counts are pooled over anchors, movable objects and days.
  SLaTe-PRO's abstract quotes the 3-tick (30-minute) window, averaged over households.
* **Event-level metric** (what the closed loop rewards; see :func:`event_counts`): each distinct
  robot move proposed by ``act`` (object, destination) is scored *once* against the person's
  next recorded move of that object at or after the proposal's tick: TP when it goes to the same
  destination, FP otherwise (another destination, or no further move that day). FN = the
  person's recorded moves that no proposal matched.
"""

from __future__ import annotations

import time
from collections import defaultdict
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from ..data.model import Day, Household, Move
from ..data.paths import load_households, parse_households, resolve_data_root
from ..errors import InitiativeError, UsageError
from ..metrics import _first_change, window_counts  # noqa: F401 - the metric lives in metrics; re-exported
from ..robots import RobotContext, canonical, make_robot, robot_factory, robot_spec
from ..robots.predict import Rollout, TraceBuilder, supports_prediction
from ..sim.events import USER, DayLog, Event, View
from ..sim.loop import LoopConfig
from ..sim.world import World
from .runner import RESULTS_SCHEMA_VERSION, code_version, combined_data_version

WINDOW_STEPS = 6  # SLaTe-PRO's lookahead_steps: windows of 1..6 ticks


def _ratio(a: float, b: float) -> float:
    return float(a) / float(b) if b else 0.0


def prf(tp: float, fp: float, fn: float) -> tuple[float, float, float]:
    p, r = _ratio(tp, tp + fp), _ratio(tp, tp + fn)
    return p, r, _ratio(2 * p * r, p + r)


# --------------------------------------------------------------------------------------------
# The sliding-window metric


def window_scores(counts: Mapping[str, np.ndarray]) -> dict[str, list[float]]:
    out: dict[str, list[float]] = {"window_precision": [], "window_recall": [], "window_f1": []}
    for tp, fp, fn in zip(counts["tp"], counts["fp"], counts["fn"]):
        p, r, f = prf(tp, fp, fn)
        out["window_precision"].append(p)
        out["window_recall"].append(r)
        out["window_f1"].append(f)
    return out


# --------------------------------------------------------------------------------------------
# The event-level metric


def event_counts(user_moves: Sequence[Move], proposals: Iterable[tuple[int, int, int]]) -> dict[str, int]:
    """Score robot proposals ``(t, obj, dst)`` of one day against the person's recorded moves.

    A proposal made at tick t targets the person's first move of ``obj`` at a tick >= t (the
    robot acts before the person within a tick). Each distinct (object, destination, target)
    is counted once: TP when the destinations agree, FP otherwise; every recorded move left
    without a TP is an FN.
    """
    by_obj: dict[int, list[int]] = defaultdict(list)
    for i, m in enumerate(user_moves):
        by_obj[m.obj].append(i)
    for lst in by_obj.values():
        lst.sort(key=lambda i: user_moves[i].t)
    seen: set[tuple[int, int, int]] = set()
    hit: set[int] = set()
    fp = 0
    for t, obj, dst in proposals:
        target = next((i for i in by_obj.get(obj, ()) if user_moves[i].t >= t), -1)
        key = (obj, dst, target)
        if key in seen:
            continue
        seen.add(key)
        if target >= 0 and user_moves[target].dst == dst:
            hit.add(target)
        else:
            fp += 1
    return {"tp": len(hit), "fp": fp, "fn": len(user_moves) - len(hit), "proposals": len(seen),
            "user_moves": len(user_moves)}


# --------------------------------------------------------------------------------------------
# Replaying a household


@dataclass
class OfflineSpec:
    """One offline evaluation: a robot, households, and how the training days are fed."""

    robot: str = "markov"
    households: Sequence[str] | str | None = ("A", "B", "C")
    robot_options: dict[str, Any] = field(default_factory=dict)
    data: str | Path | None = None
    seed: int = 0
    horizon: int = WINDOW_STEPS
    n_retrain: int = 0  # 0: train once, at the end of the training days; N: also every N days
    privileged_activity: bool = False  # hand the data set's activity labels to the robot (ablation)
    # >0: model selection without the test split: train on the training days but the last N, score on those N
    holdout: int = 0
    loop: LoopConfig = field(default_factory=LoopConfig)

    def config(self, root: Path, keys: Sequence[str]) -> dict:
        return {"robot": canonical(self.robot), "robot_options": dict(self.robot_options), "households": list(keys),
                "seed": self.seed, "horizon": self.horizon, "n_retrain": self.n_retrain,
                "privileged_activity": self.privileged_activity, "holdout": self.holdout, "data": str(root),
                "variant": variant_name(self), "protocol": "offline"}


def variant_name(spec: OfflineSpec) -> str:
    name = canonical(spec.robot)
    return f"{name}+activity(privileged)" if spec.privileged_activity else name


def _checked(roll: Any, objects: Sequence[int], horizon: int, robot: Any, t: int) -> Rollout:
    """A robot's rollout in the household's object order, or a clear error naming what is wrong."""
    who = f"robot {getattr(robot, 'name', type(robot).__name__)!r}: predict(t={t})"
    if not isinstance(roll, Rollout):
        raise InitiativeError(f"{who} returned {type(roll).__name__}, not a Rollout")
    if roll.parent.shape[0] < horizon or roll.parent.shape != roll.confidence.shape:
        raise InitiativeError(f"{who} returned {roll.parent.shape[0]} steps with confidence of shape "
                              f"{roll.confidence.shape}; {horizon} steps were asked for")
    if tuple(roll.objects) != tuple(objects):
        pos = {o: i for i, o in enumerate(roll.objects)}
        missing = [o for o in objects if o not in pos]
        if missing:
            raise InitiativeError(f"{who} has no prediction for movable object(s) {missing[:5]}")
        order = np.array([pos[o] for o in objects])
        roll = Rollout(roll.t, roll.dt, tuple(objects), np.asarray(roll.current)[order], roll.parent[:, order],
                       roll.confidence[:, order])
    return roll


def _replay_day(robot: Any, household: Household, day: Day, world: World, act: bool, retrain_due: bool,
                horizon: int, privileged: bool) -> dict:
    world.reset()
    if privileged:
        if not getattr(robot, "accepts_activity_labels", False):
            raise UsageError(f"robot {getattr(robot, 'name', '?')!r} has no activity input "
                             "(--privileged-activity is for SLaTe-PRO's activity-input variant)")
        robot.give_privileged_activity(day.index, day.activity)
    robot.start_day(day.index, world.arrangement)
    info = household.info
    by_t: dict[int, list[Move]] = defaultdict(list)
    for m in day.moves:
        by_t[m.t].append(m)
    predictor = act and supports_prediction(robot)
    events: list[Event] = []
    rollouts: dict[int, Rollout] = {}
    proposals: list[tuple[int, int, int]] = []
    rejected = 0
    for t in household.ticks:
        if act:
            view = View(t, day.index, world.arrangement, info, tuple(events))
            if predictor:
                rollouts[t] = _checked(robot.predict(t, view, horizon), info.objects, horizon, robot, t)
            for m in robot.act(t, view) or ():
                if world.check_robot_move(m.obj, m.src, m.dst) is None:
                    proposals.append((t, m.obj, m.dst))
                else:
                    rejected += 1
        tick = []
        for m in by_t.get(t, ()):
            src = world.apply(m.obj, m.dst)
            tick.append(Event(t, m.obj, src, m.dst, USER))
        robot.observe(t, tuple(tick))
        events.extend(tick)
    robot.end_of_day(DayLog(day.index, tuple(events), retrain_due, dict(world.arrangement)))
    return {"rollouts": rollouts, "proposals": proposals, "rejected": rejected}


def feed_training_days(robot: Any, household: Household, days: Sequence[Day], n_retrain: int = 0,
                       privileged: bool = False, world: World | None = None,
                       on_day: Callable[[], None] | None = None) -> None:
    """Feed recorded days to a robot as the closed loop feeds warm-up days (observe only, no act);
    ``retrain_due`` on the last day (the robot retrains before the next day) and every ``n_retrain`` days."""
    world = world or World(household)
    for pos, day in enumerate(days):
        due = pos == len(days) - 1 or (n_retrain > 0 and (pos + 1) % n_retrain == 0)
        _replay_day(robot, household, day, world, act=False, retrain_due=due, horizon=1, privileged=privileged)
        if on_day:
            on_day()


def split_days(household: Household, test_days: int | None = None) -> tuple[list[Day], list[Day]]:
    """Training and test days: the data set's own split, or the last ``test_days`` days."""
    if test_days is not None:
        return list(household.days[:-test_days]), list(household.days[-test_days:])
    train = [d for d in household.days if d.split == "train"]
    test = [d for d in household.days if d.split == "test"]
    if not train or not test:
        raise UsageError(f"household {household.key}: offline evaluation needs train and test days "
                         f"(found {len(train)} train, {len(test)} test)")
    return train, test


def _knows_plan(name: str) -> bool:
    """Robots whose spec reads the recorded plan (the Oracle) get the days offline too."""
    spec = robot_spec(name)
    return spec is not None and spec.privileged == "plan"


def evaluate_household(spec: OfflineSpec, household: Household, test_days: int | None = None,
                       on_day: Callable[[], None] | None = None,
                       factory: Callable[[RobotContext], Any] | None = None) -> dict:
    """Train, replay the test days, and return this household's ``offline`` section and extras.

    ``factory`` builds the robot from its context instead of ``spec.robot`` (for robots that
    live in your own code); ``test_days`` overrides the data set's split (the last N days)."""
    name = canonical(spec.robot)
    ctx = RobotContext(household=household.info, options=dict(spec.robot_options), seed=spec.seed, loop=spec.loop,
                       privileged_days=household.days if _knows_plan(name) else None)
    robot = factory(ctx) if factory is not None else make_robot(spec.robot, ctx)
    train, test = split_days(household, test_days)
    world = World(household)
    t0 = time.perf_counter()
    feed_training_days(robot, household, train, spec.n_retrain, spec.privileged_activity, world, on_day)
    t_train = time.perf_counter() - t0

    builder = TraceBuilder(household.info)
    H, T = spec.horizon, len(household.ticks) - 1
    ticks = list(household.ticks)
    w_counts = {k: np.zeros(H, np.int64) for k in ("tp", "fp", "fn")}
    e_counts: dict[str, int] = defaultdict(int)
    per_day = []
    anchors = 0
    rejected = 0
    has_predict = supports_prediction(robot)
    t1 = time.perf_counter()
    for day in test:
        out = _replay_day(robot, household, day, world, act=True, retrain_due=False, horizon=H,
                          privileged=spec.privileged_activity)
        rejected += out["rejected"]
        rec: dict[str, Any] = {"day": day.index, "name": day.name}
        if has_predict:
            truth = builder.from_events(day.index, [Event(m.t, m.obj, m.src, m.dst, USER) for m in day.moves]).parents
            cs = range(1, T - H + 1)
            cur = np.stack([truth[c] for c in cs])
            pred = np.stack([out["rollouts"][ticks[c + 1]].parent[:H] for c in cs])
            real = np.stack([truth[c + 1:c + 1 + H] for c in cs])
            wc = window_counts(cur, pred, real)
            for k in w_counts:
                w_counts[k] += wc[k]
            anchors += len(cs)
            rec["window_f1"] = window_scores(wc)["window_f1"]
            rec["window_counts"] = {k: wc[k].tolist() for k in ("tp", "fp", "fn")}  # for bootstraps over days
        ec = event_counts(day.moves, out["proposals"])
        for k, v in ec.items():
            e_counts[k] += v
        rec["event_f1"] = prf(ec["tp"], ec["fp"], ec["fn"])[2]
        rec["event_counts"] = ec
        per_day.append(rec)
        if on_day:
            on_day()
    t_test = time.perf_counter() - t1

    offline: dict[str, Any] = {}
    if has_predict:
        offline.update(window_scores(w_counts))
        offline["window_counts"] = {k: v.tolist() for k, v in w_counts.items()}
        offline["window_minutes"] = [household.dt * (w + 1) for w in range(H)]
        offline["anchors"] = anchors
        offline["objects"] = len(household.info.objects)
    else:
        offline.update({"window_f1": None, "window_precision": None, "window_recall": None,
                        "note": "robot has no predict(): sliding-window metric not available"})
    p, r, f = prf(e_counts["tp"], e_counts["fp"], e_counts["fn"])
    offline.update({"event_f1": f, "event_precision": p, "event_recall": r, "event_counts": dict(e_counts),
                    "rejected": rejected, "days": per_day})
    report = getattr(robot, "report", None)
    rep = report() if callable(report) else {}
    # learned robots train at the start of the first test day (retraining is deferred): count it as training
    fit = float(sum(rep.get("fit_seconds", []) or []))
    return {"offline": offline, "train_days": len(train), "test_days": len(test),
            "train_seconds": t_train + fit, "fit_seconds": fit, "test_seconds": t_test - fit,
            "data_version": household.data_version, "robot_report": rep}


def summarize_offline(per: Mapping[str, Mapping]) -> dict:
    """Mean and population std across households: ``{"mean", "std"}`` per figure, and for the
    window scores a list of them (one per window length)."""
    out: dict[str, Any] = {}
    keys = ("window_f1", "window_precision", "window_recall", "event_f1", "event_precision", "event_recall")
    for k in keys:
        vals = [h["offline"][k] for h in per.values() if h["offline"].get(k) is not None]
        if not vals:
            out[k] = None
            continue
        arr = np.array(vals, dtype=float)
        mean, std = arr.mean(axis=0), arr.std(axis=0)
        if arr.ndim > 1:
            out[k] = [{"mean": float(m), "std": float(d)} for m, d in zip(mean, std)]
        else:
            out[k] = {"mean": float(mean), "std": float(std)}
    return {"offline": out}


def training_only(household: Household, holdout: int) -> Household:
    """The household's training days only, for ``holdout`` runs: the last ``holdout`` of them become
    the scored days, so that options can be chosen without ever replaying a test day."""
    train = [i for i, d in enumerate(household.days) if d.split == "train"]
    if holdout < 1 or len(train) <= holdout:
        raise UsageError(f"household {household.key}: --holdout {holdout} needs more than {holdout} training days "
                         f"(found {len(train)})")
    return household.subset(train)


def quick_split(n_days: int) -> int:
    """Test days for a quick run on the first ``n_days`` days: the data set's 10-of-75 proportion."""
    return max(1, round(n_days * 10 / 75))


def _prepare(spec: OfflineSpec, days: int | None) -> tuple[Path, list[str], list[Household]]:
    """Checks and loads everything a run needs, before any work: the robot, the data, the households."""
    robot_factory(spec.robot)
    if spec.horizon < 1:
        raise UsageError("--horizon must be >= 1")
    if days is not None and days < 2:
        raise UsageError("offline evaluation needs at least 2 days (--days)")
    root = resolve_data_root(spec.data, allow_embedded=True).resolve()
    keys = parse_households(spec.households, root)
    households = load_households(keys, root)
    if days is not None:
        households = [h.subset(range(min(days, len(h.days)))) for h in households]
    if spec.holdout:
        households = [training_only(h, spec.holdout) for h in households]
    for h in households:  # anchors are ticks 1..T-H of a day of T+1 ticks: at least one is needed
        if spec.horizon > len(h.ticks) - 2:
            raise UsageError(f"--horizon {spec.horizon}: household {h.key}'s days have {len(h.ticks)} ticks, "
                             f"so the horizon can be at most {len(h.ticks) - 2} ticks")
    return root, keys, households


def _assemble(spec: OfflineSpec, root: Path, keys: Sequence[str], households: Sequence[Household],
              per: dict[str, dict], wall: float, days: int | None) -> dict:
    return {
        "schema_version": RESULTS_SCHEMA_VERSION,
        "config": spec.config(root, keys),
        "code_version": code_version(),
        "data_version": combined_data_version(households),
        "households": per,
        "summary": summarize_offline(per),
        "wall_seconds": wall,
        "days": days,
    }


def run_offline(spec: OfflineSpec, progress: bool = True, days: int | None = None) -> dict:
    """Offline evaluation on every household of the spec. ``days`` (quick runs): only the first N
    days of each stream, the last :func:`quick_split` of them held out as test days."""
    from tqdm import tqdm

    root, keys, households = _prepare(spec, days)
    t0 = time.perf_counter()
    per: dict[str, dict] = {}
    with tqdm(total=sum(len(h.days) for h in households), desc=f"offline {variant_name(spec)}", unit="day",
              disable=None if progress else True, dynamic_ncols=True) as bar:
        for h in households:
            bar.set_postfix_str(f"household {h.key}")
            test_days = spec.holdout or (quick_split(len(h.days)) if days else None)
            per[h.key] = evaluate_household(spec, h, test_days=test_days,
                                            on_day=lambda: bar.update(1))
    return _assemble(spec, root, keys, households, per, time.perf_counter() - t0, days)


def _offline_task(spec: OfflineSpec, days: int | None) -> tuple[int, str, dict]:
    """One (seed, household) evaluation in a worker process (joblib's loky workers already cap each
    worker's BLAS and torch threads at cores / workers)."""
    key = list(spec.households)[0]
    return spec.seed, key, run_offline(spec, progress=False, days=days)["households"][key]


def run_offline_seeds(spec: OfflineSpec, seeds: Sequence[int], jobs: int = 1, progress: bool = True,
                      days: int | None = None) -> dict[int, dict]:
    """One offline evaluation per seed (``spec.seed`` is ignored), each the ``results`` of
    :func:`run_offline`. With ``jobs > 1`` every (seed, household) runs in its own worker process:
    each household's robot seeds itself, so the figures are those of the sequential run."""
    if not seeds:
        raise UsageError("--seeds: give at least one seed")
    if jobs == 1:
        return {s: run_offline(replace(spec, seed=s), progress=progress, days=days) for s in seeds}
    import joblib
    from tqdm import tqdm

    root, keys, households = _prepare(spec, days)
    tasks = [replace(spec, seed=s, households=[k], data=str(root)) for s in seeds for k in keys]
    per: dict[int, dict[str, dict]] = {s: {} for s in seeds}
    with joblib.parallel_config(backend="loky"), tqdm(total=len(tasks), desc=f"offline {variant_name(spec)}",
                                                      unit="run", disable=None if progress else True) as bar:
        par = joblib.Parallel(n_jobs=min(jobs, len(tasks)) if jobs > 0 else jobs, return_as="generator_unordered")
        for seed, key, result in par(joblib.delayed(_offline_task)(t, days) for t in tasks):
            per[seed][key] = result
            bar.set_postfix_str(f"seed {seed} household {key} done")
            bar.update(1)
    out = {}
    for s in seeds:
        hh = {k: per[s][k] for k in keys}  # the households' order, whatever order the workers finished in
        wall = sum(float(h.get("train_seconds", 0.0)) + float(h.get("test_seconds", 0.0)) for h in hh.values())
        out[s] = _assemble(replace(spec, seed=s), root, keys, households, hh, wall, days)
        out[s]["jobs"] = jobs
    return out


def summarize_seeds(by_seed: Mapping[int, Mapping]) -> dict:
    """Across seeds: each seed's household means, then their mean and population std over seeds,
    and each household's mean over seeds (what moves with the seed is the point of several)."""
    seeds = list(by_seed)
    first = by_seed[seeds[0]]
    keys = list(first["households"])
    per_seed = {}
    for s, r in by_seed.items():
        so = r["summary"]["offline"]
        per_seed[s] = {"window_f1": [w["mean"] for w in so["window_f1"] or []],
                       "event_f1": so["event_f1"]["mean"] if so.get("event_f1") else None,
                       "households": {k: h["offline"]["window_f1"] for k, h in r["households"].items()}}

    def mean_std(rows: list) -> Any:
        arr = np.array(rows, dtype=float)
        if arr.ndim > 1:
            return [{"mean": float(m), "std": float(d)} for m, d in zip(arr.mean(axis=0), arr.std(axis=0))]
        return {"mean": float(arr.mean()), "std": float(arr.std())}

    events = [p["event_f1"] for p in per_seed.values() if p["event_f1"] is not None]
    return {"seeds": seeds, "households": keys,
            "window_minutes": next(iter(first["households"].values()))["offline"].get("window_minutes") or [],
            "per_seed": per_seed,
            "over_seeds": {"window_f1": mean_std([p["window_f1"] for p in per_seed.values()]),
                           "event_f1": mean_std(events) if events else None},
            "household_over_seeds": {k: mean_std([p["households"][k] for p in per_seed.values()]) for k in keys}}


def seeds_table(summary: Mapping) -> str:
    """Per seed: the household-mean window F1s and event F1; last row their mean ± std over seeds."""
    from .tables import markdown_table

    mins = summary["window_minutes"]
    at30 = mins.index(30) if 30 in mins else len(mins) // 2  # the headline window, or the middle one
    per_household = f"F1@{mins[at30]}min" if mins else "F1"
    header = ["Seed", *[f"F1@{m}min" for m in mins], "Event F1", *[f"{k} {per_household}" for k in summary["households"]]]
    rows = []
    for s, p in summary["per_seed"].items():
        ev = "" if p["event_f1"] is None else f"{p['event_f1']:.3f}"
        rows.append([str(s), *[f"{x:.3f}" for x in p["window_f1"]], ev,
                     *[f"{p['households'][k][at30]:.3f}" for k in summary["households"]]])
    o = summary["over_seeds"]
    ev = "" if o["event_f1"] is None else f"{o['event_f1']['mean']:.3f} ± {o['event_f1']['std']:.3f}"
    hh = summary["household_over_seeds"]
    rows.append(["mean ± std", *[f"{w['mean']:.3f} ± {w['std']:.3f}" for w in o["window_f1"]], ev,
                 *[f"{hh[k][at30]['mean']:.3f} ± {hh[k][at30]['std']:.3f}" for k in summary["households"]]])
    return markdown_table(header, rows)


def evaluate_offline(robot: str, households: Sequence[str] | str | None = ("A", "B", "C"), data: Any = None,
                     progress: bool = True, days: int | None = None, **spec: Any) -> dict:
    """Programmatic entry point (used by ``initiative reproduce``): ``run_offline`` with keyword settings
    (``robot_options``, ``seed``, ``horizon``, ``n_retrain``, ``privileged_activity``)."""
    return run_offline(OfflineSpec(robot=robot, households=households, data=data, **spec), progress=progress, days=days)


def offline_table(results: Mapping) -> str:
    from .tables import markdown_table

    hh = results["households"]
    first = next(iter(hh.values()))["offline"]
    mins = first.get("window_minutes") or []
    header = ["Household", *[f"F1@{m}min" for m in mins], "Event F1", "Event P", "Event R", "Train s"]
    rows = []
    for key, h in hh.items():
        o = h["offline"]
        wf = [f"{x:.3f}" for x in (o["window_f1"] or [])]
        rows.append([key, *wf, f"{o['event_f1']:.3f}", f"{o['event_precision']:.3f}", f"{o['event_recall']:.3f}",
                     f"{h['train_seconds']:.1f}"])
    s = results["summary"]["offline"]
    wcells = [f"{w['mean']:.3f} ± {w['std']:.3f}" for w in s["window_f1"] or []]
    ev = s["event_f1"]
    rows.append(["mean ± std", *wcells, f"{ev['mean']:.3f} ± {ev['std']:.3f}",
                 f"{s['event_precision']['mean']:.3f}", f"{s['event_recall']['mean']:.3f}", ""])
    return markdown_table(header, rows)


def offline_to_file(method: str, household: str, data: str, days: int | None, path: str,
                    versions: dict[str, str] | None = None) -> str:
    """One (method, household) offline evaluation, as ``initiative reproduce`` runs it in a worker process,
    written to its own file with the fingerprint of the package files it imported (experiments/fingerprint.py),
    as a closed-loop cell has. It lives here, not in the reproduce package, so that a worker unpickling it
    imports only what the evaluation needs: a change to the report's code leaves Table I current."""
    import json
    import os

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import torch

    torch.set_num_threads(1)
    from ..atomic import atomic_write
    from .fingerprint import fingerprint, fresh_robot_modules

    fresh_robot_modules()  # a worker's earlier evaluation of another method must not count for this one
    r = evaluate_offline(method, households=[household], data=data, progress=False, days=days)
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    r = {k: v for k, v in r.items() if not k.startswith("_")}
    r["reuse_key"] = versions or {}  # the data it was computed with, checked before reuse
    r["fingerprint"] = fingerprint()
    atomic_write(p, json.dumps(r, default=str))
    return path
