"""What each of SLaTe-PRO's CPU simplifications saves: training seconds per epoch with each one
switched back to SLaTe-PRO's own choice, side by side in one process (docs/baselines.md,
"Simplifications kept").

    PYTHONPATH=src python benchmarks/slatepro_simplifications.py --data ../shared/data [--steps 5] [--activity]

An epoch is 60 training days in mini-batches (4 days per step by default, 1 with ``--activity``); a
configuration's figure is the median time of ``--steps`` optimizer steps (forward, backward, Adam)
times its steps per epoch, after one untimed warm-up step. Validation (about 0.4 s per epoch for the
activity variant's roll-outs) is left out. ``--activity`` trains the activity-input variant (household labels as input).
The point is the ratio to the default in the same run: it says which simplifications could be
switched back within the 3-minute budget and which would need hours per model.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

# (key, label, options switched back); the numbers are those of docs/baselines.md's list
CONFIGS = [
    ("1", "(1) encoder=transformer", {"encoder": "transformer"}),
    ("2", "(1)+(2) encoder=transformer ff=2048 (paper-sized)", {"encoder": "transformer", "ff": 2048}),
    ("4", "(4) candidates=all", {"candidates": "all"}),
    ("5", "(5) importance_context=true", {"importance_context": True}),
    ("6", "(6) batch_days=1 (one day per step)", {"batch_days": 1}),
]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default=os.environ.get("INITIATIVE_DATA"))
    ap.add_argument("--household", default="A")
    ap.add_argument("--steps", type=int, default=5, help="timed optimizer steps per configuration (default 5)")
    ap.add_argument("--activity", action="store_true", help="the activity-input variant")
    ap.add_argument("--only", help="configurations to time besides the default, e.g. 5,6 (default: 1,2,4,5,6)")
    args = ap.parse_args()
    if args.steps < 1:
        ap.error("--steps must be at least 1")
    keys = {k.strip() for k in args.only.split(",")} if args.only else {c[0] for c in CONFIGS}
    unknown = keys - {c[0] for c in CONFIGS}
    if unknown:
        ap.error(f"--only: no configuration {', '.join(sorted(unknown))} (choose from 1,2,4,5,6)")
    configs = [("0", "default (ours)", {})] + [c for c in CONFIGS if c[0] in keys]

    import torch

    from initiative.data import load_households, resolve_data_root
    from initiative.experiments.offline import feed_training_days, split_days
    from initiative.robots import make_robot
    from initiative.robots.base import RobotContext
    from initiative.robots.slatepro import SlateProNet
    from initiative.sim.loop import LoopConfig

    h = load_households([args.household], resolve_data_root(args.data))[0]
    train, _ = split_days(h)
    print(f"household {args.household}: {len(train)} training days; one torch thread; "
          f"{'with' if args.activity else 'without'} activity input; {args.steps} timed steps each")
    base = default_bd = None
    for _, label, opts in configs:
        robot = make_robot("slatepro", RobotContext(h.info, seed=0, loop=LoopConfig(protocol="net"), options=dict(opts)))
        feed_training_days(robot, h, train, privileged=args.activity)
        idx, acts = robot._tensors(robot.traces)
        robot.uses_activity = robot.cfg.activity and any(tr.activity is not None for tr in robot.traces)
        torch.manual_seed(0)
        robot.net = SlateProNet(robot.space.n_feat, robot.space.O, robot.cfg)
        robot.net.train()
        opt = torch.optim.Adam(robot.net.parameters(), lr=robot.cfg.lr)
        bd = robot.batch_days
        if base is not None and opts.get("batch_days") == default_bd:
            print(f"{label:<52} is the default of this variant", flush=True)
            continue
        default_bd = default_bd or bd
        n_days = idx.shape[0] - min(robot.cfg.val_days, max(1, idx.shape[0] // 13))
        times = []
        for k in range(args.steps + 1):
            sel = torch.arange(k * bd, (k + 1) * bd) % n_days
            t0 = time.perf_counter()
            loss, _, _ = robot._forward_losses(idx[sel], acts[sel])
            opt.zero_grad()
            loss.backward()
            opt.step()
            if k:  # the first step warms caches and allocators
                times.append(time.perf_counter() - t0)
        per_epoch = statistics.median(times) * -(-n_days // bd)
        base = base or per_epoch
        print(f"{label:<52} {bd} day(s)/step  {per_epoch:8.1f} s/epoch  x{per_epoch / base:6.1f}", flush=True)


if __name__ == "__main__":
    from initiative.errors import InitiativeError

    try:
        main()
    except InitiativeError as e:  # bad data or options: the message, not a traceback
        raise SystemExit(f"slatepro_simplifications.py: {e}") from None
