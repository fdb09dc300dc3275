"""Running ``initiative reproduce``: the plan's cells (run or reused from ``OUT/cells``), the offline evaluations,
then the report's parts, written by :mod:`.write`."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Callable

from ...atomic import atomic_write, ensure_output_dir, lock_output_dir, remove_stale_temps
from ...data.paths import load_households, parse_households, resolve_data_root
from ...errors import UsageError
from ...robots import ROBOTS
from ...robots.spec import robot_spec
from ...sim.loop import LoopConfig
from ..fingerprint import group_sets
from ..runner import code_version, make_llm_client
from ..seeds import add_seed_sweeps, estimate_seconds, spread_markdown, spread_tables
from ..sweep import group_results, run_cells
from .common import _row
from .paper_sections import NET_PARAGRAPH, _assemble_paper
from .plan import (METHOD_NAMES, OFFLINE_METHODS, SEED_TABLES, TABLE2_METHODS, Plan, ReproduceOptions,
                   _default_households, reproduce_seeds)
from .sections import _assemble, _base_report
from .write import _write_report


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
    seed_sweeps = add_seed_sweeps(plan.sweeps, n_seeds, SEED_TABLES)
    ensure_output_dir(out)
    for d in (out, out / "figures", out / "offline"):
        remove_stale_temps(d)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    versions = {h.key: h.data_version for h in households}
    code = code_version()
    by_exp = plan.cells(str(root))
    pool = plan.pool(by_exp)
    jobs = opts.jobs if opts.jobs else (os.cpu_count() or 1)
    log(f"reproduce: {len(pool)} closed-loop cells over households {','.join(keys)} ({n_days} days each), "
        f"{jobs} worker(s); results in {out}")
    if opts.reuse:  # before the seed-cost line, which counts the cells still to compute
        _fill_from_store(Path(opts.reuse), out, log)
    if seed_sweeps:
        _log_seed_cost(out, by_exp, seed_sweeps, versions, code, n_seeds, jobs, log)
    from ..closure import set_aside_stale
    from ..sweep import finished_cells

    # a finished cell whose unrecorded top-level imports changed is recomputed (experiments/closure.py)
    set_aside_stale(out, code, log=lambda line: log(f"reproduce: {line}"), only=set(pool))
    reused = set(finished_cells(out, versions, code)) & set(pool)
    records = run_cells(_order(list(pool.values())), out, jobs=jobs, backend=opts.backend,
                        ray_address=opts.ray_address, progress=opts.progress, data_versions=versions, code=code,
                        log=lambda line: log(f"reproduce: {line}"))
    wall_cells = time.perf_counter() - t0
    rows = {name: group_results([records[c["id"]] for c in cells if c["id"] in records])
            for name, cells in by_exp.items()}
    _share_points(plan, rows)

    if plan.net:
        offline = _offline_table(plan, keys, root, out, jobs, log, versions, code)
        report = _assemble(plan, rows, offline, households, out, records, by_exp)
    else:
        report = _base_report(plan, households, records, rows)
    # every headline table over seeds, both protocols' (a section of the paper part, or the end of a net-only one)
    report["seed_spread"] = spread_tables(rows, plan.row_label, SEED_TABLES)
    spread = spread_markdown(report["seed_spread"], n_seeds)
    if plan.paper:  # the default protocol's tables first, then the net protocol's
        md, report["paper_protocol"] = _assemble_paper(plan, rows, out)
        net = ["## The net-move protocol (`--protocol net`)", "", NET_PARAGRAPH, ""] if plan.net else []
        report["markdown"] = md + spread + net + list(report["markdown"])
    else:
        report["markdown"] = list(report["markdown"]) + [""] + spread
    report["protocol"] = opts.protocol
    report["wall_seconds"] = time.perf_counter() - t0
    report["wall_seconds_closed_loop"] = wall_cells
    report["worker_seconds"] = _worker_seconds(by_exp, records)
    report["jobs"] = jobs
    report["learned_seeds"] = n_seeds  # ("seeds" is a run's own seeds in results.json)
    report["command"] = opts.command or "initiative reproduce" + (" --quick" if opts.quick else "")
    # the cells' own compute time: a resumed reproduce's wall time is only what this invocation computed
    report["compute_seconds"] = sum(float(r.get("wall_seconds") or 0.0) for r in records.values())
    report["cells_computed_now"] = len(set(records) - set(reused))
    report["cells_total"] = len(records)
    report["cell_ids"] = sorted(records)  # the report's own cells: what scripts/publish.py packs into the store
    write_fingerprints(out, by_exp, records, offline_fingerprints(out, keys) if plan.net else None)
    from ...llm.validity import invalid_cells

    # cells where an LLM role fell back beyond --llm-max-fallback (cell id -> reasons)
    report["validity"] = {"cells": len(records), "invalid_cells": invalid_cells(records)}
    if opts.generated:
        t_gen = time.perf_counter()
        _add_generated(report, plan, opts, out, jobs, log)
        # the header's wall time is the whole invocation's, the generated part included (it once left it out)
        report["wall_seconds_generated"] = time.perf_counter() - t_gen
        report["wall_seconds"] = time.perf_counter() - t0
    _write_report(report, out)
    return report


def _fill_from_store(store: Path, out: Path, log) -> None:
    """``--reuse STORE``: the stored cells OUT lacks, before the usual checks decide which of them are current."""
    from .store import unpack

    res = unpack(store, out)
    for line in res.bad:
        log(f"reproduce: {line}")
    log(f"reproduce: --reuse {store}: {res.copied} stored file(s) copied into {out} ({res.present} already there); "
        "each is reused only if every package file it imported is unchanged")


def _add_generated(report: dict, plan: "Plan", opts: ReproduceOptions, out: Path, jobs: int, log) -> None:
    from ..closure import collected_cells
    from ..generated import reproduce_generated

    names = {m: METHOD_NAMES.get(m, m) for m in (*TABLE2_METHODS, "routine-oracle")}
    started = time.strftime("%Y-%m-%dT%H:%M:%S")  # the cells' own "finished" format: later = computed now
    with collected_cells() as recs:
        g = reproduce_generated([m for m in plan.robots], names, opts.generated, opts.days, out, jobs,
                                backend=opts.backend, ray_address=opts.ray_address, progress=opts.progress, log=log)
    report["markdown"] = list(report["markdown"]) + [""] + g.pop("markdown")
    report["generated"] = g
    # the generated cells' own compute time: a rerun that reuses them has a wall time of seconds
    report["generated_compute_seconds"] = sum(float(r.get("wall_seconds") or 0.0) for r in recs.values())
    report["generated_cells_total"] = len(recs)
    report["generated_cells_computed_now"] = sum(1 for r in recs.values() if str(r.get("finished", "")) >= started)


def _share_points(plan: Plan, rows: dict[str, list[dict]]) -> None:
    """Copy each shared point's source row into its sweep (``Plan.shared_points``: the c_thresh sweep's default
    threshold is Table II's GAP row)."""
    for exp, pt in plan.shared_points.items():
        main = _row(rows.get(pt.source, []), pt.robot, pt.user)
        if exp in rows and main is not None:
            rows[exp].append({**main, "robot_options": {**main["robot_options"], pt.key: pt.value}})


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


