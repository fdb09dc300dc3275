"""``initiative data``: fetch, import, and inspect the HOMER+ data."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from ..data.paths import load_households, parse_households, resolve_data_root
from ..errors import UsageError
from .common import add_data_option, add_jobs_option, deprecated, resolve_jobs

DEFAULT_COUNT = 20
# The cache as the help shows it: the same on every machine, so the reference generated from the parser is too.
CACHE_TEXT = "$INITIATIVE_CACHE/homer_plus, else ~/.cache/initiative/homer_plus"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("data", help="fetch, import or inspect the HOMER+ data",
                       description="Get the HOMER+ data set and check it.")
    dsub = p.add_subparsers(dest="data_command", metavar="ACTION", required=True)

    f = dsub.add_parser("fetch", help="download the public HOMER+ archive into the user cache and verify it",
                        description="Download the public HOMER+ repository archive, import it into the compact form "
                        f"in the user cache ({CACHE_TEXT}) and verify every day by replay.")
    f.add_argument("--url", help="archive URL (.zip or .tar.gz; default the pinned GitHub commit, or $INITIATIVE_DATA_URL)")
    f.add_argument("--out", metavar="DIR", help=f"where to put the compact data (default {CACHE_TEXT})")
    f.add_argument("--sha256", help="expected sha256 of the archive")
    f.set_defaults(func=_fetch)

    i = dsub.add_parser("import", help="convert the published layout (HouseholdX/processed_seqLM_coarse) to the compact form",
                        description="Convert a directory in the data set's published layout (HouseholdX/"
                        "processed_seqLM_coarse/{train,test}/NNN.pt + common_data.json, with converted_scripts_* for "
                        "schedules) into the compact form, then re-read and verify it.")
    i.add_argument("path", help="directory holding HouseholdX folders (or one of them)")
    i.add_argument("--out", dest="out_dir", metavar="DIR", help="output data root (gets householdX/meta.json and days/)")
    i.add_argument("out", nargs="?", metavar="OUT", help="the output data root, as a second argument (same as --out)")
    i.set_defaults(func=_import)

    g = dsub.add_parser("generate", help="generate households (homes and routines) in the compact format",
                        description="Generate households from the activity library, deterministic by seed: household "
                        "i of seed S is the same whatever N or --jobs. Seeds 9000-9999 are reserved for held-out "
                        "evaluation (tune nothing on them). Writes DIR/householdgNNNN/ and DIR/generated.json.")
    g.add_argument("-n", "--count", type=int, metavar="N", help=f"how many households (default {DEFAULT_COUNT})")
    g.add_argument("--households", dest="households_count", metavar="N", help=argparse.SUPPRESS)  # old --count
    g.add_argument("--days", type=int, default=75, metavar="N", help="days per household (default 75, as HOMER+)")
    g.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the run (default 0)")
    g.add_argument("--out", required=True, metavar="DIR", help="output data root (new, empty, or written by an "
                   "earlier `data generate`)")
    g.add_argument("--add", action="store_true", help="add the generated households to a root that holds other "
                   "households (HOMER+) or other files; a default run there then averages all of them")
    add_jobs_option(g)
    g.add_argument("--scenario", action="append", metavar="NAME[:KEY=VALUE,...]",
                   help="a change in the routine, repeatable: shift:day=K,minutes=M[,activities=a|b], "
                   "new_object:day=K[,object=CLASS], away:day=K[,days=N], destination:day=K[,object=CLASS,to=CLASS], "
                   "second_person[:day=K,share=S]")
    g.add_argument("--library", metavar="FILE", help="activity library (YAML or JSON; default the shipped one)")
    g.add_argument("--quiet", action="store_true", help="no progress bar")
    g.set_defaults(func=_generate)

    st = dsub.add_parser("stats", help="per-household statistics (moves per day, regularity, Oracle/Markov scores)",
                         description="One row per household under each DIR: nodes, movable objects, moves per day "
                         "(mean, sd), objects moved, share of moves that are an object's first move of the day, "
                         "day-to-day regularity (Jaccard overlap of consecutive days' (object, destination) sets, "
                         "median absolute deviation of recurring moves' first time of day), and the one-tick "
                         "Oracle's and time-of-day Markov's closed-loop scores (scripted user).")
    st.add_argument("--data", action="append", metavar="DIR",
                    help="data root (HOMER+ or generated), repeatable: one table over all of them (default: "
                    "$INITIATIVE_DATA, then the cache)")
    st.add_argument("dirs", nargs="*", metavar="DIR", help=argparse.SUPPRESS)  # old spelling of --data
    st.add_argument("--no-closed-loop", action="store_true", help="skip the Oracle and Markov runs (seconds, not minutes)")
    st.add_argument("--days", type=int, metavar="N", help="closed-loop runs on the first N days only")
    add_jobs_option(st)
    st.add_argument("--json", metavar="FILE", help="also write the rows as JSON")
    st.set_defaults(func=_stats)

    s = dsub.add_parser("info", help="summarise the data that a run would use",
                        description="Validate the data a run would use and print a summary per household.")
    add_data_option(s)
    s.set_defaults(func=_info)


def _fetch(args: argparse.Namespace) -> int:
    from ..data.fetch import fetch

    households = fetch(url=args.url, out=Path(args.out) if args.out else None, sha256=args.sha256)
    for h in households:
        print(f"{h.name}: {len(h.days)} days, {h.num_moves} moves, {h.data_version}")
    print(f"data ready in {Path(households[0].path).parent}")
    return 0


def _import(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from ..atomic import check_output_dir
    from ..data.importer import import_tree

    out = args.out_dir
    if args.out is not None:
        if out is not None:
            raise UsageError(f"data import: give the output once, as --out {out} (not also as {args.out})")
        out = args.out
    if out is None:
        raise UsageError("data import: --out DIR is required (where the compact data goes)")
    option = "--out" if args.out_dir is not None else "OUT"
    check_output_dir(out, option)  # before any work: OUT must be (or become) a writable directory
    households = import_tree(Path(args.path), Path(out),
                             progress=lambda xs: tqdm(xs, desc="import", unit="day", leave=False, disable=None))
    for h in households:
        print(f"{h.name}: {len(h.days)} days, {h.num_moves} moves -> {h.path} ({h.data_version})")
    return 0


def _generate(args: argparse.Namespace) -> int:
    import time

    from tqdm import tqdm

    from ..data.generator import generate

    count = generate_count(args)
    jobs = resolve_jobs(args.jobs)
    t0 = time.perf_counter()
    keys = generate(args.out, households=count, days=args.days, seed=args.seed, jobs=jobs,
                    scenarios=args.scenario or (), library=args.library, add=args.add,
                    progress=lambda xs: tqdm(xs, total=count, desc="generate", unit="household",
                                             leave=False, disable=True if args.quiet else None))
    wall = time.perf_counter() - t0
    print(f"{len(keys)} households x {args.days} days (seed {args.seed}) -> {args.out} in {wall:.1f}s "
          f"({len(keys) / wall:.1f} households/s); households {keys[0]}..{keys[-1]}")
    return 0


def generate_count(args: argparse.Namespace) -> int:
    """``--count N``; the old ``--households N`` still works, with a deprecation line."""
    if args.households_count is None:
        count = DEFAULT_COUNT if args.count is None else args.count
        if count < 1:
            raise UsageError(f"--count {count}: must be >= 1")
        return count
    old = args.households_count
    if args.count is not None:
        raise UsageError(f"--households {old} and --count {args.count}: give only --count (--households is "
                         "its old name here; elsewhere --households takes household keys)")
    try:
        count = int(old)
    except ValueError:
        raise UsageError(f"--households {old}: data generate takes a count, --count N") from None
    deprecated(f"--households {old} (a count)", f"--count {count}")
    return count


def stats_roots(args: argparse.Namespace) -> list[str]:
    """``--data DIR`` (repeatable); the old positional DIRs still work, with a deprecation line."""
    if args.dirs:
        deprecated(f"data stats {' '.join(args.dirs)} (positional)", " ".join(f"--data {d}" for d in args.dirs))
    roots = [*(args.data or []), *args.dirs]
    return roots or [str(resolve_data_root(None))]


def _stats(args: argparse.Namespace) -> int:
    import json

    from tqdm import tqdm

    from ..experiments.datastats import stats_rows, stats_table
    from ..errors import UsageError
    from ..sim.loop import LoopConfig

    roots = stats_roots(args)
    jobs = resolve_jobs(args.jobs)
    if args.days is not None and not args.no_closed_loop:
        # the closed-loop runs use the default warm-up, which `data stats` has no option for
        warmup = LoopConfig().warmup_days
        if args.days <= warmup:
            raise UsageError(f"--days {args.days}: the closed-loop runs observe the first {warmup} days without "
                             f"acting, so --days must be more than {warmup} (or pass --no-closed-loop)")
    if args.json:
        _check_json_target(Path(args.json))
    rows = stats_rows(roots, closed_loop=not args.no_closed_loop, jobs=jobs, days=args.days,
                      progress=lambda xs: tqdm(xs, desc="stats", unit="household", leave=False, disable=None))
    print(stats_table(rows))
    if args.json:
        try:
            Path(args.json).write_text(json.dumps(rows, indent=1) + "\n")
        except OSError as exc:
            raise UsageError(f"--json {args.json}: cannot write ({exc.strerror or exc})") from None
    return 0


def _check_json_target(path: Path) -> None:
    """``--json FILE`` must be writable before the (possibly minutes long) statistics run, not after."""
    if path.is_dir():
        raise UsageError(f"--json {path}: is a directory (give a file name)")
    if not path.parent.is_dir():
        raise UsageError(f"--json {path}: {path.parent} is not an existing directory")
    if not os.access(path.parent, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise UsageError(f"--json {path}: cannot write there")


def _info(args: argparse.Namespace) -> int:
    root = resolve_data_root(args.data)
    print(f"data root: {root}")
    for h in load_households(parse_households(None, root), root):
        per_day = sorted(len(d.moves) for d in h.days)
        splits = {s: sum(1 for d in h.days if d.split == s) for s in ("train", "test")}
        print(f"  {h.name}: {splits['train']} train + {splits['test']} test days, {h.num_moves} moves "
              f"(per day {per_day[0]}/{per_day[len(per_day)//2]}/{per_day[-1]} min/median/max), "
              f"{sum(n.movable for n in h.nodes.values())} movable of {len(h.nodes)} nodes, {h.data_version}")
        for note in h.notes:
            print(f"    accepted: {note}")
    return 0
