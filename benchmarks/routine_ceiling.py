"""Choose the routine oracle's settings on generated TUNING seeds and write the table into docs/.

Usage: PYTHONPATH=src python benchmarks/routine_ceiling.py [--seed 1] [--households 4] [--days 40]
           [--grid threshold=0.3,0.5,0.7 horizon=30,60,120 samples=64] [--out docs/tuning/routine_oracle.md]

Runs the routine oracle (scripted user, net-move protocol) for every combination of the grid on households
0..N-1 of generator seed S (seeds 0-999 are for tuning; the held-out seeds 9000-9999 are refused), prints one
line per setting (net saved, perturbed, F1; mean ± std across households) and writes the same table to --out.
The default the robot ships with is the setting of highest mean net saved here (ties: fewer robot moves).
"""

from __future__ import annotations

import argparse
import itertools
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

from initiative.data.generator import HELD_OUT_SEEDS, generate
from initiative.sim.loop import LoopConfig  # the net protocol: what these figures were measured under
from initiative.experiments.runner import RunSpec, run


def parse_grid(items: list[str]) -> dict[str, list]:
    grid: dict[str, list] = {}
    for item in items:
        key, _, vals = item.partition("=")
        grid[key] = [float(v) if "." in v else int(v) for v in vals.split(",") if v]
    return grid


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--households", type=int, default=4)
    ap.add_argument("--days", type=int, default=40)
    ap.add_argument("--grid", nargs="*", default=["threshold=0.3,0.5,0.7", "horizon=30,60,120"])
    ap.add_argument("--out", default="docs/tuning/routine_oracle.md")
    args = ap.parse_args(argv)
    if args.seed in HELD_OUT_SEEDS:
        print(f"routine_ceiling: seed {args.seed} is held out (9000-9999): tune on seeds 0-999", file=sys.stderr)
        return 2
    grid = parse_grid(args.grid)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        keys = generate(Path(tmp), households=args.households, days=args.days, seed=args.seed)
        for combo in itertools.product(*grid.values()):
            opts = dict(zip(grid, combo))
            t0 = time.perf_counter()
            res = run(RunSpec(loop=LoopConfig(protocol="net"), robot="routine-oracle", user="scripted", households=keys, data=tmp,
                              robot_options=opts), progress=False)
            s = res["summary"]
            moves = sum(h["counts"]["robot_moves"] for h in res["households"].values())
            rows.append((opts, s, moves, time.perf_counter() - t0))
            print(f"{opts}: net {s['net_saved_pct']['mean']:.1f} ± {s['net_saved_pct']['std']:.1f}  "
                  f"perturbed {s['perturbed_pct']['mean']:.1f}  F1 {s['f1']['mean']:.3f}  moves {moves}  "
                  f"({rows[-1][3]:.0f} s)", flush=True)
    best = max(rows, key=lambda r: (round(r[1]["net_saved_pct"]["mean"], 1), -r[2]))
    lines = ["# Routine oracle: settings on generated tuning households", "",
             f"Written by `python benchmarks/routine_ceiling.py --seed {args.seed} --households {args.households} "
             f"--days {args.days} --grid {' '.join(args.grid)}` (scripted user, net-move protocol; tuning seed, "
             "not held out). Mean ± std across households.", "",
             "| " + " | ".join(grid) + " | net saved (%) | perturbed (%) | F1 | robot moves |",
             "|" + "---|" * (len(grid) + 4)]
    for opts, s, moves, _w in rows:
        mark = " **(best)**" if opts == best[0] else ""
        lines.append("| " + " | ".join(str(v) for v in opts.values()) +
                     f" | {s['net_saved_pct']['mean']:.1f} ± {s['net_saved_pct']['std']:.1f}{mark}"
                     f" | {s['perturbed_pct']['mean']:.1f} | {s['f1']['mean']:.3f} | {moves} |")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines) + "\n")
    print(f"best: {best[0]}; table written to {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
