#!/usr/bin/env python3
"""Publish a finished reproduce: its report into docs/results, its cells into docs/results/cells, and the README's
headline tables and version line, and docs/protocols.md's paper-protocol table and cause lines, recomputed from it.

    initiative reproduce --jobs 2 --out report [--reuse docs/results/cells]
    python scripts/publish.py report          # then review `git diff` and commit

Everything the README's "Headline results" section quotes comes from that one reproduce: each table cell is the
mean over seeds of the across-household mean, ± the sample sd over seeds (one run: no ±), as
tests/test_readme.py recomputes it; the reference column is experiments/paper.py's REFERENCE_TABLE2. The
generated-households part (docs/results/generated/report.md, from OUT/generated.md) is written only when the
reproduce ran ``--generated N``.
Runnable by hand from the repository root; not part of CI.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import shutil
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from initiative.experiments.reproduce.store import pack  # noqa: E402

DEST = ROOT / "docs" / "results"
README = ROOT / "README.md"
FILES = ("report.md", "results.csv", "fingerprints.json")
METRICS = (("net_saved_pct", 1), ("perturbed_pct", 1), ("f1", 3))
SEED_SUFFIX = "__seeds"
# README row -> (experiment, robot) for the scripted and the adaptive column, per headline table (paper first)
PAPER_ROWS = {
    "Oracle": (("paper_table2", "oracle"),) * 2,
    "GAP (shipped)": (("paper_table2", "gap"),) * 2,
    "GAP (`preset=harness`)": (("paper_table2_gap_harness", "gap"),) * 2,
    "SLaTe-PRO": (("paper_table2", "slatepro"),) * 2,
    "SLaTe-PRO (harness¹, privileged)": (("paper_table2_slatepro_harness", "slatepro"),) * 2,
    "STREAK": (("paper_table2_streak", "streak"), ("paper_table2_streak_guarded", "streak")),
    "STREAK (harness¹)": (("paper_table2_streak_harness", "streak"), ("paper_table2_streak_harness_guarded", "streak")),
    "NOPA": (("paper_table2", "nopa"),) * 2,
    "NOPA (harness, privileged)": (("paper_table2_nopa_harness", "nopa"),) * 2,
    "time-of-day Markov": (("paper_table2", "markov"),) * 2,
}
NET_ROWS = {
    "SLaTe-PRO": (("table2", "slatepro"),) * 2,
    "STREAK": (("table2_streak", "streak"), ("table2_streak_guarded", "streak")),
    "NOPA": (("table2", "nopa"),) * 2,
    "GAP (shipped)": (("table2", "gap"),) * 2,
    "GAP (paper configuration)": (("table2_gap_paper", "gap"),) * 2,
    "time-of-day Markov": (("table2", "markov"),) * 2,
    "FreMEn": (("table2", "fremen"),) * 2,
    "Oracle": (("table2", "oracle"),) * 2,
}


# docs/protocols.md's "Every method under the paper protocol" table: row -> (experiment, robot), scripted user
PROTOCOL_ROWS = {
    "Oracle": ("paper_table2", "oracle"),
    "GAP (shipped)": ("paper_table2", "gap"),
    "GAP (`preset=harness`)": ("paper_table2_gap_harness", "gap"),
    "SLaTe-PRO": ("paper_table2", "slatepro"),
    "SLaTe-PRO (reference knobs except a fresh model per round; privileged)": ("paper_table2_slatepro_harness",
                                                                               "slatepro"),
    "STREAK": ("paper_table2_streak", "streak"),
    "STREAK (reference knobs except 500 epochs at batch 1)": ("paper_table2_streak_harness",
                                                                               "streak"),
    "NOPA": ("paper_table2", "nopa"),
    "NOPA (`preset=harness`; privileged)": ("paper_table2_nopa_harness", "nopa"),
    "time-of-day Markov": ("paper_table2", "markov"),
}
PROTOCOLS = ROOT / "docs" / "protocols.md"


class PublishError(Exception):
    pass


def figures(rows: list[dict], exp: str, robot: str, user: str) -> list[str]:
    sel = [r for r in rows if r["experiment"] in (exp, exp + SEED_SUFFIX) and r["robot"] == robot
           and r["user"] == user and r["household"] != "mean"]
    if not sel:
        raise PublishError(f"results.csv has no {exp} / {robot} / {user} rows to publish")
    seeds = sorted({r["seed"] for r in sel})
    cells = []
    for metric, digits in METRICS:
        means = [statistics.fmean(float(r[metric]) for r in sel if r["seed"] == s) for s in seeds]
        m = f"{statistics.fmean(means):.{digits}f}"
        cells.append(f"{m} ± {statistics.stdev(means):.{digits}f}" if len(means) > 1 else m)
    return cells


def reference_cell(robot: str, with_sd: bool = False) -> str:
    """The reference's scripted-user Table II figures of ``robot`` (``with_sd``: each ± its household sd)."""
    from initiative.experiments.paper import REFERENCE_TABLE2

    ref = REFERENCE_TABLE2.get(robot, {}).get("scripted")
    if not ref:
        return "–"
    return " / ".join(f"{ref[k][0]:.{d}f}" + (f" ± {ref[k][1]:.{d}f}" if with_sd else "") for k, d in METRICS)


