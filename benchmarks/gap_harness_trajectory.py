"""GAP ``preset=harness`` trained on the days the reference harness hands its learner (issue 32).

Usage: PYTHONPATH=src python benchmarks/gap_harness_trajectory.py [--data DIR] [--households A,B,C]
       [--seeds 0,1,2] [--jobs 2] [--probes] [--robot-opt KEY=VALUE ...]

The reference harness does not train GAP on what its robot observed. ``scripts/closed_loop_eval.py`` writes each
closed-loop day as a rebuilt trajectory: every move of the person, plus only those robot moves the person
*skipped* because the robot had already made that planned move (its ``ADDED_BAD_PERC`` = 0, the "AB0" of the GAP
cell); any other robot move is left out, and a move of the person that answered one starts where the object was
in the rebuilt trajectory. Its curator (gpt-4o) and everything fitted from the curation learn from those days.
The skip is the simulated person's decision, which no robot observes (a skipped line leaves no event), so
``preset=harness`` approximates it with ``train_on=helpful`` (robots/gap/observations.py: ``helpful``).

This script runs, side by side on each household and seed (paper protocol, scripted user):

- ``harness``: ``preset=harness`` as shipped;
- ``harness, AB0 days``: the same, but each day's training day is rebuilt from the loop's own skip tags, as the
  reference rebuilds it (``experiments/harness_days.py``; the loop hands the robot its ledger's fates at the end
  of each day: privileged, as the reference's harness is, so it is a measurement and not an option of the robot).

``--probes`` runs the measured chain's last diagnostic step past ``preset=harness`` (``experiments/chain.py``'s
``PROBES``, with its options) in place of GAP itself. ``--robot-opt KEY=VALUE`` adds a GAP option to both runs
(``curator=label``: the data set's labels as the curator, also privileged).

It prints the mean ± sd over seeds of the across-household mean of net saved, perturbed and F1 (the report's
form), each household's mean over seeds with its training-day moves and closed-loop curation (goals and segments,
against gpt-4o's), the person's counts against the reference's on A, and how the robot's own fate of each of its
moves (``observations.placements``) lines up with the person's skips. The channel is a patch of
``DaySim.finish`` in this process only: no cell of the reproduce uses it.
"""

from __future__ import annotations

import argparse
import importlib
import os
import statistics as st
import sys
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from typing import get_type_hints

import yaml

os.environ.setdefault("OMP_NUM_THREADS", "1")

from initiative import api
from initiative.errors import InitiativeError
from initiative.data.paths import load_households, parse_households, resolve_data_root
from initiative.experiments import chain, runner
from initiative.experiments.harness_days import fate_agreement, rebuilt_day, skipped_moves
from initiative.experiments.paper import REFERENCE_TABLE2
from initiative.experiments.reproduce.paper_sections import reference_counts
from initiative.experiments.reference_curation import reference_curation
from initiative.robots.gap import robot as gap_robot
from initiative.robots.gap.observations import helpful, helpful_only
from initiative.sim.loop import DaySim

RUNS = {"shipped": "harness", "ab0": "harness, AB0 days"}
COUNTS = ("skipped", "skipped_repeated", "corrected", "corrected_repeated", "done_as_is", "robot_moves", "unseen")
_CURRENT: list = []  # the robot this process runs now (one at a time)


class Tagged:
    """Mixed into a GAP class: handed the loop's fates of its moves, it trains on ``helpful`` days, or on AB0 days
    (``ab0``)."""

    ab0 = False

    def __init__(self, ctx):
        super().__init__(ctx)
        self.harness_fates: dict[tuple[int, int, int], str] = {}
        self.by_fate: Counter = Counter()  # (fate, habit, skipped) -> robot moves
        self.kept: Counter = Counter()  # (fate, habit) -> robot moves train_on=helpful keeps
        self.agreement: Counter = Counter()  # kept by helpful, of them skipped
        self.by_tag: Counter = Counter()  # (the robot's branch, the loop's fate) -> robot moves
        self.train_days: dict[int, int] = {}  # day -> moves in its training day
        _CURRENT[:] = [self]

    def end_of_day(self, log):
        _CURRENT[:] = [self]
        super().end_of_day(log)
        self.train_days[log.day] = len(self.days[log.day])


def robot_class(base: type, ab0: bool) -> type:
    return type(f"Tagged{base.__name__}", (Tagged, base), {"ab0": ab0})


def base_robot(probes: bool) -> tuple[type, dict]:
    """GAP itself, or (``--probes``) the chain's last diagnostic step past preset=harness: its class and options."""
    if not probes:
        return gap_robot.GapRobot, {}
    step = chain.probe_steps("gap")[-1]
    module, _, name = step.robot.partition(":")
    factory = getattr(importlib.import_module(module), name)
    return get_type_hints(factory)["return"], {k: v for k, v in step.options.items() if k != "preset"}


