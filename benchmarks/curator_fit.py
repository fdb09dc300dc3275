"""The offline curator's thresholds that cut recorded days as the reference's gpt-4o curator cut its days.

Usage: PYTHONPATH=src python benchmarks/curator_fit.py [--data DIR] [--days 65] [--top 10] [--presets-only]

The reference harness's GAP cell curates with gpt-4o, which no run here can call. Its curation is public
(``experiments/data/reference_curation.json``): 15 / 19 / 15 goals and 804 / 738 / 888 segments on households
A / B / C over 65 days, and on A a 95th percentile of 20 minutes between a segment's consecutive moves (the
stale gap and idle tau its particle filter derives). This script runs the offline curator on each household's
first ``--days`` recorded days (the person's moves, no robot, no closed loop: in batches of 5 days, growing, as
GAP curates), over a grid of its thresholds, and ranks each setting by

    J = sum over households of |goals - ref| / ref + |segments - ref| / ref, plus |stale(A) - 20| / 20

(``experiments.reference_curation.fit_objective``). It prints the best settings, the default's, and
``preset=harness``'s (robots/gap/config.py took the best). No closed-loop figure is read: the fit matches how
finely gpt-4o cut days, not what the robot then scores.
"""

from __future__ import annotations

import argparse
import itertools
import os
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

from tqdm import tqdm

from initiative.data.paths import load_households, parse_households, resolve_data_root
from initiative.experiments.reference_curation import (fit_objective, offline_curation_counts, reference_curation,
                                                       reference_timescales)
from initiative.robots.gap.config import PRESETS, GapConfig
from initiative.robots.gap.observations import ObservedDay

GRID = {"excursion_gap": (20, 30, 40, 50, 60, 90, 120), "link_gap": (10, 20, 30, 40),
        "goal_match": (0.3, 0.4, 0.55), "link_affinity": (0.2, 0.35, 0.5, 0.65), "link_same_room": (True, False)}
KNOBS = tuple(GRID)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", default=os.environ.get("INITIATIVE_DATA"))
    ap.add_argument("--days", type=int, default=65, help="the reference curated 65 days per household")
    ap.add_argument("--top", type=int, default=10)
    ap.add_argument("--presets-only", action="store_true",
                    help="skip the grid: only the defaults' and preset=harness's counts (seconds, not minutes)")
    a = ap.parse_args(argv)
    root = resolve_data_root(a.data)
    ref = {k: (v["goals"], v["segments"]) for k, v in reference_curation()["activities"].items()}
    ref_stale = reference_timescales("A")[0]
    days = {}
    for h in load_households(parse_households(",".join(ref), root), root):
        h = h.subset(range(min(a.days, len(h.days))))
        days[h.key] = (h.info, [ObservedDay.from_plan(d) for d in h.days])
    t0 = time.perf_counter()
    rows = []
    grid = [] if a.presets_only else list(itertools.product(*(GRID[k] for k in KNOBS)))
    for values in tqdm(grid, desc="settings", unit="setting"):
        settings = dict(zip(KNOBS, values))
        counts = offline_curation_counts(days, settings)
        rows.append((fit_objective(counts), settings, counts))
    rows.sort(key=lambda r: r[0])

    def show(j, settings, counts):
        per = "  ".join(f"{k} {g}/{s}/{st:.0f}" for k, (g, s, st) in counts.items())
        print(f"J {j:6.3f}  {per}  {settings}")

    print("reference (gpt-4o, 65 days): " + "  ".join(f"{k} {g}/{s}" for k, (g, s) in ref.items())
          + f"; A's stale gap {ref_stale:.0f} min")
    print("each household: goals / segments / stale minutes")
    for r in rows[:a.top]:
        show(*r)
    default = {k: getattr(GapConfig(), k) for k in KNOBS}
    harness = {k: PRESETS["harness"].get(k, default[k]) for k in KNOBS}
    for name, settings in (("default", default), ("preset=harness", harness)):
        counts = offline_curation_counts(days, settings)
        print(f"{name}:", end=" ")
        show(fit_objective(counts), settings, counts)
    print(f"{len(rows)} settings in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
