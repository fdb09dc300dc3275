"""Questions beyond the paper, on generated households (held-out seeds): how fast a robot adapts, how much the
person's own noise moves a figure, and how much is left to learn.

- **Adaptation under change**: for each scenario (``shift``, ``destination``, ``new_object``) M households whose
  routine changes at day K; per-day net saved around the change for every learned robot (and GAP with its
  recency weighting switched off, ``gamma=1``), summarised by :func:`adaptation_metrics`.
- **Variance over the person**: the adaptive user's seeded noise gives replicates (the loop seed seeds the
  user's noise and the robot alike); :func:`seed_spread` sets each robot's spread over seeds beside its spread
  over households, and :func:`pass_k` gives the share of (household, day) pairs that are net-positive in all k
  of k seeds, k = 1..K (a pass^k-style reliability figure).
"""

from __future__ import annotations

import math
import statistics
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from ..metrics import figures
from .tables import markdown_table

SCENARIO_SEEDS = {"shift": 9500, "destination": 9600, "new_object": 9700}  # held out (9000-9999)
SCENARIO_SPECS = {"shift": "shift:day={k},minutes=120", "destination": "destination:day={k}",
                  "new_object": "new_object:day={k}"}
VARIANCE_SEED = 9800
PRE_DAYS = 10  # the pre-change level: pooled net saved over the 10 days before the change
DROP_DAYS = 3  # "right after": the first 3 days from the change
RECOVER_RUN = 3  # recovered: a 3-day rolling mean back within 90 % of the pre-change level
LOSS_DAYS = 20
NO_RECENCY = "gap (γ=1)"


def _learned(robot: str) -> bool:
    """Whether the robot learns from the days it sees (its spec says so): only those meet a change to adapt to."""
    from ..robots.spec import robot_spec

    spec = robot_spec(robot)
    return spec is not None and spec.learned


def per_day_counts(households: Mapping[str, Mapping]) -> dict[int, dict[str, int]]:
    """Counts per stream day, summed over households (evaluated days only)."""
    acc: dict[int, dict[str, int]] = {}
    for h in households.values():
        for d in h["days"]:
            if d["evaluated"]:
                c = acc.setdefault(d["day"], {k: 0 for k in d["counts"]})
                for k, v in d["counts"].items():
                    c[k] += v
    return dict(sorted(acc.items()))


def per_day_net(households: Mapping[str, Mapping]) -> dict[int, float]:
    return {day: figures(c)["net_saved_pct"] for day, c in per_day_counts(households).items() if c["baseline"]}


def adaptation_metrics(series: Mapping[int, float], k: int) -> dict[str, float | int | None]:
    """Pre-change level, drop right after the change, days to recover, and net saved lost after it.

    ``pre``: mean per-day net saved over the PRE_DAYS days before day k; ``drop``: pre minus the mean of days
    k..k+DROP_DAYS-1; ``days_to_recover``: the first j >= 0 such that the mean of days k+j..k+j+RECOVER_RUN-1 is
    at least 90 % of pre (None: not within the stream); ``lost``: the sum over days k..k+LOSS_DAYS-1 of
    max(0, pre - net), in percentage-point days (a robot 10 points below its level for 20 days lost 200).
    """
    pre_vals = [series[d] for d in range(k - PRE_DAYS, k) if d in series]
    if not pre_vals:
        return {"pre": None, "drop": None, "days_to_recover": None, "lost": None}
    pre = statistics.fmean(pre_vals)
    after = [series[d] for d in range(k, k + DROP_DAYS) if d in series]
    drop = pre - statistics.fmean(after) if after else None
    last = max(series)
    recover = None
    for j in range(0, last - k + 1):
        run = [series[d] for d in range(k + j, k + j + RECOVER_RUN) if d in series]
        if len(run) == RECOVER_RUN and statistics.fmean(run) >= 0.9 * pre:
            recover = j
            break
    lost = sum(max(0.0, pre - series[d]) for d in range(k, k + LOSS_DAYS) if d in series)
    return {"pre": pre, "drop": drop, "days_to_recover": recover, "lost": lost}


def seed_spread(by_seed: Mapping[int, Mapping[str, Mapping]]) -> dict[str, float]:
    """Mean over households of the std over seeds, beside the std over households of the seed-mean (net saved)."""
    seeds = sorted(by_seed)
    hh = sorted(set.intersection(*(set(by_seed[s]) for s in seeds)))
    per_hh = {h: [float(by_seed[s][h]["net_saved_pct"]) for s in seeds] for h in hh}
    over_seeds = statistics.fmean(statistics.pstdev(v) for v in per_hh.values()) if hh else float("nan")
    means = [statistics.fmean(v) for v in per_hh.values()]
    over_households = statistics.pstdev(means) if means else float("nan")
    return {"mean": statistics.fmean(means) if means else float("nan"), "std_over_seeds": over_seeds,
            "std_over_households": over_households, "seeds": len(seeds), "households": len(hh)}


