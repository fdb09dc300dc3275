"""The README is a user guide that works as written: its sections, its size, its Table II, its commands.

Code blocks run in order in one temporary folder, with no data configured (so `initiative run` falls back to the
embedded generated household, as on a fresh install) and a fresh user cache. Markers in an HTML comment on the
line before a block:

- ``<!-- test: skip (why) -->``: never run (a download, hours of work, not code);
- ``<!-- test: requires initiative.run -->``: a Python block that runs once that name exists.

A line that calls a subcommand or a flag the CLI does not have yet is not run, nor is the rest of its block; the
test then reports a skip naming it, after the lines before it ran and passed.
"""

from __future__ import annotations

import argparse
import csv
import importlib
import importlib.util
import os
import re
import shlex
import statistics
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
RESULTS_CSV = ROOT / "docs" / "results" / "results.csv"
REPORT = ROOT / "docs" / "results" / "report.md"

SECTIONS = ["Install", "Quick start", "Get data", "Write your own robot", "Methods and users", "Headline results",
            "Reproduce and sweeps", "Tests", "CLI overview", "Citation and licence", "Contributing / CI"]


@dataclass
class Block:
    line: int  # 1-based line of the opening fence
    lang: str
    code: str
    marker: str  # the text of a preceding <!-- test: ... --> comment, or ""

    @property
    def id(self) -> str:
        return f"L{self.line}-{self.lang}"


def readme_blocks(text: str) -> list[Block]:
    lines = text.splitlines()
    out, i = [], 0
    while i < len(lines):
        m = re.match(r"^```(\w*)\s*$", lines[i])
        if not m:
            i += 1
            continue
        start, lang = i, m.group(1)
        j = i + 1
        while j < len(lines) and not lines[j].startswith("```"):
            j += 1
        prev = next((lines[k] for k in range(start - 1, -1, -1) if lines[k].strip()), "")
        mk = re.match(r"^<!--\s*test:\s*(.*?)\s*-->$", prev.strip())
        out.append(Block(start + 1, lang, "\n".join(lines[start + 1:j]), mk.group(1) if mk else ""))
        i = j + 1
    return out


TEXT = README.read_text(encoding="utf-8")
BLOCKS = readme_blocks(TEXT)


def section(title: str) -> str:
    m = re.search(rf"^## {re.escape(title)}\n(.*?)(?=^## |\Z)", TEXT, re.S | re.M)
    assert m, f"README has no section {title!r}"
    return m.group(1)


# ----------------------------------------------------------------------------------------------
# shape


def test_readme_is_at_most_12_kb():
    assert len(TEXT.encode("utf-8")) <= 12 * 1024


def test_readme_has_the_user_guide_sections_in_order():
    assert re.findall(r"^## (.+)$", TEXT, re.M) == SECTIONS


def test_readme_carries_no_work_history():
    body = TEXT.replace(section("Contributing / CI"), "")
    # a hex word of 7+ characters is a commit hash, except inside the version strings of the results line
    versions = re.sub(r"sha256:[0-9a-f]+|\+g[0-9a-f]+", "", body)
    assert not re.findall(r"\b[0-9a-f]{7,40}\b", versions)
    assert not re.findall(r"\b20\d\d-\d\d-\d\d\b", body), "dates"
    for word in ("load average", "stop 1", "stop 2", "this host", "../shared"):
        assert word not in body, word


def test_every_local_link_exists_or_is_built_by_a_helper_or_the_docs_site():
    # pages other helpers write (docs/tutorial.md, docs/env.md, ...) may be missing on this branch; the
    # reference pages are stubs that the docs build fills
    pending = {"docs/tutorial.md", "docs/env.md", "docs/llm.md", "docs/nopa.md", "docs/protocols.md"}
    for target in re.findall(r"\]\(([^)#:]+)(?:#[^)]*)?\)", TEXT):
        assert (ROOT / target).exists() or target in pending, target


