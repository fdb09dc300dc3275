"""SLaTe-PRO ``preset=harness`` on our training schedule against the reference's (issue 32's last SLaTe-PRO step).

Runs, side by side and one process each, ``initiative run`` of SLaTe-PRO ``preset=harness`` (a fresh model every
round, up to 450 epochs, patience 40, validated every epoch, the best epoch kept) and of the probe
``initiative.robots.slatepro_probes:reference_schedule`` with the reference's whole schedule (validated every 5th
epoch, patience 40 validations, the last epoch kept, learning rate 0.001, moved-object accuracy, no plateau), on
the first ``--days`` days of each household (paper protocol, scripted user). Prints per 5-day window and pooled
over the scored windows: net saved, perturbed and robot moves of both, beside the reference's cell's counts over
the same windows (``experiments/data/reference_windows.json``), and the epochs each round trained:

    PYTHONPATH=src python benchmarks/slatepro_schedule.py --households A --days 40 [--seed 0] [--out DIR] \
        [--runs harness,schedule,data]

``--runs`` picks the runs (default ``harness,schedule``): ``data`` is the probe
``initiative.robots.slatepro_probes:reference_data``, the reference's schedule on the reference's days (validation
on each round's last 5 days only, training on the days before them in day order, nothing trained in the first
round: it makes no move until a round had a day to train on); ``data-literal`` acts on the first round's
initial weights, as the reference's loop does.

The probes read the data set's activity labels (privileged, as ``activity_input``), which the runner hands only
to a registered robot whose spec says so; so this script registers them as the plugin robots
``slatepro-reference-schedule`` and ``slatepro-reference-data`` (``initiative.robots.spec.register``) in each run's
process.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SRC = Path(__file__).resolve().parent.parent / "src"
sys.path.insert(0, str(SRC))

HARNESS = ["preset=harness"]
REFERENCE_SCHEDULE = ["preset=harness", "lr=0.001", "es_metric=moved_accuracy", "lr_patience=0"]
# --runs: name -> (table heading, robot, options)
RUNS = {
    "harness": ("preset=harness", "slatepro", HARNESS),
    "schedule": ("reference schedule", "slatepro-reference-schedule", REFERENCE_SCHEDULE),
    "data": ("reference schedule and days", "slatepro-reference-data", REFERENCE_SCHEDULE),
    "data-literal": ("the same, acting untrained", "slatepro-reference-data-literal", REFERENCE_SCHEDULE),
}

# run in a fresh process: register the probes as plugin robots, then the CLI
_CHILD = """
import sys
from initiative.robots.spec import RobotSpec, register
for name, factory, title in (("slatepro-reference-schedule", "reference_schedule", "SLaTe-PRO (reference schedule)"),
                             ("slatepro-reference-data", "reference_data", "SLaTe-PRO (reference schedule and days)"),
                             ("slatepro-reference-data-literal", "reference_data_literal",
                              "SLaTe-PRO (reference schedule and days, acting untrained)")):
    register(RobotSpec(name, "initiative.robots.slatepro_probes:" + factory, title,
                       "SLaTe-PRO preset=harness trained as the reference harness trains it",
                       config="initiative.robots.slatepro:SlateProConfig", learned=True,
                       privileged="labels", privileged_when={"activity_input": True}))
