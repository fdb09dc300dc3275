"""Window by window against the reference: net saved and perturbed per 5-day window, ours beside the reference's.

The reference harness's ``results_final/<cell>/results_X.json`` hold per-window counts (``finetune_by_ckpt``); the
ones for its scripted-user STREAK, SLaTe-PRO and NOPA cells are stored in the package
(``data/reference_windows.json``, with the repository, commit and path they were read from), so nothing is
fetched at run time. Ours come from a run's per-day counts (``households.X.days`` of results.json, or a
reproduce cell's result), pooled over the same windows (days 5-9, 10-14, ..., 70-74) and scored with the same
effort-ledger formulas (:func:`initiative.metrics.paper_figures`).
"""

from __future__ import annotations

import json
import textwrap
from functools import lru_cache
from pathlib import Path
from typing import Any, Mapping, Sequence

from ..metrics import paper_figures
from ..sim import ledger as L

REFERENCE_FILE = Path(__file__).with_name("data") / "reference_windows.json"
WINDOW = 5
FIRST = 5  # the first scored day (after the 5 warm-up days)


@lru_cache(maxsize=1)
def reference_windows() -> dict[str, Any]:
    """The stored reference counts (see the module docstring)."""
    return json.loads(REFERENCE_FILE.read_text(encoding="utf-8"))


def _zero() -> dict[str, int]:
    return {k: 0 for k in (*L.SOLO_OUTCOMES, L.P_NO_NEED, "undo", "redirected")}


def reference_series(method: str, household: str) -> list[dict]:
    """[{start, net_saved_pct, perturbed_pct, robot_moves}] of the reference's cell, one per window."""
    ref = reference_windows()
    fields = ref["fields"]
    out = []
    windows = ref["methods"][method][household]["windows"]
    for start in sorted(windows, key=int):
        row = dict(zip(fields, windows[start]))
        c = _zero()
        c.update({k: row[k] for k in fields if k in c})
        out.append({"start": int(start), **_pick(paper_figures(c)), "robot_moves": row["robot_moves"]})
    return out


def our_series(result: Mapping[str, Any]) -> list[dict]:
    """The same series from one household's result (its ``days``: per-day ``counts``, evaluated days only)."""
    pooled: dict[int, dict[str, int]] = {}
    for d in result.get("days", []):
        if not d.get("evaluated", True) or d["day"] < FIRST:
            continue
        start = FIRST + (d["day"] - FIRST) // WINDOW * WINDOW
        c = pooled.setdefault(start, _zero() | {"robot_moves": 0})
        for k, v in d["counts"].items():
            if k in c:
                c[k] += int(v)
    return [{"start": s, **_pick(paper_figures(c)), "robot_moves": c["robot_moves"]} for s, c in sorted(pooled.items())]


def _pick(fig: Mapping[str, float]) -> dict[str, float]:
    return {"net_saved_pct": fig["net_saved_pct"], "perturbed_pct": fig["perturbed_pct"]}


def window_figure(method: str, results: Mapping[str, Mapping[str, Any]], path: str | Path,
                  label: str = "ours (preset=harness)") -> Path:
    """One figure for ``method``: a column per household, net saved (top) and perturbed (bottom) per 5-day
    window, ours (from ``results``: household key -> result with per-day counts) beside the reference's."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ref = reference_windows()["methods"][method]
    keys = [h for h in sorted(ref) if h in results] or sorted(ref)
    fig, axes = plt.subplots(2, len(keys), figsize=(4 * len(keys), 5.5), sharex=True, squeeze=False)
    for j, h in enumerate(keys):
        theirs = reference_series(method, h)
        ours = our_series(results[h]) if h in results else []
        for i, (k, name) in enumerate((("net_saved_pct", "net saved (%)"), ("perturbed_pct", "perturbed (%)"))):
            ax = axes[i][j]
            ax.plot([w["start"] for w in theirs], [w[k] for w in theirs], "o-", color="0.4", label="reference")
            if ours:
                ax.plot([w["start"] for w in ours], [w[k] for w in ours], "s-", color="C0", label="ours")
            ax.set_ylabel(name if j == 0 else "")
            if i == 0:
                ax.set_title(f"household {h}")
            if i == 1:
                ax.set_xlabel("first day of the 5-day window")
            ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=8)
    # the row's full name (what of the reference's knobs it lacks) goes in the title, wrapped: in the legend a
    # long name squeezes the panels
    fig.suptitle("\n".join(textwrap.wrap(f"{method}: per 5-day window (paper protocol, scripted user); {label}",
                                          140)), fontsize=9)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# A flood: a 5-day window in which the robot makes at least FLOOD_RATIO times the mean robot moves of the run's
# first FLOOD_BASE windows (days 5-19) and at least FLOOD_MARGIN more. Set to name the reference's STREAK B and C
# (774-1,448 moves a window, then 7,429 and 4,686 from day 25) and none of its A (699-1,016).
FLOOD_RATIO, FLOOD_MARGIN, FLOOD_BASE = 4.0, 1000, 3


def flood_start(moves: Sequence[int]) -> int | None:
    """Index of the first flood window of a run's per-window robot moves, or None."""
    if len(moves) <= FLOOD_BASE:
        return None
    base = sum(moves[:FLOOD_BASE]) / FLOOD_BASE
    return next((i for i, m in enumerate(moves) if i >= FLOOD_BASE and m >= FLOOD_RATIO * base
                 and m >= base + FLOOD_MARGIN), None)


