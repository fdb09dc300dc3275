"""``initiative sweep CONFIG``: a resumable grid of closed-loop runs, in parallel processes or on Ray."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from ..data.paths import parse_households, resolve_data_root
from ..experiments.sweep import SweepConfig, group_results, run_cells, write_summary
from .common import add_data_option, add_llm_options, llm_settings


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sweep",
        help="run a grid of experiments from a YAML config (resumable, parallel, optionally on Ray)",
        description="Run every cell of a grid (robots x users x households x seeds x options) described by a YAML "
        "file (see configs/). Each finished cell is written to OUT/cells/ at once, so an interrupted sweep resumes "
        "where it stopped; summary.csv and summary.md hold mean ± std across households.",
    )
    p.add_argument("config", help="YAML sweep description (e.g. configs/cthresh.yaml)")
    p.add_argument("--out", metavar="DIR", help="output directory (default sweeps/NAME)")
    p.add_argument("--jobs", type=int, default=1, help="parallel worker processes (default 1; -1 = all cores)")
    p.add_argument("--backend", choices=("loky", "ray"), default="loky",
                   help="loky: local processes (default); ray: a Ray cluster through joblib's Ray backend")
    p.add_argument("--ray-address", metavar="ADDR", help="address of an existing Ray cluster (e.g. auto or ray://host:10001); "
                   "without it Ray starts locally")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_data_option(p)
    add_llm_options(p)
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    cfg = SweepConfig.from_file(args.config)
    cfg.llm = {**llm_settings(args), **cfg.llm}
    root = resolve_data_root(args.data, allow_embedded=True).resolve()
    if cfg.households == ["all"]:  # every household of the data (e.g. 200 generated ones)
        cfg.households = parse_households(None, root)
    out = Path(args.out or f"sweeps/{cfg.name}")
    cells = cfg.cells(str(root))
    t0 = time.perf_counter()
    records = run_cells(cells, out, jobs=args.jobs, backend=args.backend, ray_address=args.ray_address,
                        progress=not args.quiet)
    rows = group_results(records.values())
    (out / "config.json").write_text(json.dumps({"config": cfg.__dict__, "cells": len(cells)}, indent=1, default=str))
    csv_path, md_path = write_summary(rows, out)
    print(md_path.read_text(), end="")
    print(f"{len(records)}/{len(cells)} cells in {out} ({time.perf_counter() - t0:.1f}s); {csv_path}")
    return 0
