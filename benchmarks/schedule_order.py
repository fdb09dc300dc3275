"""How close the order cells are handed to the workers comes to a perfect split (issue 36's wall-time targets).

Replays a greedy schedule (each free worker takes the next cell) on the cells' recorded ``wall_seconds`` and
prints, per pool, the minutes until the last worker finishes: in the order the reproduce hands them over, ordered
by the robot specs' ``cost`` ranks, in random orders (mean of 200), and a perfect split (total / workers). Ordered by cost rank is the order
``reproduce`` hands its own pool over in (``reproduce.run._order``):

    PYTHONPATH=src python benchmarks/schedule_order.py OUT [--jobs 2]

``OUT`` is a reproduce folder: ``OUT/cells`` is the default reproduce's pool, in ``reproduce``'s order; each
``OUT/generated/<experiment>/cells`` is one pool of the generated experiments, in the order their sweeps build
them (robots in Table II's order, then options, user, seed, household).
"""

from __future__ import annotations

import argparse
import heapq
import json
import random
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "src"))


def _cells(folder: Path) -> list[dict]:
    from cells_against import read  # a cell file, gzip-compressed (a store) or not (a reproduce's folder)

    out = []
    for f in sorted(folder.glob("*.json*")):
        rec = read(f)
        if isinstance(rec, dict) and "cell" in rec:
            out.append({**rec["cell"], "t": float(rec.get("wall_seconds") or 0.0)})
    return out


def makespan(seconds: list[float], workers: int) -> float:
    free = [0.0] * workers
    for s in seconds:
        heapq.heappush(free, heapq.heappop(free) + s)
    return max(free)


def main() -> int:
    from initiative.experiments.reproduce.plan import TABLE2_METHODS
    from initiative.experiments.reproduce.run import _order

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out")
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args()
    out = Path(a.out)
    rank = {m: i for i, m in enumerate((*TABLE2_METHODS, "routine-oracle"))}

    def sweep_order(cs):
        return sorted(cs, key=lambda c: (rank.get(c["robot"], 99), json.dumps(c["robot_options"], sort_keys=True),
                                         c["user"], c["seed"], c["household"]))

    pools = [("default reproduce", out / "cells", _order)]
    pools += [(f"generated/{p.parent.name}", p, sweep_order) for p in sorted((out / "generated").glob("*/cells"))]
    rng = random.Random(0)
    print("| pool | cells | as handed over, min | by cost rank, min | random (mean), min | perfect split, min |")
    print("|---|---|---|---|---|---|")
    for name, folder, order in pools:
        cs = _cells(folder)
        if not cs:
            continue
        t = [c["t"] for c in cs]
        rnd = sum(makespan(rng.sample(t, len(t)), a.jobs) for _ in range(200)) / 200
        print(f"| {name} | {len(cs)} | {makespan([c['t'] for c in order(cs)], a.jobs) / 60:.2f} | "
              f"{makespan([c['t'] for c in _order(cs)], a.jobs) / 60:.2f} | {rnd / 60:.2f} | "
              f"{sum(t) / a.jobs / 60:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
