"""``initiative reproduce``: the paper's tables and figures in one command, with a report directory."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..experiments.reproduce import ReproduceOptions, reproduce
from .common import add_data_option, add_households_option, add_jobs_option, add_llm_options, llm_settings, resolve_jobs


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "reproduce",
        help="run every experiment of the paper that can run here and write a report",
        description="Run Table I (offline vs closed-loop F1), Table II (all methods x users), Table III "
        "(distribution shift at test time only), the c_thresh sweep, GAP's current/future split, the accepted-only "
        "ablation, a per-day timeline figure and a Monte Carlo check of Theorem 1; write report.md, figures/*.png, "
        "results.json and results.csv. Resumable: finished runs are kept in OUT/cells. LLM rows run only with an "
        "endpoint or a filled cache.",
    )
    p.add_argument("--quick", action="store_true", help="smoke test: household A, 20 days, a smaller sweep (minutes)")
    p.add_argument("--out", metavar="DIR", default="report", help="report directory (default report/)")
    add_jobs_option(p)
    p.add_argument("--backend", choices=("loky", "ray"), default="loky", help="local processes (default) or Ray")
    p.add_argument("--ray-address", metavar="ADDR", help="existing Ray cluster address")
    add_households_option(p, "A,B,C; --quick: A")
    p.add_argument("--days", type=int, metavar="N", help="only the first N days of each household")
    p.add_argument("--timeline-day", type=int, help="day index drawn in the timeline figure (default 65 = test/000)")
    p.add_argument("--generated", type=int, default=0, metavar="N",
                   help="also run every method on N generated households (held-out seeds) and around a routine shift")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--protocol", choices=("net", "paper", "both"), default="both",
                   help="paper: the authors' harness only (every method under both users, the act-reset table, "
                   "its c_thresh sweep and GAP ablations); net: our net-move loop's tables only; both (default: "
                   "the paper protocol's tables and the net protocol's, several hours on 2 cores with 3 seeds: "
                   "benchmarks/reproduce_cost.py measures it; docs/protocols.md)")
    p.add_argument("--paper-core", action="store_true",
                   help="the paper protocol's core only (Oracle, Markov and GAP, scripted user; act-reset Oracle): "
                   "a faster run; --quick implies it")
    p.add_argument("--seeds", type=int, metavar="N", help="seeds of every learned robot in the headline tables "
                   "(Table II under both protocols and both users, and the paper protocol's act-reset table; "
                   "deterministic robots run once): default 3, --quick and --paper-core 1")
    p.add_argument("--chain-full", action="store_true",
                   help="the measured chain's expensive steps too (STREAK's any-node destinations and what follows "
                   "them, its 500 epochs at batch 1 among them, and SLaTe-PRO's fresh model per round, as the "
                   "reference ran them: CPU hours per household each; docs/baselines-harness.md)")
    p.add_argument("--verify", action="store_true", help="rerun cells and compare each with the committed "
                   "results.csv (--against): deterministic robots exactly, learned ones within the published seed "
                   "spread; one line per cell, non-zero exit on a miss (docs/howto/reproduce-a-figure.md)")
    p.add_argument("--cells", metavar="SUBSET", help="with --verify: the cells, EXPERIMENT[:ROBOT[:USER[:HOUSEHOLD]]] "
                   "comma-separated, or `ci` (the CI subset); default every seed-0 cell of results.csv")
    p.add_argument("--against", metavar="CSV", default="docs/results/results.csv",
                   help="with --verify: the published results.csv (default docs/results/results.csv)")
    p.add_argument("--reuse", metavar="STORE", help="first fill OUT with the cells stored in STORE (the published "
                   "report's: docs/results/cells in a source checkout); only cells whose imported package files "
                   "changed are then recomputed (docs/howto/reproduce-a-figure.md)")
    p.add_argument("--paper-full", action="store_true", help=argparse.SUPPRESS)  # the default since 0.2
    add_data_option(p)
    add_llm_options(p)
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    if args.paper_full:
        from .common import deprecated

        deprecated("--paper-full", "no flag (the whole paper protocol is now the default of `reproduce`)")
    if args.generated < 0:
        from ..errors import UsageError

        raise UsageError(f"--generated must be >= 0, got {args.generated}")
    if args.reuse and args.verify:
        from ..errors import UsageError

        raise UsageError("--reuse: not with --verify (verify reruns the published cells; --out DIR reuses a folder "
                         "of your own)")
    if args.cells and not args.verify:
        from ..errors import UsageError

        raise UsageError("--cells: only with --verify")
    import shlex

    argv = getattr(args, "argv", None)
    command = "initiative " + " ".join(shlex.quote(a) for a in argv) if argv else None
    if args.verify:
        from ..experiments.verify import verify_main

        args.jobs_resolved = resolve_jobs(args.jobs)
        return verify_main(args)
    opts = ReproduceOptions(out=Path(args.out), data=args.data, quick=args.quick, jobs=resolve_jobs(args.jobs),
                            backend=args.backend, ray_address=args.ray_address, households=args.households,
                            days=args.days, timeline_day=args.timeline_day, progress=not args.quiet,
                            llm=llm_settings(args), generated=args.generated, protocol=args.protocol,
                            paper_core=args.paper_core, seeds=args.seeds, command=command,
                            chain_full=args.chain_full, reuse=args.reuse)
    rep = reproduce(opts)
    print(f"report: {Path(args.out) / 'report.md'} ({rep['wall_seconds']:.0f} s)")
    validity = rep.get("validity") or {}
    if validity.get("invalid_cells"):
        from ..llm.validity import invalid_cells_line
        from .common import EXIT_INVALID

        line = invalid_cells_line(validity["invalid_cells"], validity["cells"], str(Path(args.out) / "cells"))
        print(f"initiative: error: {line}", file=sys.stderr)
        return EXIT_INVALID
    return 0
