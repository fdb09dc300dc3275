"""Throughput of GAP's particle filter (A2): observation updates per second at N = 1000.

Usage: PYTHONPATH=src python benchmarks/particle_filter.py [--data DIR] [--household A] [--particles 1000]

Task graphs are fitted on the household's 65 training days (offline curator, γ = 1); the
filter then replays the 10 test days tick by tick the way the robot drives it: every user
move is one observation update, and every tick ends with the idle/stale step. It prints
updates per second over several passes (best, median, worst: the machine is shared), for
the updates alone and with the tick steps and a belief query after every update (more
than the robot asks for), and how often the heaviest open goal matched
the offline curator's goal of the move just seen.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

from initiative.data.paths import load_households, parse_households, resolve_data_root
from initiative.robots.gap.config import GapConfig
from initiative.robots.gap.curators import OfflineCurator
from initiative.robots.gap.observations import ObservedDay
from initiative.robots.gap.particle_filter import ParticleFilter
from initiative.robots.gap.taskgraph import TaskGraphs


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", default=os.environ.get("INITIATIVE_DATA"))
    ap.add_argument("--household", default="A")
    ap.add_argument("--particles", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=5, help="passes over the test days (best and median reported)")
    args = ap.parse_args(argv)
    root = resolve_data_root(args.data)
    h = load_households(parse_households(args.household, root), root)[0]
    cfg = GapConfig(n_particles=args.particles)
    days = [ObservedDay.from_plan(d) for d in h.days]
    cur = OfflineCurator.from_config(h.info, cfg)
    curation = cur.update(days)
    train = {d.index: d for d in days[:65]}
    tg = TaskGraphs.fit(curation, train, gamma=1.0, alpha=cfg.laplace_alpha, hops=cfg.cont_hops)
    pf = ParticleFilter(tg, h.ticks, h.dt, n_particles=cfg.n_particles, max_open=cfg.max_open, epsilon=cfg.epsilon,
                        robot_advance_p=cfg.robot_advance_p, std_floor=cfg.time_prior_std_floor,
                        idle_tau=cfg.idle_tau, stale_minutes=cfg.stale_minutes, end_close_p=cfg.end_close_p,
                        resample_frac=cfg.resample_frac, seed=cfg.pf_seed)
    test = days[65:]
    hits = scored = 0
    clock = time.perf_counter
    passes = []  # (updates, update seconds, tick seconds, query seconds) per pass
    for _ in range(args.repeat):
        n_up, t_update, t_tick, t_query = 0, 0.0, 0.0, 0.0
        for d in test:
            truth = {i: s.goal for s in curation.segments(d.index) for i in s.moves}
            pf.reset()
            by_t: dict[int, list[int]] = {}
            for i, m in enumerate(d.moves):
                by_t.setdefault(m.t, []).append(i)
            for t in h.ticks:
                ev = by_t.get(t, [])
                for i in ev:
                    m = d.moves[i]
                    c0 = clock()
                    pf.observe_user(t, m.obj, m.dst)
                    c1 = clock()
                    og = pf.open_goals()
                    c2 = clock()
                    t_update += c1 - c0
                    t_query += c2 - c1
                    n_up += 1
                    if og and i in truth:
                        scored += 1
                        hits += tg.goals[og[0].goal] == truth[i]
                c0 = clock()
                pf.end_tick(t, bool(ev))
                t_tick += clock() - c0
        passes.append((n_up, t_update, t_tick, t_query))
    n_ticks = len(h.ticks) * len(test)
    rates = sorted(n / tu for n, tu, _, _ in passes)
    best = max(passes, key=lambda p: p[0] / p[1])
    updates = best[0]
    print(f"household {h.key}: {tg.stats().goals} goals, {tg.V} nodes, N = {pf.N}, MAX_OPEN = {pf.K}")
    print(f"{updates} observation updates per pass, {len(passes)} passes: best {rates[-1]:,.0f} updates/s "
          f"({1e6 / rates[-1]:.0f} us each), median {rates[len(rates) // 2]:,.0f}, worst {rates[0]:,.0f}")
    print(f"best pass, per tick: idle/stale step {1e6 * best[2] / n_ticks:.0f} us; belief query (open goals) "
          f"{1e6 * best[3] / updates:.0f} us per query")
    print(f"best pass with the tick steps and a query after every update: "
          f"{updates / (best[1] + best[2] + best[3]):,.0f} updates/s")
    print(f"heaviest open goal = curated goal of the move just seen: {hits / max(scored, 1):.3f} of {scored}")
    print(f"filter stats: {pf.stats}")
    print(f"load average: {os.getloadavg()[0]:.2f} (2 cores shared)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