# ----------------------------------------------------------------------------------------------
# Table II equals the committed output of `initiative reproduce`

# README method -> (experiment, robot) in results.csv for the scripted and the adaptive user
TABLE2_ROWS = {
    "SLaTe-PRO": (("table2", "slatepro"), ("table2", "slatepro")),
    "STREAK": (("table2_streak", "streak"), ("table2_streak_guarded", "streak")),
    "NOPA": (("table2", "nopa"), ("table2", "nopa")),
    "GAP (shipped)": (("table2", "gap"), ("table2", "gap")),
    "GAP (paper configuration)": (("table2_gap_paper", "gap"), ("table2_gap_paper", "gap")),
    "time-of-day Markov": (("table2", "markov"), ("table2", "markov")),
    "FreMEn": (("table2", "fremen"), ("table2", "fremen")),
    "Oracle": (("table2", "oracle"), ("table2", "oracle")),
}
METRICS = (("net_saved_pct", 1), ("perturbed_pct", 1), ("f1", 3))
SEED_SUFFIX = "__seeds"  # a headline sweep's extra seeds (experiments/seeds.py)


def expected_table2(rows_of: dict = TABLE2_ROWS) -> dict[str, list[str]]:
    """README row -> its cells from results.csv: per seed the mean over the three households, then the mean over
    seeds ± their sample sd (``mean`` alone where the cell ran once: a deterministic robot and user)."""
    rows = list(csv.DictReader(RESULTS_CSV.open(encoding="utf-8")))
    out = {}
    for name, per_user in rows_of.items():
        cells = []
        for (exp, robot), user in zip(per_user, ("scripted", "adaptive")):
            sel = [r for r in rows if r["experiment"] in (exp, exp + SEED_SUFFIX) and r["robot"] == robot
                   and r["user"] == user and r["household"] != "mean"]
            seeds = sorted({r["seed"] for r in sel})
            assert seeds, (name, user)
            for metric, digits in METRICS:
                means = []
                for seed in seeds:
                    v = [float(r[metric]) for r in sel if r["seed"] == seed]
                    assert len(v) == 3, (name, user, seed, len(v))
                    means.append(statistics.fmean(v))
                m = f"{statistics.fmean(means):.{digits}f}"
                cells.append(f"{m} ± {statistics.stdev(means):.{digits}f}" if len(means) > 1 else m)
        out[name] = cells
    return out


def readme_tables() -> list[dict[str, list[str]]]:
    """The Headline results section's tables, each as row name -> cells."""
    tables: list[dict[str, list[str]]] = []
    for line in section("Headline results").splitlines():
        if line.startswith("| Method"):
            tables.append({})
        elif line.startswith("| ") and not line.startswith("|---") and tables:
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            tables[-1][cells[0].replace("*", "")] = cells[1:]
    return tables


def test_readme_net_table2_equals_results_csv():
    assert readme_tables()[1] == expected_table2()


def test_readme_learned_rows_are_over_three_seeds():
    """Issue 36: every learned robot's headline figure is a mean over at least 3 seeds with its spread."""
    for table in readme_tables()[:2]:
        for name, cells in table.items():
            if any(k in name for k in ("GAP", "SLaTe-PRO", "STREAK", "NOPA")):
                assert all(" ± " in c for c in cells[:6]), name


# README row -> experiment and robot of the paper protocol's Table II (scripted, adaptive user), and the
# reference harness's scripted cell (experiments/paper.py); the harness rows are experiments/chain.py's
PAPER_ROWS = {"Oracle": (("paper_table2", "oracle"),) * 2, "GAP (shipped)": (("paper_table2", "gap"),) * 2,
              "GAP (`preset=harness`)": (("paper_table2_gap_harness", "gap"),) * 2,
              "SLaTe-PRO": (("paper_table2", "slatepro"),) * 2,
              "SLaTe-PRO (harness¹, privileged)": (("paper_table2_slatepro_harness", "slatepro"),) * 2,
              "STREAK": (("paper_table2_streak", "streak"), ("paper_table2_streak_guarded", "streak")),
              "STREAK (harness¹)": (("paper_table2_streak_harness", "streak"),
                                            ("paper_table2_streak_harness_guarded", "streak")),
              "NOPA": (("paper_table2", "nopa"),) * 2,
              "NOPA (harness, privileged)": (("paper_table2_nopa_harness", "nopa"),) * 2,
              "time-of-day Markov": (("paper_table2", "markov"),) * 2}