def _reusable(path: Path, want: dict[str, str]) -> bool:
    """An offline result on disk computed on the same data and days (and parses), every package file it
    imported unchanged since: reused across commits as a closed-loop cell is. A result without a fingerprint
    (an older reproduce's) is reused only at the code version it records."""
    from ..closure import closure_stale
    from ..sweep import stale_code

    try:
        r = json.loads(path.read_text(encoding="utf-8"))
        key = dict(r.get("reuse_key") or {})
    except (OSError, ValueError, AttributeError, TypeError):
        return False
    rec = {"fingerprint": r.get("fingerprint"), "code_version": key.pop("code_version", None)}
    code = want.get("code_version")
    return (key == {k: v for k, v in want.items() if k != "code_version"} and stale_code(rec, code) is None
            and closure_stale(rec, code) is None)


def _offline_table(plan: Plan, keys, root, out: Path, jobs: int, log, versions: dict[str, str] | None = None,
                   code: str | None = None) -> dict:
    """Table I's offline column: one resumable offline evaluation per (method, household), in parallel."""
    methods = [m for m in OFFLINE_METHODS if m in ROBOTS]
    try:
        from ..offline import offline_to_file, summarize_offline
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
            joblib.delayed(offline_to_file)(m, hk, str(root), plan.opts.days, str(p), want[hk]) for m, hk, p in missing)
    res = {}
    for m in methods:
        per = {hk: json.loads((out / "offline" / f"{m}-{hk}.json").read_text())["households"][hk] for hk in keys}
        res[m] = {"households": per, "summary": summarize_offline(per)}
    return {"available": True, "results": res}


def _log_seed_cost(out: Path, by_exp: dict, seed_sweeps: list[str], versions: dict, code: str, n_seeds: int,
                   jobs: int, log) -> None:
    """Say what the extra seeds cost, from the same cells' seed-0 times where an earlier run left them."""
    from ..sweep import finished_cells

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


def offline_fingerprints(out: Path, keys) -> dict[str, dict]:
    """Table I's offline evaluations as fingerprinted entries, named as cells are
    (``table1_offline/METHOD/offline/HOUSEHOLD/seed0``); those written before offline results had one are left out."""
    found: dict[str, dict] = {}
    for m in OFFLINE_METHODS:
        for hk in keys:
            try:
                fp = json.loads((out / "offline" / f"{m}-{hk}.json").read_text(encoding="utf-8")).get("fingerprint")
            except (OSError, ValueError, AttributeError):
                continue
            if isinstance(fp, dict) and fp:
                found[f"table1_offline/{m}/offline/{hk}/seed0"] = fp
    return found


def write_fingerprints(out: Path, by_exp: dict, records: dict, extra: dict[str, dict] | None = None) -> Path:
    """``OUT/fingerprints.json``: per cell (by name), the package files it imported and their sha256, so that
    ``scripts/release_check.py`` can name the cells a source change makes stale; ``extra``: other fingerprinted
    results by name (Table I's offline evaluations)."""
    files: dict[str, str] = {}
    cells: dict[str, list[str]] = {}
    from ..closure import widened

    for label, fp in (extra or {}).items():
        fp = widened(fp)
        files.update(fp)
        cells[label] = sorted(fp)
    for name, cc in by_exp.items():
        for c in cc:
            rec = records.get(c["id"])
            fp = (rec or {}).get("fingerprint")
            if not isinstance(fp, dict):
                continue
            fp = widened(fp)  # with the files it ran but could not record (experiments/closure.py)
            files.update(fp)
            cells[cell_label(name, c)] = sorted(fp)
    body = {"format": 1, "package": "src/initiative", "files": dict(sorted(files.items())), **group_sets(cells)}
    return atomic_write(out / "fingerprints.json", json.dumps(body, indent=0, sort_keys=True) + "\n")


def cell_label(experiment: str, cell: dict) -> str:
    """A cell's name in the report: ``experiment/robot/user[/options]/household/seedS``."""
    opts = ",".join(f"{k}={v}" for k, v in sorted(cell["robot_options"].items()))
    return "/".join([experiment, cell["robot"], cell["user"], *([opts] if opts else []), cell["household"],
                     f"seed{cell['seed']}"])
