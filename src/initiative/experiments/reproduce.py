"""``initiative reproduce``: every experiment of the paper that can run here, in one resumable command.

All closed-loop runs are cells of one pool (``OUT/cells``, see :mod:`.sweep`), run in parallel
and resumable; the report is assembled from the cells, so a rerun after an interruption only
computes what is missing. Methods or users that this installation lacks (or that need an LLM
endpoint that is not configured) are listed in the report as not run, never silently dropped.
"""

from __future__ import annotations

import json
import os
import platform
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from ..atomic import atomic_open, atomic_write, ensure_output_dir, lock_output_dir, remove_stale_temps
from ..errors import UsageError
from ..sim.loop import LoopConfig
from ..sim.protocols.net import NET as _NET
from ..sim.protocols.paper import PAPER as _PAPER

NET, PAPER = _NET.name, _PAPER.name  # the report's two parts: our loop's tables, the authors' harness's
from ..data.paths import load_households, parse_households, resolve_data_root
from ..metrics import HEADLINE, aggregate, figures
from ..robots import ROBOTS
from ..robots.spec import ROBOT_SPECS, paper_table2, robot_spec
from ..sim.users import USERS, user_spec
from . import paper
from .fingerprint import group_sets
from .runner import code_version, combined_data_version, make_llm_client
from .seeds import add_seed_sweeps, estimate_seconds, spread_markdown, spread_tables
from .sweep import SweepConfig, group_results, run_cells
from .tables import markdown_table

# what describes a robot is its spec (robots/spec.py): Table II's rows and order, the LLM it needs, its title
TABLE2_METHODS = paper_table2()
# the paper protocol's rows (docs/protocols.md); GAP with the reference's knobs is the `gap` preset `harness`
PAPER_METHODS = ("oracle", "markov", "slatepro", "streak", "nopa", "gap")
PAPER_C_THRESH_GRID = (0.0, 0.1, 0.2, 0.3, 0.5)
# the paper protocol's core beside the net tables (a run of one household under this protocol: Oracle ~1 s,
# Markov ~1 min, GAP ~5 min, SLaTe-PRO and STREAK ~7-8 min of one core)
PAPER_CORE_SCRIPTED = ("oracle", "markov", "gap")
# our GAP options standing for the reference's ablation flags (PFSINGLE, NOPREC, NOPREP)
PAPER_ABLATIONS = {"no_pf": ("no particle filter", {"n_particles": 1}),
                   "no_precedence": ("no precedence gate", {"precedence_factor": 1.0}),
                   "no_prep": ("no prep branch", {"future_horizon": 0})}
C_THRESH_GRID = (0.02, 0.05, 0.1, 0.2, 0.3, 0.5)
STREAK_SAFEGUARDS = dict(robot_spec("streak").variants["guarded"])  # type: ignore[union-attr]
METHOD_NAMES = {s.name: s.title for s in ROBOT_SPECS}


@dataclass
class ReproduceOptions:
    out: Path = Path("report")
    data: str | None = None
    quick: bool = False
    jobs: int = 0  # 0 = all cores
    backend: str = "loky"
    ray_address: str | None = None
    llm: dict[str, Any] = field(default_factory=dict)
    households: str | None = None  # default A,B,C (quick: A)
    days: int | None = None  # default all (quick: 20)
    timeline_day: int | None = None  # default: the first test day (quick: the last day)
    progress: bool = True
    generated: int = 0  # N > 0: also every method on N generated households and around a routine shift
    protocol: str = "both"  # net: our loop only; paper: the authors' harness only; both (default)
    paper_core: bool = False  # paper protocol: its core only (Oracle, Markov, GAP, scripted; --quick implies it)
    seeds: int | None = None  # seeds of the learned robots in the headline tables (default 3; --quick/--paper-core 1)
    command: str | None = None  # the command line, for the report's header
    chain_full: bool = False  # the measured chain's expensive steps too (experiments/chain.py EXPENSIVE: hours each)


def _fmt(mean: float, std: float, pct: bool) -> str:
    return f"{mean:.1f} ± {std:.1f}" if pct else f"{mean:.3f} ± {std:.3f}"