def rewrite_table(lines: list[str], start: int, spec: dict, rows: list[dict], with_reference: bool) -> None:
    """Rewrite the figure cells of the table whose header is ``lines[start]``, keeping its rows' order and names."""
    i = start + 2
    while i < len(lines) and lines[i].startswith("| "):
        name = lines[i].strip().strip("|").split("|")[0].strip()
        key = name.replace("*", "")
        if key not in spec:
            raise PublishError(f"README row {name!r} has no results.csv mapping in scripts/publish.py")
        (exp_s, robot), (exp_a, _) = spec[key]
        cells = figures(rows, exp_s, robot, "scripted") + figures(rows, exp_a, robot, "adaptive")
        if with_reference:
            cells.append(reference_cell(robot))
        lines[i] = "| " + " | ".join([name, *cells]) + " |"
        i += 1


def update_readme(text: str, rows: list[dict], report: str) -> str:
    lines = text.splitlines()
    head = next((i for i, x in enumerate(lines) if x == "## Headline results"), None)
    if head is None:
        raise PublishError("README.md has no '## Headline results' section")
    tables = [i for i, x in enumerate(lines) if i > head and x.startswith("| Method")]
    end = next((i for i, x in enumerate(lines) if i > head and x.startswith("## ")), len(lines))
    tables = [i for i in tables if i < end]
    if len(tables) < 2:
        raise PublishError("README.md's Headline results section needs its two tables (paper, net)")
    rewrite_table(lines, tables[0], PAPER_ROWS, rows, with_reference=True)
    rewrite_table(lines, tables[1], NET_ROWS, rows, with_reference=False)
    m = re.search(r"^- code version: (\S+); data version: (\S+)$", report, re.M)
    if not m:
        raise PublishError("report.md has no '- code version: ...; data version: ...' line")
    code, data = m.groups()
    out = "\n".join(lines) + "\n"
    out, n = re.subn(r"Data `[^`]+`, code `[^`]+`", f"Data `{data}`, code `{code}`", out, count=1)
    if not n:
        raise PublishError("README.md's Headline results has no 'Data `...`, code `...`' line to update")
    return out


def _robot_moves(sweeps: dict | None, exp: str, robot: str) -> str | None:
    """``A / B / C`` robot moves of the cell's seed-0 scripted run in results.json's sweeps, or None."""
    for r in (sweeps or {}).get(exp, []):
        if r.get("robot") == robot and r.get("user") == "scripted" and int(r.get("seed") or 0) == 0:
            hh = r.get("households", {})
            return " / ".join(f"{int(hh[k]['counts']['robot_moves']):,}" for k in sorted(hh))
    return None