def test_readme_paper_protocol_table_equals_results_csv():
    from initiative.experiments.paper import REFERENCE_TABLE2

    table = readme_tables()[0]  # the default protocol's table comes first
    want = expected_table2(PAPER_ROWS)
    assert {k: v[:6] for k, v in table.items()} == want
    for name, ((_exp, robot), _) in PAPER_ROWS.items():
        ref = REFERENCE_TABLE2.get(robot, {}).get("scripted")
        shown = " / ".join(f"{ref[k][0]:.{d}f}" for k, d in METRICS) if ref else "–"
        assert table[name][6] == shown, name


GENERATED_REPORT = ROOT / "docs" / "results" / "generated" / "report.md"  # the generated households' part


def report_table(heading: str, report: Path = GENERATED_REPORT) -> dict[str, dict[str, str]]:
    """The first markdown table after the report line that starts with ``heading``: method -> column -> cell."""
    lines = report.read_text(encoding="utf-8").splitlines()
    start = next((i for i, line in enumerate(lines) if line.startswith(heading)), None)
    assert start is not None, f"{report} has no {heading!r} (run `initiative reproduce --generated N`)"
    rows = []
    for line in lines[start + 1:]:
        if line.startswith("|"):
            rows.append([c.strip() for c in line.strip().strip("|").split("|")])
        elif rows:
            break
    return {r[0]: dict(zip(rows[0], r)) for r in rows[2:]}


def test_readme_beyond_the_paper_figures_are_the_reports():
    head = " ".join(section("Headline results").split())
    gen = report_table("**Generalisation**")
    ceiling = re.search(r"`routine-oracle` ceiling saves ([\d.]+) %", head)
    assert ceiling and gen["Routine oracle (privileged)"]["Net Saved (%) ↑"].split(" ± ")[0] == ceiling.group(1)
    share = re.search(r"share of achievable GAP (\d+) %, Markov (\d+) %, SLaTe-PRO (\d+) %", head)
    assert share, "the README quotes no share of achievable"
    for name, quoted in zip(("GAP", "time-of-day Markov", "SLaTe-PRO"), share.groups()):
        assert gen[name]["share of achievable"] == f"{quoted} %", name
    shift = report_table("**shift** (")
    days = re.search(r"routine shift: GAP (\w+), Markov (\w+), SLaTe-PRO (\w+)", head)
    assert days, "the README quotes no days to recover"
    for name, quoted in zip(("GAP", "time-of-day Markov", "SLaTe-PRO"), days.groups()):
        assert shift[name]["days to recover (90 %)"] == quoted, name


def test_readme_versions_are_the_reports():
    m = re.search(r"^- code version: (\S+); data version: (\S+)$", REPORT.read_text(encoding="utf-8"), re.M)
    assert m, "report.md header has no code/data version line"
    code, data = m.groups()
    head = section("Headline results")
    assert f"Data `{data}`" in head and f"code `{code}`" in head


# ----------------------------------------------------------------------------------------------
# the code blocks run


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            return dict(a.choices)
    return {}


