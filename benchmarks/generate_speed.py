"""Routine generator speed and memory: households per second, peak memory of the parent and of a worker.

    python benchmarks/generate_speed.py [--households 1000] [--days 75] [--jobs 2] [--out DIR]

The target (issue 11): 1,000 households x 75 days in at most 2 minutes on 2 cores with --jobs 2, peak
memory at most 1 GB. Generation writes as it goes (each worker holds one household at a time), so memory
does not grow with the number of households. On a shared machine the wall time depends on the load:
the load average is printed beside the figures.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import tempfile
import time
from pathlib import Path

from initiative.data.generator import generate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--households", type=int, default=1000)
    ap.add_argument("--days", type=int, default=75)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", help="where to write (default a temporary folder, removed afterwards)")
    args = ap.parse_args()
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="generate_speed_"))
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    keys = generate(out, households=args.households, days=args.days, seed=args.seed, jobs=args.jobs)
    wall = time.perf_counter() - t0
    files = sum(1 for _ in out.rglob("*.json"))
    size = sum(p.stat().st_size for p in out.rglob("*.json"))
    me = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    child = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(f"{len(keys)} households x {args.days} days, --jobs {args.jobs}: {wall:.1f} s wall, "
          f"{len(keys) / wall:.1f} households/s, {len(keys) * args.days / wall:.0f} days/s")
    print(f"  written: {files} files, {size / 2**20:.0f} MiB")
    print(f"  peak memory: parent {me:.0f} MiB, largest worker {child:.0f} MiB "
          f"(at most {me + args.jobs * child:.0f} MiB together)")
    print(f"  load average at start {load0:.1f}, at end {os.getloadavg()[0]:.1f} (cpus: {os.cpu_count()})")
    if not args.out:
        shutil.rmtree(out, ignore_errors=True)


if __name__ == "__main__":
    main()
