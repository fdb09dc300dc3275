"""Writing the report: ``report.md`` (its header, then the sections' markdown), ``results.json`` and ``results.csv``."""

from __future__ import annotations

import json
from pathlib import Path

from ...atomic import atomic_open, atomic_write
from ...metrics import HEADLINE
from ...sim.loop import LoopConfig


def _time_lines(rep: dict) -> list[str]:
    """This invocation's wall time and the cells' compute time (a resumed run computes only what is missing)."""
    wall = rep["wall_seconds"]
    line = (f"- wall time: {wall:.0f} s ({wall / 60:.1f} min) with {rep['jobs']} worker process(es) on "
            f"{rep['environment']['cpus']} CPU(s)")
    if rep.get("wall_seconds_generated") is not None:
        g = rep["wall_seconds_generated"]
        line += f", {g:.0f} s ({g / 60:.1f} min) of it for the generated households (`--generated`)"
    if "compute_seconds" in rep:
        comp = rep["compute_seconds"]
        line += (f"; the closed-loop cells' compute time: {comp:.0f} s of worker time (about "
                 f"{comp / max(1, rep['jobs']) / 60:.1f} min on {rep['jobs']} worker(s)), "
                 f"{rep.get('cells_computed_now', 0)} of {rep.get('cells_total', 0)} cells computed by this "
                 "invocation, the rest reused")
    if "generated_compute_seconds" in rep:
        comp = rep["generated_compute_seconds"]
        line += (f"; the generated households' cells: {comp:.0f} s of worker time (about "
                 f"{comp / max(1, rep['jobs']) / 60:.1f} min on {rep['jobs']} worker(s)), "
                 f"{rep.get('generated_cells_computed_now', 0)} of {rep.get('generated_cells_total', 0)} computed by "
                 "this invocation")
    return [line]


def _table2_time(rep: dict) -> list[str]:
    ws = rep.get("worker_seconds", {})
    t2 = sum(v for k, v in ws.items() if k.startswith("table2"))
    if not t2:
        return []
    jobs = max(1, rep["jobs"])
    return [f"- Table II alone: {t2:.0f} s of worker time, about {t2 / jobs / 60:.1f} min of wall time on "
            f"{jobs} worker(s); the rest went to Tables I and III, the sweep and the ablations"]


def _header(rep: dict) -> list[str]:
    """The report's header: command, households, times, versions, invalid cells and what was not run."""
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
    return head


def _write_csv(rep: dict, out: Path) -> None:
    """``results.csv``: one line per (experiment, cell, household) and one per cell's mean over households."""
    import csv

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


def _write_report(rep: dict, out: Path) -> None:
    atomic_write(out / "report.md", "\n".join(_header(rep) + rep["markdown"]) + "\n")
    public = {k: v for k, v in rep.items() if k != "markdown"}
    atomic_write(out / "results.json", json.dumps(public, indent=1, default=str) + "\n")
    _write_csv(rep, out)
