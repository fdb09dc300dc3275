"""Seeds as an axis of every closed-loop figure: which runs a seed moves, and the spread over seeds.

A learned robot's figure moves with its seed (and between machines: floating point differs between CPUs and
libraries and the closed loop amplifies it, issue 36), so a table that prints one run per cell cannot tell a
1-point difference between two methods from noise. The summaries here give, per figure, the mean over seeds of
the across-household mean, its sd over seeds, and a 95 % interval from the *stratified bootstrap* of the
``rliable`` practice (Agarwal et al., 2021): the seeds are resampled with replacement within each household
(the strata) and the statistic is the mean over households of the per-household seed means.
``scipy.stats.bootstrap`` with one sample per household and ``paired=False`` is exactly that resampling (each
sample resampled independently), so the library does it; the generator is fixed (``BOOTSTRAP_SEED``) so the
interval is the same on every run.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from ..errors import UsageError
from ..metrics import HEADLINE, fmt_pm

BOOTSTRAP_SEED = 0
BOOTSTRAP_RESAMPLES = 2000
LEVEL = 0.95
MAX_SEEDS = 1000
def is_learned(robot: str) -> bool:
    """Whether ``robot``'s figures depend on its seed: its spec's ``seed_dependent`` (the time-of-day Markov chain
    and FreMEn learn by counting, without a random draw: their cells reproduce exactly on another machine, so they
    run once). An unknown (``module:factory``) robot may draw: treated as seeded."""
    from ..robots import canonical
    from ..robots.spec import robot_spec

    spec = robot_spec(canonical(robot))
    return spec.seed_dependent if spec is not None else True


def user_is_stochastic(user: str, options: Mapping[str, Any] | None = None) -> bool:
    """Whether the user model draws from the loop's seeded generator (the adaptive user's ``noise``, LLM users)."""
    options = options or {}
    if user == "scripted":
        return False
    if user == "adaptive":
        try:
            return float(options.get("noise", 0.0)) > 0.0
        except (TypeError, ValueError):
            return True
    return True


def seed_record(robot: str, user: str, user_options: Mapping[str, Any] | None, seed: int) -> dict:
    """The seeds a run used, recorded separately: the robot's, and the user's where the user draws (else None)."""
    return {"robot": int(seed), "user": int(seed) if user_is_stochastic(user, user_options) else None,
            "robot_learned": is_learned(robot)}


def parse_seed_list(text: str, option: str = "--seed") -> list[int]:
    """``"3"``, ``"0,1,2"``, ``"0-4"`` or a mix -> distinct seeds in the order given (at most MAX_SEEDS)."""
    seeds: dict[int, None] = {}
    for part in str(text).split(","):
        part = part.strip()
        lo, sep, hi = part.partition("-")
        try:
            rng = range(int(lo), int(hi) + 1) if sep else [int(lo)]
        except ValueError:
            raise UsageError(f"{option} {text!r}: {part!r} is not a seed (give e.g. 0, 0,1,2 or 0-4)") from None
        if not rng:
            raise UsageError(f"{option} {text!r}: the range {part!r} is empty")
        if min(rng) < 0 or max(rng) >= 2**63:
            raise UsageError(f"{option} {text!r}: seeds must be integers in 0 .. 2**63-1")
        seeds.update(dict.fromkeys(rng))
        if len(seeds) > MAX_SEEDS:
            raise UsageError(f"{option} {text!r}: more than {MAX_SEEDS} seeds")
    return list(seeds)


def resolve_seeds(seed: Sequence[int] | int | None, n_seeds: int | None) -> list[int]:
    """``--seeds N`` (seeds 0 .. N-1) or ``--seed LIST``; both at once only when they agree on the count."""
    listed = [seed] if isinstance(seed, int) else list(seed or [0])
    if n_seeds is None:
        return listed
    if isinstance(n_seeds, bool) or not isinstance(n_seeds, int) or not 1 <= n_seeds <= MAX_SEEDS:
        raise UsageError(f"--seeds {n_seeds!r}: must be an integer in 1..{MAX_SEEDS} (the number of seeds)")
    if len(listed) > 1:
        raise UsageError("--seeds N and a list --seed A,B,... name the seeds twice: give one of them")
    first = listed[0]
    return list(range(first, first + n_seeds))


# ---------------------------------------------------------------------------------------------------------
# the spread over seeds


def interval(per_household: Mapping[str, Sequence[float]], level: float = LEVEL) -> tuple[float, float]:
    """The stratified-bootstrap ``level`` interval of the mean over households of the per-household seed means.

    One seed per household leaves nothing to resample: the interval is the point itself (a deterministic robot).
    """
    samples = [np.asarray(v, dtype=float) for v in per_household.values() if len(v)]
    if not samples:
        return (float("nan"), float("nan"))
    point = float(np.mean([s.mean() for s in samples]))
    if any(len(s) < 2 for s in samples) or all(np.ptp(s) == 0 for s in samples):
        return (point, point)  # a household with one seed has nothing to resample
    from scipy.stats import bootstrap

    def statistic(*xs, axis=-1):
        return np.mean([np.mean(x, axis=axis) for x in xs], axis=0)

    res = bootstrap(tuple(samples), statistic, paired=False, vectorized=True, n_resamples=BOOTSTRAP_RESAMPLES,
                    confidence_level=level, method="percentile", rng=np.random.default_rng(BOOTSTRAP_SEED))
    lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
    return (min(lo, point), max(hi, point))


def summarize_seeds(per_seed: Mapping[int, Mapping[str, Mapping[str, Any]]], keys: Sequence[str] = HEADLINE) -> dict:
    """``{seed: {household: figures}}`` -> per figure: mean over seeds of the across-household mean, sd over seeds
    (sample sd; 0 for one seed), the seeds' means, their range, and the 95 % stratified-bootstrap interval."""
    seeds = sorted(per_seed)
    households = sorted({h for s in seeds for h in per_seed[s]})
    out: dict[str, Any] = {"seeds": seeds, "households": households, "n_seeds": len(seeds)}
    for k in keys:
        means = [float(np.mean([float(per_seed[s][h][k]) for h in per_seed[s]])) for s in seeds]
        by_h = {h: [float(per_seed[s][h][k]) for s in seeds if h in per_seed[s]] for h in households}
        lo, hi = interval(by_h)
        out[k] = {"mean": float(np.mean(means)), "sd": float(np.std(means, ddof=1)) if len(means) > 1 else 0.0,
                  "seed_means": means, "min": min(means), "max": max(means), "ci95": [lo, hi]}
    out["interval"] = ("stratified bootstrap over households and seeds (seeds resampled within each household), "
                       f"{BOOTSTRAP_RESAMPLES} resamples, percentile {LEVEL:.0%}, generator seed {BOOTSTRAP_SEED}")
    return out


