"""Which of GAP's goals make the moves that land badly: each robot move of a run by the goal that proposed it.

``gap_reference_churn.py`` sorts every robot move by the person's next lines of the object (all of them to the
robot's destination, some, none, moved again by the robot first, no more lines that day) and finds, against the
reference's robot, fewer moves the person finds in place and more on objects the person is done with. This runs
GAP (default
``--robot-opt preset=harness``) on one household, records for every move it makes the candidate behind it (its
source, its goal, the goal's γ-weighted number of segments, the node's share P(node | goal) of those segments),
and prints the same categories per group over days 5-73:

    PYTHONPATH=src python benchmarks/gap_placement_by_goal.py --household B
    PYTHONPATH=src python benchmarks/gap_placement_by_goal.py --household B --robot-opt curator=label

The goals' names are the curator's (the offline curator names a goal by its objects and where they go).
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import tempfile
from collections import Counter, defaultdict
from pathlib import Path

def _sibling(name: str):
    spec = importlib.util.spec_from_file_location(name, Path(__file__).with_name(f"{name}.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


churn, patching = _sibling("gap_reference_churn"), _sibling("gap_patching")

SEGMENT_BINS = ((5, "< 5"), (20, "5-20"), (50, "20-50"), (float("inf"), ">= 50"))
SHARE_BINS = ((0.1, "< 0.1"), (0.3, "0.1-0.3"), (0.6, "0.3-0.6"), (float("inf"), ">= 0.6"))
FIRST_DAY, LAST_DAY = 5, 73  # the days gap_reference_churn.py compares (the reference has no file of day 74)


def _bin(x: float, bins) -> str:
    return next(label for top, label in bins if x < top)


def group_placements(days: dict[int, list[dict]], lines: dict[int, dict], proposed: dict[tuple, tuple]
                     ) -> dict[str, Counter]:
    """{group: Counter of categories} from the ledger days ({day: entries}), their script lines by tick
    ({day: gap_reference_churn.plan_lines(...)}) and, per (day, tick, object, destination), the proposing
    candidate's (source, goal name, segment weight, node share)."""
    groups: dict[str, Counter] = defaultdict(Counter)
    for d, entries in days.items():
        if not FIRST_DAY <= d <= LAST_DAY:
            continue
        robot = [e for e in sorted(entries, key=lambda e: e["seq"]) if e["actor"] == "robot"]
        cats = churn.placements([(e["t"], e["obj"], e["dst"]) for e in robot], lines[d])
        for e, (cat, _) in zip(robot, cats):
            src, goal, seg, share = proposed.get((d, e["t"], e["obj"], e["dst"]), ("(unmatched)", "?", -1.0, -1.0))
            groups[f"source {src}"][cat] += 1
            groups[f"goal segments {_bin(seg, SEGMENT_BINS)}"][cat] += 1
            groups[f"P(node | goal) {_bin(share, SHARE_BINS)}"][cat] += 1
            groups[f"goal {goal}"][cat] += 1
    return groups


def table(groups: dict[str, Counter], min_goal_moves: int) -> list[str]:
    cols = list(churn.PLACEMENTS)
    lines = ["| moves of | " + " | ".join(cols) + " | moves |", "|" + "---|" * (len(cols) + 2)]
    order = ("source", "goal segments", "P(node", "goal ")
    for prefix in order:
        keys = [k for k in groups if k.startswith(prefix) and not (prefix == "goal " and k.startswith("goal segments"))]
        for k in sorted(keys, key=lambda k: -sum(groups[k].values())):
            n = sum(groups[k].values())
            if prefix == "goal " and n < min_goal_moves:
                continue
            lines.append(f"| {k} | " + " | ".join(f"{groups[k][c]} ({100 * groups[k][c] / n:.0f} %)" for c in cols)
                         + f" | {n} |")
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--household", default="B")
    ap.add_argument("--robot-opt", action="append", default=[], metavar="KEY=VALUE",
                    help="GAP options (default preset=harness unless a preset is given)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--days", type=int, default=None)
    ap.add_argument("--data", default=None)
    ap.add_argument("--min-goal-moves", type=int, default=150, help="list the goals with at least this many moves")
    a = ap.parse_args(argv)
    import initiative.robots.gap.planner as planner_mod
    import initiative.robots.gap.robot as gap_robot
    from initiative.cli import main as cli
    from initiative.report.store import read_ledgers

    proposed: dict[tuple, tuple] = {}
    days = patching.DayCounter()
    select = planner_mod.Planner.select

    def recording_select(self, candidates, t, *args, **kwargs):
        chosen = select(self, candidates, t, *args, **kwargs)
        for c in chosen:
            g = self.g
            known = 0 <= c.goal < len(g.goals)
            proposed.setdefault((days.n, t, c.obj, c.dst), (
                c.source, g.goals[c.goal] if known else "?", float(g.seg_weight[c.goal]) if known else -1.0,
                float(g.p_node[c.goal, c.node]) if known and c.node >= 0 else -1.0))
        return chosen

    opts = patching.harness_options(a.robot_opt)
    with patching.patched(planner_mod.Planner, "select", recording_select), \
            patching.patched(gap_robot.GapRobot, "start_day", days.wrap(gap_robot.GapRobot.start_day)), \
            tempfile.TemporaryDirectory() as out:
        argv_run = ["run", "--robot", "gap", "--households", a.household, "--quiet", "--out", out, "--overwrite",
                    "--seed", str(a.seed), *[x for o in opts for x in ("--robot-opt", o)]]
        argv_run += ["--days", str(a.days)] if a.days else []
        argv_run += ["--data", a.data] if a.data else []
        rc = cli(argv_run)
        found = read_ledgers(out, a.household) if rc == 0 else None
    if rc:
        return rc
    if found is None:
        print(f"gap_placement_by_goal: the run kept no ledger of household {a.household}", file=sys.stderr)
        return 2
    from initiative.data import load_households, resolve_data_root
    from initiative.data.script_lines import load_script_lines

    household = load_households([a.household], resolve_data_root(a.data))[0]
    script, ticks = load_script_lines(household), churn.paper_ticks(household)
    groups = group_placements({d: rec["ledger"]["entries"] for d, rec in found[1].items()},
                              {d: churn.plan_lines(script[rec["ledger"]["day_name"]], ticks)
                               for d, rec in found[1].items()}, proposed)
    if not groups:
        print(f"gap_placement_by_goal: no robot move on days {FIRST_DAY}-{LAST_DAY}", file=sys.stderr)
        return 2
    print(f"household {a.household}, seed {a.seed}, {' '.join(opts)}: robot moves of days {FIRST_DAY}-{LAST_DAY} "
          "by the person's next lines of the object")
    print("\n".join(table(groups, a.min_goal_moves)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
