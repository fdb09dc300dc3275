"""``initiative reproduce --generated N``: every method on N generated households, and around a routine shift.

Two experiments beside the paper's, on households from the routine generator with *held-out* seeds
(9000 and up: nobody tunes a default on them):

- **generalisation**: every Table II method against the scripted user on N generated households (homes of
  60-120 nodes, 30-50 objects, other people's routines), so a method tuned on HOMER+'s one home shows
  whether it carries over;
- **routine shift**: M = min(N, 5) households whose activities all start two hours later from day K (the
  ``shift`` scenario); net saved per day around the change, as a table (before / just after / later) and a
  figure. This is the continual-learning situation of the paper's Theorem 1.

Each experiment keeps its own cell pool (``OUT/generated/<name>/cells``): cell ids do not include the data
path, and generated households of two sets share keys (g0000, ...).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable

from ..metrics import HEADLINE, aggregate, figures
from .closure import run_current_cells
from .sweep import SweepConfig, group_results
from .tables import markdown_table

GENERALISATION_SEED = 9000  # held-out seeds: 9000-9999
SHIFT_SEED = 9500
SHIFT_MINUTES = 120
SHIFT_HOUSEHOLDS = 5
CEILING = "routine-oracle"
# The generated experiments run under the net protocol: its every move is claimable, so the routine ceiling
# and the one-tick Oracle bound the same quantity (generated households have script lines, docs/generated.md)
GENERATED_LOOP = {"protocol": "net"}


def _ensure(root: Path, n: int, days: int, seed: int, scenarios: list[str], log) -> list[str]:
    """Generate the set once; a rerun with the same settings reuses it (resumable like the cells)."""
    from ..data.generator import GENERATED_INDEX, generate, load_library

    index = root / GENERATED_INDEX
    want = {"seed": seed, "households": n, "days": days, "scenarios": scenarios,
            "library_sha256": load_library().sha256}
    if index.exists():
        have = json.loads(index.read_text())
        if all(have.get(k) == v for k, v in want.items()):
            return list(have["keys"])
    log(f"generating {n} households x {days} days (seed {seed}{', ' + ', '.join(scenarios) if scenarios else ''})")
    return generate(root, households=n, days=days, seed=seed, scenarios=scenarios)


def share_of_achievable(rows: list[dict]) -> dict[str, float]:
    """Each method's mean net saved as a share of the routine oracle's (the ceiling from routine knowledge)."""
    ceiling = next((r for r in rows if r["robot"] == CEILING), None)
    if ceiling is None or not ceiling["summary"]["net_saved_pct"]["mean"]:
        return {}
    top = ceiling["summary"]["net_saved_pct"]["mean"]
    return {r["robot"]: r["summary"]["net_saved_pct"]["mean"] / top for r in rows}


def _method_table(rows: list[dict], names: dict[str, str]) -> str:
    order = {m: i for i, m in enumerate(names)}
    share = share_of_achievable(rows)
    body = []
    for r in sorted(rows, key=lambda r: order.get(r["robot"], 99)):
        s = r["summary"]
        body.append([names.get(r["robot"], r["robot"]), f"{s['net_saved_pct']['mean']:.1f} ± {s['net_saved_pct']['std']:.1f}",
                     f"{s['perturbed_pct']['mean']:.1f} ± {s['perturbed_pct']['std']:.1f}",
                     f"{s['f1']['mean']:.3f} ± {s['f1']['std']:.3f}",
                     f"{100 * share[r['robot']]:.0f} %" if r["robot"] in share else "–", str(len(r["households"]))])
    return markdown_table(["Method", "Net Saved (%) ↑", "Perturbed (%) ↓", "F1 ↑", "share of achievable",
                           "households"], body)


def _window(row: dict, lo: int, hi: int) -> dict:
    """Mean ± std across households of the figures pooled over evaluated days lo <= day < hi."""
    per = {}
    for hk, h in row["households"].items():
        days = [d for d in h["days"] if d["evaluated"] and lo <= d["day"] < hi]
        if not days:
            continue
        counts = {k: sum(d["counts"][k] for d in days) for k in days[0]["counts"]}
        per[hk] = figures(counts)
    return aggregate(per) if per else {k: {"mean": float("nan"), "std": float("nan")} for k in HEADLINE}


def _per_day(row: dict) -> dict[int, float]:
    """Net saved % per day, pooled across households (sum of counts, so small days weigh less)."""
    from .adaptation import per_day_net

    return per_day_net(row["households"])


def _shift_figure(rows: list[dict], names: dict[str, str], k: int, path: Path) -> None:
    from .adaptation import change_figure

    order = {m: i for i, m in enumerate(names)}
    series = {names.get(r["robot"], r["robot"]): _per_day(r)
              for r in sorted(rows, key=lambda r: order.get(r["robot"], 99)) if r["robot"] != "nothing"}
    change_figure(series, k, f"days since the routine shift (+{SHIFT_MINUTES} min, day {k})",
                  "Net saved around a routine shift (generated households, scripted user)", path)


def reproduce_generated(robots: list[str], names: dict[str, str], n: int, days: int | None, out: Path, jobs: int,
                        backend: str = "loky", ray_address: str | None = None, progress: bool = True,
                        log: Callable[[str], None] = print) -> dict[str, Any]:
    """Run both experiments; write ``OUT/generated.md`` and the figure; return the figures for results.json."""
    n_days = days or 75
    base = out / "generated"
    gen_root = base / "generalisation" / "data"
    keys = _ensure(gen_root, n, n_days, GENERALISATION_SEED, [], log)
    # the routine oracle (knows the person model, not the day's draws) is the ceiling "share of achievable" uses
    grobots = list(robots) + ([CEILING] if CEILING not in robots else [])
    gcfg = SweepConfig(name="generalisation", robots=grobots, users=["scripted"], households=keys, days=days,
                       loop=dict(GENERATED_LOOP))
    cells = gcfg.cells(str(gen_root.resolve()))
    log(f"generalisation: {len(cells)} cells ({len(grobots)} methods x {len(keys)} generated households)")
    recs = run_current_cells(cells, base / "generalisation", jobs=jobs, backend=backend, ray_address=ray_address,
                     progress=progress)
    grows = group_results(recs[c["id"]] for c in cells if c["id"] in recs)

    m = min(n, SHIFT_HOUSEHOLDS)
    k = max(10, (2 * n_days) // 3) if n_days >= 20 else n_days // 2
    shift_root = base / "shift" / "data"
    skeys = _ensure(shift_root, m, n_days, SHIFT_SEED, [f"shift:day={k},minutes={SHIFT_MINUTES}"], log)
    scfg = SweepConfig(name="shift", robots=list(robots), users=["scripted"], households=skeys, days=days,
                       loop=dict(GENERATED_LOOP))
    scells = scfg.cells(str(shift_root.resolve()))
    log(f"routine shift: {len(scells)} cells ({len(robots)} methods x {m} households, shift at day {k})")
    srecs = run_current_cells(scells, base / "shift", jobs=jobs, backend=backend, ray_address=ray_address, progress=progress)
    srows = group_results(srecs[c["id"]] for c in scells if c["id"] in srecs)

    windows = [("before (10 days)", k - 10, k), ("days 0-4 after", k, k + 5), ("days 5-14 after", k + 5, k + 15),
               ("day 15 to the end", k + 15, n_days)]
    order = {mm: i for i, mm in enumerate(names)}
    body = []
    shift_json = {}
    for r in sorted(srows, key=lambda r: order.get(r["robot"], 99)):
        cells_ = []
        shift_json[r["robot"]] = {}
        for label, lo, hi in windows:
            s = _window(r, lo, hi)["net_saved_pct"]
            shift_json[r["robot"]][label] = s
            cells_.append("–" if s["mean"] != s["mean"] else f"{s['mean']:.1f} ± {s['std']:.1f}")
        body.append([names.get(r["robot"], r["robot"]), *cells_])
    fig_path = out / "figures" / "routine_shift.png"
    _shift_figure(srows, names, k, fig_path)

    from ..data.stats import household_stats
    from ..data.paths import load_households

    stats = [household_stats(h) for h in load_households(keys, gen_root)]
    mpd = [s["moves_per_day_mean"] for s in stats]
    md = [
        "## Generated households (held-out seeds)", "",
        f"Households from `initiative data generate` with seed {GENERALISATION_SEED} (seeds 9000-9999 are held out: "
        f"no default was tuned on them): {len(keys)} homes of {min(s['nodes'] for s in stats)}-"
        f"{max(s['nodes'] for s in stats)} nodes and {min(s['movable'] for s in stats)}-"
        f"{max(s['movable'] for s in stats)} movable objects, {n_days} days each, "
        f"{min(mpd):.0f}-{max(mpd):.0f} moves per day. Scripted user, mean ± std across households.", "",
        "**Generalisation** (every method, scripted user). *Share of achievable*: net saved as a share of the "
        "routine oracle's, which knows the person model behind the households but not each day's draws "
        "(privileged; the one-tick Oracle knows the draw itself):", "", _method_table(grows, names), "",
        f"**Routine shift** ({m} households, seed {SHIFT_SEED}: from day {k} every activity starts {SHIFT_MINUTES} "
        "minutes later). Net saved (%) pooled over each window, mean ± std across households:", "",
        markdown_table(["Method", *[w[0] for w in windows]], body), "",
        f"![net saved per day around the shift](figures/{fig_path.name})", ""]
    from .adaptation import reproduce_adaptation

    adapt = reproduce_adaptation(robots, names, n, days, out, jobs, backend=backend, ray_address=ray_address,
                                 progress=progress, log=log)
    md += ["**Adaptation under change** (held-out seeds, scripted user; learned methods and GAP without its "
           "recency weighting, `gamma=1`). Days to recover: the first day from the change whose 3-day mean is back "
           "within 90 % of the 10 days before it.", "", *adapt.pop("markdown")]
    (out / "generated.md").write_text("\n".join(md) + "\n")
    return {"generalisation": {r["robot"]: r["summary"] for r in grows},
            "share_of_achievable": share_of_achievable(grows), "shift": shift_json, "shift_day": k,
            "households": keys, "shift_households": skeys, "adaptation": adapt, "markdown": md}
