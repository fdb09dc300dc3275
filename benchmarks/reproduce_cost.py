"""What the default ``initiative reproduce`` costs, robot by robot (issue 36's 60-minute target).

Reads the cells a reproduce has finished (``OUT/cells/<id>.json``, each with its own ``wall_seconds``) against
the cells the reproduce plans for these options, and prints per robot and protocol: cells planned, finished, the
worker seconds they took, the mean per cell, and the worker seconds still to go (the unfinished cells at the
mean of finished cells of the same robot, protocol and shape; of the same robot where none has finished). The
total divided by the workers is the wall time the closed-loop cells need on a machine to themselves. Run it
during a reproduce to see where it stands, or after one to see where its time went:

    PYTHONPATH=src python benchmarks/reproduce_cost.py --out report [--seeds 3] [--jobs 2]

A cell's ``wall_seconds`` is wall time: cells that ran beside other work on a shared machine read longer.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections import defaultdict
from pathlib import Path


def planned_cells(data: str | None, seeds: int | None, households: str | None) -> list[dict]:
    """The closed-loop cells ``initiative reproduce`` would run with these options, as it builds them."""
    from initiative.data.paths import resolve_data_root
    from initiative.experiments.reproduce.plan import SEED_TABLES, Plan, ReproduceOptions, reproduce_seeds
    from initiative.experiments.seeds import add_seed_sweeps

    opts = ReproduceOptions(data=data, seeds=seeds, households=households)
    keys = (households or "A,B,C").split(",")
    plan = Plan(opts, keys, 75, have_llm=False)
    add_seed_sweeps(plan.sweeps, reproduce_seeds(opts), SEED_TABLES)
    return list(plan.pool(plan.cells(str(resolve_data_root(data, allow_embedded=True).resolve()))).values())


def _seconds(rec: dict) -> float:
    """A cell's own ``wall_seconds`` (0 where it is missing or not a finite number)."""
    v = rec.get("wall_seconds")
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) else 0.0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="report", help="the reproduce's output folder (default report/)")
    ap.add_argument("--data", default=os.environ.get("INITIATIVE_DATA"))
    ap.add_argument("--seeds", type=int, default=None, help="as given to the reproduce (default 3)")
    ap.add_argument("--households", default=None)
    ap.add_argument("--jobs", type=int, default=2, help="workers to project the wall time for (default 2)")
    ap.add_argument("--generated", type=int, default=None, metavar="N",
                    help="also project `reproduce --generated N` from the generated cells OUT holds (OUT/generated)")
    a = ap.parse_args()
    cells_dir = Path(a.out) / "cells"
    if not cells_dir.is_dir():
        print(f"reproduce_cost: {cells_dir} does not exist (run `initiative reproduce --out {a.out}` first)",
              file=sys.stderr)
        return 2
    from initiative.experiments.runner import code_version
    from initiative.experiments.sweep import finished_cells

    planned = planned_cells(a.data, a.seeds, a.households)
    ids = {c["id"] for c in planned}
    # the cells the reproduce itself would reuse: well-formed, and computed by the code installed now
    stale_lines: list[str] = []
    reusable = finished_cells(cells_dir.parent, None, code_version(), stale=stale_lines)
    done = {cid: _seconds(rec) for cid, rec in reusable.items() if cid in ids}
    stale = sum(1 for line in stale_lines if line.split(":", 1)[0] in ids)

    def group(c: dict) -> tuple[str, str, str]:
        loop = c.get("loop") or {}
        return c["robot"], loop.get("protocol", "paper"), loop.get("shape", "retrain")

    by: dict[tuple, dict] = defaultdict(lambda: {"planned": 0, "done": 0, "seconds": 0.0, "todo": []})
    for c in planned:
        g = by[group(c)]
        g["planned"] += 1
        if c["id"] in done:
            g["done"] += 1
            g["seconds"] += done[c["id"]]
        else:
            g["todo"].append(c)
    robot_mean: dict[str, list[float]] = defaultdict(lambda: [0.0, 0])
    for (robot, _p, _s), g in by.items():
        robot_mean[robot][0] += g["seconds"]
        robot_mean[robot][1] += g["done"]
    head = f"{'robot':<16}{'protocol':<9}{'shape':<10}{'cells':>6}{'done':>6}{'worker s':>10}{'s/cell':>8}{'to go s':>9}"
    print(head)
    print("-" * len(head))
    tot_done = tot_todo = 0.0
    unknown = 0
    for key in sorted(by, key=lambda k: -(by[k]["seconds"] / max(by[k]["done"], 1)) * by[k]["planned"]):
        g = by[key]
        mean = g["seconds"] / g["done"] if g["done"] else (
            robot_mean[key[0]][0] / robot_mean[key[0]][1] if robot_mean[key[0]][1] else None)
        todo = mean * len(g["todo"]) if mean is not None else None
        unknown += len(g["todo"]) if mean is None else 0
        tot_done += g["seconds"]
        tot_todo += todo or 0.0
        print(f"{key[0].rsplit(':', 1)[-1]:<16}{key[1]:<9}{key[2]:<10}{g['planned']:>6}{g['done']:>6}{g['seconds']:>10.0f}"
              f"{(f'{mean:.0f}' if mean is not None else '?'):>8}{(f'{todo:.0f}' if todo is not None else '?'):>9}")
    total = tot_done + tot_todo
    print("-" * len(head))
    print(f"{len(planned)} cells planned, {len(done)} finished with the code installed now ({stale} stale): {tot_done:.0f} worker s done, about {tot_todo:.0f} "
          f"to go{f' (+ {unknown} cell(s) of robots with no finished cell yet)' if unknown else ''}")
    print(f"closed-loop cells in all: about {total:.0f} worker s = {total / 60:.0f} worker min, "
          f"{total / 60 / a.jobs:.0f} min of wall time on {a.jobs} worker(s) (Table I's offline fits and the "
          "figures come on top)")
    if a.generated is not None:
        generated_cost(Path(a.out), a.generated, a.jobs)
    return 0