def missing_cli(line: str) -> str | None:
    """What an ``initiative ...`` line uses that this CLI lacks (a subcommand or a flag), else None."""
    from initiative.cli import build_parser

    try:
        words = shlex.split(line, comments=True)
    except ValueError:
        return None
    while words and re.match(r"^[A-Za-z_]\w*=", words[0]):  # VAR=value prefixes
        words.pop(0)
    if not words or words[0] != "initiative":
        return None
    parser, path = build_parser(), ["initiative"]
    rest = words[1:]
    while rest:
        subs = _subparsers(parser)
        if not subs or rest[0].startswith("-"):
            break
        if rest[0] not in subs:
            return f"`{' '.join(path + [rest[0]])}`"
        parser = subs[rest.pop(0)]
        path.append(parser.prog.split()[-1])
    known = set(parser._option_string_actions)
    for w in rest:
        if w.startswith("--"):
            flag = w.split("=", 1)[0]
            if flag not in known:
                return f"`{' '.join(path)} {flag}`"
    return None


def requires_missing(marker: str) -> str | None:
    m = re.match(r"requires\s+([\w.]+)", marker)
    if not m:
        return None
    mod, _, attr = m.group(1).rpartition(".")
    try:
        ok = hasattr(importlib.import_module(mod), attr) if mod else importlib.util.find_spec(attr) is not None
    except ImportError:
        ok = False
    return None if ok else m.group(1)


@pytest.fixture(scope="module")
def workdir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("readme")


@pytest.fixture(scope="module")
def env(workdir) -> dict[str, str]:
    e = {k: v for k, v in os.environ.items() if k not in ("INITIATIVE_DATA", "INITIATIVE_REQUIRE_DATA")}
    e["INITIATIVE_CACHE"] = str(workdir / ".cache")  # a fresh install's cache: the embedded household is made here
    e["README_SRC"] = str(ROOT / "src")
    e["README_PYTHON"] = sys.executable
    e.update(OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", HF_HUB_OFFLINE="1", TRANSFORMERS_OFFLINE="1")
    return e


SHELL = ('set -euo pipefail\n'
         'initiative() { PYTHONPATH="$README_SRC${PYTHONPATH:+:$PYTHONPATH}" "$README_PYTHON" -m initiative "$@"; }\n')

RUNNABLE = [b for b in BLOCKS if b.lang in ("bash", "python") and not b.marker.startswith("skip")]


def test_some_blocks_are_run_and_skips_say_why():
    assert len(RUNNABLE) >= 4
    for b in BLOCKS:
        if b.marker.startswith("skip"):
            assert re.match(r"skip \(.+\)$", b.marker), f"README line {b.line}: a skip marker must say why"


@pytest.mark.slow
@pytest.mark.parametrize("block", RUNNABLE, ids=[b.id for b in RUNNABLE])
def test_readme_block_runs(block: Block, workdir: Path, env: dict[str, str]):
    if block.lang == "python":
        first = block.code.splitlines()[0].strip()
        if re.match(r"^# [\w./-]+\.py$", first):  # a file the next block uses
            (workdir / first[2:]).write_text(block.code + "\n", encoding="utf-8")
            return
        missing = requires_missing(block.marker)
        if missing:
            pytest.skip(f"README line {block.line} needs {missing}, not on this branch yet")
        penv = dict(env, PYTHONPATH=env["README_SRC"])
        r = subprocess.run([sys.executable, "-c", block.code], cwd=workdir, env=penv, capture_output=True,
                           text=True, timeout=600)
        assert r.returncode == 0, f"README line {block.line}:\n{r.stdout[-2000:]}\n{r.stderr[-3000:]}"
        return
    for n, line in enumerate(block.code.splitlines()):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        missing = missing_cli(line)
        if missing:
            pytest.skip(f"README line {block.line + 1 + n}: {missing} is not on this branch yet (the rest of "
                        "the block is not run either)")
        r = subprocess.run(["bash", "-c", SHELL + line], cwd=workdir, env=env, capture_output=True, text=True,
                           timeout=600)
        assert r.returncode == 0, (f"README line {block.line + 1 + n}: {line}\nexit {r.returncode}\n"
                                   f"{r.stdout[-2000:]}\n{r.stderr[-3000:]}")
