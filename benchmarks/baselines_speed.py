"""Training speed of the learned baselines (issue 13 targets, 2 cores): prints, per robot,

1. fitting one household's model from scratch on its 65 training days, to convergence (early
   stopping on the held-out last training days) (target <= 3 min), and
2. a whole closed-loop run of one household (75 days, 14 retrainings every 5 days, warm-started
   from the previous model; scripted user) (target <= 3 min), split into training and everything else.

    PYTHONPATH=src python benchmarks/baselines_speed.py --data ../shared/data [--robots slatepro,streak]

One torch thread (as the robots default to). The machine's load average is printed with the figures:
on a shared machine the same run takes longer; compare figures taken under similar load. The CPU
time of this process is printed too: it is what the wall time would be with the machine to itself
(one thread, one process), and varies much less with other people's load.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default=os.environ.get("INITIATIVE_DATA"))
    ap.add_argument("--household", default="A")
    ap.add_argument("--robots", default="slatepro,streak,markov,fremen")
    ap.add_argument("--skip-closed-loop", action="store_true")
    args = ap.parse_args()

    from initiative.data import load_households, resolve_data_root
    from initiative.experiments.offline import feed_training_days, split_days
    from initiative.robots import make_robot
    from initiative.robots.base import RobotContext
    from initiative.sim.loop import LoopConfig, run_stream
    from initiative.sim.users import ScriptedUser

    root = resolve_data_root(args.data)
    h = load_households([args.household], root)[0]
    train, _ = split_days(h)
    print(f"household {h.key}: {len(train)} training days, {len(h.days)} days in the stream; "
          f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, OMP_NUM_THREADS={os.environ['OMP_NUM_THREADS']}")
    rows = []
    for name in args.robots.split(","):
        load0 = os.getloadavg()[0]
        robot = make_robot(name, RobotContext(h.info, seed=0, loop=LoopConfig()))
        feed_training_days(robot, h, train)
        t0, c0 = time.perf_counter(), time.process_time()
        robot.train_pending()
        scratch, scratch_cpu = time.perf_counter() - t0, time.process_time() - c0
        log = getattr(robot, "train_log", None) or [{}]
        epochs = sum(r.get("epochs", 0) for r in log) or "-"  # STREAK: summed over its continual-learning rounds
        row = {"robot": name, "scratch_s": scratch, "epochs": epochs, "load": load0}
        if not args.skip_closed_loop:
            cfg = LoopConfig()
            robot = make_robot(name, RobotContext(h.info, seed=0, loop=cfg))
            t0, c0 = time.perf_counter(), time.process_time()
            run_stream(h, robot, ScriptedUser(), cfg)
            row["loop_s"] = time.perf_counter() - t0
            row["loop_cpu_s"] = time.process_time() - c0
            row["loop_fits"] = robot.fits
            row["loop_fit_s"] = sum(robot.fit_seconds)
            row["load_end"] = os.getloadavg()[0]
        rows.append(row)
        print(f"{name:9s} from scratch on {len(train)} days: {scratch:6.1f} s wall, {scratch_cpu:6.1f} s CPU "
              f"({epochs} epochs; target <= 180 s)"
              + (f" | closed loop {len(h.days)} days: {row['loop_s']:6.1f} s wall, {row['loop_cpu_s']:6.1f} s CPU, "
                 f"{row['loop_fits']} fits taking {row['loop_fit_s']:.1f} s wall (target <= 180 s)"
                 if "loop_s" in row else "")
              + f" | load average {load0:.2f}", flush=True)


if __name__ == "__main__":
    main()
