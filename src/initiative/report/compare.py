"""``initiative compare``: several runs side by side, with bootstrap confidence intervals, and a figure.

Intervals: a bootstrap over the evaluated days, stratified by household. Each replicate draws every
household's evaluated days with replacement, pools their counts into the household's figures (as
``results.json`` does) and averages the households. Households are held fixed, because a benchmark's
households are a fixed set (three for HOMER+) -- too few for an interval over households to say much (a
t-interval with 2 degrees of freedom is ±4.3 standard errors) -- while days are many and are what a second
run on the same homes would draw anew. So an interval says how much a figure owes to which days happened
to be scored, not how it would change in other homes.

Runs on the same households and days are also compared *paired*: the difference to the first run is
bootstrapped with the same days drawn for both, which removes the day-to-day variation they share.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from ..errors import UsageError
from ..metrics import ledger_terms
from ..sim.protocols import protocol_of
from .results import Results, read_results

METRICS = (("net_saved_pct", "Net saved (%) ↑", True), ("perturbed_pct", "Perturbed (%) ↓", True),
           ("f1", "F1 ↑", False))
RESAMPLES = 2000  # percentile intervals settle to ±0.1 point by ~1000 replicates on HOMER+'s 70 days
LEVEL = 0.95


# the counts either protocol's figures need (net: baseline, skipped, as_is, corrected, undo; the paper
# protocol's effort ledger: its per-line outcomes, undo and redirected); a count a run lacks is 0
COUNT_COLUMNS = ("baseline", "skipped", "as_is", "corrected", "undo", "redirected", "skipped_repeated",
                 "corrected_repeated", "corrected_despite_correct", "done_as_is", "done_early", "accepted")


def pooled(c: np.ndarray, paper: bool = False) -> dict[str, np.ndarray]:
    """Headline figures from summed counts (columns: COUNT_COLUMNS), under the net protocol or the paper one.

    The same ratios as metrics.figures, on arrays (a zero denominator gives 0, as there).
    """
    t = ledger_terms({k: c[..., i].astype(float) for i, k in enumerate(COUNT_COLUMNS)}, paper=paper)

    def ratio(a, b):
        return np.divide(a, b, out=np.zeros_like(a, dtype=float), where=b != 0)

    tp, fp, fn = t["tp"], t["fp"], t["fn"]
    if paper:
        f1 = ratio(2 * tp, 2 * tp + fp + fn)
    else:
        p, r = ratio(tp, tp + fp), ratio(tp, tp + fn)
        f1 = ratio(2 * p * r, p + r)
    return {"net_saved_pct": 100.0 * ratio(t["saved"], t["base"]), "perturbed_pct": 100.0 * ratio(t["hard"], t["base"]),
            "f1": f1}


def is_paper(r: Results) -> bool:
    """Whether a run's counts are the paper protocol's (per-line outcomes, effort ledger)."""
    return any("done_as_is" in (h.get("counts") or {}) for h in r["households"].values())


def day_counts(h: dict) -> tuple[list[int], np.ndarray]:
    """A household's evaluated day indices and their counts (one row per day, COUNT_COLUMNS)."""
    days = [d for d in h.get("days", []) if d.get("evaluated")]
    return [d["day"] for d in days], np.array([[d["counts"].get(k, 0) for k in COUNT_COLUMNS] for d in days],
                                                dtype=float).reshape(len(days), len(COUNT_COLUMNS))


@dataclass
class Estimate:
    value: float
    lo: float | None = None
    hi: float | None = None

    def text(self, pct: bool, signed: bool = False) -> str:
        f = (lambda x: f"{x:+.1f}" if signed else f"{x:.1f}") if pct else (lambda x: f"{x:+.3f}" if signed else f"{x:.3f}")
        if self.lo is None:
            return f(self.value)
        star = "*" if signed and (self.lo > 0 or self.hi < 0) else ""
        return f"{f(self.value)} [{f(self.lo)}, {f(self.hi)}]{star}"


@dataclass
class Comparison:
    """Everything ``initiative compare`` prints and draws."""

    labels: list[str]
    runs: list[Results]
    households: list[str]  # union, in first-seen order
    # estimates[run][metric][household or "mean"]
    estimates: list[dict[str, dict[str, Estimate]]]
    # diffs[run - 1][metric][household or "mean"]: run minus the first run, paired (None when not comparable)
    diffs: list[dict[str, dict[str, Estimate]] | None]
    warnings: list[str] = field(default_factory=list)
    resamples: int = RESAMPLES
    level: float = LEVEL


def _interval(samples: np.ndarray, level: float) -> tuple[float, float]:
    a = (1.0 - level) / 2.0
    lo, hi = np.quantile(samples, [a, 1.0 - a])
    return float(lo), float(hi)


