"""How well the offline curator's goals agree with the data set's coarse activity labels.

Usage: PYTHONPATH=src python benchmarks/curator_agreement.py [--data DIR] [--households A,B,C] [--chunk 5]

The curator sees each household's recorded days (the person's moves, no robot) the way
GAP sees them in a run: in batches of ``--chunk`` days, growing. Over every move it prints

- goal ARI / NMI: the curator's goal of each move against the move's activity label, over
  all days (segmentation *and* the same goal across days);
- segment ARI: per day, the curator's episodes against the label's episodes (contiguous
  runs of one label), averaged over days (segmentation only);
- the same two against labels where each meal's dish washing is folded into the meal
  (``wash_dishes_breakfast`` -> ``breakfast``), because the curator keeps one object use
  (bowl out, used, washed, put back) in one episode by design.

A move left unassigned, or labelled idle, counts as a cluster of its own. The labels are
read here only to score; the curator never sees them.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np
from sklearn.metrics import adjusted_rand_score, normalized_mutual_info_score

from initiative.data.paths import load_households, parse_households, resolve_data_root
from initiative.robots.gap.curators import LabelCurator, OfflineCurator, label_at
from initiative.robots.gap.observations import ObservedDay
from initiative.robots.gap.config import GapConfig

FOLD = {"wash_dishes_breakfast": "breakfast", "wash_dishes_lunch": "lunch", "wash_dishes_dinner": "dinner"}


def labels_of(h, day, od, fold=False):
    out = []
    for i, m in enumerate(od.moves):
        a = label_at(day.activity, m.t, h.day_start, h.dt)
        if a in ("idle", "unknown"):
            a = f"__idle_{day.index}_{i}"
        out.append(FOLD.get(a, a) if fold else a)
    return out


def runs(labels):
    ids, cur, k = [], None, -1
    for a in labels:
        if a != cur:
            k, cur = k + 1, a
        ids.append(k)
    return ids


def curate(curator, days, chunk):
    for end in range(chunk, len(days) + chunk, chunk):
        curator.update(days[:end])
    return curator.curation


def score(h, curation, ods):
    goal_pred, goal_true, goal_true_f, seg_ari, seg_ari_f = [], [], [], [], []
    for day, od in zip(h.days, ods):
        pred = [f"__none_{day.index}_{i}" for i in range(len(od))]
        seg = list(range(-1, -len(od) - 1, -1))
        for k, s in enumerate(curation.segments(od.index)):
            for i in s.moves:
                pred[i] = s.goal
                seg[i] = k
        lab, lab_f = labels_of(h, day, od), labels_of(h, day, od, fold=True)
        goal_pred += pred
        goal_true += lab
        goal_true_f += lab_f
        seg_ari.append(adjusted_rand_score(runs(lab), seg))
        seg_ari_f.append(adjusted_rand_score(runs(lab_f), seg))
    return {
        "goal_ari": adjusted_rand_score(goal_true, goal_pred),
        "goal_nmi": normalized_mutual_info_score(goal_true, goal_pred),
        "segment_ari": float(np.mean(seg_ari)),
        "goal_ari_folded": adjusted_rand_score(goal_true_f, goal_pred),
        "segment_ari_folded": float(np.mean(seg_ari_f)),
        "vocabulary": len(curation.goals),
        "assigned": curation.assigned_share(),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", default=os.environ.get("INITIATIVE_DATA"))
    ap.add_argument("--households", default=None)
    ap.add_argument("--chunk", type=int, default=5, help="days per curation batch (GAP retrains every 5)")
    ap.add_argument("--days", type=int, default=None, help="only the first N days")
    ap.add_argument("--show-goals", action="store_true", help="print each household's goal vocabulary")
    args = ap.parse_args(argv)
    root = resolve_data_root(args.data)
    keys = parse_households(args.households, root)
    cfg = GapConfig()
    rows = []
    for h in load_households(keys, root):
        if args.days:
            h = h.subset(range(min(args.days, len(h.days))))
        ods = [ObservedDay.from_plan(d) for d in h.days]
        t0 = time.perf_counter()
        off = OfflineCurator.from_config(h.info, cfg)
        r = score(h, curate(off, ods, args.chunk), ods)
        r["seconds"] = time.perf_counter() - t0
        lab = score(h, curate(LabelCurator(h.days, h.day_start, h.dt), ods, args.chunk), ods)
        rows.append((h.key, r, lab))
        if args.show_goals:
            print(f"household {h.key}: {len(off.curation.goals)} goals")
            for g in sorted(off.curation.goals.values(), key=lambda g: -g.count):
                print(f"  {g.count:4d}  {g.name}: {g.description}")
    print("offline curator vs HOMER+ coarse activity labels (moves of the recorded days)")
    print(f"{'household':9s} {'goal ARI':>8s} {'goal NMI':>8s} {'seg ARI':>8s} {'goal ARI*':>9s} {'seg ARI*':>8s} "
          f"{'goals':>5s} {'labels':>6s} {'assigned':>8s} {'time s':>6s}")
    for key, r, lab in rows:
        print(f"{key:9s} {r['goal_ari']:8.3f} {r['goal_nmi']:8.3f} {r['segment_ari']:8.3f} {r['goal_ari_folded']:9.3f} "
              f"{r['segment_ari_folded']:8.3f} {r['vocabulary']:5d} {lab['vocabulary']:6d} {r['assigned']:8.3f} "
              f"{r['seconds']:6.2f}")
    m = {k: np.mean([r[k] for _, r, _ in rows]) for k in ("goal_ari", "goal_nmi", "segment_ari", "goal_ari_folded",
                                                          "segment_ari_folded")}
    print(f"{'mean':9s} {m['goal_ari']:8.3f} {m['goal_nmi']:8.3f} {m['segment_ari']:8.3f} {m['goal_ari_folded']:9.3f} "
          f"{m['segment_ari_folded']:8.3f}")
    print("* = meal dish-washing labels folded into the meal. Label curator (sanity): goal ARI "
          + ", ".join(f"{k} {lab['goal_ari']:.3f}" for k, _, lab in rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