def fmt_seeds(s: Mapping[str, Any], pct: bool) -> str:
    """``mean ± sd [lo, hi]`` as the tables print a figure over seeds."""
    d = 1 if pct else 3
    lo, hi = s["ci95"]
    return f"{fmt_pm(s['mean'], s['sd'], pct)} [{lo:.{d}f}, {hi:.{d}f}]"


COLUMNS = (("net_saved_pct", "Net Saved (%)", True), ("perturbed_pct", "Perturbed (%)", True), ("f1", "F1", False))


def seeds_table(rows: Iterable[tuple[str, Mapping[str, Any], bool]]) -> str:
    """A markdown table of ``(label, summarize_seeds(...), learned)`` rows."""
    from .tables import markdown_table

    body = []
    for label, s, learned in rows:
        body.append([label, f"{s['n_seeds']}" + ("" if learned else " (deterministic)"),
                     *[fmt_seeds(s[k], pct) for k, _, pct in COLUMNS]])
    header = ["method", "seeds", *[f"{name}: mean ± sd over seeds [95 % interval]" for _, name, pct in COLUMNS]]
    return markdown_table(header, body)


# ---------------------------------------------------------------------------------------------------------
# several seeds of one `initiative run`


def run_seeds(spec, seeds: Sequence[int], progress: bool = True) -> dict[int, dict]:
    """``runner.run`` once per seed (the loop's seed: the robot's and, for a stochastic user, the user's)."""
    from dataclasses import replace

    from .runner import run

    out = {}
    for s in seeds:
        one = replace(spec, loop=replace(spec.loop, seed=int(s)))
        out[int(s)] = run(one, progress=progress)
    return out


def seed_dir(out: str | os.PathLike, seed: int) -> Path:
    """Where one seed's results.json goes in a run of several seeds (as ``evaluate-offline --seeds``)."""
    return Path(out) / f"seed-{int(seed)}"