def update_protocols(text: str, rows: list[dict], report: str, sweeps: dict | None = None) -> str:
    """docs/protocols.md's paper-protocol table (figures from results.csv, the reference's from REFERENCE_TABLE2,
    robot moves from results.json's sweeps where given, else kept) and its cause bullets (the report's
    ``Cause (METHOD): ...`` lines), with the code version the report records."""
    lines = text.splitlines()
    head = next((i for i, x in enumerate(lines) if x.startswith("| method | ours: net saved %")), None)
    if head is None:
        raise PublishError("docs/protocols.md has no '| method | ours: net saved % ...' table")
    i = head + 2
    while i < len(lines) and lines[i].startswith("| "):
        cells = [c.strip() for c in lines[i].strip().strip("|").split("|")]
        if cells[0] not in PROTOCOL_ROWS:
            raise PublishError(f"docs/protocols.md row {cells[0]!r} has no results.csv mapping in scripts/publish.py")
        exp, robot = PROTOCOL_ROWS[cells[0]]
        moves = _robot_moves(sweeps, exp, robot) or cells[3]
        lines[i] = "| " + " | ".join([cells[0], " / ".join(figures(rows, exp, robot, "scripted")),
                                      reference_cell(robot, with_sd=True), moves]) + " |"
        i += 1
    causes = dict(re.findall(r"^Cause \((\w[\w-]*)\): (.+)$", report, re.M))
    for j, x in enumerate(lines):
        m = re.match(r"^- \*\*([\w-]+)\*\*: ", x)
        if m and m.group(1) in causes:
            lines[j] = f"- **{m.group(1)}**: {causes[m.group(1)]}"
    out = "\n".join(lines) + "\n"
    code = re.search(r"^- code version: \S+\+g(\w{7})", report, re.M)
    if code:
        out = re.sub(r"In\nthe published reproduce \(code `\w+`\)", f"In\nthe published reproduce (code `{code.group(1)}`)",
                     out, count=1)
    return out


def report_cell_ids(src: Path) -> list[str] | None:
    """The report's own cells (results.json's ``cell_ids``); None for a report written before it recorded them
    (then every cell in ``src`` is packed)."""
    path = src / "results.json"
    if not path.is_file():
        return None
    try:
        ids = json.loads(path.read_text(encoding="utf-8")).get("cell_ids")
    except (OSError, ValueError, AttributeError) as exc:
        raise PublishError(f"{path}: not a readable reproduce results.json ({exc})") from None
    if ids is not None and not (isinstance(ids, list) and all(isinstance(i, str) for i in ids)):
        raise PublishError(f"{path}: cell_ids must be a list of cell ids")
    return ids


GENERATED_HEADING = "## Generated households (held-out seeds)"


def generated_page(generated: str, report: str) -> str:
    """docs/results/generated/report.md from a reproduce's OUT/generated.md: titled, dated by the reproduce that
    made it (its command and code version, from report.md's header), its figure links pointing at the report's
    figures."""
    if not generated.startswith(GENERATED_HEADING):
        raise PublishError(f"generated.md does not start with {GENERATED_HEADING!r}: not a reproduce's generated part")
    command = re.search(r"^- command: `([^`]+)`", report, re.M)
    code = re.search(r"^- code version: (\S+);", report, re.M)
    if not command or not code or "--generated" not in command.group(1):
        raise PublishError("report.md's header names no `--generated` command and code version: "
                           "the generated part must come from the same reproduce as the report")
    # links from the page's folder (docs/results/generated) to the report and its figures (docs/results)
    up = Path(os.path.relpath(DEST, DEST / "generated")).as_posix()
    body = generated[len(GENERATED_HEADING):].lstrip("\n").replace("](figures/", f"]({up}/figures/")
    return (f"# Generated households (held-out seeds)\n\nFrom `{command.group(1)}` at code version "
            f"{code.group(1)} (net protocol), the same reproduce as [the report]({up}/report.md), whose last section "
            f"this is.\n\n{body}")