class Plan:
    """The experiments to run, built from what this installation has."""

    def __init__(self, opts: ReproduceOptions, households: list[str], n_days: int, have_llm: bool):
        self.opts = opts
        self.households = households
        self.n_days = n_days
        self.have_llm = have_llm
        self.skipped: list[str] = []
        self.robots = [m for m in TABLE2_METHODS if self._robot_ok(m)]
        self.users = [u for u in ("scripted", "adaptive", "llm") if self._user_ok(u)]
        if opts.quick:
            self.timeline_day = n_days - 1
        else:
            self.timeline_day = opts.timeline_day if opts.timeline_day is not None else min(65, n_days - 1)
        self.sweeps: dict[str, SweepConfig] = {}
        self.cthresh_default: float | None = None
        # the report has one part per protocol it runs (PROTOCOLS' keys name them); "both": every part
        self.protocols = {"both": (NET, PAPER)}.get(opts.protocol, (opts.protocol,))
        if any(p not in (NET, PAPER) for p in self.protocols):
            raise UsageError(f"--protocol {opts.protocol!r}: must be {NET}, {PAPER} or both")
        self.net = NET in self.protocols
        self.paper = PAPER in self.protocols
        if self.paper:
            self._paper_sweeps(opts, households)
        if not self.net:
            return
        base = dict(households=households, days=opts.days, llm=opts.llm)
        # STREAK meets a reacting user with the paper's footnote safeguards (at most 2 moves per tick,
        # never onto a node's own child); against the scripted user it runs as published.
        guarded = "streak" in self.robots and any(u != "scripted" for u in self.users)
        plain = [m for m in self.robots if not (guarded and m == "streak")]
        self.sweeps["table2"] = SweepConfig(name="table2", robots=plain, users=self.users,
                                            keep_days=[self.timeline_day], **base)
        if guarded:
            self.sweeps["table2_streak"] = SweepConfig(name="table2_streak", robots=["streak"], users=["scripted"],
                                                       **base)
            self.sweeps["table2_streak_guarded"] = SweepConfig(
                name="table2_streak_guarded", robots=["streak"], users=[u for u in self.users if u != "scripted"],
                robot_options=dict(STREAK_SAFEGUARDS), **base)
        shift = [m for m in ("slatepro", "streak", "nopa", "gap") if m in self.robots]
        if shift:
            self.sweeps["table3"] = SweepConfig(name="table3", robots=shift, users=["scripted"],
                                                loop={"warmup_days": max(0, n_days - 5)}, **base)
        if "gap" in self.robots:
            grid = (0.05, 0.1, 0.3) if opts.quick else C_THRESH_GRID
            # The default threshold's point is Table II's GAP row itself: the same run under another id
            # would cost three GAP runs and, being the same cell, give the same figures.
            from ..robots.gap.config import GapConfig

            self.cthresh_default = GapConfig().c_thresh if "scripted" in self.users else None
            grid = [c for c in grid if c != self.cthresh_default]
            self.sweeps["cthresh"] = SweepConfig(name="cthresh", robots=["gap"], users=["scripted"],
                                                 grid={"c_thresh": list(grid)}, **base)
            self.sweeps["accepted_only"] = SweepConfig(name="accepted_only", robots=["gap"], users=["scripted"],
                                                       robot_options={"train_on": "accepted"}, **base)
            self.sweeps["label_curator"] = SweepConfig(name="label_curator", robots=["gap"], users=["scripted"],
                                                       robot_options={"curator": "label"}, **base)
            # Table II's second GAP row: the paper's configuration beside the shipped one (docs/gap.md)
            self.sweeps["table2_gap_paper"] = SweepConfig(name="table2_gap_paper", robots=["gap"], users=self.users,
                                                          robot_options={"preset": "paper"}, **base)
        else:
            self.skipped.append("c_thresh sweep, GAP split, accepted-only ablation: the `gap` robot is not installed")
        for name, cfg in self.sweeps.items():  # the net tables say so (paper is the loop's default)
            if not name.startswith("paper_"):
                cfg.loop = {"protocol": NET, **cfg.loop}

    def _paper_sweeps(self, opts: ReproduceOptions, households: list[str]) -> None:
        """The paper protocol's experiments (docs/protocols.md), beside the reference harness's own figures."""
        base = dict(households=households, days=opts.days, llm=opts.llm)
        robots = [m for m in PAPER_METHODS if m in ROBOTS]
        users = [u for u in ("scripted", "adaptive") if u in USERS]
        paper_loop = {"protocol": PAPER}
        full = not (opts.paper_core or opts.quick)
        if full:
            # STREAK meets a reacting user with the footnote safeguards, as the reference's LLM-user cell does
            plain = [m for m in robots if m != "streak" or users == ["scripted"]]
            self.sweeps["paper_table2"] = SweepConfig(name="paper_table2", robots=plain, users=users,
                                                      loop=paper_loop, **base)
            if "streak" in robots and users != ["scripted"]:
                self.sweeps["paper_table2_streak"] = SweepConfig(name="paper_table2_streak", robots=["streak"],
                                                                 users=["scripted"], loop=paper_loop, **base)
                self.sweeps["paper_table2_streak_guarded"] = SweepConfig(
                    name="paper_table2_streak_guarded", robots=["streak"], users=[u for u in users if u != "scripted"],
                    loop=paper_loop, robot_options=dict(STREAK_SAFEGUARDS), **base)
            ar_robots = robots
        else:
            # the paper protocol's core (--paper-core, --quick): the Oracle check and the fast rows, for a smoke
            # test (a SLaTe-PRO or STREAK run of a household is 1-1.5 min of one core under this protocol)
            core = [m for m in PAPER_CORE_SCRIPTED if m in robots]
            self.sweeps["paper_table2"] = SweepConfig(name="paper_table2", robots=core, users=["scripted"],
                                                      loop=paper_loop, **base)
            if "oracle" in robots and "adaptive" in users:
                self.sweeps["paper_table2_adaptive"] = SweepConfig(name="paper_table2_adaptive", robots=["oracle"],
                                                                   users=["adaptive"], loop=paper_loop, **base)
            ar_robots = [m for m in ("oracle",) if m in robots]
            left = [METHOD_NAMES.get(m, m) for m in robots if m not in core]
            self.skipped.append(f"paper protocol (`--paper-core`{' / `--quick`' if opts.quick else ''}: its core "
                                f"only): {', '.join(left)} under the scripted user, every learned method under "
                                "the adaptive user and in the act-reset shape, the c_thresh sweep and the GAP "
                                "ablations; without the flag `initiative reproduce` runs them all")
        if "gap" in robots and _gap_has_preset("harness"):
            # the reference's knobs for GAP (lead gate off, acceptance gate with build-upon, ...; branch `gap`)
            self.sweeps["paper_table2_gap_harness"] = SweepConfig(
                name="paper_table2_gap_harness", robots=["gap"], users=users if full else ["scripted"],
                loop=paper_loop, robot_options={"preset": "harness"}, **base)
        elif "gap" in robots:
            self.skipped.append("paper protocol, GAP with the reference's knobs (`--robot-opt preset=harness`): "
                                "this installation's GAP has no such preset")
        if full:  # the measured chain from each shipped learned robot to its preset=harness (experiments/chain.py)
            from . import chain

            methods = [m for m in chain.METHODS if m in robots]
            self.sweeps.update(chain.chain_sweeps(households, opts.days, opts.llm, methods, self.sweeps,
                                                  include_expensive=opts.chain_full))
            self.skipped += chain.not_run(methods, opts.chain_full)
        self.sweeps["paper_act_reset"] = SweepConfig(name="paper_act_reset", robots=ar_robots, users=["scripted"],
                                                     loop={"protocol": PAPER, "shape": "act-reset"}, **base)
        if "gap" in robots and full:
            from ..robots.gap.config import GapConfig

            default = GapConfig().c_thresh
            self.sweeps["paper_cthresh"] = SweepConfig(
                name="paper_cthresh", robots=["gap"], users=["scripted"], loop=paper_loop,
                grid={"c_thresh": [c for c in PAPER_C_THRESH_GRID if c != default]}, **base)
            for slug, (_label, options) in PAPER_ABLATIONS.items():
                self.sweeps[f"paper_ablation_{slug}"] = SweepConfig(
                    name=f"paper_ablation_{slug}", robots=["gap"], users=["scripted"], loop=paper_loop,
                    robot_options=dict(options), **base)

    def _robot_ok(self, m: str) -> bool:
        if m not in ROBOTS:
            self.skipped.append(f"{METHOD_NAMES.get(m, m)}: robot `{m}` is not installed")
            return False
        if robot_spec(m).needs_llm and not self.have_llm:  # type: ignore[union-attr]
            self.skipped.append(f"{METHOD_NAMES.get(m, m)}: needs an LLM endpoint or a filled cache (--llm-*)")
            return False
        return True

    def _user_ok(self, u: str) -> bool:
        if u not in USERS:
            self.skipped.append(f"user `{u}` is not installed")
            return False
        if user_spec(u).needs_llm and not self.have_llm:  # type: ignore[union-attr]
            self.skipped.append("LLM user: needs an LLM endpoint or a filled cache (--llm-*); the rule-based "
                                "`adaptive` user stands in for it")
            return False
        return True

    def cells(self, root: str) -> dict[str, list[dict]]:
        return {name: cfg.cells(root) for name, cfg in self.sweeps.items()}


def _gap_has_preset(name: str) -> bool:
    try:
        from ..robots.gap.config import PRESETS
    except ImportError:
        return False
    return name in PRESETS


def _order(cells: list[dict]) -> list[dict]:
    """Longest first, so that parallel workers finish together."""
    def cost(robot: str) -> int:
        spec = robot_spec(robot)
        return spec.cost if spec is not None else 9

    return sorted(cells, key=lambda c: (cost(c["robot"]), c["user"], c["household"]))


