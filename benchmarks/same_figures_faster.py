"""A speed-up that must not change what a robot computes: this checkout against another, side by side.

For each robot, runs ``initiative run`` (one household, the first ``--days`` days, scripted user) with this
checkout's code and with ``--against``'s (e.g. ``git worktree add /tmp/old REV``, then ``--against
/tmp/old/src``), alternating the two ``--repeat`` times, and prints each side's CPU seconds (user + system of the
child process: on a shared machine that varies far less than wall time), the ratio of the medians, and whether
the two results.json files agree in everything but timings and the code version:

    PYTHONPATH=src python benchmarks/same_figures_faster.py --against /tmp/old/src --robots gap,streak \\
        [--days 20] [--protocol paper] [--repeat 2] [--robot-opt KEY=VALUE ...] [--data DIR]

"identical: no" names the first field that differs; a speed-up that changes figures is not this kind of change.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent / "src"
# fields that hold timings, paths or the code version: what may differ between two runs of the same computation
VOLATILE = ("seconds", "wall", "finished", "started", "elapsed", "code_version", "fingerprint", "environment",
            "command", "path", "out")


def _strip(o):
    if isinstance(o, dict):
        return {k: _strip(v) for k, v in o.items() if not any(x in k for x in VOLATILE)}
    if isinstance(o, list):
        return [_strip(x) for x in o]
    return o


def _first_difference(a, b, where: str = "") -> str | None:
    if type(a) is not type(b):
        return where or "/"
    if isinstance(a, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                return f"{where}/{k}"
            d = _first_difference(a[k], b[k], f"{where}/{k}")
            if d:
                return d
        return None
    if isinstance(a, list):
        if len(a) != len(b):
            return f"{where} (length)"
        for i, (x, y) in enumerate(zip(a, b)):
            d = _first_difference(x, y, f"{where}[{i}]")
            if d:
                return d
        return None
    return None if a == b else (where or "/")


def _run(src: Path, robot: str, a: argparse.Namespace, out: Path) -> float:
    """CPU seconds of one ``initiative run`` with the code under ``src``."""
    env = {**os.environ, "PYTHONPATH": str(src), "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    cmd = [sys.executable, "-m", "initiative", "run", "--robot", robot, "--user", "scripted", "--households",
           a.household, "--days", str(a.days), "--protocol", a.protocol, "--out", str(out), "--quiet"]
    if a.data:
        cmd += ["--data", a.data]
    for kv in a.robot_opt:
        cmd += ["--robot-opt", kv]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    done = subprocess.run(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["(no message)"])[-1]
        raise SystemExit(f"same_figures_faster: `initiative run` with {src} failed ({done.returncode}): {last}")
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--against", required=True, help="the other checkout's src/ folder")
    ap.add_argument("--robots", default="gap")
    ap.add_argument("--household", default="A")
    ap.add_argument("--days", type=int, default=20)
    ap.add_argument("--protocol", default="paper")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--robot-opt", action="append", default=[], metavar="KEY=VALUE", help="passed to both runs")
    ap.add_argument("--data", default=os.environ.get("INITIATIVE_DATA"))
    a = ap.parse_args()
    other = Path(a.against).resolve()
    if not (other / "initiative").is_dir():
        print(f"same_figures_faster: {other} holds no initiative package (give the other checkout's src/)",
              file=sys.stderr)
        return 2
    print(f"this: {HERE}  against: {other}  household {a.household}, {a.days} days, {a.protocol} protocol, "
          f"load average {os.getloadavg()[0]:.1f}")
    print(f"{'robot':<10}{'against CPU s':>15}{'this CPU s':>12}{'ratio':>8}  identical")
    with tempfile.TemporaryDirectory() as tmp:
        for robot in a.robots.split(","):
            times: dict[str, list[float]] = {"this": [], "against": []}
            outs = {}
            for i in range(a.repeat):
                for side, src in (("against", other), ("this", HERE)):
                    out = Path(tmp) / f"{robot}-{side}-{i}"
                    times[side].append(_run(src, robot, a, out))
                    outs[side] = out / "results.json"
            x, y = (_strip(json.loads(outs[s].read_text())) for s in ("against", "this"))
            diff = _first_difference(x, y)
            t0, t1 = statistics.median(times["against"]), statistics.median(times["this"])
            print(f"{robot:<10}{t0:>15.1f}{t1:>12.1f}{t0 / t1:>8.2f}  {'yes' if diff is None else 'no: ' + diff}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
