"""``initiative run``: one method against one user model, printed like the paper's Table II."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..atomic import lock_output_dir
from ..errors import UsageError
from ..robots import canonical
from ..experiments.runner import CHECKPOINT_FILE, RunSpec, run, write_results
from ..experiments.tables import run_table
from ..sim.protocols import protocol_of
from .common import (EXIT_INVALID, add_data_option, add_households_option, add_llm_options, add_loop_options,
                     add_run_out_options, check_run_out, llm_settings, loop_config, new_run_dir, parse_kv,
                     robot_options, run_dir_name)

DEFAULT_ROBOT = "gap"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "run",
        help="run a robot against a simulated user in the closed loop",
        description="Run a robot against a simulated user on HOMER+ households in the closed loop, print the "
        "metrics (mean ± std across households) and write results.json.",
    )
    p.add_argument("--robot", default=DEFAULT_ROBOT,
                   help=f"robot name (see `initiative robots`) or module:factory (default {DEFAULT_ROBOT})")
    p.add_argument("--user", default="scripted", help="user model (see `initiative robots`) or package.module:factory; default scripted")
    add_households_option(p)
    add_data_option(p)
    add_run_out_options(p, "runs/ROBOT-USER-HOUSEHOLDS-DAYS")
    p.add_argument("--robot-opt", action="append", metavar="KEY=VALUE", help="robot option, repeatable (e.g. c_thresh=0.2)")
    p.add_argument("--user-opt", action="append", metavar="KEY=VALUE", help="user option, repeatable (e.g. noise=0.1)")
    p.add_argument("--days", type=int, metavar="N", help="only the first N days of each household (quick runs)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--resume", action="store_true",
                   help="go on with the run interrupted in --out DIR (Ctrl-C, a kill) from its last finished day, "
                   "with the same arguments: a run saves its state there after every day (checkpoint.pkl, removed "
                   "when results.json is written); the results are those of an uninterrupted run")
    p.add_argument("--seeds", type=int, metavar="N", help="run with N seeds (--seed, default 0, and the N-1 after "
                   "it): OUT/seed-S/results.json each and OUT/summary.json, the mean ± sd over seeds of the "
                   "across-household mean with a 95 %% stratified-bootstrap interval")
    add_loop_options(p)
    add_llm_options(p)
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    spec = RunSpec(
        robot=args.robot,
        user=args.user,
        households=args.households,
        robot_options=robot_options(args.robot, args.robot_opt),
        user_options=parse_kv(args.user_opt, "--user-opt"),
        loop=loop_config(args),
        data=args.data,
        days=args.days,
        llm=llm_settings(args),
    )
    from ..experiments.seeds import resolve_seeds

    seeds = resolve_seeds(args.seed, args.seeds)
    if len(seeds) > 1:
        if args.resume:
            raise UsageError("--resume goes on with one seed's run: resume its folder (OUT/seed-S) with --seed S")
        check_run_out(args.out, args.overwrite)  # before any work: a bad --out must not cost a whole run
        return main_seeds(args, spec, seeds)
    out = claim_run_dir(args)
    try:
        results = run(spec, progress=not args.quiet, checkpoint_dir=out, resume=args.resume)
    except KeyboardInterrupt:
        if (Path(out) / CHECKPOINT_FILE).is_file():
            print(f"initiative: interrupted; {out}/{CHECKPOINT_FILE} holds the days done: the same command with "
                  f"--resume --out {out} goes on from there", file=sys.stderr)
        raise  # a claimed folder left empty is removed with its lock (atomic.release_output_locks)
    except Exception:  # an error, not an interruption: the folder is left as it was (a resumed run's kept)
        if not args.resume:
            (Path(out) / CHECKPOINT_FILE).unlink(missing_ok=True)
        raise
    path = write_results(results, out)
    (Path(out) / CHECKPOINT_FILE).unlink(missing_ok=True)  # results written: the checkpoint has served
    cfg = results["config"]
    n_eval = {k: h["evaluated_days"] for k, h in results["households"].items()}
    from ..llm.validity import accepted_note

    note = accepted_note(results.get("llm_fallbacks"))
    protocol = protocol_of(results)
    observe = (cfg.get("loop") or {}).get("observe")
    proto = (protocol.name + (f" shape={results['shape']}" if results.get("shape") else "")
             + (f" observe={observe}" if observe not in (None, protocol.observations[0]) else ""))
    print(f"robot={cfg['robot']}  user={cfg['user']}  protocol={proto}  evaluated days per household={n_eval}  "
          f"wall={results['wall_seconds']:.1f}s" + (f"  [{note}]" if note else "")
          + ("" if results.get("valid", True) else "  [INVALID: see below]"))
    print(run_table(results))
    if protocol.effort_ledger:  # every outcome count behind the effort ledger (docs/protocols.md)
        for k, h in results["households"].items():
            c = h["counts"]
            print(f"{k}: " + ", ".join(f"{n} {c[n]}" for n in (*protocol.outcome_kinds, "undo", "redirected",
                                                                "unseen")) + f"; solo {c['baseline']}")
    if cfg["user"] != "scripted":
        parts = []
        for k, h in results["households"].items():
            u = h["user"]
            detail = ", ".join(f"{d} {n}" for d, n in u["decisions"].items())
            parts.append(f"{k}: {u['queries']} queries" + (f" ({detail})" if detail else ""))
        print("user decisions: " + "; ".join(parts))
    if results.get("llm", {}).get("queries"):
        s = results["llm"]
        print(f"llm: {s['model']} via {s['endpoint'] or 'cache only'}: {s['queries']} queries, "
              f"{s['cache_hits']} from cache, {s['calls']} calls, {s['prompt_tokens']}+{s['completion_tokens']} "
              f"tokens, {s['failures']} failed")
    print(f"results: {path}")
    if not results.get("valid", True):
        print(f"initiative: error: invalid run: {'; '.join(results['invalid_reasons'])}; results written with "
              f"valid: false to {path}", file=sys.stderr)
        return EXIT_INVALID
    return 0


def claim_run_dir(args: argparse.Namespace) -> str:
    """The run's folder, claimed and locked before any work (the checkpoints go there after every day): ``--out``
    (checked: a bad one must not cost a whole run) or a new default folder."""
    from ..errors import UsageError

    if args.resume and not args.out:
        raise UsageError("--resume needs --out DIR: the folder of the interrupted run")
    if args.out:
        if not args.resume:
            check_run_out(args.out, args.overwrite)
            if not args.overwrite and (Path(args.out) / CHECKPOINT_FILE).is_file():
                raise UsageError(f"--out {args.out}: holds the checkpoint of an interrupted run; pass --resume to "
                                 "go on with it, or --overwrite to start again")
        lock_output_dir(args.out)  # one writer at a time (released when the command ends)
        return args.out
    out = str(new_run_dir(default_run_base(args)))
    lock_output_dir(out)
    return out


def main_seeds(args: argparse.Namespace, spec: RunSpec, seeds: list[int]) -> int:
    """One run per seed (OUT/seed-S/results.json) and OUT/summary.json over households x seeds."""
    from ..experiments.seeds import COLUMNS, is_learned, run_seeds, seed_dir, write_seeds_summary

    if args.out:
        check_run_out(str(seed_dir(args.out, seeds[0])), args.overwrite)
        if not args.overwrite and (Path(args.out) / "summary.json").exists():
            raise UsageError(f"--out {args.out}: already holds summary.json of an earlier run; pass --overwrite")
        lock_output_dir(args.out)
    per_seed = run_seeds(spec, seeds, progress=not args.quiet)
    out = Path(args.out) if args.out else new_run_dir(default_run_base(args) + f"-{len(seeds)}seeds")
    lock_output_dir(out)
    invalid = []
    for s, results in per_seed.items():
        path = write_results(results, seed_dir(out, s))
        print(f"seed {s}: " + "  ".join(f"{name} {results['summary'][k]['mean']:.{1 if pct else 3}f}"
                                        for k, name, pct in COLUMNS) + f"  ({path})")
        if not results.get("valid", True):
            invalid.append(f"seed {s}: {'; '.join(results['invalid_reasons'])}")
    path, summary = write_seeds_summary(per_seed, out)
    s = summary["summary"]
    cfg = summary["config"]
    note = "" if is_learned(cfg["robot"]) or summary["user_stochastic"] else \
        "  (a deterministic robot and user: every seed gives the same figures)"
    print(f"robot={cfg['robot']}  user={cfg['user']}  households={','.join(s['households'])}  "
          f"seeds={','.join(map(str, seeds))}{note}")
    print(run_seeds_table(s))
    print(f"95 % interval: {s['interval']}")
    print(f"summary: {path}")
    if invalid:
        print(f"initiative: error: invalid run(s): {'; '.join(invalid)}", file=sys.stderr)
        return EXIT_INVALID
    return 0


def run_seeds_table(s: dict) -> str:
    from ..experiments.seeds import COLUMNS, fmt_seeds
    from ..experiments.tables import markdown_table

    header = ["", *[f"{name}" for _, name, _ in COLUMNS]]
    rows = [["mean ± sd over seeds [95 %]", *[fmt_seeds(s[k], pct) for k, _, pct in COLUMNS]]]
    for i, seed in enumerate(s["seeds"]):
        rows.append([f"seed {seed}", *[f"{s[k]['seed_means'][i]:.{1 if pct else 3}f}" for k, _, pct in COLUMNS]])
    return markdown_table(header, rows)


def default_run_base(args: argparse.Namespace) -> str:
    """``runs/ROBOT-USER-HOUSEHOLDS-DAYS`` (``all`` / ``alldays`` when not given); new_run_dir adds ``-N``."""
    keys = [k.strip() for k in (args.households or "").split(",") if k.strip()]
    households = ("+".join(keys) if len(keys) <= 4 else f"{keys[0]}..{keys[-1]}") if keys else "all"
    days = f"{args.days}days" if args.days else "alldays"
    return f"runs/{run_dir_name(canonical(args.robot), args.user, households, days)}"
