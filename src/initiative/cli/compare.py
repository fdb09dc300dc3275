"""``initiative compare RUN_DIR...``: runs side by side with confidence intervals, and a figure."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "compare",
        help="compare runs side by side (net saved, perturbed, F1 with confidence intervals) and draw a figure",
        description="Print the runs' net saved, perturbed and F1 per household and their mean across households, "
        "side by side, each with a confidence interval, then each run minus the first; write a figure (PNG). "
        "Intervals: a bootstrap over the evaluated days, stratified by household (each household's days drawn "
        "with replacement, counts pooled as in results.json, households averaged). Households are held fixed: a "
        "benchmark's households are a fixed, small set (three for HOMER+), too few for an interval over "
        "households (a t-interval on 3 has 2 degrees of freedom), while the days are what another run on the same "
        "homes would draw anew. So an interval covers the choice of days, not other homes. Differences are "
        "paired: the same days drawn for both runs, on the days both scored. Runs on different households, days, "
        "protocols, users or loop settings are still compared, with a warning line naming the difference.",
    )
    p.add_argument("run_dirs", nargs="+", metavar="RUN_DIR", help="run directories (or their results.json)")
    p.add_argument("--out", metavar="FIG", default=None,
                   help="figure to write (default: compare.png inside the first run's folder, or compare-2.png, "
                   "compare-3.png ... when that exists: an earlier figure is never replaced)")
    p.add_argument("--overwrite", action="store_true", help="replace the file --out names if it exists")
    p.add_argument("--labels", metavar="A,B,...", help="names of the runs in the table (default: folder names)")
    p.add_argument("--resamples", type=int, default=2000, metavar="N",
                   help="bootstrap resamples (default 2000; 0: no intervals)")
    p.add_argument("--level", type=float, default=0.95, help="confidence level of the intervals (default 0.95)")
    p.add_argument("--seed", type=int, default=0, help="bootstrap seed (default 0), so a table can be reproduced")
    p.set_defaults(func=main)


def figure_path(run_dirs: list[str], out: str | None, overwrite: bool) -> Path:
    """Where the figure goes: ``--out`` (an existing file only with ``--overwrite``), else the first free
    ``compare[-N].png`` in the first run's folder (never the current folder, never an earlier figure)."""
    from ..errors import UsageError

    if out is not None:
        path = Path(out)
        if path.is_file() and not overwrite:
            raise UsageError(f"--out {out}: the file exists; pass --overwrite to replace it, or name another file")
        return path
    first = Path(run_dirs[0])
    folder = first.parent if first.is_file() else first
    path, n = folder / "compare.png", 1
    while path.exists():
        n += 1
        path = folder / f"compare-{n}.png"
    return path


def main(args: argparse.Namespace) -> int:
    from ..report.compare import compare, figure, table

    labels = [x.strip() for x in args.labels.split(",")] if args.labels else None
    fig_path = figure_path(args.run_dirs, args.out, args.overwrite)  # before the bootstrap: a refusal costs nothing
    cmp = compare(args.run_dirs, labels=labels, resamples=args.resamples, level=args.level, seed=args.seed)
    for w in cmp.warnings:
        print(f"initiative: warning: {w}", file=sys.stderr)
    for lab, r in zip(cmp.labels, cmp.runs):
        cfg = r.config
        print(f"{lab}: robot={cfg.get('robot')} user={cfg.get('user')} households={','.join(r.household_keys)} "
              f"({r.path})")
    print(table(cmp))
    path = figure(cmp, fig_path)
    print(f"figure: {path}")
    return 0