def reproduce(opts: ReproduceOptions, log: Callable[[str], None] = print) -> dict:
    t0 = time.perf_counter()
    if opts.jobs < 0:
        raise UsageError(f"--jobs {opts.jobs}: must be >= 1, or 0 for all cores")
    if opts.days is not None and opts.days < 1:
        raise UsageError(f"--days {opts.days}: must be >= 1")
    out = lock_output_dir(opts.out)  # one writer at a time
    root = resolve_data_root(opts.data, allow_embedded=True).resolve()
    keys = parse_households(opts.households or _default_households(root, opts.quick), root)
    if opts.quick and opts.days is None:
        opts.days = 20
    households = load_households(keys, root)
    n_days = min(len(h.days) for h in households)
    if opts.days is not None:
        n_days = min(n_days, opts.days)
    warmup = LoopConfig().warmup_days
    if n_days <= warmup:
        raise UsageError(f"--days {n_days}: Table II observes {warmup} days without acting, so reproduce needs "
                         f"at least {warmup + 1} days")
    if opts.timeline_day is not None and not 0 <= opts.timeline_day < n_days:
        raise UsageError(f"--timeline-day {opts.timeline_day}: must be a day index in 0..{n_days - 1}")
    llm = make_llm_client(opts.llm)
    plan = Plan(opts, keys, n_days, have_llm=llm is not None)
    n_seeds = reproduce_seeds(opts)
    seed_sweeps = add_seed_sweeps(plan.sweeps, n_seeds)
    ensure_output_dir(out)
    for d in (out, out / "figures", out / "offline"):
        remove_stale_temps(d)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    versions = {h.key: h.data_version for h in households}
    code = code_version()
    by_exp = plan.cells(str(root))
    pool: dict[str, dict] = {}
    for cells in by_exp.values():
        for c in cells:
            pool.setdefault(c["id"], c)
    jobs = opts.jobs if opts.jobs else (os.cpu_count() or 1)
    log(f"reproduce: {len(pool)} closed-loop cells over households {','.join(keys)} ({n_days} days each), "
        f"{jobs} worker(s); results in {out}")
    if seed_sweeps:
        _log_seed_cost(out, by_exp, seed_sweeps, versions, code, n_seeds, jobs, log)
    from .sweep import finished_cells

    reused = set(finished_cells(out, versions, code)) & set(pool)
    records = run_cells(_order(list(pool.values())), out, jobs=jobs, backend=opts.backend,
                        ray_address=opts.ray_address, progress=opts.progress, data_versions=versions, code=code,
                        log=lambda line: log(f"reproduce: {line}"))
    wall_cells = time.perf_counter() - t0
    rows = {name: group_results([records[c["id"]] for c in cells if c["id"] in records])
            for name, cells in by_exp.items()}
    _share_default_cthresh(plan, rows)

    if plan.net:
        offline = _offline_table(plan, keys, root, out, jobs, log, versions, code)
        report = _assemble(plan, rows, offline, households, out, records, by_exp)
    else:
        report = _base_report(plan, households, records, rows)
    if plan.paper:  # the default protocol's tables first, then the net protocol's
        md, report["paper_protocol"] = _assemble_paper(plan, rows, out)
        report["seed_spread"] = spread_tables(rows, METHOD_NAMES)
        md += spread_markdown(report["seed_spread"], n_seeds)
        net = ["## The net-move protocol (`--protocol net`)", "", NET_PARAGRAPH, ""] if plan.net else []
        report["markdown"] = md + net + list(report["markdown"])
    report["protocol"] = opts.protocol
    report["wall_seconds"] = time.perf_counter() - t0
    report["wall_seconds_closed_loop"] = wall_cells
    report["worker_seconds"] = _worker_seconds(by_exp, records)
    report["jobs"] = jobs
    report["seeds"] = n_seeds
    report["command"] = opts.command or "initiative reproduce" + (" --quick" if opts.quick else "")
    # the cells' own compute time: a resumed reproduce's wall time is only what this invocation computed
    report["compute_seconds"] = sum(float(r.get("wall_seconds") or 0.0) for r in records.values())
    report["cells_computed_now"] = len(set(records) - set(reused))
    report["cells_total"] = len(records)
    write_fingerprints(out, by_exp, records)
    from ..llm.validity import invalid_cells

    # cells where an LLM role fell back beyond --llm-max-fallback (cell id -> reasons)
    report["validity"] = {"cells": len(records), "invalid_cells": invalid_cells(records)}
    if opts.generated:
        _add_generated(report, plan, opts, out, jobs, log)
    _write_report(report, out)
    return report


# ------------------------------------------------------------------------------------------------
# generated households (`--generated N`; see experiments/generated.py)


def _default_households(root: Path, quick: bool) -> str | None:
    """A,B,C (quick: A) on HOMER+; every household (quick: the first) of any other data, e.g. the embedded one."""
    from ..data.compact import household_dirs

    have = list(household_dirs(root))
    if all(k in have for k in ("A", "B", "C")):
        return "A" if quick else "A,B,C"
    return have[0] if quick and have else None


def _add_generated(report: dict, plan: "Plan", opts: ReproduceOptions, out: Path, jobs: int, log) -> None:
    from .generated import reproduce_generated

    names = {m: METHOD_NAMES.get(m, m) for m in (*TABLE2_METHODS, "routine-oracle")}
    g = reproduce_generated([m for m in plan.robots], names, opts.generated, opts.days, out, jobs,
                            backend=opts.backend, ray_address=opts.ray_address, progress=opts.progress, log=log)
    report["markdown"] = list(report["markdown"]) + [""] + g.pop("markdown")
    report["generated"] = g


def _share_default_cthresh(plan: Plan, rows: dict[str, list[dict]]) -> None:
    """Put Table II's GAP (scripted) row into the c_thresh sweep as the point of the default threshold."""
    if plan.cthresh_default is None or "cthresh" not in rows:
        return
    main = _row(rows.get("table2", []), "gap", "scripted")
    if main is not None:
        rows["cthresh"].append({**main, "robot_options": {**main["robot_options"], "c_thresh": plan.cthresh_default}})


def _worker_seconds(by_exp: dict[str, list[dict]], records: dict[str, dict]) -> dict[str, float]:
    """Seconds the workers spent on each experiment's cells (a cell shared by two counts for the first)."""
    seen: set[str] = set()
    out: dict[str, float] = {}
    for name, cells in by_exp.items():
        out[name] = 0.0
        for c in cells:
            if c["id"] in records and c["id"] not in seen:
                seen.add(c["id"])
                out[name] += float(records[c["id"]].get("wall_seconds") or 0.0)
    return out


OFFLINE_METHODS = tuple(m for m in TABLE2_METHODS if robot_spec(m).offline)  # type: ignore[union-attr]


def _offline_one(method: str, household: str, data: str, days: int | None, path: str,
                 versions: dict[str, str] | None = None) -> str:
    """One (method, household) offline evaluation in a worker process, written to its own file."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import torch

    torch.set_num_threads(1)
    from .offline import evaluate_offline

    r = evaluate_offline(method, households=[household], data=data, progress=False, days=days)
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    r = {k: v for k, v in r.items() if not k.startswith("_")}
    r["reuse_key"] = versions or {}  # the data and code it was computed with, checked before reuse
    atomic_write(p, json.dumps(r, default=str))
    return path


def _reusable(path: Path, want: dict[str, str]) -> bool:
    """An offline result on disk that was computed with the same data and code (and parses)."""
    try:
        return json.loads(path.read_text(encoding="utf-8")).get("reuse_key") == want
    except (OSError, ValueError, AttributeError):
        return False


def _offline_table(plan: Plan, keys, root, out: Path, jobs: int, log, versions: dict[str, str] | None = None,
                   code: str | None = None) -> dict:
    """Table I's offline column: one resumable offline evaluation per (method, household), in parallel."""
    methods = [m for m in OFFLINE_METHODS if m in ROBOTS]
    try:
        from .offline import summarize_offline
    except ImportError:
        return {"available": False, "why": "offline evaluation (`initiative evaluate-offline`) is not installed"}
    import joblib

    todo = [(m, hk, out / "offline" / f"{m}-{hk}.json") for m in methods for hk in keys]
    want = {hk: {"data_version": (versions or {}).get(hk), "code_version": code, "days": plan.opts.days}
            for hk in keys}
    missing = [t for t in todo if not _reusable(t[2], want[t[1]])]
    if missing:
        log(f"offline evaluation: {len(missing)} (method, household) runs")
        joblib.Parallel(n_jobs=jobs if len(missing) > 1 else 1)(
            joblib.delayed(_offline_one)(m, hk, str(root), plan.opts.days, str(p), want[hk]) for m, hk, p in missing)
    res = {}
    for m in methods:
        per = {hk: json.loads((out / "offline" / f"{m}-{hk}.json").read_text())["households"][hk] for hk in keys}
        res[m] = {"households": per, "summary": summarize_offline(per)}
    return {"available": True, "results": res}


def _row(rows: list[dict], robot: str, user: str, **opts) -> dict | None:
    for r in rows:
        if r["robot"] == robot and r["user"] == user and all(r["robot_options"].get(k) == v for k, v in opts.items()):
            return r
    return None


