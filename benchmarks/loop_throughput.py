"""Closed-loop throughput: simulated days per second for the do-nothing robot and the Oracle.

    python benchmarks/loop_throughput.py [--data DIR] [--household A] [--repeats 5]

Prints the best of several repeats for each robot, measured side by side in one process
(the machines are shared and noisy: compare the two figures, not runs on different days).
"""

from __future__ import annotations

import argparse
import time

from initiative.data import load_households, resolve_data_root
from initiative.robots import RobotContext, make_robot
from initiative.sim.loop import LoopConfig, run_stream
from initiative.sim.users import make_user


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data")
    ap.add_argument("--household", default="A")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--user", default="scripted")
    args = ap.parse_args()
    root = resolve_data_root(args.data)
    (h,) = load_households([args.household], root)
    cfg = LoopConfig(protocol="net")
    print(f"household {h.name}: {len(h.days)} days, {h.num_moves} planned moves; user={args.user}")
    for name in ("nothing", "oracle"):
        best = float("inf")
        for _ in range(args.repeats):
            robot = make_robot(name, RobotContext(h.info, loop=cfg, privileged_days=h.days))
            t0 = time.perf_counter()
            run_stream(h, robot, make_user(args.user), cfg)
            best = min(best, time.perf_counter() - t0)
        print(f"  {name:<8} {len(h.days) / best:8.0f} days/s  ({best * 1000:.0f} ms for {len(h.days)} days, best of {args.repeats})")


if __name__ == "__main__":
    main()
