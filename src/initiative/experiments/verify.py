"""``initiative reproduce --verify``: rerun published cells here and compare them with results.csv.

A deterministic robot (with a user that draws nothing) must give the published figures exactly (to the six
significant digits results.csv keeps). A learned robot's figures move between machines (floating point differs
between CPUs and libraries, and the closed loop amplifies it; issue 36): a rerun elsewhere is another draw from
the distribution that the published seeds sample. So each of its figures is judged against the 95 % *prediction
interval* of one new draw from the published seeds of that household (``EXPERIMENT`` and ``EXPERIMENT__seeds``
rows): ``mean ± t(n−1, 0.975) · sd · sqrt(1 + 1/n)``. At that level one figure in twenty of a correct
reproduction falls outside by chance, so the verdict allows the misses a binomial count of such chances
explains (:func:`allowed_misses`: exceeded with probability at most 1 %); every deterministic miss fails it.
Where results.csv has no other seed for a cell (a chain step, Table III), its figure is judged by the same
rule with the seed spread of its robot's published multi-seed cells under the same protocol and user: the pooled
within-cell sd ``s`` over ``df`` degrees of freedom (:func:`pooled_spreads`), and the interval of the difference
of two single draws, ``published ± t(df, 0.975) · s · sqrt(2)``; those figures count with the others in the
binomial allowance. Only where no such pool exists (a robot published at one seed only) does the fixed
tolerance ``FALLBACK`` apply, rounded up from the largest cross-machine differences issue 36 lists for one
household at one seed (1.0 point of net saved, 2.4 of perturbed).
"""

from __future__ import annotations

import csv
import json
import sys
import tempfile
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..errors import UsageError
from .chain import PROBES
from .seeds import SEED_SUFFIX, is_learned, user_is_stochastic

METRICS = (("net_saved_pct", 1), ("perturbed_pct", 1), ("f1", 3))
FALLBACK = {"net_saved_pct": 2.0, "perturbed_pct": 3.0, "f1": 0.03}
LEVEL = 0.95  # the prediction interval of one learned figure
FALSE_ALARM = 0.01  # the chance that a correct reproduction's learned misses exceed allowed_misses
# the CI subset: the Oracle under both protocols, Markov and one GAP cell (net protocol: figures that the
# paper protocol's observation changes leave as they are), household A; about 2-3 min on 2 cores
CI_CELLS = ("paper_table2:oracle:scripted:A", "paper_table2:oracle:adaptive:A", "table2:oracle:scripted:A",
            "table2:markov:scripted:A", "table2:gap:scripted:A")


def read_published(path: str | Path) -> list[dict]:
    p = Path(path)
    try:
        rows = list(csv.DictReader(p.open(encoding="utf-8")))
    except OSError as exc:
        raise UsageError(f"--against {p}: cannot read ({exc.strerror or exc})") from None
    need = {"experiment", "robot", "user", "robot_options", "household", *(m for m, _ in METRICS)}
    if not rows or not need <= set(rows[0]):
        raise UsageError(f"--against {p}: not a reproduce results.csv (needs columns {', '.join(sorted(need))})")
    for r in rows:
        r["seed"] = int(r.get("seed") or 0)
        try:
            r["robot_options"] = json.loads(r["robot_options"])
        except ValueError:
            raise UsageError(f"--against {p}: robot_options {r['robot_options']!r} is not JSON") from None
    return rows


def select(rows: list[dict], subset: str | None) -> list[dict]:
    """The seed-0 household rows that ``subset`` names (EXPERIMENT[:ROBOT[:USER[:HOUSEHOLD]]], or ``ci``)."""
    base = [r for r in rows if r["household"] != "mean" and r["seed"] == 0
            and not r["experiment"].endswith(SEED_SUFFIX)]
    if not subset:
        return base
    parts = CI_CELLS if subset.strip() == "ci" else [s.strip() for s in subset.split(",") if s.strip()]
    out: list[dict] = []
    for sel in parts:
        f = sel.split(":")
        if len(f) > 4:
            raise UsageError(f"--cells {sel!r}: give EXPERIMENT[:ROBOT[:USER[:HOUSEHOLD]]]")
        hit = [r for r in base if all(v in ("", "*") or r[k] == v
                                      for k, v in zip(("experiment", "robot", "user", "household"), f))]
        if not hit:
            raise UsageError(f"--cells {sel!r}: no such cell in the published results.csv")
        out += [r for r in hit if r not in out]
    return out


