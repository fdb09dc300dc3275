"""``initiative evaluate-offline``: train on the training days, replay the test days open-loop, score forecasts."""

from __future__ import annotations

import argparse

from ..atomic import check_output_dir
from ..errors import UsageError
from ..experiments.offline import WINDOW_STEPS, OfflineSpec, offline_table, run_offline
from ..experiments.runner import write_results
from .common import add_data_option, parse_kv


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "evaluate-offline",
        help="offline (open-loop) evaluation: SLaTe-PRO's sliding-window F1 and an event-level F1",
        description="Train a robot on the 65 training days of each household (fed exactly as the closed loop feeds "
        "it, as warm-up observations), replay the 10 test days without applying its moves, and score its forecasts: "
        "SLaTe-PRO's sliding-window F1 for windows of 1..6 ticks, and an event-level F1 that scores each proposed "
        "move once against the person's next move of that object. Writes results.json.",
    )
    p.add_argument("--robot", required=True, help="robot name (e.g. slatepro, streak, markov, fremen) or module:factory")
    p.add_argument("--households", help="comma-separated household keys, e.g. A,B,C or g0000,g0001 "
                   "(default: every household of the data: A,B,C for HOMER+)")
    add_data_option(p)
    p.add_argument("--out", metavar="DIR", help="output directory for results.json (default runs/offline-ROBOT)")
    p.add_argument("--robot-opt", action="append", metavar="KEY=VALUE", help="robot option, repeatable")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--horizon", type=int, default=WINDOW_STEPS,
                   help=f"roll-out steps asked of predict() = the longest window (default {WINDOW_STEPS})")
    p.add_argument("--n-retrain", type=int, default=0, metavar="N",
                   help="also retrain every N training days (default 0: train once, after the last training day)")
    p.add_argument("--privileged-activity", action="store_true",
                   help="hand the data set's activity labels to the robot (SLaTe-PRO's activity-input variant; "
                   "never available in the closed loop)")
    p.add_argument("--days", type=int, metavar="N", help="quick run: only the first N days of each household, "
                   "the last N*10/75 of them as test days")
    p.add_argument("--holdout", type=int, default=0, metavar="N",
                   help="model selection: train on the training days but the last N and score on those N; "
                   "the test days are never replayed (default 0: the data set's train/test split)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    for flag, value, low in (("--days", args.days, 1), ("--seed", args.seed, 0), ("--horizon", args.horizon, 1),
                             ("--holdout", args.holdout, 0)):
        if value is not None and value < low:
            raise UsageError(f"{flag} {value}: must be >= {low}")
    if args.out:
        check_output_dir(args.out)  # before any work: a bad --out must not cost a whole evaluation
    spec = OfflineSpec(robot=args.robot, households=args.households, robot_options=parse_kv(args.robot_opt, "--robot-opt"),
                       data=args.data, seed=args.seed, horizon=args.horizon, n_retrain=max(0, args.n_retrain),
                       privileged_activity=args.privileged_activity, holdout=args.holdout)
    if args.holdout and args.days:
        raise UsageError("--holdout and --days: choose one (--holdout scores the last training days, --days is a quick run)")
    results = run_offline(spec, progress=not args.quiet, days=args.days)
    cfg = results["config"]
    out = args.out or f"runs/offline-{cfg['variant']}".replace(":", "_").replace("+", "_").replace("(", "").replace(")", "")
    if args.holdout and not args.out:
        out += f"-holdout{args.holdout}"
    path = write_results(results, out)
    print(f"offline  robot={cfg['variant']}  households={','.join(cfg['households'])}  wall={results['wall_seconds']:.1f}s")
    if args.holdout:
        print(f"scored on the last {args.holdout} training days of each household (--holdout), not on its test days")
    print(offline_table(results))
    print("F1@30min is the figure SLaTe-PRO's abstract quotes (mean over households).")
    print(f"results: {path}")
    return 0