def _train_day(day, fates, habits):
    """Stands in for robots/gap/robot.py's ``helpful_only`` (``train_on=helpful``) in this process."""
    r = _CURRENT[0]
    skipped = skipped_moves(day, r.harness_fates)
    r.by_fate.update(fate_agreement(fates, skipped, habits.has))
    proxy = {p.index for p in fates if p.index is not None and helpful(p, habits)}
    r.kept.update((p.fate, "habit" if habits.has(p.obj, p.src, p.dst) else "no habit") for p in fates
                  if p.index in proxy)
    r.agreement.update(kept=len(proxy), kept_skipped=len(proxy & skipped))
    return rebuilt_day(day, skipped) if r.ab0 else helpful_only(day, fates, habits)  # shipped: the robot's own


def _finish(self, retrain_due, _orig=DaySim.finish):
    if isinstance(self.robot, Tagged):
        self.robot.harness_fates = {(r.t, r.obj, r.dst): r.fate for r in self.ledger.robot_moves}
        self.robot.by_tag.update((r.tag, r.fate) for r in self.ledger.robot_moves)
    return _orig(self, retrain_due)


def _privileged_days(name, options, days, _orig=runner.privileged_days):
    """The runner's privileged_days, with this script's robots (handed to ``api.run`` as classes, so named
    ``initiative.api:...``) taken for GAP: ``curator=label`` reads the labels."""
    return _orig("gap" if str(name).startswith("initiative.api:") else name, options, days)


def run_one(job: tuple[str, str, int, str, dict, bool]) -> dict:
    kind, hh, seed, data, opts, probes = job
    runner.privileged_days = _privileged_days
    DaySim.finish = _finish
    gap_robot.helpful_only = _train_day
    t0 = time.time()
    base, base_opts = base_robot(probes)
    res = api.run(robot_class(base, kind == "ab0"), households=hh, data=data, seed=seed,
                  robot_opts={"preset": "harness", **base_opts, **opts}, loop={"protocol": "paper"})
    r = _CURRENT[0]
    cur = r.curator.curation
    return {"kind": kind, "household": hh, "seed": seed, "net_saved_pct": res.metric("net_saved_pct", hh),
            "perturbed_pct": res.metric("perturbed_pct", hh), "f1": res.metric("f1", hh),
            "counts": dict(res["households"][hh].get("counts", {})), "goals": len(cur.goals),
            "segments": sum(len(cur.segments(d)) for d in r.days), "train_moves": sum(r.train_days.values()),
            "train_days": dict(r.train_days), "by_fate": dict(r.by_fate), "kept": dict(r.kept), "agreement": dict(r.agreement),
            "by_tag": dict(r.by_tag), "seconds": time.time() - t0}


def _mean(rows: list[dict], key: str) -> float:
    return st.fmean(r[key] for r in rows)


def _print_days(rows: list[dict], keys: list[str]) -> None:
    """Training-day moves against the reference's tagged days, where the reference's are stored (A)."""
    tagged = reference_curation().get("tagged_days", {})
    for k in keys:
        if k not in tagged:
            continue
        ref = [tagged[k][d]["n_events"] for d in sorted(tagged[k])]
        print(f"\ntraining-day moves of {k} against the reference's tagged days ({len(ref)} days), mean over seeds:")
        print(f"  reference: warm-up days 0-4 {ref[:5]}, days 5-{len(ref) - 1} {sum(ref[5:])}")
        for kind, name in RUNS.items():
            sel = [r["train_days"] for r in rows if r["kind"] == kind and r["household"] == k]
            warm = [st.fmean(td[d] for td in sel) for d in range(5)]
            rest = st.fmean(sum(td[d] for d in range(5, len(ref))) for td in sel)
            print(f"  {name}: warm-up days 0-4 {[round(w) for w in warm]}, days 5-{len(ref) - 1} {rest:.0f}")


def _print_tags(rows: list[dict]) -> None:
    """The robot's moves by the branch that proposed them (its tag), with the loop's fate, all households."""
    print("\nrobot moves by the branch that made them (current goals, upcoming goals), households and seeds pooled:")
    for kind, name in RUNS.items():
        tab: Counter = Counter()
        for r in rows:
            if r["kind"] == kind:
                tab.update(r["by_tag"])
        total = sum(tab.values())
        for tag in sorted({t for t, _ in tab}, key=str):
            n = sum(v for (t, _), v in tab.items() if t == tag)
            print(f"  {name:<19}{str(tag):<9}{n:>7} ({n / max(total, 1):4.0%}); helpful "
                  f"{tab[(tag, 'helpful')] / n:.0%}, corrected {tab[(tag, 'corrected')] / n:.0%}, superseded "
                  f"{tab[(tag, 'superseded')] / n:.0%}")


