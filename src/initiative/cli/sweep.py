"""``initiative sweep CONFIG``: a resumable grid of closed-loop runs, in parallel processes or on Ray."""

from __future__ import annotations

import argparse
import json
import sys
import time

from ..atomic import atomic_write, lock_output_dir, remove_stale_temps
from ..data.paths import load_households, parse_households, resolve_data_root
from ..errors import UsageError
from ..experiments.closure import run_current_cells
from ..experiments.runner import public_llm_settings
from ..experiments.sweep import (MAX_CELLS, SweepConfig, check_cell_count, check_keep_days, group_results,
                                 write_summary)
from ..robots import robot_factory
from ..sim.loop import LoopConfig
from ..sim.protocols import get_protocol
from ..sim.users import USERS, make_user
from .common import (EXIT_INVALID, add_data_option, add_jobs_option, add_llm_options, add_protocol_options,
                     llm_settings, protocol_settings, resolve_jobs)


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
    add_jobs_option(p, "parallel worker processes (with --backend ray: 0 = all the cluster's cores)")
    p.add_argument("--backend", choices=("loky", "ray"), default="loky",
                   help="loky: local processes (default); ray: a Ray cluster through joblib's Ray backend")
    p.add_argument("--ray-address", metavar="ADDR", help="address of an existing Ray cluster (e.g. auto or ray://host:10001); "
                   "without it Ray starts locally")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--seeds", type=int, metavar="N", help="run every cell with seeds 0..N-1 (replaces the file's "
                   "seeds); summary.json and the printed table give the mean ± sd over seeds of the across-household "
                   "mean with a 95 %% stratified-bootstrap interval")
    p.add_argument("--seed", metavar="LIST", help="the seeds, e.g. 0,1,2 or 0-4 (replaces the file's seeds)")
    p.add_argument("--yes", action="store_true",
                   help=f"run a grid of more than {MAX_CELLS} cells (without it such a sweep stops before any work)")
    add_data_option(p)
    add_protocol_options(p, default=None)  # overrides the YAML's loop.protocol / loop.shape
    add_llm_options(p)
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    # 0 = all cores: this machine's, or on Ray the cluster's (run_cells takes -1 for that)
    jobs = -1 if args.backend == "ray" and args.jobs in (0, -1) else resolve_jobs(args.jobs)
    if args.backend == "ray" and args.jobs == -1:
        resolve_jobs(-1)  # the deprecation line
    cfg = SweepConfig.from_file(args.config)
    if protocol_settings(args):
        cfg.loop = {**cfg.loop, **protocol_settings(args)}
        LoopConfig(**cfg.loop)  # a bad combination fails here
    if args.seeds is not None or args.seed is not None:
        from ..experiments.seeds import parse_seed_list, resolve_seeds

        cfg.seeds = resolve_seeds(parse_seed_list(args.seed) if args.seed is not None else [0], args.seeds)
    cfg.llm = {**llm_settings(args), **cfg.llm}
    if cfg.households != ["all"]:
        check_cell_count(cfg, getattr(args, "yes", False), args.config)  # a 2M-cell grid is refused before any work
    out = lock_output_dir(args.out or f"sweeps/{cfg.name}")  # one writer at a time
    root = resolve_data_root(args.data, allow_embedded=True).resolve()
    # Validate the data here, before any worker starts, and learn the versions a reused cell must match.
    # households: all = every household of the data (e.g. 200 generated ones)
    keys = parse_households(None if cfg.households == ["all"] else cfg.households, root)
    households = load_households(keys, root)
    if get_protocol(LoopConfig(**cfg.loop).protocol).needs_plan_file:  # each plan, before any worker starts
        from ..data.script_lines import load_script_lines

        for h in households:
            load_script_lines(h)
    for h in households:
        if cfg.days is None and LoopConfig(**cfg.loop).warmup_for(len(h.days)) >= len(h.days):
            raise UsageError(f"{args.config}: loop.warmup_days leaves none of the {len(h.days)} days of household "
                             f"{h.key} evaluated")
    for robot in cfg.robots:
        robot_factory(robot)  # an unknown robot or user fails before any work
    for user in cfg.users:
        if user not in USERS:
            make_user(user)
    cfg.households = keys
    check_cell_count(cfg, getattr(args, "yes", False), args.config)  # again with the households "all" stands for
    check_keep_days(cfg, {h.key: min(cfg.days or len(h.days), len(h.days)) for h in households}, args.config)
    cells = cfg.cells(str(root))
    out.mkdir(parents=True, exist_ok=True)
    remove_stale_temps(out)
    t0 = time.perf_counter()
    # reuses only current cells: the recorded fingerprint and its unrecorded imports (experiments/closure.py)
    records = run_current_cells(cells, out, jobs=jobs, backend=args.backend, ray_address=args.ray_address,
                                progress=not args.quiet, data_versions={h.key: h.data_version for h in households},
                                log=lambda line: print(f"sweep: {line}", file=sys.stderr))
    rows = group_results(records.values())
    public = {**cfg.__dict__, "llm": public_llm_settings(cfg.llm)}
    atomic_write(out / "config.json", json.dumps({"config": public, "cells": len(cells)}, indent=1, default=str))
    csv_path, md_path = write_summary(rows, out)
    print(md_path.read_text(), end="")
    if len(set(cfg.seeds)) > 1:
        from ..experiments.seeds import write_sweep_seeds

        seeds_path, table = write_sweep_seeds(rows, out)
        print(f"over seeds {','.join(map(str, cfg.seeds))} (95 % stratified bootstrap over households and seeds):")
        print(table)
        print(f"{seeds_path}")
    print(f"{len(records)}/{len(cells)} cells in {out} ({time.perf_counter() - t0:.1f}s); {csv_path}")
    from ..llm.validity import invalid_cells, invalid_cells_line

    bad = invalid_cells(records)  # an LLM role fell back beyond --llm-max-fallback in these cells
    if bad:
        print(f"initiative: error: {invalid_cells_line(bad, len(records), str(out / 'cells'))}", file=sys.stderr)
        return EXIT_INVALID
    return 0
