"""Seconds per simulated day of each learned robot over a long deployment (one generated household).

Usage: PYTHONPATH=src python benchmarks/long_run.py [--days 75,150,300] [--robots gap,slatepro,streak,markov,fremen]
           [--seed S] [--user scripted] [--robot-opt key=value ...] [--gen-dir DIR]

One household (household 0 of generator seed ``--seed``, a tuning seed: 0-999) is generated with as many days
as the longest run; each run replays its first N days (warm-up 5, retraining every 5 days, as always). A robot
whose cost per day does not grow with the history shows the same s/day at every N; the last column is the run's
wall time over the first run's. For GAP the robot's own time split (curation, task graphs, embedding,
transformer, filter, acting) is printed too, so that whatever grows can be seen. ``--robot-opt`` applies to GAP
only (e.g. preset=paper). The figures are CPU seconds of this process (every robot runs on one thread), which
the other work on a shared machine disturbs far less than the wall time (printed too, with the load average).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("HF_HUB_OFFLINE", "1")

from initiative.cli.common import parse_kv
from initiative.data.generator import generate
from initiative.errors import UsageError
from initiative.sim.loop import LoopConfig  # the net protocol: what these figures were measured under
from initiative.experiments.runner import RunSpec, run

LEARNED = ("gap", "slatepro", "streak", "markov", "fremen")


def day_counts(text: str) -> list[int]:
    try:
        out = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise UsageError(f"--days expects day counts like 75,150,300, got {text!r}") from None
    if not out or min(out) <= 5:
        raise UsageError(f"--days: every count must be more than the 5 warm-up days, got {text!r}")
    return sorted(set(out))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--days", default="75,150,300", help="comma-separated run lengths (default 75,150,300)")
    ap.add_argument("--robots", default=",".join(LEARNED), help=f"default {','.join(LEARNED)}")
    ap.add_argument("--seed", type=int, default=7, help="generator seed (default 7: tuning range)")
    ap.add_argument("--user", default="scripted")
    ap.add_argument("--robot-opt", action="append", metavar="KEY=VALUE", help="GAP option, repeatable")
    ap.add_argument("--gen-dir", help="generate here and keep it (default: a temporary folder)")
    args = ap.parse_args(argv)
    days = day_counts(args.days)
    robots = [r.strip() for r in args.robots.split(",") if r.strip()]
    gap_opts = parse_kv(args.robot_opt, "--robot-opt")
    tmp = None if args.gen_dir else tempfile.TemporaryDirectory(prefix="initiative-long-")
    root = Path(args.gen_dir or tmp.name) / f"seed{args.seed}"
    if not (root / "generated.json").exists():
        generate(root, households=1, days=max(days), seed=args.seed)
    key = "g0000"
    print(f"household 0 of generator seed {args.seed}, {args.user} user, runs of {', '.join(map(str, days))} days; "
          f"GAP options {gap_opts or '{}'}")
    print(f"{'robot':10s} {'days':>5s} {'cpu s':>8s} {'s/day':>7s} {'x first':>8s} {'wall s':>8s} {'net %':>6s} "
          f"{'pert %':>7s}  load   time split (wall s)")
    for r in robots:
        first = None
        for n in days:
            spec = RunSpec(loop=LoopConfig(protocol="net"), robot=r, user=args.user, households=[key], data=root, days=n,
                           robot_options=gap_opts if r == "gap" else {})
            t0, c0 = time.perf_counter(), time.process_time()
            res = run(spec, progress=False)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            first = first or cpu
            h = res["households"][key]
            rep = h.get("robot_report") or {}
            split = rep.get("seconds") or ({"fit": round(sum(rep["fit_seconds"]), 1)} if "fit_seconds" in rep else {})
            split_s = " ".join(f"{k} {v:.1f}" for k, v in sorted(split.items()))
            print(f"{r:10s} {n:5d} {cpu:8.1f} {cpu / n:7.3f} {cpu / first:8.2f} {wall:8.1f} {h['net_saved_pct']:6.1f} "
                  f"{h['perturbed_pct']:7.1f}  {os.getloadavg()[0]:4.1f}   {split_s}", flush=True)
    if tmp is not None:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
