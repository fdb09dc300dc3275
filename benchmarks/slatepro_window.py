"""SLaTe-PRO's window-bounded candidate space, with and without, side by side (issue 36 item 6).

Usage: PYTHONPATH=src python benchmarks/slatepro_window.py [--days 300] [--seed 7] [--segment 75]
           [--robot-opt key=value ...]

One generated household (household 0 of generator seed ``--seed``, a tuning seed) runs ``--days`` days under the
net protocol twice at once, in two processes: ``window_candidates=true`` (the default: a windowed retraining keeps
only its window's (object, destination) pairs) and ``window_candidates=false`` (every pair ever seen). With the
default ``train_window`` of 75 days the two are identical up to 75 days; beyond, the bounded one's cost per
retraining stays flat while the other's grows with the candidate space. Printed per ``--segment`` days: the
seconds of fitting per simulated day (the robot's own fit_seconds: wall clock, which a loaded machine inflates),
then each run's CPU seconds (of its own process), candidate pairs at the end, net saved and perturbed.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")


def _one(root: str, days: int, opts: dict) -> dict:
    from initiative.experiments.runner import RunSpec, run
    from initiative.sim.loop import LoopConfig

    spec = RunSpec(loop=LoopConfig(protocol="net"), robot="slatepro", user="scripted", households=["g0000"],
                   data=Path(root), days=days, robot_options=opts)
    c0 = time.process_time()
    res = run(spec, progress=False)
    h = res["households"]["g0000"]
    rep = h.get("robot_report") or {}
    return {"cpu": time.process_time() - c0, "fit": rep.get("fit_seconds", []), "pairs": rep.get("candidates"),
            "net": h["net_saved_pct"], "pert": h["perturbed_pct"]}


def main(argv=None) -> int:
    from initiative.cli.common import parse_kv
    from initiative.data.generator import generate

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--days", type=int, default=300)
    ap.add_argument("--seed", type=int, default=7, help="generator seed (default 7: tuning range)")
    ap.add_argument("--segment", type=int, default=75, help="days per row of the cost table (default 75)")
    ap.add_argument("--robot-opt", action="append", metavar="KEY=VALUE", help="SLaTe-PRO option for both runs")
    args = ap.parse_args(argv)
    if args.days <= 5 or args.segment < 5:
        ap.error("--days must be more than the 5 warm-up days and --segment at least 5")
    opts = parse_kv(args.robot_opt, "--robot-opt")
    with tempfile.TemporaryDirectory(prefix="initiative-slatepro-window-") as tmp:
        root = Path(tmp) / f"seed{args.seed}"
        generate(root, households=1, days=args.days, seed=args.seed)
        variants = {"with (window_candidates=true)": {**opts, "window_candidates": True},
                    "without (window_candidates=false)": {**opts, "window_candidates": False}}
        with ProcessPoolExecutor(max_workers=2) as pool:
            futs = {name: pool.submit(_one, str(root), args.days, o) for name, o in variants.items()}
            out = {name: f.result() for name, f in futs.items()}
    print(f"household 0 of generator seed {args.seed}, scripted user, net protocol, {args.days} days, both at once")
    print("fit seconds (wall) per simulated day, by segment (the retraining before day 5k counts in day 5k's):")
    segs = list(range(0, args.days, args.segment))
    print(f"{'variant':36s} " + " ".join(f"{f'{s}-{min(s + args.segment, args.days)}':>9s}" for s in segs))
    for name, r in out.items():
        per = []
        for s in segs:
            e = min(s + args.segment, args.days)
            fits = [sec for i, sec in enumerate(r["fit"]) if s <= 5 * (i + 1) < e]
            per.append(sum(fits) / (e - s))
        print(f"{name:36s} " + " ".join(f"{v:9.2f}" for v in per))
    for name, r in out.items():
        print(f"{name:36s} run CPU s {r['cpu']:8.1f}  pairs at the end {r['pairs']}  net saved {r['net']:.1f} %  "
              f"perturbed {r['pert']:.1f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