def publish(src: Path, dry_run: bool = False) -> list[str]:
    """Copy ``src``'s report into docs/results and rewrite the README and docs/protocols.md from it; ``dry_run``:
    only recompute them."""
    if not (src / "report.md").is_file() or not (dry_run or (src / "cells").is_dir()):
        raise PublishError(f"{src}: not a finished reproduce folder (needs report.md, results.csv and cells/)")
    rows = list(csv.DictReader((src / "results.csv").open(encoding="utf-8")))
    for r in rows:
        r["seed"] = int(r.get("seed") or 0)
    report = (src / "report.md").read_text(encoding="utf-8")
    readme = update_readme(README.read_text(encoding="utf-8"), rows, report)
    sweeps = None
    if (src / "results.json").is_file():
        sweeps = json.loads((src / "results.json").read_text(encoding="utf-8")).get("sweeps")
    protocols = update_protocols(PROTOCOLS.read_text(encoding="utf-8"), rows, report, sweeps)
    done = []
    if dry_run:
        return ["dry run: README tables recomputed, nothing written"]
    for name in FILES:
        shutil.copy2(src / name, DEST / name)
        done.append(f"{DEST / name}")
    for png in sorted((src / "figures").glob("*.png")):
        shutil.copy2(png, DEST / "figures" / png.name)
    done.append(f"{DEST / 'figures'}: {len(list((src / 'figures').glob('*.png')))} figure(s)")
    if (src / "generated.md").is_file():
        (DEST / "generated").mkdir(parents=True, exist_ok=True)
        (DEST / "generated" / "report.md").write_text(
            generated_page((src / "generated.md").read_text(encoding="utf-8"), report), encoding="utf-8")
        # its figures are the report's own (docs/results/figures, copied above): the page links them there
        shutil.rmtree(DEST / "generated" / "figures", ignore_errors=True)
        done.append(f"{DEST / 'generated' / 'report.md'}: the generated households' part")
    res = pack(src, DEST / "cells", cell_ids=report_cell_ids(src))
    done.append(f"{DEST / 'cells'}: {res.written} written, {res.unchanged} unchanged, {res.removed} removed"
                + (f", {res.unplanned} of OUT's cells not the report's (left out)" if res.unplanned else ""))
    code = re.search(r"^- code version: (\S+);", report, re.M)
    n = len(list((DEST / "cells").glob("*.json.gz")))
    (DEST / "cells" / "README.md").write_text(
        f"# The cells of docs/results/report.md\n\n{n} closed-loop cells of the reproduce at code "
        f"`{code.group(1) if code else '?'}` (and Table I's offline results under offline/), each cell file "
        "gzip-compressed byte for byte. `initiative reproduce --reuse docs/results/cells` starts from them and "
        "recomputes only the cells whose imported package files changed (docs/howto/reproduce-a-figure.md).\n",
        encoding="utf-8")
    done.extend(res.skipped)
    README.write_text(readme, encoding="utf-8")
    done.append(f"{README}: headline tables and versions")
    PROTOCOLS.write_text(protocols, encoding="utf-8")
    done.append(f"{PROTOCOLS}: the paper-protocol table" + ("" if sweeps else " (robot moves kept: no results.json)")
                + " and the cause lines")
    return done


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", type=Path, help="the reproduce's output folder (its --out)")
    ap.add_argument("--dry-run", action="store_true", help="check that every README row can be recomputed")
    args = ap.parse_args(argv)
    try:
        for line in publish(args.out, args.dry_run):
            print(line)
    except (PublishError, OSError) as exc:
        print(f"publish: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
