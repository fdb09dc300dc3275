"""NOPA `preset=harness` with the two goal forms side by side (docs/nopa.md "Goals and proposals").

For ``goals=end_state`` and ``goals=counts`` (every other harness knob on), runs one household under the paper
protocol (scripted user, seed 0) and prints the figures, the fates of the robot's moves, the particle sets drawn
and why, the median and mean plan length of the first particle at each act, and the share of emitted goal moves
whose L_M is L_max (a predicate beyond the plan's first T_prop steps):

    PYTHONPATH=src python benchmarks/nopa_goal_form.py --data ../shared/data [--household A]

It wraps ``NopaRobot.candidates`` to count; the robot's own behaviour is unchanged.
"""

from __future__ import annotations

import argparse
import os
import statistics
from collections import Counter

os.environ.setdefault("OMP_NUM_THREADS", "1")


def run(form: str, household: str, data: str | None) -> dict:
    from initiative.data import load_households, resolve_data_root
    from initiative.experiments.runner import RunSpec, run_household
    from initiative.robots import nopa
    from initiative.sim.loop import LoopConfig

    lm, plans = Counter(), []
    plain = nopa.NopaRobot.candidates

    def counted(self, t, state):
        out = plain(self, t, state)
        if out and out[0][0] > self.cfg.min_value and out[0][3] == "goal":
            lm["beyond" if out[0][5] >= self.cfg.L_max else "within"] += 1
        if self._particles:
            plans.append(len(self._particles[0].tau))
        return out

    nopa.NopaRobot.candidates = counted
    try:
        h = load_households([household], resolve_data_root(data))[0]
        spec = RunSpec(robot="nopa", households=[household], robot_options={"preset": "harness", "goals": form},
                       loop=LoopConfig(protocol="paper"))
        res = run_household(spec, h)
    finally:
        nopa.NopaRobot.candidates = plain
    return {"res": res, "lm": lm, "plans": plans}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default=os.environ.get("INITIATIVE_DATA"))
    ap.add_argument("--household", default="A")
    args = ap.parse_args()
    for form in ("end_state", "counts"):
        out = run(form, args.household, args.data)
        r, lm, plans = out["res"], out["lm"], out["plans"]
        n = sum(lm.values())
        print(f"goals={form:9s} {args.household}: net saved {r['net_saved_pct']:.1f}, perturbed {r['perturbed_pct']:.1f}, "
              f"F1 {r['f1']:.3f}, robot moves {r['counts']['robot_moves']}, fates {r['robot_move_fates']}, "
              f"particle sets {r['robot_report']['filter']['resample']}, plan length median "
              f"{statistics.median(plans) if plans else 0:.0f} mean {statistics.fmean(plans) if plans else 0:.1f}, "
              f"moves with L_M = L_max {lm['beyond'] / n if n else 0:.0%} of {n}", flush=True)


if __name__ == "__main__":
    main()
