"""GAP's self-churn under ``preset=harness``, with each ``robot_filter`` side by side (docs/gap-harness.md).

For ``robot_filter=ours`` and ``robot_filter=reference`` (every other harness knob on), runs one household
under the paper protocol (scripted user, seed 0) and prints the figures, the fates of the robot's moves, and how
often the robot moves an object the person has not touched since the robot last placed it that day: in the same
tick (two destinations of one object), on a later tick, and of those how many take the object back to where the
robot had taken it from (the robot moving an object there and back):

    PYTHONPATH=src python benchmarks/gap_self_churn.py --data ../shared/data [--household A]

It wraps ``GapRobot.act`` and ``GapRobot.observe`` to count; the robot's own behaviour is unchanged.
"""

from __future__ import annotations

import argparse
import os
from collections import Counter

os.environ.setdefault("OMP_NUM_THREADS", "1")


def run(mode: str, household: str, data: str | None) -> dict:
    from initiative.data import load_households, resolve_data_root
    from initiative.experiments.runner import RunSpec, run_household
    from initiative.robots.gap import robot as gap
    from initiative.sim.events import ROBOT
    from initiative.sim.loop import LoopConfig

    counts: Counter = Counter()
    mine: dict[int, tuple[int, int, int]] = {}  # object -> (day, tick, where the robot took it from), until touched
    act, observe = gap.GapRobot.act, gap.GapRobot.observe

    def counted_act(self, t, view):
        moves = list(act(self, t, view))
        for m in moves:
            counts["moves"] += 1
            prev = mine.get(m.obj)
            if prev is not None and prev[0] == self._day:
                counts["same tick" if prev[1] == t else "later tick"] += 1
                if m.dst == prev[2]:
                    counts["back to where the robot took it from"] += 1
            mine[m.obj] = (self._day, t, m.src)
        return moves

    def counted_observe(self, t, events):
        for e in events:
            if e.actor != ROBOT:
                mine.pop(e.obj, None)
        return observe(self, t, events)

    gap.GapRobot.act, gap.GapRobot.observe = counted_act, counted_observe
    try:
        h = load_households([household], resolve_data_root(data))[0]
        spec = RunSpec(robot="gap", households=[household], loop=LoopConfig(protocol="paper"),
                       robot_options={"preset": "harness", "robot_filter": mode})
        res = run_household(spec, h)
    finally:
        gap.GapRobot.act, gap.GapRobot.observe = act, observe
    return {"result": res, "counts": counts}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=None)
    ap.add_argument("--household", default="A")
    args = ap.parse_args()
    rows = {mode: run(mode, args.household, args.data) for mode in ("ours", "reference")}
    print(f"GAP preset=harness, household {args.household}, paper protocol, scripted user, seed 0")
    print(f"{'':44s} {'ours':>10s} {'reference':>10s}")
    for label, get in (("net saved %", lambda r: f"{r['result']['net_saved_pct']:.1f}"),
                       ("perturbed %", lambda r: f"{r['result']['perturbed_pct']:.1f}"),
                       ("F1", lambda r: f"{r['result']['f1']:.3f}")):
        print(f"{label:44s} {get(rows['ours']):>10s} {get(rows['reference']):>10s}")
    for k in ("moves", "same tick", "later tick", "back to where the robot took it from"):
        print(f"{'robot moves: ' + k if k != 'moves' else 'robot moves':44s} "
              f"{rows['ours']['counts'][k]:>10d} {rows['reference']['counts'][k]:>10d}")
    for fate in ("helpful", "corrected", "superseded", "unresolved"):
        print(f"{'fate: ' + fate:44s} {rows['ours']['result']['robot_move_fates'].get(fate, 0):>10d} "
              f"{rows['reference']['result']['robot_move_fates'].get(fate, 0):>10d}")
    for k in ("skipped", "corrected_repeated"):
        print(f"{k:44s} {rows['ours']['result']['counts'][k]:>10d} {rows['reference']['result']['counts'][k]:>10d}")


if __name__ == "__main__":
    main()