def _last_days_summary(row: dict, n: int) -> dict:
    """Mean ± std across households of the figures pooled over the last n days (for Table III's comparison)."""
    per = {}
    for hk, h in row["households"].items():
        days = [d for d in h["days"] if d["evaluated"]][-n:]
        counts = {k: sum(d["counts"][k] for d in days) for k in days[0]["counts"]} if days else {}
        per[hk] = figures(counts) if counts else {k: 0.0 for k in HEADLINE}
    return aggregate(per)


def _miss_section(plan: Plan, sources: list[tuple[str, list[dict]]]) -> list[str]:
    """Where recall goes (scripted user): the as-is moves of every method by miss reason (sim/misses.py)."""
    body = []
    for m, source in sources:
        r = _row(source, "gap" if m == "gap-paper" else m, "scripted")
        if r is None or m == "nothing":
            continue
        agg: dict[str, int] = {}
        for h in r["households"].values():
            for k, v in (h.get("missed_by_reason") or {}).items():
                agg[k] = agg.get(k, 0) + int(v)
        total = sum(agg.values())
        if not total:
            continue
        top = sorted(agg.items(), key=lambda kv: -kv[1])[:5]
        name = "GAP (paper configuration)" if m == "gap-paper" else METHOD_NAMES.get(m, m)
        body.append([name, str(total), "; ".join(f"{k} {100 * v / total:.0f}%" for k, v in top)])
    if not body:
        return []
    return ["### Where recall goes (scripted user)", "",
            "Every planned move the person did as-is (a false negative) with why the robot missed it, summed over "
            "households (`initiative explain RUN_DIR` shows one run; reasons in docs/gap.md).", "",
            markdown_table(["Method", "as-is moves", "largest reasons (share of as-is moves)"], body), ""]