def pass_k(by_seed: Mapping[int, Mapping[str, Mapping]], ks: Sequence[int] | None = None) -> dict[int, float]:
    """Share of (household, evaluated day) pairs whose net saved is > 0 in all of the first k seeds."""
    seeds = sorted(by_seed)
    ks = list(ks or range(1, len(seeds) + 1))
    positive: dict[tuple[str, int], list[bool]] = {}
    for s in seeds:
        for h, res in by_seed[s].items():
            for d in res["days"]:
                if d["evaluated"] and d["counts"]["baseline"]:
                    positive.setdefault((h, d["day"]), []).append(d["counts"]["skipped"] - d["counts"]["undo"] > 0)
    pairs = [v for v in positive.values() if len(v) == len(seeds)]
    return {k: (sum(all(v[:k]) for v in pairs) / len(pairs) if pairs else float("nan")) for k in ks}


def _fmt(x: Any, nd: int = 1) -> str:
    if x is None:
        return "not within the run"
    if isinstance(x, float) and math.isnan(x):
        return "–"
    return f"{x:.{nd}f}" if isinstance(x, float) else str(x)


def change_figure(series_by_robot: Mapping[str, Mapping[int, float]], k: int, xlabel: str, title: str,
                  path: Path) -> None:
    """Per-day net saved of each robot from 20 days before a change at day ``k`` (GAP without recency dashed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.2))
    for name, series in series_by_robot.items():
        xs = [d - k for d in series if d >= k - 20]
        ax.plot(xs, [series[d] for d in series if d >= k - 20], label=name, lw=1.4,
                ls="--" if name == NO_RECENCY else "-")
    ax.axvline(0, color="k", ls="--", lw=1)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("net saved (%) per day")
    ax.set_title(title)
    ax.legend(fontsize=8, ncol=2)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _pass_k_figure(curves: Mapping[str, Mapping[int, float]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for name, c in curves.items():
        ax.plot(list(c), list(c.values()), marker="o", label=name)
    ax.set_xlabel("k (user seeds)")
    ax.set_ylabel("share of (household, day) net-positive in all k")
    ax.set_title("pass^k over the person's noise (adaptive user)")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def reproduce_adaptation(robots: Sequence[str], names: Mapping[str, str], n: int, days: int | None, out: Path,
                         jobs: int, backend: str = "loky", ray_address: str | None = None, progress: bool = True,
                         log: Callable[[str], None] = print, ensure=None, seeds: int = 4) -> dict[str, Any]:
    """Run the scenario and user-seed experiments; return their figures and markdown lines."""
    kw = dict(backend=backend, ray_address=ray_address, progress=progress, log=log, ensure=ensure)
    res = reproduce_scenarios(robots, names, n, days, out, jobs, **kw)
    var = reproduce_variance(robots, names, n, days, out, jobs, seeds=seeds, **kw)
    res["variance"] = var["variance"]
    res["markdown"] = res["markdown"] + var["markdown"]
    return res


def reproduce_scenarios(robots: Sequence[str], names: Mapping[str, str], n: int, days: int | None, out: Path,
                        jobs: int, backend: str = "loky", ray_address: str | None = None, progress: bool = True,
                        log: Callable[[str], None] = print, ensure=None) -> dict[str, Any]:
    """Adaptation under change: per scenario, min(n, 5) held-out households; figures and markdown lines."""
    from .generated import GENERATED_LOOP, SHIFT_HOUSEHOLDS, _ensure
    from .closure import run_current_cells
    from .sweep import SweepConfig, group_results

    ensure = ensure or _ensure
    n_days = days or 75
    m = min(n, SHIFT_HOUSEHOLDS)
    k = max(10, (2 * n_days) // 3) if n_days >= 20 else n_days // 2
    learned = [r for r in robots if _learned(r)]
    base = out / "generated"
    md: list[str] = []
    result: dict[str, Any] = {"change_day": k, "scenarios": {}}
    for scen, spec in SCENARIO_SPECS.items():
        folder = base / ("shift" if scen == "shift" else f"adapt_{scen}")  # the shift cells are generated.py's own
        root = folder / "data"
        keys = ensure(root, m, n_days, SCENARIO_SEEDS[scen], [spec.format(k=k)], log)
        cfgs = [SweepConfig(name=scen, robots=list(learned), users=["scripted"], households=keys, days=days,
                            loop=dict(GENERATED_LOOP))]
        if "gap" in learned:
            cfgs.append(SweepConfig(name=scen, robots=["gap"], users=["scripted"], households=keys, days=days,
                                    robot_options={"gamma": 1.0}, loop=dict(GENERATED_LOOP)))
        cells = [c for cfg in cfgs for c in cfg.cells(str(root.resolve()))]
        log(f"adaptation ({scen}): {len(cells)} cells ({len(learned)} learned methods + GAP γ=1 x {m} households, "
            f"change at day {k})")
        recs = run_current_cells(cells, folder, jobs=jobs, backend=backend, ray_address=ray_address,
                         progress=progress)
        rows = group_results(recs[c["id"]] for c in cells if c["id"] in recs)
        series: dict[str, dict[int, float]] = {}
        for r in rows:
            label = NO_RECENCY if r["robot_options"].get("gamma") == 1.0 else names.get(r["robot"], r["robot"])
            series[label] = per_day_net(r["households"])
        metrics = {name: adaptation_metrics(s, k) for name, s in series.items()}
        fig = out / "figures" / f"adaptation_{scen}.png"
        change_figure(series, k, f"days since the change ({scen}, day {k})",
                      f"Adaptation: {scen} (generated households, held-out seeds, scripted user)", fig)
        result["scenarios"][scen] = {"households": keys, "metrics": metrics}
        body = [[name, _fmt(v["pre"]), _fmt(v["drop"]), _fmt(v["days_to_recover"]), _fmt(v["lost"], 0)]
                for name, v in metrics.items()]
        md += [f"**{scen}** ({m} households, seed {SCENARIO_SEEDS[scen]}, `--scenario {spec.format(k=k)}`):", "",
               markdown_table(["Method", f"net saved before ({PRE_DAYS} days)", f"drop (first {DROP_DAYS} days)",
                               "days to recover (90 %)", f"lost in {LOSS_DAYS} days (point-days)"], body), "",
               f"![{scen}](figures/{fig.name})", ""]

    result["markdown"] = md
    return result


def reproduce_variance(robots: Sequence[str], names: Mapping[str, str], n: int, days: int | None, out: Path,
                       jobs: int, backend: str = "loky", ray_address: str | None = None, progress: bool = True,
                       log: Callable[[str], None] = print, ensure=None, seeds: int = 4) -> dict[str, Any]:
    """Variance over the person: the adaptive user's seeded noise, ``seeds`` replicates on min(n, 5) households."""
    from .generated import GENERATED_LOOP, SHIFT_HOUSEHOLDS, _ensure
    from .closure import run_current_cells
    from .sweep import SweepConfig

    ensure = ensure or _ensure
    n_days = days or 75
    m = min(n, SHIFT_HOUSEHOLDS)
    learned = [r for r in robots if _learned(r)]
    base = out / "generated"
    md: list[str] = []
    result: dict[str, Any] = {}
    root = base / "variance" / "data"
    keys = ensure(root, m, n_days, VARIANCE_SEED, [], log)
    cfg = SweepConfig(name="variance", robots=list(learned), users=["adaptive"], households=keys, days=days,
                      seeds=list(range(seeds)), loop=dict(GENERATED_LOOP))
    cells = cfg.cells(str(root.resolve()))
    log(f"variance over the person: {len(cells)} cells ({len(learned)} methods x {m} households x {seeds} seeds)")
    recs = run_current_cells(cells, base / "variance", jobs=jobs, backend=backend, ray_address=ray_address,
                     progress=progress)
    by_robot: dict[str, dict[int, dict[str, dict]]] = {}
    for c in cells:
        if c["id"] in recs:
            by_robot.setdefault(c["robot"], {}).setdefault(c["seed"], {})[c["household"]] = recs[c["id"]]["result"]
    spread = {r: seed_spread(v) for r, v in by_robot.items()}
    curves = {names.get(r, r): pass_k(v) for r, v in by_robot.items()}
    pk_fig = out / "figures" / "pass_k.png"
    _pass_k_figure(curves, pk_fig)
    result["variance"] = {"households": keys, "seeds": seeds, "spread": spread,
                          "pass_k": {r: {str(kk): v for kk, v in c.items()} for r, c in curves.items()}}
    body = [[names.get(r, r), _fmt(s["mean"]), _fmt(s["std_over_seeds"]), _fmt(s["std_over_households"]),
             *[_fmt(curves[names.get(r, r)].get(kk, float("nan")), 2) for kk in range(1, seeds + 1)]]
            for r, s in spread.items()]
    md += [f"**Variance over the person** ({m} households, seed {VARIANCE_SEED}, adaptive user with {seeds} noise "
           "seeds; the loop seed seeds the user's noise and the robot alike):", "",
           markdown_table(["Method", "net saved (%)", "std over seeds", "std over households",
                           *[f"pass^{kk}" for kk in range(1, seeds + 1)]], body), "",
           f"![pass^k](figures/{pk_fig.name})", ""]
    result["markdown"] = md
    return result


__all__ = ["adaptation_metrics", "seed_spread", "pass_k", "per_day_net", "reproduce_adaptation",
           "reproduce_scenarios", "reproduce_variance"]