def generated_cost(out: Path, n: int, jobs: int) -> None:
    """``reproduce --generated N`` projected from a smaller one's cells: each experiment's worker seconds per
    generated household, times the households it would run at N (generalisation: N; the routine-shift and
    adaptation experiments: min(N, 5))."""
    from initiative.experiments.generated import SHIFT_HOUSEHOLDS

    root = out / "generated"
    exps = sorted(p for p in root.glob("*") if (p / "cells").is_dir()) if root.is_dir() else []
    if not exps:
        print(f"reproduce_cost: {root} holds no generated cells (run `initiative reproduce --generated 2 --out {out}`)",
              file=sys.stderr)
        return
    print()
    head = f"{'generated experiment':<22}{'cells':>6}{'homes':>6}{'worker s':>10}{'s/home':>8}{f'homes at {n}':>12}{'projected s':>13}"
    print(head)
    print("-" * len(head))
    total = 0.0
    for exp in exps:
        recs = []
        for p in sorted((exp / "cells").glob("*.json")):
            try:
                rec = json.loads(p.read_text())
                rec["cell"]["household"]
            except (OSError, ValueError, KeyError, TypeError) as exc:
                print(f"reproduce_cost: {p}: not a finished cell ({type(exc).__name__}: {exc}); left out",
                      file=sys.stderr)
                continue
            recs.append(rec)
        homes = {r["cell"]["household"] for r in recs}
        secs = sum(_seconds(r) for r in recs)
        per = secs / max(len(homes), 1)
        at_n = n if exp.name == "generalisation" else min(n, SHIFT_HOUSEHOLDS)
        total += per * at_n
        print(f"{exp.name:<22}{len(recs):>6}{len(homes):>6}{secs:>10.0f}{per:>8.0f}{at_n:>12}{per * at_n:>13.0f}")
    print("-" * len(head))
    print(f"reproduce --generated {n}: about {total:.0f} worker s of generated cells = {total / 60 / jobs:.0f} min of "
          f"wall time on {jobs} worker(s), on top of the default reproduce (generating the households comes on top)")


if __name__ == "__main__":
    raise SystemExit(main())
