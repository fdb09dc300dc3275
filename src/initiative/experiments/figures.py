"""Figures: the per-day timeline (the picture a reader looks at first) and parameter sweeps."""

from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

from ..atomic import atomic_save
from ..data.model import Household
from ..sim import ledger as L

OUTCOME_STYLE = {
    L.SKIPPED: dict(marker="o", color="#2ca02c", label="planned move skipped (robot did it)"),
    L.AS_IS: dict(marker="o", color="#b0b0b0", label="planned move done as-is"),
    L.CORRECTED: dict(marker="X", color="#ff7f0e", label="planned move corrected (perturbed)"),
}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _hhmm(x, _pos=None) -> str:
    m = int(round(x))
    return f"{m // 60:02d}:{m % 60:02d}"


def timeline(led: L.DayLedger, household: Household, path: str | Path, title: str | None = None) -> Path:
    """One row per object: the person's planned moves by outcome, undos, and the robot's moves."""
    plt = _plt()
    from matplotlib.ticker import FuncFormatter, MultipleLocator

    day = next(d for d in household.days if d.index == led.day)
    objs: list[int] = []
    for m in day.moves:
        if m.obj not in objs:
            objs.append(m.obj)
    for r in led.robot_moves:
        if r.obj not in objs:
            objs.append(r.obj)
    row = {o: i for i, o in enumerate(objs)}
    fig_h = max(3.0, 0.22 * len(objs) + 1.6)
    fig, ax = plt.subplots(figsize=(9, fig_h), dpi=110)
    for outcome, style in OUTCOME_STYLE.items():
        pts = [(m.t, row[m.obj]) for m, o in zip(day.moves, led.outcomes) if o == outcome]
        if pts:
            xs, ys = zip(*pts)
            ax.scatter(xs, ys, s=36, marker=style["marker"], color=style["color"], label=f"{style['label']} ({len(pts)})",
                       zorder=3, edgecolors="none")
    undos = [(e.t, row[e.obj]) for e in led.entries if e.kind in (L.USER_UNDO, L.USER_UNBLOCK)]
    if undos:
        xs, ys = zip(*undos)
        ax.scatter(xs, [y - 0.28 for y in ys], s=40, marker="v", color="#d62728", label=f"undo by the person ({len(undos)})",
                   zorder=4)
    tags = sorted({r.tag or "robot" for r in led.robot_moves})
    palette = ["#1f77b4", "#9467bd", "#17becf", "#8c564b"]
    for i, tag in enumerate(tags):
        pts = [(r.t, row[r.obj]) for r in led.robot_moves if (r.tag or "robot") == tag]
        xs, ys = zip(*pts)
        name = "robot move" if tag == "robot" else f"robot move ({tag})"
        ax.scatter(xs, [y + 0.28 for y in ys], s=30, marker="^", color=palette[i % len(palette)],
                   label=f"{name} ({len(pts)})", zorder=4)
    ax.set_yticks(range(len(objs)))
    ax.set_yticklabels([household.nodes[o].cls for o in objs], fontsize=7)
    ax.set_ylim(len(objs) - 0.4, -0.6)
    ax.set_xlim(household.day_start - 10, household.day_end + 10)
    ax.xaxis.set_major_locator(MultipleLocator(120))
    ax.xaxis.set_minor_locator(MultipleLocator(30))
    ax.xaxis.set_major_formatter(FuncFormatter(_hhmm))
    ax.set_xlabel("time of day")
    ax.set_ylabel("object")
    ax.grid(axis="x", alpha=0.3)
    ax.grid(axis="y", alpha=0.1)
    c = led.counts()
    ax.legend(fontsize=7, loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=3, frameon=False)
    fig.suptitle(title or f"{household.name} day {led.day_name}: skipped {c['skipped']}, as-is {c['as_is']}, "
                 f"corrected {c['corrected']}, undo {c['undo']}, robot moves {c['robot_moves']}", fontsize=9)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_save(path, lambda tmp: fig.savefig(tmp, bbox_inches="tight"))
    plt.close(fig)
    return path


def threshold_figure(rows: Sequence[Mapping], param: str, path: str | Path, title: str = "") -> Path:
    """Net saved and perturbed vs a parameter (left) and precision vs recall (right), mean ± std over households."""
    plt = _plt()
    rows = sorted(rows, key=lambda r: r["robot_options"][param])
    xs = [r["robot_options"][param] for r in rows]
    s = [r["summary"] for r in rows]
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.6), dpi=110)
    for key, label, color in (("net_saved_pct", "net saved (%)", "#2ca02c"), ("perturbed_pct", "perturbed (%)", "#ff7f0e")):
        m = [v[key]["mean"] for v in s]
        e = [v[key]["std"] for v in s]
        a.errorbar(xs, m, yerr=e, marker="o", capsize=3, label=label, color=color)
    a.set_xlabel(param)
    a.set_ylabel("% of baseline moves")
    a.legend(fontsize=8)
    a.grid(alpha=0.3)
    p = [v["precision"]["mean"] for v in s]
    r = [v["recall"]["mean"] for v in s]
    b.plot(r, p, marker="o", color="#1f77b4")
    for x, rr, pp in zip(xs, r, p):
        b.annotate(f"{param}={x:g}", (rr, pp), textcoords="offset points", xytext=(4, 4), fontsize=7)
    b.set_xlabel("recall")
    b.set_ylabel("precision")
    b.grid(alpha=0.3)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_save(path, fig.savefig)
    plt.close(fig)
    return path