def flood_line(method: str, ours: Sequence[tuple[int, str, Sequence[dict]]]) -> str:
    """Whether ours floods, on which seeds and households, beside the reference's cell, by :func:`flood_start`;
    ``ours``: (seed, household, our_series) of each run."""
    def say(runs: Sequence[tuple[str, Sequence[dict]]]) -> list[str]:
        out = []
        for who, series in runs:
            i = flood_start([w["robot_moves"] for w in series])
            if i is not None:
                out.append(f"{who} from day {series[i]['start']}")
        return out

    def largest(runs: Sequence[tuple[str, Sequence[dict]]]) -> str:
        who, w = max(((who, w) for who, series in runs for w in series), key=lambda x: x[1]["robot_moves"])
        return f"{w['robot_moves']:,} moves ({who}, days {w['start']}-{w['start'] + WINDOW - 1})"

    mine = [(f"{h}, seed {s}", series) for s, h, series in sorted(ours) if series]
    theirs = [(h, reference_series(method, h)) for h in sorted(reference_windows()["methods"][method])]
    if not mine:
        return ""
    ours_f, ref_f = say(mine), say(theirs)
    seeds = sorted({s for s, _h, _ in ours})
    return (f"Floods ({method}; a 5-day window with at least {FLOOD_RATIO:g}x the robot moves of the run's first "
            f"{FLOOD_BASE} windows and {FLOOD_MARGIN:,} more): ours "
            + ("; ".join(ours_f) if ours_f else f"none on seed{'s' if len(seeds) > 1 else ''} "
               + ", ".join(map(str, seeds)))
            + f", largest window {largest(mine)}; the reference "
            + ("; ".join(ref_f) if ref_f else "none") + f", largest window {largest(theirs)}.")


def reference_methods() -> tuple[str, ...]:
    """The methods whose per-window reference counts are stored."""
    return tuple(reference_windows()["methods"])


def window_section(rows: Mapping[str, Sequence[dict]], out: Path, methods: Sequence[str] | None = None,
                   sweep_of: Mapping[str, str] | None = None, label_of: Mapping[str, str] | None = None) -> list[str]:
    """The report's lines linking one figure per method (default: every stored one) whose harness cell ran
    (``sweep_of``: method -> the sweep holding its harness row, scripted user; ``label_of``: method -> what that
    row is, in the legend and the caption: a row that lacks some of the reference's knobs says which)."""
    md: list[str] = []
    for m in methods if methods is not None else reference_methods():
        name = (sweep_of or {}).get(m)
        row = next((r for r in rows.get(name, []) if r["user"] == "scripted"), None) if name else None
        if row is None or not any(h.get("days") for h in row["households"].values()):
            continue
        label = (label_of or {}).get(m, "ours (preset=harness)")
        fig = window_figure(m, row["households"], out / "figures" / f"windows_{m}.png", label=label)
        md += [f"![{m} per window against the reference](figures/{fig.name})", "", f"*{m}*: {label}.", ""]
        runs = [(int(r.get("seed", 0)), h, our_series(res)) for r in rows.get(name, []) + rows.get(name + "__seeds", [])
                if r["user"] == "scripted" for h, res in r["households"].items()
                if h in reference_windows()["methods"][m]]
        line = flood_line(m, runs)
        if line:
            md += [line, ""]
    if md:
        md = ["### Window by window against the reference (harness rows, scripted user)", "",
              "Net saved and perturbed per 5-day window, ours beside the reference's `results_final` counts "
              "(stored in the package: `initiative/experiments/data/reference_windows.json`).", ""] + md
    return md


__all__ = ["reference_windows", "reference_series", "our_series", "window_figure", "window_section", "flood_start",
           "flood_line"]