def _assemble(plan: Plan, rows: dict, offline: dict, households, out: Path, records: dict, by_exp: dict) -> dict:
    from .figures import threshold_figure, timeline
    from .theory import check_theorem, theorem_figure

    md: list[str] = []
    rep: dict[str, Any] = {"households": plan.households, "days": plan.n_days, "quick": plan.opts.quick,
                           "not_run": plan.skipped,
                           "code_version": code_version(), "data_version": combined_data_version(households),
                           "environment": {"python": platform.python_version(), "platform": platform.platform(),
                                           "cpus": os.cpu_count()}}
    t2 = rows.get("table2", []) + rows.get("table2_streak", []) + rows.get("table2_streak_guarded", [])
    users = plan.users

    # ---- Table II -----------------------------------------------------------------------------
    header = ["Method"]
    for u in users:
        header += [f"{u}: Net Saved (%) ↑", f"{u}: Perturbed (%) ↓", f"{u}: F1 ↑"]
    body, table2 = [], {}
    gap_paper = rows.get("table2_gap_paper", [])
    table_rows = [(m, t2) for m in plan.robots]
    if gap_paper and "gap" in plan.robots:
        k = plan.robots.index("gap")
        table_rows.insert(k + 1, ("gap-paper", gap_paper))
    for m, source in table_rows:
        name = {"gap": "GAP (shipped)", "gap-paper": "GAP (paper configuration)"}.get(m, METHOD_NAMES.get(m, m)) \
            if gap_paper else METHOD_NAMES.get(m, m)
        line = [name]
        for u in users:
            r = _row(source, "gap" if m == "gap-paper" else m, u)
            if r is None:
                line += ["–"] * 3
                continue
            s = r["summary"]
            table2.setdefault(m, {})[u] = s
            line += [_fmt(s["net_saved_pct"]["mean"], s["net_saved_pct"]["std"], True),
                     _fmt(s["perturbed_pct"]["mean"], s["perturbed_pct"]["std"], True),
                     _fmt(s["f1"]["mean"], s["f1"]["std"], False)]
        body.append(line)
    rep["table2"] = table2
    paper_rows = []
    for m, per_user in paper.TABLE2.items():
        line = [f"{METHOD_NAMES.get(m, m)} (paper)"]
        for u in ("llm", "scripted"):
            p = per_user[u]
            line += [_fmt(*p["net_saved_pct"], True), _fmt(*p["perturbed_pct"], True), _fmt(*p["f1"], False)]
        paper_rows.append(line)
    md += ["## Table II: closed-loop performance", "",
           f"Mean ± std across households {', '.join(plan.households)}; {plan.n_days} days each, the first 5 "
           "observed without acting.", "", markdown_table(header, body), "",
           "The paper's Table II (LLM user, then scripted user):", "",
           markdown_table(["Method", "LLM: Net Saved (%)", "LLM: Perturbed (%)", "LLM: F1", "scripted: Net Saved (%)",
                           "scripted: Perturbed (%)", "scripted: F1"], paper_rows), ""]
    if "table2_streak_guarded" in rows:
        md += [f"STREAK runs against the reacting user(s) with the paper's footnote safeguards "
               f"({', '.join(f'{k}={v}' for k, v in STREAK_SAFEGUARDS.items())}), against the scripted user as "
               "published.", ""]
    if "llm" not in users:
        md += ["Our `adaptive` column is the rule-based stand-in for the paper's LLM user (no endpoint or cache "
               "was configured); it follows the LLM prompt's rules without an LLM, so compare its *direction*, not "
               "its exact figures, with the paper's LLM-user column.", ""]

    if gap_paper:
        md += ["*GAP (shipped)* is `--robot gap` as installed; *GAP (paper configuration)* is `--robot gap "
               "--robot-opt preset=paper`, the paper's §6 values (docs/gap.md lists what differs and where each "
               "shipped value was chosen).", ""]
    md += _miss_section(plan, [(m, t2) for m in plan.robots] + ([("gap-paper", gap_paper)] if gap_paper else []))

    # ---- robot effort: what the paper's metrics do not charge -------------------------------
    eff_rows = []
    for m in plan.robots:
        r = _row(t2, m, "scripted")
        if r is None or m == "nothing":
            continue
        tot = {k: sum(h["counts"][k] for h in r["households"].values()) for k in ("robot_moves", "unresolved", "rejected")}
        days = sum(h["evaluated_days"] for h in r["households"].values()) or 1
        fates: dict[str, int] = {}
        for h in r["households"].values():
            for k, v in h.get("robot_move_fates", {}).items():
                fates[k] = fates.get(k, 0) + v
        n = tot["robot_moves"] or 1
        eff_rows.append([METHOD_NAMES.get(m, m), f"{tot['robot_moves'] / days:.1f}",
                         f"{100 * fates.get('helpful', 0) / n:.0f}",
                         f"{100 * (fates.get('corrected', 0) + fates.get('undone', 0) + fates.get('redirected', 0)) / n:.0f}",
                         f"{100 * tot['unresolved'] / n:.0f}", f"{100 * fates.get('superseded', 0) / n:.0f}",
                         str(tot["rejected"])])
    if eff_rows:
        md += ["### Robot effort (scripted user)", "",
               "The paper's metrics charge a robot move only when the person undoes or corrects it. These columns show "
               "the rest: moves that nobody touched again that day (*unresolved*) or that the robot itself moved again "
               "(*superseded*) cost the robot effort and change the home without helping.", "",
               markdown_table(["Method", "robot moves per day", "made a move skipped (%)", "caused a correction (%)",
                               "unresolved (%)", "superseded (%)", "rejected"], eff_rows), ""]

    # ---- decisions of the adaptive user -------------------------------------------------------
    dec_rows = []
    for m in plan.robots:
        for u in users:
            if u == "scripted":
                continue
            r = _row(t2, m, u)
            if r is None:
                continue
            agg: dict[str, int] = {}
            q = 0
            for h in r["households"].values():
                q += h["user"]["queries"]
                for k, v in h["user"]["decisions"].items():
                    agg[k] = agg.get(k, 0) + v
            dec_rows.append([METHOD_NAMES.get(m, m), u, str(q), str(agg.get("allow", 0)), str(agg.get("undo", 0)),
                             str(agg.get("redirect", 0))])
    if dec_rows:
        md += ["### Adaptive user decisions (all households)", "",
               markdown_table(["Method", "user", "queries", "allow", "undo", "redirect"], dec_rows), ""]

    # ---- Table I --------------------------------------------------------------------------------
    from .table1 import fmt_drop, method_table1

    md += ["## Table I: offline vs closed-loop F1", ""]
    t1 = {}
    if offline.get("available"):
        body, verdicts = [], []
        for m, res in offline["results"].items():
            off = res.get("summary", {}).get("offline", {})
            ev = off.get("event_f1", {})
            win = off.get("window_f1", [])
            w3 = win[2] if len(win) >= 3 else None
            wp = (off.get("window_precision") or [])
            wp3 = wp[2] if len(wp) >= 3 else None
            closed = {u: _row(t2, m, u) for u in users}
            t = method_table1(res, closed)
            line = [METHOD_NAMES.get(m, m),
                    _fmt(w3["mean"], w3["std"], False) if isinstance(w3, dict) else "–",
                    _fmt(wp3["mean"], wp3["std"], False) if isinstance(wp3, dict) else "–",
                    _fmt(ev["mean"], ev["std"], False) if ev else "–"]
            for u in users:
                s = table2.get(m, {}).get(u)
                line.append(_fmt(s["f1"]["mean"], s["f1"]["std"], False) if s else "–")
            for kind in ("window", "event"):
                line += [fmt_drop(t["drop"].get(kind, {}).get(u)) for u in users]
            p = paper.TABLE1.get(m, {})
            line.append(f"{p.get('offline_precision', '–')} / {p.get('offline_f1', '–')}")
            line.append(f"{p.get('llm', '–')} / {p.get('scripted', '–')}")
            body.append(line)
            verdicts.append(f"- **{METHOD_NAMES.get(m, m)}**: {t['verdict']}.")
            t1[m] = {"offline": off, "closed_loop": {u: table2.get(m, {}).get(u) for u in users},
                     "drop": t["drop"], "verdict": t["verdict"]}
        md += ["Mean ± std across households. Drop = offline F1 − closed-loop F1, with a 95 % interval from a "
               "bootstrap over days (offline test days and closed-loop days resampled within each household). The "
               "window F1 (30 min) is the figure SLaTe-PRO publishes; the event F1 scores each proposed move once, "
               "as the closed loop does. *Collapse* = closed-loop F1 at most half the offline window F1, with an "
               "interval above zero.", "",
               "**Like with like.** The paper's \"offline F1\" values (SLaTe-PRO 0.634, STREAK 0.677) are the "
               "average *precision* of the reference harness's own offline replication; the F1s there are 0.517 and "
               "0.582 (its DESIGN, offline replication table). So the paper's drop to the closed loop (0.634 → 0.264) "
               "compares a precision with an F1; its F1-to-F1 drop is 0.517 → 0.264 (SLaTe-PRO) and 0.582 → 0.296 "
               "(STREAK). Below, our offline precision stands beside the reference's offline precision and our F1s "
               "beside its F1s; our drops are F1 to F1.", "",
               markdown_table(["Method", "offline window F1 (30 min)", "offline window precision (30 min)",
                               "offline event F1",
                               *[f"closed loop F1 ({u})" for u in users],
                               *[f"drop from window F1 ({u})" for u in users],
                               *[f"drop from event F1 ({u})" for u in users],
                               "reference offline: precision (the paper's \"offline F1\") / F1",
                               "paper closed loop F1: LLM / scripted"], body), "", *verdicts, ""]
    else:
        md += [f"Not run: {offline.get('why')}.", ""]
    rep["table1"] = t1

    # ---- Table III ----------------------------------------------------------------------------
    t3rows = rows.get("table3", [])
    if t3rows:
        body, t3 = [], {}
        for r in t3rows:
            m = r["robot"]
            main = _row(t2, m, "scripted")
            last5 = _last_days_summary(main, 5) if main else None
            s = r["summary"]
            p = paper.TABLE3.get(m, {})
            t3[m] = {"test_only": s, "training": main["summary"] if main else None, "training_last5": last5}
            body.append([METHOD_NAMES.get(m, m),
                         *[_fmt(s[k]["mean"], s[k]["std"], k != "f1") for k in ("net_saved_pct", "perturbed_pct", "f1")],
                         *([_fmt(main["summary"][k]["mean"], main["summary"][k]["std"], k != "f1")
                            for k in ("net_saved_pct", "perturbed_pct", "f1")] if main else ["–"] * 3),
                         *([_fmt(last5[k]["mean"], last5[k]["std"], k != "f1")
                            for k in ("net_saved_pct", "perturbed_pct", "f1")] if last5 else ["–"] * 3),
                         f"{_fmt(*p['test_only']['net_saved_pct'], True)} / {_fmt(*p['training']['net_saved_pct'], True)}"
                         if p else "–"])
        rep["table3"] = t3
        md += ["## Table III: distribution shift at test time only vs during training (scripted user)", "",
               f"*Test time only*: the robot observes without acting for all but the last 5 days ("
               f"{max(0, plan.n_days - 5)} warm-up days), so it trains on data free of robot actions; its figures are "
               "over those 5 days. *During training* is the main setting (Table II); its figures are given over all "
               "evaluated days and over the same last 5 days.", "",
               markdown_table(["Method", "test only: Net Saved", "test only: Perturbed", "test only: F1",
                               "training: Net Saved", "training: Perturbed", "training: F1",
                               "training, last 5 days: Net Saved", "… Perturbed", "… F1",
                               "paper net saved: test only / training"], body), ""]

    # ---- c_thresh sweep -----------------------------------------------------------------------
    cth = rows.get("cthresh", [])
    if cth:
        fig = threshold_figure(cth, "c_thresh", out / "figures" / "cthresh.png",
                               title="GAP, scripted user: effect of the confidence threshold c_thresh")
        body = [[f"{r['robot_options']['c_thresh']:g}",
                 *[_fmt(r["summary"][k]["mean"], r["summary"][k]["std"], k in ("net_saved_pct", "perturbed_pct"))
                   for k in ("net_saved_pct", "perturbed_pct", "f1", "precision", "recall")]]
                for r in sorted(cth, key=lambda r: r["robot_options"]["c_thresh"])]
        best = max(cth, key=lambda r: r["summary"]["f1"]["mean"])
        rep["cthresh"] = {str(r["robot_options"]["c_thresh"]): r["summary"] for r in cth}
        md += ["## Confidence threshold sweep (GAP, scripted user)", "",
               f"![c_thresh sweep](figures/{fig.name})", "",
               markdown_table(["c_thresh", "Net Saved (%)", "Perturbed (%)", "F1", "precision", "recall"], body), "",
               f"Best F1 at c_thresh = {best['robot_options']['c_thresh']:g} (the paper chose {paper.C_THRESH}).", ""]

    # ---- GAP split ------------------------------------------------------------------------------
    split_rows = []
    for u in users:
        r = _row(t2, "gap", u)
        if r is None:
            continue
        tags: dict[str, dict[str, float]] = {}
        for h in r["households"].values():
            for tag, v in h["by_tag"].items():
                t = tags.setdefault(tag, {"moves": 0, "helpful": 0, "harmful": 0})
                for k in t:
                    t[k] += v[k]
        total = sum(t["moves"] for t in tags.values()) or 1
        for tag, t in sorted(tags.items()):
            prec = t["helpful"] / (t["helpful"] + t["harmful"]) if t["helpful"] + t["harmful"] else 0.0
            p = paper.GAP_SPLIT.get("llm" if u != "scripted" else "scripted", {})
            pp = {"current": (1 - p.get("future_share", 0), p.get("precision_current")),
                  "future": (p.get("future_share"), p.get("precision_future"))}.get(tag)
            split_rows.append([u, tag, str(t["moves"]), f"{100 * t['moves'] / total:.1f}", f"{prec:.2f}",
                               f"{100 * pp[0]:.1f} / {pp[1]:.2f}" if pp and pp[0] is not None else "–"])
    if split_rows:
        rep["gap_split"] = split_rows
        md += ["## GAP: current-goal vs future-goal assistance", "",
               markdown_table(["user", "source", "robot moves", "share (%)", "precision", "paper: share / precision"],
                              split_rows), "",
               "Precision here counts a move as right when it made the person skip a planned move, wrong when it was "
               "undone, redirected or caused a correction (moves that were superseded, neutral or left unresolved "
               "count neither way).", ""]

    # ---- accepted-only and curator ablations ---------------------------------------------------
    abl = []
    main = _row(t2, "gap", "scripted")
    for name, exp in (("accepted-only training", "accepted_only"), ("label curator (upper bound on grounding)",
                                                                     "label_curator")):
        rr = rows.get(exp, [])
        if not rr or main is None:
            continue
        s, m0 = rr[0]["summary"], main["summary"]
        abl.append([name, *[_fmt(s[k]["mean"], s[k]["std"], k != "f1") for k in ("net_saved_pct", "perturbed_pct", "f1")],
                    f"{s['net_saved_pct']['mean'] - m0['net_saved_pct']['mean']:+.1f}",
                    f"{s['perturbed_pct']['mean'] - m0['perturbed_pct']['mean']:+.1f}",
                    f"{paper.ACCEPTED_ONLY['net_saved_pct_delta']:+.1f} / {paper.ACCEPTED_ONLY['perturbed_pct_delta']:+.1f}"
                    if exp == "accepted_only" else "–"])
    if abl:
        rep["ablations"] = abl
        md += ["## GAP ablations (scripted user)", "",
               markdown_table(["variant", "Net Saved (%)", "Perturbed (%)", "F1", "Δ net saved", "Δ perturbed",
                               "paper Δ net saved / Δ perturbed"], abl), ""]

    # ---- timeline -----------------------------------------------------------------------------
    who = "gap" if "gap" in plan.robots else "oracle"
    r = _row(t2, who, "scripted")
    hk = plan.households[0]
    if r is not None and str(plan.timeline_day) in r["households"][hk].get("ledgers", {}):
        from ..sim.ledger import DayLedger

        led = DayLedger.from_dict(r["households"][hk]["ledgers"][str(plan.timeline_day)])
        h = next(x for x in households if x.key == hk)
        fig = timeline(led, h, out / "figures" / "timeline.png",
                       title=f"{METHOD_NAMES.get(who, who)}, scripted user — household {hk}, day {led.day_name}: "
                             f"skipped {led.counts()['skipped']}, as-is {led.counts()['as_is']}, corrected "
                             f"{led.counts()['corrected']}, undo {led.counts()['undo']}")
        md = [f"![timeline](figures/{fig.name})", "",
              f"*One day in the closed loop ({METHOD_NAMES.get(who, who)}, household {hk}, {led.day_name}): each row "
              "is an object; dots are the person's planned moves by outcome, triangles the robot's moves.*", ""] + md

    # ---- Theorem 1 ------------------------------------------------------------------------------
    cases = check_theorem(runs=4000 if plan.opts.quick else 20000)
    theorem_figure(cases, out / "figures" / "theorem1.png", runs=2000 if plan.opts.quick else 4000)
    rep["theorem1"] = [c.to_dict() for c in cases]
    md += ["## Theorem 1 (degradation time bound), Monte Carlo", "",
           markdown_table(["ε0", "k", "δ", "S_deg", "t_deg", "P(degraded by t_deg)", "1 − δ", "holds",
                           "median degradation step", "P without compounding"],
                          [[f"{c.eps0:g}", f"{c.k:g}", f"{c.delta:g}", f"{c.s_deg:.1f}", f"{c.t_deg:.0f}",
                            f"{c.p_degraded:.4f}", f"{c.bound:.2f}", "yes" if c.holds else "NO",
                            f"{c.median_time:.0f}", f"{c.p_without_compounding:.4f}"] for c in cases]), "",
           "![Theorem 1](figures/theorem1.png)", "",
           (f"The bound holds in all {len(cases)} cases" if all(c.holds for c in cases) else
            f"The bound FAILS in {sum(not c.holds for c in cases)} of {len(cases)} cases") +
           f"; the median degradation step is {max(c.median_time / c.t_deg for c in cases):.0%} of t_deg or less, "
           "because errors compound while the proof bounds the non-compounding Bernoulli(ε0) process (last column).",
           ""]
    rep["cell_code_versions"] = sorted({rec.get("code_version", "?") for rec in records.values()})
    rep["markdown"] = md
    rep["sweeps"] = {name: [_public_row(r) for r in rr] for name, rr in rows.items()}
    return rep


