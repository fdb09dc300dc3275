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

The reference logs the same quantity per tick in its cell's ``memory_KEY/policy_diag.jsonl`` (``pred_next.p``,
``prep_fired``; its ``day_in_process`` N is run day N + 4). ``--reference-diag`` prints that file's table instead
(nothing is run), from a clone of ``Maithili/GAP``:

    python benchmarks/gap_upcoming_confidence.py \
        --reference-diag GAP/results_final/hybrid_scripted/memory_B/policy_diag.jsonl
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import tempfile
from collections import defaultdict
from pathlib import Path

import numpy as np

_spec = importlib.util.spec_from_file_location("gap_patching", Path(__file__).with_name("gap_patching.py"))
patching = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(patching)


REFERENCE_DAY_SHIFT = 4  # policy_diag's day_in_process N is run day N + 4 (as its attributed_days files)


def reference_rows(path: Path) -> dict[int, list[tuple[float, int]]]:
    """{run day: [(pred_next.p, 1 if its preparation fired else 0), ...]} from a reference policy_diag.jsonl."""
    days: dict[int, list[tuple[float, int]]] = defaultdict(list)
    with path.open(encoding="utf-8") as f:
        for n, line in enumerate(f, 1):
            if not line.strip():
                continue
            try:
                r = json.loads(line)
                p = float((r.get("pred_next") or {}).get("p") or 0.0)
                days[int(r["day_in_process"]) + REFERENCE_DAY_SHIFT].append((p, int(bool(r["prep_fired"]))))
            except (ValueError, KeyError, TypeError, AttributeError) as exc:
                raise ValueError(f"{path}: line {n}: expected day_in_process, prep_fired and pred_next.p "
                                 f"({type(exc).__name__}: {exc})") from exc
    if not days:
        raise ValueError(f"{path}: no ticks")
    return days


def table(asked: dict[int, list[tuple[float, int]]]) -> list[str]:
    by: dict[int, list] = defaultdict(list)
    for d, v in asked.items():
        by[d // 5 * 5].extend(v)
    out = ["| days | ticks | mean largest P(next goal) | share >= 0.5 | share with a goal prepared |",
           "|---|---|---|---|---|"]
    for w, v in sorted(by.items()):
        x = np.array(v, dtype=float)
        out.append(f"| {w}-{w + 4} | {len(x)} | {x[:, 0].mean():.3f} | {np.mean(x[:, 0] >= 0.5):.2f} | "
                   f"{np.mean(x[:, 1] > 0):.2f} |")
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--household", default="B")
    ap.add_argument("--days", type=int, default=30)
    ap.add_argument("--robot", default="gap")
    ap.add_argument("--robot-opt", action="append", default=[], metavar="KEY=VALUE",
                    help="robot option (repeatable); preset=harness is added unless a preset is given")
    ap.add_argument("--data", default=None)
    ap.add_argument("--seed", type=int, default=0, help="the robot's seed (default 0)")
    ap.add_argument("--reference-diag", type=Path, default=None, metavar="JSONL",
                    help="print the reference's table from its policy_diag.jsonl instead of running GAP")
    a = ap.parse_args()
    if a.reference_diag is not None:
        try:
            print("\n".join(table(reference_rows(a.reference_diag))))
        except (OSError, ValueError) as exc:
            print(f"gap_upcoming_confidence: {exc}", file=sys.stderr)
            return 2
        return 0
    import initiative.robots.gap.anticipation as anticipation
    import initiative.robots.gap.robot as gap_robot
    from initiative.cli import main as cli

    asked: dict[int, list[tuple[float, int]]] = defaultdict(list)
    days = patching.DayCounter()
    next_goals = anticipation.AnticipationModel.next_goals

    def record(self, history, t, horizon, min_conf, exclude=frozenset()):
        out = next_goals(self, history, t, horizon, min_conf, exclude)
        p_goal = self.predict(list(history))[0]
        tot = float(p_goal.sum())
        asked[days.n].append((float(p_goal.max()) / tot if tot > 0 else 0.0, len(out)))
        return out

    opts = patching.harness_options(a.robot_opt)
    with patching.patched(anticipation.AnticipationModel, "next_goals", record), \
            patching.patched(gap_robot.GapRobot, "start_day", days.wrap(gap_robot.GapRobot.start_day)), \
            tempfile.TemporaryDirectory() as out:
        argv = ["run", "--robot", a.robot, "--households", a.household, "--days", str(a.days), "--quiet",
                "--out", out, "--overwrite", "--seed", str(a.seed), *[x for o in opts for x in ("--robot-opt", o)]]
        if a.data:
            argv += ["--data", a.data]
        rc = cli(argv)
    if rc:
        return rc
    if not asked:
        print("gap_upcoming_confidence: the upcoming-goal branch was never asked (not upcoming=reference?)",
              file=sys.stderr)
        return 2
    print("\n".join(table(asked)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