def write_seeds_summary(per_seed: Mapping[int, dict], out: str | os.PathLike) -> tuple[Path, dict]:
    """``OUT/summary.json``: the spread over households x seeds of a run of several seeds."""
    from ..atomic import atomic_write

    first = per_seed[min(per_seed)]
    figures = {s: {h: v for h, v in r["households"].items()} for s, r in per_seed.items()}
    cfg = dict(first["config"])
    summary = {
        "config": {k: v for k, v in cfg.items()},
        "robot_learned": is_learned(cfg["robot"]),
        "user_stochastic": user_is_stochastic(cfg["user"], cfg.get("user_options")),
        "code_version": first.get("code_version"), "data_version": first.get("data_version"),
        "runs": {str(s): f"{seed_dir('.', s).name}/results.json" for s in sorted(per_seed)},
        "summary": summarize_seeds(figures),
    }
    path = atomic_write(Path(out) / "summary.json", json.dumps(summary, indent=1) + "\n")
    return path, summary


# ---------------------------------------------------------------------------------------------------------
# the reproduce's headline tables over seeds

# a headline table over seeds is (title -> (sweep names, user)); which tables those are is the reproduce plan's
# (experiments/reproduce/plan.py SEED_TABLES), so that choosing them does not change this module, which every cell
# imports; a sweep NAME's extra seeds are the sweep NAME__seeds
SeedTables = Mapping[str, tuple[tuple[str, ...], str]]
SEED_SUFFIX = "__seeds"


def add_seed_sweeps(sweeps: dict, n_seeds: int, tables: SeedTables) -> list[str]:
    """Add, for each sweep of the headline ``tables``, a sweep of its learned robots (all robots with a stochastic user) on seeds
    1 .. n_seeds-1 (seed 0 is the sweep itself, so its cells and ids stay as they were); return their names."""
    from dataclasses import replace

    added = []
    if n_seeds <= 1:
        return added
    names = sorted({n for names, _ in tables.values() for n in names})
    for name in names:
        cfg = sweeps.get(name)
        if cfg is None:
            continue
        stochastic = any(user_is_stochastic(u, cfg.user_options) for u in cfg.users)
        robots = [r for r in cfg.robots if stochastic or is_learned(r)]
        if robots:
            sweeps[name + SEED_SUFFIX] = replace(cfg, name=name + SEED_SUFFIX, robots=robots,
                                                 seeds=list(range(1, n_seeds)), keep_days=[])
            added.append(name + SEED_SUFFIX)
    return added


def spread_tables(rows: Mapping[str, list[dict]], label: Callable[[dict], str], tables: SeedTables) -> dict:
    """Per headline table (``tables``; ``label`` names a row's method, as the caller's tables name it): per method, ``summarize_seeds`` over the seeds its cells ran with."""
    out: dict = {}
    for title, (sweeps, user) in tables.items():
        methods: dict[str, dict] = {}
        for sweep in sweeps:
            for r in [*rows.get(sweep, []), *rows.get(sweep + SEED_SUFFIX, [])]:
                if r["user"] != user:
                    continue
                key = json.dumps([r["robot"], r["robot_options"]], sort_keys=True)
                m = methods.setdefault(key, {"robot": r["robot"], "robot_options": r["robot_options"],
                                             "label": label(r), "per_seed": {}})
                m["per_seed"][int(r["seed"])] = r["households"]
        if methods:
            out[title] = {m["label"]: {"robot": m["robot"], "robot_options": m["robot_options"],
                                       "learned": is_learned(m["robot"]),
                                       **summarize_seeds(m["per_seed"])} for m in methods.values()}
    return out


def spread_markdown(tables: Mapping[str, Mapping[str, dict]], n_seeds: int) -> list[str]:
    """The report's section: each headline table over seeds, how far each method's seed spread reaches, and
    which differences between methods lie outside it (their 95 % intervals do not overlap)."""
    if not tables:
        return []
    md = [f"### The headline tables over seeds (learned robots {n_seeds} seed(s), deterministic robots once)", "",
          "Mean ± sample sd over seeds of the across-household mean, and its 95 % interval (stratified bootstrap "
          "over households and seeds, experiments/seeds.py); a deterministic robot runs once (its figures do not "
          "depend on the seed). The single-run tables above are seed 0.", ""]
    for title, methods in tables.items():
        md += [f"**{title}**", "", seeds_table([(label, s, s["learned"]) for label, s in methods.items()]), ""]
        reach = [f"{label} {s['net_saved_pct']['max'] - s['net_saved_pct']['min']:.1f} net saved / "
                 f"{s['perturbed_pct']['max'] - s['perturbed_pct']['min']:.1f} perturbed"
                 for label, s in methods.items() if s["learned"] and s["n_seeds"] > 1]
        if reach:
            md += ["How far the seed spread reaches (max − min of the seeds' across-household means, points): "
                   + "; ".join(reach) + ".", ""]
        md += differences(methods) + [""]
    return md