def published_seeds(rows: list[dict], r: dict) -> dict[int, dict]:
    """Every published seed of the cell ``r`` (its experiment and EXPERIMENT__seeds): seed -> row."""
    same = lambda x: (x["experiment"] in (r["experiment"], r["experiment"] + SEED_SUFFIX)  # noqa: E731
                      and x["robot"] == r["robot"] and x["user"] == r["user"] and x["household"] == r["household"]
                      and x["robot_options"] == r["robot_options"])
    return {x["seed"]: x for x in rows if same(x)}


def prediction_interval(values: list[float], level: float = LEVEL) -> tuple[float, float]:
    """Where one more draw from the distribution that ``values`` sample falls with probability ``level``
    (normal model, unknown variance: Student's t with n − 1 degrees of freedom)."""
    from scipy.stats import t

    v = np.asarray(values, dtype=float)
    n = len(v)
    half = float(t.ppf(0.5 + level / 2, n - 1)) * float(v.std(ddof=1)) * float(np.sqrt(1 + 1 / n))
    return float(v.mean()) - half, float(v.mean()) + half


def allowed_misses(tests: int, level: float = LEVEL, false_alarm: float = FALSE_ALARM) -> int:
    """The most learned figures outside their prediction intervals that a correct reproduction of ``tests``
    figures shows by chance: the smallest k with P(Binomial(tests, 1 − level) > k) <= ``false_alarm``."""
    from scipy.stats import binom

    if tests <= 0:
        return 0
    return int(binom.ppf(1 - false_alarm, tests, 1 - level))


# a diagnostic variant of a robot (the measured chain's probe steps) -> the robot it varies
_PROBE_METHOD = {robot: method for method, steps in PROBES.items() for _slug, _label, robot, _opts in steps}


def _pool_key(r: dict, protocol_of: Callable[[str], str | None]) -> tuple[str, str, str | None]:
    """Which cells share a seed spread: the robot (a probe counts as the robot it varies), the user and the
    protocol the experiment ran under (``Plan.protocol_of``)."""
    return _PROBE_METHOD.get(r["robot"], r["robot"]), r["user"], protocol_of(r["experiment"])


def pooled_spreads(rows: list[dict], protocol_of: Callable[[str], str | None]
                   ) -> dict[tuple[str, str, str | None], dict[str, tuple[float, int]]]:
    """Per robot, user and protocol: each metric's pooled within-cell sd over the published cells that have
    two or more seeds, with its degrees of freedom (the sum of n − 1): ``key -> {metric: (sd, df)}``."""
    cells: dict[tuple, list[dict]] = {}
    for r in rows:
        if r["household"] == "mean":
            continue
        exp = r["experiment"].removesuffix(SEED_SUFFIX)
        key = (exp, r["robot"], r["user"], json.dumps(r["robot_options"], sort_keys=True), r["household"])
        cells.setdefault(key, []).append({**r, "experiment": exp})
    sums: dict[tuple, dict[str, list[float]]] = {}
    for group in cells.values():
        if len(group) < 2:
            continue
        acc = sums.setdefault(_pool_key(group[0], protocol_of), {m: [0.0, 0] for m, _ in METRICS})
        for m, _ in METRICS:
            v = np.asarray([float(x[m]) for x in group])
            acc[m][0] += float(((v - v.mean()) ** 2).sum())
            acc[m][1] += len(v) - 1
    return {k: {m: (float(np.sqrt(ss / df)), int(df)) for m, (ss, df) in acc.items()} for k, acc in sums.items()}


