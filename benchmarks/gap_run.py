"""Wall time of a full GAP run (targets: one household of 75 days <= 3 min, all three <= 10 min).

Usage: PYTHONPATH=src python benchmarks/gap_run.py [--data DIR] [--households A,B,C] [--user scripted]
                                                   [--robot-opt key=value ...] [--out DIR]

Runs ``initiative run --robot gap`` in this process (one torch thread), then prints per
household the wall time, where GAP spent it (curation, task graphs, embedding, transformer
training, filtering, acting) and the headline figures, and the total. The machine is
shared (2 cores, other jobs): the load average is printed with the times.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("HF_HUB_OFFLINE", "1")

from initiative.cli.common import parse_kv
from initiative.sim.loop import LoopConfig  # the net protocol: what these figures were measured under
from initiative.experiments.runner import RunSpec, run, write_results
from initiative.experiments.tables import run_table


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", default=os.environ.get("INITIATIVE_DATA"))
    ap.add_argument("--households", default="A,B,C")
    ap.add_argument("--user", default="scripted")
    ap.add_argument("--robot-opt", action="append", metavar="KEY=VALUE")
    ap.add_argument("--days", type=int, default=None)
    ap.add_argument("--out", default=None, help="also write results.json here")
    args = ap.parse_args(argv)
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    spec = RunSpec(loop=LoopConfig(protocol="net"), robot="gap", user=args.user, households=args.households,
                   robot_options=parse_kv(args.robot_opt, "--robot-opt"), data=args.data, days=args.days)
    res = run(spec, progress=False)
    wall = time.perf_counter() - t0
    if args.out:
        write_results(res, args.out)
    print(f"GAP / {args.user}, options {spec.robot_options or '{}'}")
    print(f"{'household':9s} {'days':>4s} {'wall s':>7s}  {'curate':>6s} {'graphs':>6s} {'embed':>6s} {'train':>6s} "
          f"{'filter':>6s} {'act':>6s}  {'net%':>5s} {'pert%':>5s} {'F1':>6s}")
    for k, h in res["households"].items():
        s = h["robot_report"]["seconds"]
        n_days = len(h["days"])
        print(f"{k:9s} {n_days:4d} {h['wall_seconds']:7.1f}  {s.get('curation', 0):6.1f} {s.get('task_graphs', 0):6.1f} "
              f"{s.get('embedding', 0):6.1f} {s.get('transformer', 0):6.1f} {s.get('filtering', 0):6.1f} "
              f"{s.get('acting', 0):6.1f}  {h['net_saved_pct']:5.1f} {h['perturbed_pct']:5.1f} {h['f1']:6.3f}")
    print(f"total wall {wall:.1f} s (includes loading the data and the embedding model); "
          f"load average {load0:.2f} at start, {os.getloadavg()[0]:.2f} at end (2 cores, shared)")
    print(run_table(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
