"""Training speed of the learned baselines (issue 13 targets, 2 cores): prints, per robot,

1. fitting one household's model from scratch on its 65 training days, to convergence (early
   stopping on the held-out last training days) (target <= 3 min), and
2. a whole closed-loop run of one household (75 days, 14 retrainings every 5 days, warm-started
   from the previous model; scripted user) (target <= 3 min), split into training and everything else.

    PYTHONPATH=src python benchmarks/baselines_speed.py --data ../shared/data [--robots slatepro,streak]

``--against OTHER/src`` times another checkout's code too (``git worktree add /tmp/old REV``), in
alternation with this one, ``--repeat`` times each, and prints the ratio of the medians: on a shared
machine only figures measured side by side in one run compare.

One torch thread (as the robots default to). The machine's load average is printed with the figures:
on a shared machine the same run takes longer; compare figures taken under similar load. The CPU
time of this process is printed too: it is what the wall time would be with the machine to itself
(one thread, one process), and varies much less with other people's load.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default=os.environ.get("INITIATIVE_DATA"))
    ap.add_argument("--household", default="A")
    ap.add_argument("--robots", default="slatepro,streak,markov,fremen")
    ap.add_argument("--skip-closed-loop", action="store_true")
    ap.add_argument("--against", metavar="SRC", help="another checkout's src/ folder to time in alternation")
    ap.add_argument("--repeat", type=int, default=2, help="with --against: runs of each code (default 2)")
    ap.add_argument("--rows-json", action="store_true", help=argparse.SUPPRESS)  # one run, rows as JSON
    args = ap.parse_args()
    if args.against:
        if args.repeat < 1:
            ap.error("--repeat must be at least 1")
        compare(args)
        return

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
        robot = make_robot(name, RobotContext(h.info, seed=0, loop=LoopConfig(protocol="net")))
        feed_training_days(robot, h, train)
        t0, c0 = time.perf_counter(), time.process_time()
        robot.train_pending()
        scratch, scratch_cpu = time.perf_counter() - t0, time.process_time() - c0
        log = getattr(robot, "train_log", None) or [{}]
        epochs = sum(r.get("epochs", 0) for r in log) or "-"  # STREAK: summed over its continual-learning rounds
        row = {"robot": name, "scratch_s": scratch, "epochs": epochs, "load": load0}
        if not args.skip_closed_loop:
            cfg = LoopConfig(protocol="net")
            robot = make_robot(name, RobotContext(h.info, seed=0, loop=cfg))
            t0, c0 = time.perf_counter(), time.process_time()
            run_stream(h, robot, ScriptedUser(), cfg)
            row["loop_s"] = time.perf_counter() - t0
            row["loop_cpu_s"] = time.process_time() - c0
            row["loop_fits"] = robot.fits
            row["loop_fit_s"] = sum(robot.fit_seconds)
            row["loop_rest_s"] = row["loop_s"] - row["loop_fit_s"]  # roll-outs, acting, the simulation
            row["load_end"] = os.getloadavg()[0]
        rows.append(row)
        print(f"{name:9s} from scratch on {len(train)} days: {scratch:6.1f} s wall, {scratch_cpu:6.1f} s CPU "
              f"({epochs} epochs; target <= 180 s)"
              + (f" | closed loop {len(h.days)} days: {row['loop_s']:6.1f} s wall, {row['loop_cpu_s']:6.1f} s CPU, "
                 f"{row['loop_fits']} fits taking {row['loop_fit_s']:.1f} s wall (target <= 180 s)"
                 if "loop_s" in row else "")
              + f" | load average {load0:.2f}", flush=True)
    if args.rows_json:
        print("ROWS " + json.dumps(rows), flush=True)


def compare(args: argparse.Namespace) -> None:
    """This checkout against ``--against``, alternating, each in a fresh process."""
    here = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "src")
    codes = {"this": os.path.abspath(here), "against": os.path.abspath(args.against)}
    base = ([sys.executable, os.path.abspath(__file__), "--household", args.household, "--robots", args.robots,
             "--rows-json"] + (["--data", args.data] if args.data else [])
            + (["--skip-closed-loop"] if args.skip_closed_loop else []))
    runs: dict[str, list[list[dict]]] = {k: [] for k in codes}
    for r in range(args.repeat):
        for name in (("against", "this") if r % 2 else ("this", "against")):
            env = {**os.environ, "PYTHONPATH": codes[name]}
            out = subprocess.run(base, env=env, capture_output=True, text=True)
            if out.returncode:
                sys.exit(f"run of {codes[name]} failed:\n{out.stderr[-2000:]}")
            runs[name].append(json.loads(out.stdout.split("ROWS ", 1)[1]))
            print(f"[{r + 1}/{args.repeat}] {name}: " + "; ".join(
                f"{row['robot']} scratch {row['scratch_s']:.1f} s" + (f", loop {row['loop_s']:.1f} s" if "loop_s" in row
                                                                     else "") for row in runs[name][-1]), flush=True)
    for key in ("scratch_s", "loop_s", "loop_fit_s", "loop_rest_s"):
        for i, row in enumerate(runs["this"][0]):
            if key not in row:
                continue
            a = statistics.median(run[i][key] for run in runs["this"])
            b = statistics.median(run[i][key] for run in runs["against"])
            print(f"{row['robot']:9s} {key:10s} median this {a:6.1f} s, against {b:6.1f} s: ratio {a / b:.3f}")


if __name__ == "__main__":
    main()