def judge(row: dict, seeds: dict[int, dict], got: dict, exact: bool,
          pooled: dict[str, tuple[float, int]] | None = None) -> tuple[bool, str, tuple[int, int]]:
    """(passed, the figures and the tolerance applied, (figures judged by a prediction interval, how many of them
    fell outside)) for one rerun cell; ``pooled`` is its robot's pooled seed spread (:func:`pooled_spreads`),
    used where the cell itself has one published seed."""
    parts, ok = [], True
    if exact:
        for m, d in METRICS:
            same = f"{float(got[m]):.6g}" == row[m]
            ok &= same
            parts.append(f"{m} {float(got[m]):.6g} {'==' if same else '!='} {row[m]}")
        return ok, "exact (deterministic): " + ", ".join(parts), (0, 0)
    if len(seeds) >= 2:
        outside = 0
        for m, d in METRICS:
            lo, hi = prediction_interval([float(x[m]) for x in seeds.values()])
            inside = lo - 1e-9 <= float(got[m]) <= hi + 1e-9
            outside += not inside
            parts.append(f"{m} {float(got[m]):.{d}f} in [{lo:.{d}f}, {hi:.{d}f}]" + ("" if inside else " MISS"))
        return (not outside, f"{LEVEL:.0%} prediction interval from {len(seeds)} published seeds: " + ", ".join(parts),
                (len(METRICS), outside))
    if pooled:
        from scipy.stats import t

        outside = 0
        for m, d in METRICS:
            sd, df = pooled[m]
            half = float(t.ppf(0.5 + LEVEL / 2, df)) * sd * float(np.sqrt(2))
            pub = float(row[m])
            inside = abs(float(got[m]) - pub) <= half + 1e-9
            outside += not inside
            parts.append(f"{m} {float(got[m]):.{d}f} vs {pub:.{d}f} ± {half:.{d}f}" + ("" if inside else " MISS"))
        return (not outside, f"one published seed: {LEVEL:.0%} interval of a new seed from its robot's pooled seed "
                f"sd (df {pooled['net_saved_pct'][1]}): " + ", ".join(parts), (len(METRICS), outside))
    for m, d in METRICS:
        pub, tol = float(row[m]), FALLBACK[m]
        inside = abs(float(got[m]) - pub) <= tol + 1e-9
        ok &= inside
        parts.append(f"{m} {float(got[m]):.{d}f} vs {pub:.{d}f} ± {tol:g}" + ("" if inside else " MISS"))
    return ok, "no published seed spread for this cell: fallback tolerance " + ", ".join(parts), (0, 0)