def _base_report(plan: Plan, households, records: dict, rows: dict) -> dict:
    """The report's frame when only the paper protocol runs (no net-protocol tables)."""
    return {"households": plan.households, "days": plan.n_days, "quick": plan.opts.quick, "not_run": plan.skipped,
            "code_version": code_version(), "data_version": combined_data_version(households),
            "environment": {"python": platform.python_version(), "platform": platform.platform(),
                            "cpus": os.cpu_count()},
            "cell_code_versions": sorted({rec.get("code_version", "?") for rec in records.values()}),
            "markdown": [], "sweeps": {name: [_public_row(r) for r in rr] for name, rr in rows.items()}}


PROTOCOLS_PARAGRAPH = (
    "**What the two protocols measure.** The *net* protocol (the sections after this one) replays each object's net move per "
    "10-minute tick from a fresh arrangement every day: every planned move can be claimed, the Oracle perturbs "
    "only through its own one-tick-ahead rule, and the figures are shares of the person's net moves. The *paper* "
    "protocol replays the authors' harness: the person's fine VirtualHome script lines (several per object per "
    "tick, put-backs, lines on objects that are not graph nodes), tagged line by line against the robot's pending "
    "moves and scored with the reference's effort ledger (`skipped_repeated` saved, `corrected_repeated` "
    "perturbed, `no_need_to_move` outside the denominator), in a world that carries over from day to day, with "
    "the sample sd. Many lines are unclaimable by construction, so the same robot scores lower net saved and its "
    "own Oracle is perturbed (8.8 %). To compare with the paper's tables, quote the paper protocol; to compare "
    "methods on a benchmark where every move is claimable, quote the net protocol.")


NET_PARAGRAPH = (
    "Every table from here to the end of the report is measured under our net-move loop: the person's plan is "
    "each object's net move per tick, every day starts from the initial arrangement, and every planned move can "
    "be claimed; tables give the population sd. Table I's offline figures are the same under both protocols.")


def _pm(pair: tuple, pct: bool) -> str:
    return _fmt(pair[0], pair[1], pct)


