"""Does ``torch.use_deterministic_algorithms(True)`` cost anything, or change a figure? (issue 36, item 4)

Runs one learned robot's closed loop on one household, alternately with the deterministic algorithms off and
on (each in a fresh process, ``--repeat`` times each), and prints each run's CPU seconds (what the wall time
would be with the machine to itself; it varies much less with other people's load than wall time), the ratio
of the medians, and whether the two settings gave the same counts on every day.

    PYTHONPATH=src python benchmarks/deterministic_torch.py --data ../shared/data [--robot gap] [--days 20]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

CHILD = r"""
import json, resource, sys
import initiative.experiments.fingerprint as F
if sys.argv[1] == "off":
    F.deterministic_torch = lambda load=False: None
import initiative.experiments.runner as R
spec = R.RunSpec(robot=sys.argv[2], households=[sys.argv[3]], days=int(sys.argv[4]), data=sys.argv[5])
res = R.run(spec, progress=False)
h = res["households"][sys.argv[3]]
cpu = resource.getrusage(resource.RUSAGE_SELF)
print(json.dumps({"cpu": cpu.ru_utime + cpu.ru_stime, "days": [d["counts"] for d in h["days"]],
                  "net": h["net_saved_pct"], "det": res["environment"].get("torch_deterministic")}))
"""


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--data", required=True)
    p.add_argument("--robot", default="gap")
    p.add_argument("--household", default="A")
    p.add_argument("--days", type=int, default=20)
    p.add_argument("--repeat", type=int, default=2)
    a = p.parse_args()
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    runs: dict[str, list[dict]] = {"off": [], "on": []}
    for _ in range(a.repeat):
        for mode in ("off", "on"):
            out = subprocess.run([sys.executable, "-c", CHILD, mode, a.robot, a.household, str(a.days), a.data],
                                 capture_output=True, text=True, env=env, check=True).stdout.strip().splitlines()[-1]
            runs[mode].append(json.loads(out))
            r = runs[mode][-1]
            print(f"{mode:3s}: {r['cpu']:.1f} CPU s, net saved {r['net']:.4f}, torch deterministic {r['det']}")
    med = {m: statistics.median(r["cpu"] for r in rr) for m, rr in runs.items()}
    same = all(r["days"] == runs["off"][0]["days"] for rr in runs.values() for r in rr)
    print(f"{a.robot} household {a.household}, {a.days} days, load {os.getloadavg()[0]:.1f}: median CPU s off "
          f"{med['off']:.1f}, on {med['on']:.1f} (on/off {med['on'] / med['off']:.3f}); "
          f"same counts every day: {same}")


if __name__ == "__main__":
    main()