def _print_fates(rows: list[dict]) -> None:
    """How the robot's own fate of each of its moves lines up with the person's skips (the harness runs)."""
    fate: Counter = Counter()
    kept: Counter = Counter()
    agree: Counter = Counter()
    for r in rows:
        if r["kind"] == "shipped":
            fate.update(r["by_fate"])
            kept.update(r["kept"])
            agree.update(r["agreement"])
    print("\nthe robot's fate of each of its moves (observations.placements) against the person's skips "
          "(harness runs, all households and seeds):")
    print(f"  {'fate':<12}{'':<10}{'moves':>7}{'skipped':>9}   kept by train_on=helpful")
    for f, h in sorted({(f, h) for f, h, _ in fate}):
        n, s = fate[(f, h, True)] + fate[(f, h, False)], fate[(f, h, True)]
        print(f"  {f:<12}{h:<10}{n:>7}{s:>9} ({s / n:4.0%})   {kept[(f, h)]}")
    skipped = sum(n for (_, _, s), n in fate.items() if s)
    print(f"  helpful keeps {agree['kept']} moves, {agree['kept_skipped'] / max(agree['kept'], 1):.0%} of them "
          f"skipped; it keeps {agree['kept_skipped'] / max(skipped, 1):.0%} of the {skipped} skipped")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", default=None)
    ap.add_argument("--households", default="A,B,C")
    ap.add_argument("--seeds", default="0", help="comma-separated robot seeds (default 0)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--probes", action="store_true",
                    help="run the measured chain's last diagnostic step past preset=harness instead of GAP itself")
    ap.add_argument("--robot-opt", action="append", default=[], metavar="KEY=VALUE",
                    help="a GAP option on top of preset=harness, for both runs (e.g. curator=label)")
    a = ap.parse_args(argv)
    try:
        opts = {k: yaml.safe_load(v) for k, _, v in (o.partition("=") for o in a.robot_opt)}
    except yaml.YAMLError as e:
        ap.error(f"--robot-opt: {e}")
    root = resolve_data_root(a.data)
    keys = [h.key for h in load_households(parse_households(a.households, root), root)]
    seeds = [int(s) for s in a.seeds.split(",")]
    jobs = [(kind, k, s, str(root), opts, a.probes) for s in seeds for k in keys for kind in RUNS]
    with ProcessPoolExecutor(a.jobs) as pool:
        rows = list(pool.map(run_one, jobs))
    ref, band = reference_curation()["activities"], REFERENCE_TABLE2["gap"]["scripted"]
    extra = "".join(f" {k}={v}" for k, v in opts.items())
    what = f"the chain's last probe ({base_robot(True)[0].__name__})" if a.probes else "GAP"
    print(f"{what} preset=harness{extra}, paper protocol, scripted user, households {','.join(keys)}, seeds {a.seeds}")
    print(f"{'run':<19}{'net saved':>16}{'perturbed':>16}{'F1':>16}")
    for kind, name in RUNS.items():
        cols = []
        for m in ("net_saved_pct", "perturbed_pct", "f1"):
            per_seed = [_mean([r for r in rows if r["kind"] == kind and r["seed"] == s], m) for s in seeds]
            sd = st.stdev(per_seed) if len(per_seed) > 1 else 0.0
            cols.append(f"{st.fmean(per_seed):.3f} ± {sd:.3f}" if m == "f1" else f"{st.fmean(per_seed):.1f} ± {sd:.1f}")
        print(f"{name:<19}" + "".join(f"{c:>16}" for c in cols))
    print(f"{'reference':<19}" + "".join(f"{f'{m:.3f} ± {s:.3f}' if k == 'f1' else f'{m:.1f} ± {s:.1f}':>16}"
                                        for k, (m, s) in band.items()) + "   (± across households)")
    print(f"\nper household, mean over seeds:\n{'run':<19}{'hh':<7}{'net':>6}{'pert':>6}{'F1':>7}{'train moves':>12}"
          f"{'goals':>7}{'segments':>9}   gpt-4o goals/segments (65 days)")
    for kind, name in RUNS.items():
        for k in keys:
            sel = [r for r in rows if r["kind"] == kind and r["household"] == k]
            rc = ref.get(k, {})
            print(f"{name:<19}{k:<7}{_mean(sel, 'net_saved_pct'):>6.1f}{_mean(sel, 'perturbed_pct'):>6.1f}"
                  f"{_mean(sel, 'f1'):>7.3f}{_mean(sel, 'train_moves'):>12.0f}{_mean(sel, 'goals'):>7.0f}"
                  f"{_mean(sel, 'segments'):>9.0f}   {rc.get('goals', '-')}/{rc.get('segments', '-')}")
    print(f"\ncounts, seed {seeds[0]} ({', '.join(COUNTS)}):")
    for r in rows:
        if r["seed"] == seeds[0]:
            print(f"  {RUNS[r['kind']]:<19}{r['household']:<7}" + " ".join(f"{r['counts'].get(c, 0):>6}" for c in COUNTS))
    for k in keys:  # the reference's cell on the same households (experiments/data/reference_windows.json)
        c = reference_counts("gap", k) or {}
        print(f"  {'reference':<19}{k:<7}" + " ".join(f"{c.get(x, 0):>6}" for x in COUNTS))
    _print_days(rows, keys)
    _print_tags(rows)
    _print_fates(rows)
    print(f"({sum(r['seconds'] for r in rows):.0f} worker s)")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except InitiativeError as e:  # bad households, data root or option: one line, not a traceback
        sys.exit(f"gap_harness_trajectory.py: {e}")
