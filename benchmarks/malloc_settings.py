"""What ``initiative/malloc.py``'s glibc settings buy, robot by robot, and that they change no figure.

Runs ``initiative run`` (one household, the first ``--days`` days, scripted user) twice per robot, side by side:
once with ``INITIATIVE_MALLOC=system`` (malloc as the system configured it) and once with the default settings,
alternating ``--repeat`` times. Prints each side's wall, user and system seconds and peak memory (medians), the
wall-time ratio, and whether the two results.json files agree in everything but timings:

    PYTHONPATH=src python benchmarks/malloc_settings.py --robots streak,slatepro,gap [--days 15] \\
        [--protocol paper] [--repeat 1] [--robot-opt ROBOT:KEY=VALUE ...] [--data DIR]

``--robot-opt streak:candidates=all`` passes ``candidates=all`` to that robot's runs only. System time is the
kernel mapping and zeroing fresh pages, which the settings remove; it varies less than wall time on a shared host.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from same_figures_faster import _first_difference, _strip  # noqa: E402  (the same notion of "identical")

SRC = Path(__file__).resolve().parent.parent / "src"


# reports its one child's CPU time and peak memory: RUSAGE_CHILDREN's ru_maxrss is the largest child so far
_WRAPPER = """
import resource, subprocess, sys
r = subprocess.run(sys.argv[1:], stdout=subprocess.DEVNULL)
if r.returncode:
    sys.exit(r.returncode)
u = resource.getrusage(resource.RUSAGE_CHILDREN)
print(u.ru_utime, u.ru_stime, u.ru_maxrss)
"""


def _run(robot: str, malloc: str, a: argparse.Namespace, opts: list[str], out: Path) -> dict[str, float]:
    env = {**os.environ, "PYTHONPATH": str(SRC), "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    for k in ("MALLOC_MMAP_MAX_", "MALLOC_TRIM_THRESHOLD_", "INITIATIVE_MALLOC"):
        env.pop(k, None)
    if malloc == "system":
        env["INITIATIVE_MALLOC"] = "system"
    cmd = [sys.executable, "-m", "initiative", "run", "--robot", robot, "--user", "scripted", "--households",
           a.household, "--days", str(a.days), "--protocol", a.protocol, "--out", str(out), "--quiet"]
    if a.data:
        cmd += ["--data", a.data]
    for kv in opts:
        cmd += ["--robot-opt", kv]
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", _WRAPPER, *cmd], env=env, stdout=subprocess.PIPE,
                          stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["(no message)"])[-1]
        raise SystemExit(f"malloc_settings: `initiative run --robot {robot}` failed ({done.returncode}): {last}")
    user, system, rss_kb = (float(x) for x in done.stdout.split())
    return {"wall": wall, "user": user, "sys": system, "rss_mb": rss_kb / 1024}



def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--robots", default="streak,slatepro,gap")
    ap.add_argument("--household", default="A")
    ap.add_argument("--days", type=int, default=15)
    ap.add_argument("--protocol", default="paper")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--robot-opt", action="append", default=[], metavar="ROBOT:KEY=VALUE")
    ap.add_argument("--data", default=os.environ.get("INITIATIVE_DATA"))
    a = ap.parse_args()
    per_robot: dict[str, list[str]] = {}
    for item in a.robot_opt:
        robot, sep, kv = item.partition(":")
        if not sep or "=" not in kv:
            print(f"malloc_settings: --robot-opt {item!r}: write ROBOT:KEY=VALUE", file=sys.stderr)
            return 2
        per_robot.setdefault(robot, []).append(kv)
    print(f"household {a.household}, {a.days} days, {a.protocol} protocol, load average {os.getloadavg()[0]:.1f}")
    print(f"{'robot':<10}{'side':<9}{'wall s':>8}{'user s':>8}{'sys s':>8}{'peak MB':>9}{'wall ratio':>12}  identical")
    with tempfile.TemporaryDirectory() as tmp:
        for robot in a.robots.split(","):
            got: dict[str, list[dict[str, float]]] = {"system": [], "tuned": []}
            outs = {}
            for i in range(a.repeat):
                for side in ("system", "tuned"):
                    out = Path(tmp) / f"{robot}-{side}-{i}"
                    got[side].append(_run(robot, side, a, per_robot.get(robot, []), out))
                    outs[side] = out / "results.json"
            x, y = (_strip(json.loads(outs[s].read_text())) for s in ("system", "tuned"))
            diff = _first_difference(x, y)
            med = {s: {k: statistics.median(r[k] for r in got[s]) for k in got[s][0]} for s in got}
            for side in ("system", "tuned"):
                m = med[side]
                ratio = f"{med['system']['wall'] / m['wall']:.2f}" if side == "tuned" else ""
                same = ("yes" if diff is None else "no: " + diff) if side == "tuned" else ""
                print(f"{robot:<10}{side:<9}{m['wall']:>8.1f}{m['user']:>8.1f}{m['sys']:>8.1f}{m['rss_mb']:>9.0f}"
                      f"{ratio:>12}  {same}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