def verify(args: Any, log=print) -> int:
    from ..data.paths import load_households, parse_households, resolve_data_root
    from .reproduce import Plan, ReproduceOptions
    from .runner import code_version, make_llm_client
    from .sweep import run_cells

    rows = read_published(args.against)
    chosen = select(rows, args.cells)
    root = resolve_data_root(args.data, allow_embedded=True).resolve()
    keys = sorted({r["household"] for r in rows if r["household"] != "mean"})
    parse_households(",".join(keys), root)
    households = load_households(keys, root)
    n_days = min(len(h.days) for h in households)
    if args.days:
        n_days = min(n_days, args.days)

    opts = ReproduceOptions(data=args.data, days=args.days, households=",".join(keys), llm={})
    plan = Plan(opts, keys, n_days, have_llm=make_llm_client({}) is not None)
    by_exp = plan.cells(str(root))
    cells, missing, shared = [], [], []
    for r in chosen:
        src = _source_row(plan, rows, r)
        if src is not None:  # a sweep point that is another experiment's cell: verify that cell, once
            shared.append((r, src))
            if src in chosen or any(s is src for s, _ in cells):
                continue
            r = src
        match = [c for c in by_exp.get(r["experiment"], []) if c["robot"] == r["robot"] and c["user"] == r["user"]
                 and c["household"] == r["household"] and c["seed"] == 0 and c["robot_options"] == r["robot_options"]]
        if match:
            cells.append((r, match[0]))
        else:
            missing.append(r)
    for r, src in shared:
        log(f"same  {_name(r)}: the published row of {_name(src)} (the same cell), judged on that line")
    out = Path(args.out) if args.out != "report" else Path(tempfile.mkdtemp(prefix="initiative-verify-"))
    log(f"verify: {len(cells)} cell(s) against {args.against}; rerun cells in {out}")
    records = run_cells([c for _, c in cells], out, jobs=args.jobs_resolved, progress=not args.quiet,
                        data_versions={h.key: h.data_version for h in households}, code=code_version(),
                        log=lambda line: log(f"verify: {line}"))
    pools = pooled_spreads(rows, plan.protocol_of)
    misses = 0  # cells that fail the verdict whatever the count (deterministic, fallback, missing)
    judged, outside, soft = 0, 0, 0  # learned figures judged by a prediction interval, outside it, their cells
    for r, c in cells:
        name = _name(r)
        rec = records.get(c["id"])
        if rec is None:
            misses += 1
            log(f"MISS  {name}: {_why_missing(out, c['id'])}")
            continue
        exact = not is_learned(r["robot"]) and not user_is_stochastic(r["user"], c["user_options"])
        ok, text, (n_judged, n_out) = judge(r, published_seeds(rows, r), rec["result"], exact,
                                            pools.get(_pool_key(r, plan.protocol_of)))
        judged, outside = judged + n_judged, outside + n_out
        if n_judged:
            soft += not ok
        else:
            misses += not ok
        log(f"{'ok   ' if ok else 'MISS '} {name}: {text}")
    for r in missing:
        misses += 1
        log(f"MISS  {r['experiment']}:{r['robot']}:{r['user']}:{r['household']}: this installation's reproduce "
            "has no such cell (robot or experiment missing)")
    allowed = allowed_misses(judged)
    passed = not misses and outside <= allowed
    total = len(cells) + len(missing)
    learned = (f"; learned: {outside} of {judged} figure(s) outside their {LEVEL:.0%} prediction intervals, "
               f"at most {allowed} expected by chance (binomial, {FALSE_ALARM:.0%} false alarm)") if judged else ""
    log(f"verify: {'PASS' if passed else 'FAIL'}: {total - misses - soft} of {total} cell(s) inside every "
        f"tolerance (deterministic: exactly; learned: the {LEVEL:.0%} prediction interval of a new seed from the "
        f"published seeds or their robot's pooled seed sd, or the fallback "
        f"{', '.join(f'{k} ± {v:g}' for k, v in FALLBACK.items())} where no spread is published){learned}")
    return 0 if passed else 1


def _name(r: dict) -> str:
    return f"{r['experiment']}:{r['robot']}:{r['user']}:{r['household']}" + (
        f" {json.dumps(r['robot_options'], sort_keys=True)}" if r["robot_options"] else "")


def _source_row(plan: Any, rows: list[dict], r: dict) -> dict | None:
    """The published row of the cell that ``r`` was copied from in the report (``Plan.shared_source``), or None."""
    src = plan.shared_source(r["experiment"], r["robot_options"])
    if src is None:
        return None
    exp, options = src
    hit = [x for x in rows if x["experiment"] == exp and x["robot"] == r["robot"] and x["user"] == r["user"]
           and x["household"] == r["household"] and x["seed"] == 0 and x["robot_options"] == options]
    return hit[0] if hit else None


def _why_missing(out: Path, cid: str) -> str:
    """Why a rerun cell has no usable record: not finished, or computed by code that changed meanwhile."""
    from .runner import code_version
    from .sweep import stale_code

    try:
        rec = json.loads((out / "cells" / f"{cid}.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return "the rerun did not finish"
    why = stale_code(rec, code_version())
    return f"the rerun is stale, a package file changed while verify ran ({why}); run it again" if why else \
        "the rerun's cell file is not a well-formed finished cell"


def verify_main(args: Any) -> int:
    """The CLI's entry (``args.jobs_resolved`` set by it: the CLI layer resolves ``--jobs``)."""
    return verify(args, log=lambda line: print(line, flush=True) if not line.startswith("verify: recomputing")
                  else print(line, file=sys.stderr))
