"""GAP beside Markov, SLaTe-PRO, NOPA and the Oracle on generated households (mean ± std), scripted user.

Usage: PYTHONPATH=src python benchmarks/gap_generalisation.py [--households N] [--seed S | --seeds A-B]
           [--days D] [--methods gap,markov,slatepro,nopa,oracle] [--robot-opt key=value ...] [--out DIR]

``--seed S --households N``: households 0..N-1 of generator seed S. ``--seeds A-B``: household 0 of each
seed A..B (one household per seed). Seeds 0-999 are for tuning; 9000-9999 are held out (docs/generated.md):
run them only with the defaults fixed. ``--robot-opt`` applies to GAP only (e.g. preset=paper). The
households are generated into a temporary folder (or ``--gen-dir``) and removed afterwards.
Prints one line per method, the per-household figures with ``--per-household``, and GAP's net saved
as a share of the Oracle's (the issue's "within 4 points of A-C" check).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("HF_HUB_OFFLINE", "1")

import numpy as np

from initiative.cli.common import parse_kv
from initiative.data.generator import generate
from initiative.errors import UsageError
from initiative.sim.loop import LoopConfig  # the net protocol: what these figures were measured under
from initiative.experiments.runner import RunSpec, run

NAMES = {"gap": "GAP", "markov": "time-of-day Markov", "slatepro": "SLaTe-PRO", "nopa": "NOPA", "oracle": "Oracle"}


def seed_range(text: str) -> list[int]:
    try:
        a, _, b = text.partition("-")
        lo, hi = int(a), int(b or a)
    except ValueError:
        raise UsageError(f"--seeds expects A-B (e.g. 9000-9019), got {text!r}") from None
    if hi < lo:
        raise UsageError(f"--seeds: {hi} < {lo}")
    return list(range(lo, hi + 1))


def make_roots(args, base: Path) -> list[tuple[Path, list[str]]]:
    """(data root, household keys) per generation run."""
    if args.seeds:
        roots = []
        for s in seed_range(args.seeds):
            root = base / f"seed{s}"
            keys = generate(root, households=1, days=args.days, seed=s)
            roots.append((root, keys))
        return roots
    root = base / f"seed{args.seed}"
    return [(root, generate(root, households=args.households, days=args.days, seed=args.seed))]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--households", type=int, default=5, help="households of --seed (default 5)")
    ap.add_argument("--seed", type=int, default=0, help="generator seed (default 0: tuning range)")
    ap.add_argument("--seeds", help="A-B: household 0 of each of these seeds instead")
    ap.add_argument("--days", type=int, default=40, help="days per household (default 40)")
    ap.add_argument("--methods", default="gap,markov,slatepro,nopa,oracle")
    ap.add_argument("--robot-opt", action="append", metavar="KEY=VALUE", help="GAP option, repeatable")
    ap.add_argument("--user", default="scripted")
    ap.add_argument("--gen-dir", help="generate here and keep it (default: a temporary folder)")
    ap.add_argument("--per-household", action="store_true")
    args = ap.parse_args(argv)
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    gap_opts = parse_kv(args.robot_opt, "--robot-opt")
    tmp = None if args.gen_dir else tempfile.TemporaryDirectory(prefix="initiative-gen-")
    base = Path(args.gen_dir or tmp.name)
    t0 = time.perf_counter()
    roots = make_roots(args, base)
    n = sum(len(k) for _, k in roots)
    what = f"seeds {args.seeds} (household 0 each)" if args.seeds else f"seed {args.seed}, households 0..{n - 1}"
    print(f"{n} generated households ({what}), {args.days} days each, {args.user} user; GAP options {gap_opts or '{}'}")
    per: dict[str, dict[str, dict]] = {}
    for m in methods:
        t1 = time.perf_counter()
        per[m] = {}
        for root, keys in roots:
            spec = RunSpec(loop=LoopConfig(protocol="net"), robot=m, user=args.user, households=keys, data=root, days=args.days,
                           robot_options=gap_opts if m == "gap" else {})
            res = run(spec, progress=False)
            for k, h in res["households"].items():
                per[m][f"{root.name}/{k}"] = h
        print(f"  ran {NAMES.get(m, m)} in {time.perf_counter() - t1:.0f} s", file=sys.stderr)
    print(f"{'method':20s} {'net saved %':>14s} {'perturbed %':>14s} {'F1':>15s} {'precision':>10s} {'recall':>8s}")
    for m in methods:
        rows = list(per[m].values())
        f = lambda k: np.array([h[k] for h in rows], dtype=float)  # noqa: E731
        ns, pt, f1 = f("net_saved_pct"), f("perturbed_pct"), f("f1")
        print(f"{NAMES.get(m, m):20s} {ns.mean():7.1f} ± {ns.std():4.1f} {pt.mean():7.1f} ± {pt.std():4.1f} "
              f"{f1.mean():7.3f} ± {f1.std():5.3f} {f('precision').mean():10.3f} {f('recall').mean():8.3f}")
    if "gap" in per and "oracle" in per:
        o = np.mean([h["net_saved_pct"] for h in per["oracle"].values()])
        g = np.mean([h["net_saved_pct"] for h in per["gap"].values()])
        print(f"GAP's net saved as a share of the Oracle's: {100 * g / o if o else float('nan'):.1f} %")
    if "gap" in per:
        miss: dict[str, int] = {}
        for h in per["gap"].values():
            for k, v in (h.get("missed_by_reason") or {}).items():
                miss[k] = miss.get(k, 0) + int(v)
        tot = sum(miss.values()) or 1
        print("GAP's misses: " + ", ".join(f"{k} {100 * v / tot:.0f}%" for k, v in sorted(miss.items(), key=lambda kv: -kv[1])))
    if args.per_household:
        for key in per[methods[0]]:
            print(f"  {key:22s} " + "  ".join(
                f"{m}: {per[m][key]['net_saved_pct']:5.1f}/{per[m][key]['perturbed_pct']:4.1f}/{per[m][key]['f1']:.3f}"
                for m in methods))
    print(f"total wall {time.perf_counter() - t0:.0f} s (2 shared cores; load average {os.getloadavg()[0]:.2f})")
    if tmp is not None:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