def _assemble_paper(plan: Plan, rows: dict, out: Path | None = None) -> tuple[list[str], dict]:
    """The paper protocol's tables beside the reference harness's own figures."""
    keys = ("net_saved_pct", "perturbed_pct", "f1")
    md = ["## The paper protocol (the default: the authors' harness)", "", PROTOCOLS_PARAGRAPH, "",
          "`initiative run` (docs/protocols.md). Mean ± sample sd across households "
          f"{', '.join(plan.households)}. Every table's robots observe what the reference's robots observe, "
          "their own moves and each object's net change per tick (`--observe ticks`, the default).", ""]
    rep: dict[str, Any] = {}
    t2_names = ("paper_table2", "paper_table2_adaptive", "paper_table2_streak", "paper_table2_streak_guarded")
    t2 = [r for n in t2_names for r in rows.get(n, [])] + rows.get("paper_table2_gap_harness", [])
    users = [u for u in ("scripted", "adaptive") if any(r["user"] == u for r in t2)]
    body, table = [], {}
    entries = [(m, m, {}) for m in PAPER_METHODS]
    if rows.get("paper_table2_gap_harness"):
        entries.insert(entries.index(("gap", "gap", {})) + 1, ("gap-harness", "gap", {"preset": "harness"}))
    for key, robot, opts in entries:
        src = rows.get("paper_table2_gap_harness", []) if key == "gap-harness" else \
            [r for n in t2_names for r in rows.get(n, [])]
        name = {"gap": "GAP (shipped)", "gap-harness": "GAP (reference knobs, preset=harness)"}.get(
            key, METHOD_NAMES.get(key, key))
        line = [name]
        for u in users:
            r = _row(src, robot, u, **opts)
            if r is None:
                line += ["–"] * 3
                continue
            s = r["summary"]
            table.setdefault(key, {})[u] = s
            line += [_fmt(s[k]["mean"], s[k]["std"], k != "f1") for k in keys]
        ref = paper.REFERENCE_TABLE2.get(robot, {})
        line += [" / ".join(_pm(ref[u][k], k != "f1") for k in keys) if u in ref else "–"
                 for u in ("scripted", "llm")]
        body.append(line)
    rep["table2"] = table
    header = ["Method", *[f"{u}: {c}" for u in users for c in ("Net Saved (%)", "Perturbed (%)", "F1")],
              "reference, scripted: net / perturbed / F1", "reference, LLM user: net / perturbed / F1"]
    absent = [m for m in paper.REFERENCE_TABLE2 if m not in table]
    md += ["### Table II under the paper protocol (retrain shape: 5 warm-up days, retrain every 5, 70 scored days, "
           "no reset)", "", markdown_table(header, body), "",
           ("Reference rows not run here: " + "; ".join(
               f"{METHOD_NAMES.get(m, m)} " + " / ".join(_pm(paper.REFERENCE_TABLE2[m]["scripted"][k], k != "f1")
                                                         for k in keys) for m in absent) + " (scripted). "
            if absent else "")
           + "The paper's older GAP row: "
           + " / ".join(_pm(paper.REFERENCE_OLDER["gap"]["scripted"][k], k != "f1") for k in keys)
           + " (scripted). Our `adaptive` column is the rule-based user asked about every robot move (the "
           "reference's query rule), not the reference's LLM person (`--user llm-paper`, which needs an LLM "
           "endpoint); read it beside the reference's LLM column for direction only. STREAK meets the adaptive "
           f"user with the footnote safeguards ({', '.join(f'{k}={v}' for k, v in STREAK_SAFEGUARDS.items())}), "
           "as the reference's LLM-user cell does.", ""]
    from . import chain

    chain_md, causes = chain.chain_section(rows)
    rep["chain_causes"] = causes
    md += _paper_differences(table, causes) + chain_md
    if out is not None:  # the harness cells window by window beside the reference's (experiments/windows.py)
        from .windows import window_section

        md += window_section(rows, out, sweep_of={m: chain.harness_sweep(m) for m in ("streak", "slatepro", "nopa")})
    ar = rows.get("paper_act_reset", [])
    if ar:
        body, t = [], {}
        for m in PAPER_METHODS:
            r = _row(ar, m, "scripted")
            if r is None:
                continue
            s = r["summary"]
            t[m] = s
            ref = paper.REFERENCE_ACT_RESET.get(m)
            body.append([METHOD_NAMES.get(m, m), *[_fmt(s[k]["mean"], s[k]["std"], k != "f1") for k in keys],
                         " / ".join(_pm(ref[k], k != "f1") for k in keys) if ref else "–"])
        rep["act_reset"] = t
        cfg = LoopConfig(protocol=PAPER, shape="act-reset")
        warm = cfg.warmup_for(plan.n_days)
        md += [f"### Distribution shift at test time only (act-reset: observe {warm} days, train once, act on the "
               f"last {plan.n_days - warm} days, reset every day; scripted user)", "",
               markdown_table(["Method", "Net Saved (%)", "Perturbed (%)", "F1", "reference: net / perturbed / F1"],
                              body), ""]
    cth = list(rows.get("paper_cthresh", []))
    main = _row(rows.get("paper_table2", []), "gap", "scripted")
    if cth and main is not None:
        from ..robots.gap.config import GapConfig

        cth.append({**main, "robot_options": {**main["robot_options"], "c_thresh": GapConfig().c_thresh}})
        body = []
        for r in sorted(cth, key=lambda r: r["robot_options"]["c_thresh"]):
            c = r["robot_options"]["c_thresh"]
            ref = paper.REFERENCE_CTHRESH.get(round(c, 2))
            body.append([f"{c:g}", *[_fmt(r["summary"][k]["mean"], r["summary"][k]["std"], k != "f1") for k in keys],
                         f"{ref[0]:.1f} / {ref[1]:.1f} / {ref[2]:.3f}" if ref else "–"])
        rep["cthresh"] = {str(r["robot_options"]["c_thresh"]): r["summary"] for r in cth}
        md += ["### c_thresh sweep (GAP shipped, scripted user, paper protocol)", "",
               markdown_table(["c_thresh", "Net Saved (%)", "Perturbed (%)", "F1",
                               "reference (its GAP knobs): net / perturbed / F1"], body), ""]
    abl = []
    if main is not None:
        s0 = main["summary"]
        ref = paper.REFERENCE_ABLATIONS["full"]
        abl.append(["full (shipped GAP)", *[_fmt(s0[k]["mean"], s0[k]["std"], k != "f1") for k in keys],
                    f"{ref[0]:.1f} / {ref[1]:.1f} / {ref[2]:.3f}"])
        for slug, (label, options) in PAPER_ABLATIONS.items():
            rr = rows.get(f"paper_ablation_{slug}", [])
            if not rr:
                continue
            s = rr[0]["summary"]
            ref = paper.REFERENCE_ABLATIONS.get(label)
            abl.append([f"{label} ({', '.join(f'{k}={v}' for k, v in options.items())})",
                        *[_fmt(s[k]["mean"], s[k]["std"], k != "f1") for k in keys],
                        f"{ref[0]:.1f} / {ref[1]:.1f} / {ref[2]:.3f}" if ref else "–"])
    if len(abl) > 1:
        rep["ablations"] = abl
        md += ["### GAP ablations (scripted user, paper protocol)", "",
               markdown_table(["variant", "Net Saved (%)", "Perturbed (%)", "F1", "reference: net / perturbed / F1"],
                              abl), "",
               "The reference's acceptance-gate and build-upon ablations need its acceptance gate, which only "
               "`preset=harness` has.", ""]
    return md, rep


def _paper_differences(table: dict, causes: dict | None = None) -> list[str]:
    """Each method's difference from the reference's scripted cell, measured, with its cause: the line generated
    from the method's measured chain (experiments/chain.py) where the run has one, else paper.PAPER_CAUSES."""
    keys = (("net_saved_pct", "net saved", 1), ("perturbed_pct", "perturbed", 1), ("f1", "F1", 3))
    causes = causes or {}
    out = ["**Each method against the reference (scripted user; ours − reference) and its cause:**", ""]
    for key, per_user in table.items():
        robot = "gap" if key == "gap-harness" else key
        ref = paper.REFERENCE_TABLE2.get(robot, {}).get("scripted")
        ours = per_user.get("scripted")
        name = {"gap": "GAP (shipped)", "gap-harness": "GAP (`preset=harness`)"}.get(key, METHOD_NAMES.get(key, key))
        cause = causes.get(key) or paper.PAPER_CAUSES.get(key, "not analysed")
        if ref is None or ours is None:
            out.append(f"- **{name}**: {cause}.")
            continue
        diff = ", ".join(f"{label} {ours[k]['mean'] - ref[k][0]:+.{d}f}" for k, label, d in keys)
        out.append(f"- **{name}**: {diff}. {cause[0].upper() + cause[1:]}.")
    return out + [""]