from initiative.cli import main
sys.exit(main(sys.argv[1:]))
"""


def _command(robot: str, opts: list[str], a: argparse.Namespace, out: Path) -> list[str]:
    cmd = [sys.executable, "-c", _CHILD, "run", "--robot", robot, "--user", "scripted",
           "--households", a.households, "--days", str(a.days), "--protocol", "paper", "--seed", str(a.seed),
           "--out", str(out), "--quiet"]
    if a.data:
        cmd += ["--data", a.data]
    for kv in opts:
        cmd += ["--robot-opt", kv]
    return cmd


def _pooled(counts: list[dict]) -> dict:
    from initiative.experiments.windows import _zero
    from initiative.metrics import paper_figures

    c = _zero()  # the counts the window series pool
    moves = 0
    for row in counts:
        for k, v in row.items():
            if k in c:
                c[k] += int(v)
        moves += int(row.get("robot_moves", 0))
    f = paper_figures(c)
    return {"net_saved_pct": f["net_saved_pct"], "perturbed_pct": f["perturbed_pct"], "robot_moves": moves}


def _ours(result: dict, last_day: int) -> tuple[list[dict], dict]:
    from initiative.experiments.windows import FIRST, our_series

    days = [d for d in result.get("days", []) if d.get("evaluated", True) and FIRST <= d["day"] < last_day]
    rows = [dict(d["counts"]) for d in days]
    return our_series({"days": days}), _pooled(rows) if rows else {}


def _reference(household: str, last_day: int) -> tuple[list[dict], dict]:
    from initiative.experiments.windows import WINDOW, reference_series, reference_windows

    ref = reference_windows()
    windows = ref["methods"]["slatepro"][household]["windows"]
    keep = sorted((int(s) for s in windows if int(s) + WINDOW <= last_day))
    series = [r for r in reference_series("slatepro", household) if r["start"] in keep]
    rows = [dict(zip(ref["fields"], windows[str(s)])) for s in keep]
    return series, _pooled(rows)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--households", default="A")
    ap.add_argument("--days", type=int, default=40,
                    help="run the first N days (a fit every 5 days from the 5th; figures over whole 5-day windows)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--data", default=None)
    ap.add_argument("--out", default=None, help="keep the runs' folders here (default: a temporary folder)")
    ap.add_argument("--runs", default="harness,schedule", help=f"comma-separated, of {', '.join(RUNS)}")
    a = ap.parse_args()
    if a.days < 10:
        ap.error(f"--days {a.days}: the first scored 5-day window is days 5-9, so at least 10 days")
    picked = [r.strip() for r in a.runs.split(",") if r.strip()]
    unknown = [r for r in picked if r not in RUNS]
    if unknown or not picked:
        ap.error(f"--runs {a.runs!r}: pick from {', '.join(RUNS)}")
    base = Path(a.out) if a.out else Path(tempfile.mkdtemp(prefix="slatepro_schedule_"))
    runs = {RUNS[r][0]: RUNS[r][1:] for r in picked}
    procs, t0 = {}, time.perf_counter()
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(SRC), os.environ.get("PYTHONPATH")]))}
    for name, (robot, opts) in runs.items():
        out = base / name.replace(" ", "_").replace("=", "_")
        procs[name] = (out, subprocess.Popen(_command(robot, opts, a, out), stdout=subprocess.DEVNULL,
                                             stderr=subprocess.PIPE, text=True, env=env))
    results = {}
    for name, (out, p) in procs.items():
        _, err = p.communicate()
        if p.returncode:
            print(f"{name}: failed (exit {p.returncode}): {err.strip()[-800:]}", file=sys.stderr)
            return 1
        results[name] = json.loads((out / "results.json").read_text())
    print(f"{len(runs)} run(s): {time.perf_counter() - t0:.0f} s wall, side by side; folders under {base}")
    from initiative.experiments.windows import FIRST, WINDOW

    last = FIRST + (a.days - FIRST) // WINDOW * WINDOW  # whole windows only: the reference's counts are per window
    for hh in a.households.split(","):
        print(f"\n## {hh}, days {FIRST}-{last - 1}, paper protocol, scripted user, seed {a.seed}\n")
        series, pooled = {}, {}
        for name, res in results.items():
            series[name], pooled[name] = _ours(res["households"][hh], last)
        series["reference"], pooled["reference"] = _reference(hh, last)
        names = list(series)
        print("| window | " + " | ".join(f"{n}: net / perturbed / moves" for n in names) + " |")
        print("|---|" + "---|" * len(names))
        for i, row in enumerate(series["reference"]):
            cells = []
            for n in names:
                r = series[n][i] if i < len(series[n]) else None
                cells.append("–" if r is None else
                             f"{r['net_saved_pct']:.1f} / {r['perturbed_pct']:.1f} / {r['robot_moves']}")
            print(f"| {row['start']}-{row['start'] + 4} | " + " | ".join(cells) + " |")
        print("| pooled | " + " | ".join(f"**{pooled[n]['net_saved_pct']:.1f} / {pooled[n]['perturbed_pct']:.1f}"
                                         f" / {pooled[n]['robot_moves']}**" for n in names) + " |")
        for name, res in results.items():
            report = res["households"][hh].get("robot_report") or {}
            fits = [t for t in report.get("training", []) if isinstance(t, dict)]
            print(f"\n{name}: epochs per round {[t.get('epochs') for t in fits]}, "
                  f"best (or last validated) epoch {[t.get('best_epoch') for t in fits]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