def _boot(counts: dict[str, np.ndarray], idx: dict[str, np.ndarray], paper: bool = False
          ) -> dict[str, dict[str, np.ndarray]]:
    """Replicated figures per household (and their mean) for the drawn day indices."""
    out: dict[str, dict[str, np.ndarray]] = {}
    for key, c in counts.items():
        out[key] = pooled(c[idx[key]].sum(axis=1), paper)
    if out:
        out["mean"] = {m: np.mean([out[k][m] for k in counts], axis=0) for m, _, _ in METRICS}
    return out


def _labels(paths: Sequence[str], runs: Sequence[Results], labels: Sequence[str] | None) -> list[str]:
    if labels:
        if len(labels) != len(runs):
            raise UsageError(f"--labels has {len(labels)} names for {len(runs)} runs")
        return list(labels)
    names = [(r.path.name if r.path is not None else str(p)) or str(p) for p, r in zip(paths, runs)]
    if len(set(names)) < len(names):
        names = [f"{n}#{i + 1}" for i, n in enumerate(names)]
    return names


def differences(labels: Sequence[str], runs: Sequence[Results]) -> list[str]:
    """A line for each way the runs are not on the same footing (households, days, protocol, ...)."""
    out = []

    def describe(what: str, values: list, fmt=lambda v: str(v)) -> None:
        if any(v != values[0] for v in values[1:]):
            out.append(f"runs differ in {what}: " + "; ".join(f"{lab} {fmt(v)}" for lab, v in zip(labels, values)))

    describe("households", [r.household_keys for r in runs], lambda v: ",".join(v))
    if out:
        out[-1] += " (each run's mean is over its own households; a difference's, over those both have)"
    # the protocol is the run's top-level field (a closed-loop config has none; an offline one says "offline")
    describe("protocol", [protocol_of(r).name for r in runs])
    common = set.intersection(*[set(r.household_keys) for r in runs])
    for key in sorted(common, key=runs[0].household_keys.index):
        describe(f"evaluated days of household {key}", [day_counts(r["households"][key])[0] for r in runs],
                 lambda v: f"{len(v)} days ({v[0]}..{v[-1]})" if v else "none")
        describe(f"data of household {key}", [r["households"][key].get("data_version") for r in runs])
    describe("user", [r.config.get("user") for r in runs])
    describe("loop settings", [r.config.get("loop") for r in runs],
             lambda v: ",".join(f"{k}={x}" for k, x in (v or {}).items()))
    return out


def compare(paths: Sequence[str | os.PathLike], labels: Sequence[str] | None = None, resamples: int = RESAMPLES,
            level: float = LEVEL, seed: int = 0) -> Comparison:
    """Read the runs and compute every estimate (see the module docstring for the intervals)."""
    if len(paths) < 1:
        raise UsageError("compare needs at least one RUN_DIR")
    if resamples < 0:
        raise UsageError(f"--resamples {resamples}: must be >= 0 (0: no intervals)")
    if not 0.0 < level < 1.0:
        raise UsageError(f"--level {level}: must be between 0 and 1, e.g. 0.95")
    runs = [read_results(p) for p in paths]
    labels = _labels([str(p) for p in paths], runs, labels)
    households: list[str] = []
    for r in runs:
        households += [k for k in r.household_keys if k not in households]
    rng = np.random.default_rng(seed)
    estimates = []
    for r in runs:
        counts = {k: day_counts(h)[1] for k, h in r["households"].items()}
        est: dict[str, dict[str, Estimate]] = {m: {} for m, _, _ in METRICS}
        boot = None
        if resamples and all(len(c) for c in counts.values()):
            idx = {k: rng.integers(0, len(c), size=(resamples, len(c))) for k, c in counts.items()}
            boot = _boot(counts, idx, is_paper(r))
        for m, _, _ in METRICS:
            for k, h in r["households"].items():
                est[m][k] = Estimate(float(h[m]), *(_interval(boot[k][m], level) if boot else (None, None)))
            est[m]["mean"] = Estimate(float(r.summary[m]["mean"]),
                                      *(_interval(boot["mean"][m], level) if boot else (None, None)))
        estimates.append(est)
    diffs: list[dict[str, dict[str, Estimate]] | None] = []
    base = runs[0]
    for r in runs[1:]:
        diffs.append(_paired(base, r, resamples, level, rng))
    return Comparison(labels, runs, households, estimates, diffs, differences(labels, runs), resamples, level)