def differences(methods: Mapping[str, dict], key: str = "net_saved_pct") -> list[str]:
    """Each pair of methods: the difference of their means, and whether it lies outside the seed spread."""
    labels = sorted(methods, key=lambda m: -methods[m][key]["mean"])
    outside, inside = [], []
    for i, a in enumerate(labels):
        for b in labels[i + 1:]:
            sa, sb = methods[a][key], methods[b][key]
            d = sa["mean"] - sb["mean"]
            text = f"{a} − {b} {d:+.1f}"
            (outside if sa["ci95"][0] > sb["ci95"][1] else inside).append(text)
    name = {"net_saved_pct": "net saved"}.get(key, key)
    out = [f"Differences in {name} outside the seed spread (95 % intervals apart): "
           + ("; ".join(outside) if outside else "none") + "."]
    if inside:
        out.append(f"Within it (intervals overlap; not told apart by these seeds): {'; '.join(inside)}.")
    return out


def estimate_seconds(records: Mapping[str, dict], base_cells: Iterable[dict], extra_cells: Iterable[dict]) -> float:
    """Worker seconds the extra seeds' cells will take, from the same cells' seed-0 times where they ran
    (a cell's cost hardly depends on its seed); 0 where no seed-0 time is known."""
    def key(c: dict) -> str:
        return json.dumps({k: c[k] for k in ("robot", "user", "household", "robot_options", "user_options", "days")}
                          | {"loop": {k: v for k, v in c["loop"].items() if k != "seed"}}, sort_keys=True, default=str)

    t0 = {key(c): float(records[c["id"]].get("wall_seconds") or 0.0) for c in base_cells if c["id"] in records}
    return sum(t0.get(key(c), 0.0) for c in extra_cells if c["id"] not in records)


def seed_groups(rows: Iterable[dict]) -> list[dict]:
    """Sweep rows (experiments/sweep.group_results) that differ only by seed, grouped: per group its robot, user,
    options, loop (without the seed) and ``summarize_seeds`` over the seeds it ran with."""
    groups: dict[str, dict] = {}
    for r in rows:
        loop = {k: v for k, v in (r["loop"] or {}).items() if k != "seed"}
        key = json.dumps([r["robot"], r["user"], r["robot_options"], r["user_options"], loop, r["days"]],
                         sort_keys=True, default=str)
        g = groups.setdefault(key, {"robot": r["robot"], "user": r["user"], "robot_options": r["robot_options"],
                                    "user_options": r["user_options"], "loop": loop, "days": r["days"],
                                    "per_seed": {}})
        g["per_seed"][int(r["seed"])] = r["households"]
    out = []
    for g in groups.values():
        per_seed = g.pop("per_seed")
        out.append({**g, "learned": is_learned(g["robot"]),
                    "user_stochastic": user_is_stochastic(g["user"], g["user_options"]),
                    "summary": summarize_seeds(per_seed)})
    return out


def write_sweep_seeds(rows: Iterable[dict], out: str | os.PathLike) -> tuple[Path, str]:
    """A sweep over several seeds: ``OUT/summary.json`` (per group the spread over households x seeds) and the
    markdown table it prints."""
    from ..atomic import atomic_write
    from .tables import markdown_table

    groups = seed_groups(rows)
    varying = sorted({k for g in groups for k in g["robot_options"]})
    body = []
    for g in groups:
        s = g["summary"]
        body.append([g["robot"], g["user"], *[str(g["robot_options"].get(k, "")) for k in varying],
                     str(s["n_seeds"]) + ("" if g["learned"] or g["user_stochastic"] else " (deterministic)"),
                     *[fmt_seeds(s[k], pct) for k, _, pct in COLUMNS]])
    header = ["robot", "user", *varying, "seeds",
              *[f"{name}: mean ± sd over seeds [95 %]" for _, name, _ in COLUMNS]]
    path = atomic_write(Path(out) / "summary.json", json.dumps({"groups": groups}, indent=1, default=str) + "\n")
    return path, markdown_table(header, body)
