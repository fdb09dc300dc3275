"""Where NOPA's tuned defaults come from: a small grid on generated *tuning* households (never A–C).

Usage: PYTHONPATH=src python benchmarks/nopa_tuning.py [--seed 0] [--households 5] [--days 40]
           [--grid "episode_gap=1,2,3,6" --grid "w_m=0,0.5,1,2"] [--set key=value] [--user scripted]
           [--gen-dir DIR]

Each ``--grid key=v1,v2`` is one sweep around the current defaults (one option varied at a time).
Prints net saved / perturbed / F1 (mean ± std over the households) per value. Seeds 0-999 are the
tuning range (docs/generated.md); the held-out seeds 9000-9999 and HOMER+ A–C are never used here.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np
import yaml

from initiative.data.generator import GENERATED_INDEX, generate
from initiative.sim.loop import LoopConfig  # the net protocol: what these figures were measured under
from initiative.experiments.runner import RunSpec, run

DEFAULT_GRID = ["episode_gap=1,2,3,6", "w_m=0,0.5,1,2,5", "L_max=1,3,6,12", "restore=true,false"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--households", type=int, default=5)
    ap.add_argument("--days", type=int, default=40)
    ap.add_argument("--grid", action="append")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="fixed option for every run")
    ap.add_argument("--user", default="scripted")
    ap.add_argument("--gen-dir")
    args = ap.parse_args(argv)
    if not 0 <= args.seed < 1000:
        ap.error("--seed: tuning seeds are 0-999 (9000-9999 are held out)")
    tmp = None if args.gen_dir else tempfile.TemporaryDirectory(prefix="initiative-nopa-tune-")
    root = Path(args.gen_dir or tmp.name) / f"seed{args.seed}"
    index = root / GENERATED_INDEX
    keys = (json.loads(index.read_text())["keys"] if index.exists()
            else generate(root, households=args.households, days=args.days, seed=args.seed))
    base = {k: yaml.safe_load(v) for k, _, v in (item.partition("=") for item in args.set)}
    t0 = time.perf_counter()
    print(f"NOPA tuning: seed {args.seed}, households {','.join(keys)}, {args.days} days, {args.user} user, "
          f"fixed options {base or '{}'}")
    for item in args.grid or DEFAULT_GRID:
        key, _, values = item.partition("=")
        for raw in values.split(","):
            value = yaml.safe_load(raw)
            res = run(RunSpec(loop=LoopConfig(protocol="net"), robot="nopa", user=args.user, households=keys, data=root, days=args.days,
                              robot_options={**base, key: value}), progress=False)
            rows = list(res["households"].values())
            f = lambda k: np.array([h[k] for h in rows], dtype=float)  # noqa: E731
            ns, pt, f1 = f("net_saved_pct"), f("perturbed_pct"), f("f1")
            print(f"  {key}={raw:6s} net saved {ns.mean():5.1f} ± {ns.std():4.1f}  perturbed {pt.mean():5.1f} ± "
                  f"{pt.std():4.1f}  F1 {f1.mean():.3f} ± {f1.std():.3f}  ({res['wall_seconds']:.0f} s)", flush=True)
    print(f"total wall {time.perf_counter() - t0:.0f} s (load average {os.getloadavg()[0]:.2f})")
    if tmp is not None:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