def _paired(a: Results, b: Results, resamples: int, level: float, rng) -> dict[str, dict[str, Estimate]] | None:
    """b minus a on the households and evaluated days both have; the same days drawn for both."""
    keys = [k for k in a.household_keys if k in b["households"]]
    ca, cb = {}, {}
    for k in keys:
        da, xa = day_counts(a["households"][k])
        db, xb = day_counts(b["households"][k])
        common = sorted(set(da) & set(db))
        if not common:
            continue
        ca[k] = xa[[da.index(d) for d in common]]
        cb[k] = xb[[db.index(d) for d in common]]
    if not ca:
        return None
    whole = {k: np.zeros((1, len(c)), dtype=int) + np.arange(len(c)) for k, c in ca.items()}
    qa, qb = is_paper(a), is_paper(b)
    pa, pb = _boot(ca, whole, qa), _boot(cb, whole, qb)
    ba = bb = None
    if resamples:
        idx = {k: rng.integers(0, len(c), size=(resamples, len(c))) for k, c in ca.items()}
        ba, bb = _boot(ca, idx, qa), _boot(cb, idx, qb)
    out: dict[str, dict[str, Estimate]] = {m: {} for m, _, _ in METRICS}
    for m, _, _ in METRICS:
        for k in [*ca, "mean"]:
            ci = _interval(bb[k][m] - ba[k][m], level) if ba else (None, None)
            out[m][k] = Estimate(float(pb[k][m][0] - pa[k][m][0]), *ci)
    return out


def table(cmp: Comparison) -> str:
    """Rows: metric × household (and mean); columns: the runs, then each run minus the first."""
    from ..experiments.tables import markdown_table

    pct_level = f"{100 * cmp.level:g}%"
    header = ["Metric", "Household", *[f"{lab}" for lab in cmp.labels],
              *[f"{lab} − {cmp.labels[0]}" for lab in cmp.labels[1:]]]
    rows = []
    for m, name, pct in METRICS:
        for n, k in enumerate([*cmp.households, "mean"]):
            cells = [name if n == 0 else "", k]
            for est in cmp.estimates:
                e = est[m].get(k)
                cells.append(e.text(pct) if e else "—")
            for d in cmp.diffs:
                e = d[m].get(k) if d else None
                cells.append(e.text(pct, signed=True) if e else "—")
            rows.append(cells)
    out = markdown_table(header, rows)
    if cmp.resamples:
        out += (f"\n[lo, hi]: {pct_level} bootstrap interval over the evaluated days, households held fixed "
                f"({cmp.resamples} resamples); differences paired on the days both runs scored; "
                "* the interval excludes 0. mean: across households.")
    return out


def figure(cmp: Comparison, path: str | os.PathLike) -> Path:
    """Three panels (net saved, perturbed, F1): bars per household and the mean, one colour per run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..atomic import atomic_save

    groups = [*cmp.households, "mean"]
    n = len(cmp.runs)
    width = 0.8 / n
    colors = plt.get_cmap("tab10").colors
    fig, axes = plt.subplots(1, 3, figsize=(4.0 * 3, 3.8), dpi=110)
    for ax, (m, name, _pct) in zip(axes, METRICS):
        for i, (lab, est) in enumerate(zip(cmp.labels, cmp.estimates)):
            xs, ys, lo, hi = [], [], [], []
            for g, k in enumerate(groups):
                e = est[m].get(k)
                if e is None:
                    continue
                xs.append(g - 0.4 + width * (i + 0.5))
                ys.append(e.value)
                # a percentile interval can miss the point by a hair (a ratio of sums): whiskers never negative
                lo.append(max(0.0, e.value - e.lo) if e.lo is not None else 0.0)
                hi.append(max(0.0, e.hi - e.value) if e.hi is not None else 0.0)
            ax.bar(xs, ys, width=width * 0.92, color=colors[i % len(colors)], label=lab,
                   yerr=[lo, hi] if cmp.resamples else None, capsize=3, error_kw=dict(lw=1))
        ax.set_xticks(range(len(groups)))
        ax.set_xticklabels(groups)
        ax.set_title(name, fontsize=10)
        ax.grid(axis="y", alpha=0.3)
        ax.axvline(len(groups) - 1.5, color="#999999", lw=0.8, ls=":")
    handles, names = axes[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=min(n, 5), fontsize=9,
               frameon=False)
    sub = (f"bars: pooled over evaluated days; whiskers: {100 * cmp.level:g}% bootstrap interval over days"
           if cmp.resamples else "bars: pooled over evaluated days")
    fig.suptitle(sub, fontsize=9)
    fig.tight_layout()
    path = Path(path)
    if path.is_dir():
        raise UsageError(f"--out {path}: is a directory; give a file name such as {path / 'compare.png'}")
    if not path.parent.is_dir():
        raise UsageError(f"--out {path}: folder {path.parent} does not exist")
    try:
        atomic_save(path, lambda tmp: fig.savefig(tmp, bbox_inches="tight"))
    finally:
        plt.close(fig)
    return path
