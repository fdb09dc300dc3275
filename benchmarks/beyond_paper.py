"""The adaptation and person-variance experiments of `reproduce --generated N`, alone and at a chosen size.

Usage: PYTHONPATH=src python benchmarks/beyond_paper.py [--households 5] [--days 75] [--robots gap,markov,slatepro]
           [--seeds 4] [--variance-households N] [--variance-days D] [--jobs 1] [--out report-beyond]

`initiative reproduce --generated N` runs these after the generalisation table, on min(N, 5) held-out households
per experiment and every learned method; this script runs the same code (experiments/adaptation.py) with fewer
households, days or methods, for a machine that cannot afford the whole run. It writes OUT/beyond.md (the tables)
and OUT/figures/{adaptation_*.png, pass_k.png}, and prints the tables. Resumable: cells are kept under OUT.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("HF_HUB_OFFLINE", "1")

from initiative.experiments.adaptation import reproduce_scenarios, reproduce_variance
from initiative.experiments.reproduce import METHOD_NAMES


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--households", type=int, default=5, help="households per experiment (at most 5)")
    ap.add_argument("--days", type=int, default=75)
    ap.add_argument("--robots", default="gap,markov,slatepro")
    ap.add_argument("--seeds", type=int, default=4, help="user-noise seeds of the variance experiment")
    ap.add_argument("--variance-households", type=int, help="households of the variance experiment (default --households)")
    ap.add_argument("--variance-days", type=int, help="days of the variance experiment (default --days)")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--out", default="report-beyond")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    robots = [r.strip() for r in args.robots.split(",") if r.strip()]
    out = Path(args.out)
    t0 = time.perf_counter()
    res = reproduce_scenarios(robots, dict(METHOD_NAMES), args.households, args.days, out, args.jobs,
                              progress=not args.quiet)
    vh, vd = args.variance_households or args.households, args.variance_days or args.days
    var = reproduce_variance(robots, dict(METHOD_NAMES), vh, vd, out, args.jobs, progress=not args.quiet,
                             seeds=args.seeds)
    wall = time.perf_counter() - t0
    md = ["# Adaptation and variance over the person (generated held-out households)", "",
          f"Written by `python benchmarks/beyond_paper.py --households {args.households} --days {args.days} "
          f"--robots {args.robots} --seeds {args.seeds} --variance-households {vh} --variance-days {vd}` in "
          f"{wall / 60:.1f} min "
          f"(`initiative reproduce --generated N` runs the same code on min(N, 5) households, 75 days and every "
          "learned method).", "", *res["markdown"], *var["markdown"]]
    (out / "beyond.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