def _public_row(r: dict) -> dict:
    return {k: v for k, v in r.items() if k != "households"} | {
        "households": {hk: {kk: vv for kk, vv in h.items() if kk not in ("days", "ledgers")}
                       for hk, h in r["households"].items()}}


DEFAULT_SEEDS = 3  # the headline tables' learned robots: at least 3 seeds (issue 36)


def reproduce_seeds(opts: ReproduceOptions) -> int:
    """Seeds of the headline tables' learned robots: ``--seeds N``, else 3 (1 for --quick and --paper-core)."""
    if opts.seeds is not None:
        if isinstance(opts.seeds, bool) or not isinstance(opts.seeds, int) or opts.seeds < 1:
            raise UsageError(f"--seeds {opts.seeds!r}: must be an integer >= 1")
        return opts.seeds
    return 1 if (opts.quick or opts.paper_core) else DEFAULT_SEEDS


def _log_seed_cost(out: Path, by_exp: dict, seed_sweeps: list[str], versions: dict, code: str, n_seeds: int,
                   jobs: int, log) -> None:
    """Say what the extra seeds cost, from the same cells' seed-0 times where an earlier run left them."""
    from .sweep import finished_cells

    done = finished_cells(out, versions, code)
    extra = [c for n in seed_sweeps for c in by_exp.get(n, [])]
    base = [c for n in seed_sweeps for c in by_exp.get(n[: -len("__seeds")], [])]
    todo = [c for c in extra if c["id"] not in done]
    est = estimate_seconds(done, base, extra)
    known = "" if not todo else (f", about {est / 60:.0f} min of worker time ({est / jobs / 60:.0f} min on "
                                 f"{jobs} worker(s)) by their seed-0 cells' times" if est else
                                 " (no seed-0 times yet to estimate their cost)")
    log(f"reproduce: {n_seeds} seeds for the headline tables' learned robots: {len(extra)} extra cell(s), "
        f"{len(todo)} to compute{known}")


def write_fingerprints(out: Path, by_exp: dict, records: dict) -> Path:
    """``OUT/fingerprints.json``: per cell (by name), the package files it imported and their sha256, so that
    ``scripts/release_check.py`` can name the cells a source change makes stale."""
    files: dict[str, str] = {}
    cells: dict[str, list[str]] = {}
    for name, cc in by_exp.items():
        for c in cc:
            rec = records.get(c["id"])
            fp = (rec or {}).get("fingerprint")
            if not isinstance(fp, dict):
                continue
            files.update(fp)
            cells[cell_label(name, c)] = sorted(fp)
    body = {"format": 1, "package": "src/initiative", "files": dict(sorted(files.items())), **group_sets(cells)}
    return atomic_write(out / "fingerprints.json", json.dumps(body, indent=0, sort_keys=True) + "\n")


def cell_label(experiment: str, cell: dict) -> str:
    """A cell's name in the report: ``experiment/robot/user[/options]/household/seedS``."""
    opts = ",".join(f"{k}={v}" for k, v in sorted(cell["robot_options"].items()))
    return "/".join([experiment, cell["robot"], cell["user"], *([opts] if opts else []), cell["household"],
                     f"seed{cell['seed']}"])


def _time_lines(rep: dict) -> list[str]:
    """This invocation's wall time and the cells' compute time (a resumed run computes only what is missing)."""
    wall = rep["wall_seconds"]
    line = (f"- wall time: {wall:.0f} s ({wall / 60:.1f} min) with {rep['jobs']} worker process(es) on "
            f"{rep['environment']['cpus']} CPU(s)")
    if "compute_seconds" in rep:
        comp = rep["compute_seconds"]
        line += (f"; the closed-loop cells' compute time: {comp:.0f} s of worker time (about "
                 f"{comp / max(1, rep['jobs']) / 60:.1f} min on {rep['jobs']} worker(s)), "
                 f"{rep.get('cells_computed_now', 0)} of {rep.get('cells_total', 0)} cells computed by this "
                 "invocation, the rest reused")
    return [line]


def _table2_time(rep: dict) -> list[str]:
    ws = rep.get("worker_seconds", {})
    t2 = sum(v for k, v in ws.items() if k.startswith("table2"))
    if not t2:
        return []
    jobs = max(1, rep["jobs"])
    return [f"- Table II alone: {t2:.0f} s of worker time, about {t2 / jobs / 60:.1f} min of wall time on "
            f"{jobs} worker(s); the rest went to Tables I and III, the sweep and the ablations"]


def _write_report(rep: dict, out: Path) -> None:
    import csv

    head = ["# initiative: reproduction report", "",
            f"- command: `{rep.get('command') or 'initiative reproduce' + (' --quick' if rep['quick'] else '')}`",
            f"- households: {', '.join(rep['households'])}; days per household: {rep['days']}",
            *_time_lines(rep),
            *_table2_time(rep),
            f"- code version: {rep['code_version']}; data version: {rep['data_version']}",
            f"- closed-loop cells computed by code version(s): {', '.join(rep['cell_code_versions'])}"
            + (" — cells reused from earlier code versions: every package file each of them imported is "
               "unchanged (its fingerprint, OUT/fingerprints.json)" if len(rep["cell_code_versions"]) > 1 else ""),
            "- stand-ins: user models and curators as listed per table; GAP runs with its default offline curator "
            "unless stated", ""]
    bad = (rep.get("validity") or {}).get("invalid_cells")
    if bad:  # an LLM role fell back beyond --llm-max-fallback: those figures measure the fallback, not the LLM
        head += [f"**INVALID: {len(bad)} cell(s) fell back beyond --llm-max-fallback** (valid: false): "
                 + "; ".join(f"{cid}: {r[0] if r else 'invalid'}" for cid, r in list(bad.items())[:3]), ""]
    if rep["not_run"]:
        head += ["Not run here:", "", *[f"- {s}" for s in rep["not_run"]], ""]
    atomic_write(out / "report.md", "\n".join(head + rep["markdown"]) + "\n")
    public = {k: v for k, v in rep.items() if k != "markdown"}
    atomic_write(out / "results.json", json.dumps(public, indent=1, default=str) + "\n")
    with atomic_open(out / "results.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["experiment", "robot", "user", "robot_options", "warmup_days", "household", *HEADLINE, "seed"])
        for name, rr in rep["sweeps"].items():
            for r in rr:
                if r["loop"].get("shape") == "act-reset":  # its warm-up is all but the acting days
                    r = {**r, "loop": {**r["loop"], "warmup_days": LoopConfig(**r["loop"]).warmup_for(rep["days"])}}
                for hk, h in r["households"].items():
                    w.writerow([name, r["robot"], r["user"], json.dumps(r["robot_options"], sort_keys=True),
                                r["loop"].get("warmup_days", 5), hk, *[f"{h[k]:.6g}" for k in HEADLINE],
                                r.get("seed", 0)])
                w.writerow([name, r["robot"], r["user"], json.dumps(r["robot_options"], sort_keys=True),
                            r["loop"].get("warmup_days", 5), "mean", *[f"{r['summary'][k]['mean']:.6g}" for k in HEADLINE],
                            r.get("seed", 0)])
