"""How sure GAP's transformer is of the next goal, window by window: what makes its upcoming-goal branch fire.

Under ``upcoming=reference`` (``preset=harness``) the robot prepares a goal when the transformer's P(next goal = g)
is at least ``next_goal_conf`` (0.5) and its expected start is within the horizon, as the reference's
``_prep_branch`` does with ``pred_next.p``. This runs GAP (default ``--robot-opt preset=harness``) on one household
and prints, per 5-day window of the days it acts on: the ticks asked, the mean of the largest P(next goal), the
share of ticks where it is at least 0.5, and the share where a goal was prepared:

    PYTHONPATH=src python benchmarks/gap_upcoming_confidence.py --household B --days 30
    PYTHONPATH=src python benchmarks/gap_upcoming_confidence.py --household B --days 30 \\
        --robot initiative.robots.gap.probes:reference_transformer \\
        --robot-opt max_epochs=400 --robot-opt batch_days=100000 --robot-opt warm_patience=50

The reference's own per-tick values are in its cell's ``memory_KEY/policy_diag.jsonl`` (``pred_next.p``,
``prep_fired``), in a clone of ``Maithili/GAP``; docs/gap-harness.md compares a sample of them.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from collections import defaultdict

import numpy as np


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--household", default="B")
    ap.add_argument("--days", type=int, default=30)
    ap.add_argument("--robot", default="gap")
    ap.add_argument("--robot-opt", action="append", default=[], metavar="KEY=VALUE",
                    help="robot option (repeatable); preset=harness is added unless a preset is given")
    ap.add_argument("--data", default=None)
    a = ap.parse_args()
    import initiative.robots.gap.anticipation as anticipation
    import initiative.robots.gap.robot as gap_robot
    from initiative.cli import main as cli

    asked: dict[int, list[tuple[float, int]]] = defaultdict(list)
    day = {"n": -1}
    next_goals, start_day = anticipation.AnticipationModel.next_goals, gap_robot.GapRobot.start_day

    def record(self, history, t, horizon, min_conf, exclude=frozenset()):
        out = next_goals(self, history, t, horizon, min_conf, exclude)
        p_goal = self.predict(list(history))[0]
        tot = float(p_goal.sum())
        asked[day["n"]].append((float(p_goal.max()) / tot if tot > 0 else 0.0, len(out)))
        return out

    def count_day(self, *args, **kwargs):
        day["n"] += 1
        return start_day(self, *args, **kwargs)

    opts = list(a.robot_opt)
    if not any(o.startswith("preset=") for o in opts):
        opts.insert(0, "preset=harness")
    anticipation.AnticipationModel.next_goals = record
    gap_robot.GapRobot.start_day = count_day
    try:
        with tempfile.TemporaryDirectory() as out:
            argv = ["run", "--robot", a.robot, "--households", a.household, "--days", str(a.days), "--quiet",
                    "--out", out, "--overwrite", *[x for o in opts for x in ("--robot-opt", o)]]
            if a.data:
                argv += ["--data", a.data]
            rc = cli(argv)
    finally:  # the robot's own methods back (a caller in the same process, e.g. a test, runs GAP unpatched)
        anticipation.AnticipationModel.next_goals = next_goals
        gap_robot.GapRobot.start_day = start_day
    if rc:
        return rc
    if not asked:
        print("gap_upcoming_confidence: the upcoming-goal branch was never asked (not upcoming=reference?)",
              file=sys.stderr)
        return 2
    by: dict[int, list] = defaultdict(list)
    for d, v in asked.items():
        by[d // 5 * 5].extend(v)
    print("| days | ticks | mean largest P(next goal) | share >= 0.5 | share with a goal prepared |")
    print("|---|---|---|---|---|")
    for w, v in sorted(by.items()):
        x = np.array(v)
        print(f"| {w}-{w + 4} | {len(x)} | {x[:, 0].mean():.3f} | {np.mean(x[:, 0] >= 0.5):.2f} | "
              f"{np.mean(x[:, 1] > 0):.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
