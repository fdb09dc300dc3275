"""``initiative view``: the per-move ledgers a run saves, the HTML page, and the page as a browser renders it.

The page is opened in headless Chromium (Debian's ``chromium``; `.ci/run` installs it): outside CI a missing
browser skips with the reason, under CI=true or INITIATIVE_REQUIRE_DATA=1 it fails.
"""

from __future__ import annotations

import gzip
import json
import os
import platform
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest

from initiative.cli import main
from initiative.data.toy import periodic_household
from initiative.experiments.runner import RESULTS_SCHEMA_VERSION, RunSpec, code_version, run_household, write_results
from initiative.metrics import aggregate
from initiative.report.ledgers import read_ledgers
from initiative.report.results import read_results
from initiative.report.view import build_page
from initiative.sim.loop import LoopConfig


def toy_results(robot: str = "oracle", n_days: int = 7, warmup: int = 5) -> dict:
    """What runner.run returns, for the periodic toy household (runner.run reads households from disk)."""
    h = periodic_household(n_days)
    spec = RunSpec(robot=robot, households=[h.key], loop=LoopConfig(protocol="net", warmup_days=warmup))
    res = run_household(spec, h)
    res["_household"] = h
    per = {h.key: res}
    # every field runner.run writes, so that the file is a results.json like any other
    return {"schema_version": RESULTS_SCHEMA_VERSION, "config": spec.config(Path("toy"), [h.key]),
            "code_version": code_version(), "data_version": h.data_version, "households": per,
            "summary": aggregate(per), "environment": {"python": platform.python_version(),
                                                       "platform": platform.platform()}, "wall_seconds": 0.0}


@pytest.fixture
def toy_run(tmp_path) -> Path:
    write_results(toy_results(), tmp_path / "run")
    return tmp_path / "run"


def test_run_saves_per_move_ledgers_that_read_back(toy_run):
    head, days = read_ledgers(toy_run, "Periodic")
    assert head["household"] == "Periodic" and head["format"] == 1
    assert {v[0] for v in head["nodes"].values()} >= {"bowl", "mug", "book", "table", "sink"}
    assert sorted(days) == list(range(7))  # warm-up days too
    res = json.loads((toy_run / "results.json").read_text())
    for rec in res["households"]["Periodic"]["days"]:
        led = days[rec["day"]]
        assert led["name"] == rec["name"] and led["evaluated"] == rec["evaluated"]
        assert len(led["plan"]) == 8 == len(led["ledger"]["outcomes"])
        # the ledger's outcomes are the day's counts in results.json
        for outcome in ("skipped", "as_is", "corrected"):
            assert led["ledger"]["outcomes"].count(outcome) == rec["counts"][outcome]
    # the one-tick Oracle on a day with no back-to-back moves: every evaluated planned move skipped
    assert days[5]["ledger"]["outcomes"] == ["skipped"] * 8
    assert days[0]["ledger"]["outcomes"] == ["as_is"] * 8  # warm-up: the robot watches
    assert "_household" not in res["households"]["Periodic"] and "_ledgers" not in res["households"]["Periodic"]


def test_ledgers_of_households_not_in_the_run_are_removed(toy_run):
    stale = toy_run / "ledgers" / "Other.jsonl.gz"
    stale.write_bytes(gzip.compress(b"{}\n"))
    write_results(toy_results(), toy_run)
    assert not stale.exists() and (toy_run / "ledgers" / "Periodic.jsonl.gz").exists()


def _unescaped(page: str) -> str:
    """plotly's JSON writes / as \\u002f (so that no string can close the script tag)."""
    return page.replace("\\u002f", "/")


def _plotly_traces(page: str) -> dict[str, int]:
    """Trace name -> number of points, from the figures' JSON in the page."""
    out = {}
    for m in re.finditer(r'"name":"([^"]+) \((\d+)\)"', page):
        out[m.group(1)] = int(m.group(2))
    return out


def test_page_shows_the_day_the_curve_and_the_table(toy_run):
    res = read_results(toy_run)
    page, note = build_page(res)
    page = _unescaped(page)
    assert note is None
    traces = _plotly_traces(page)
    assert traces["planned move skipped"] == 8 and traces["planned move done as-is"] == 0
    assert traces["robot: helpful"] == 8
    # hover: the bowl's 08:00 move was skipped because the one-tick Oracle moved it at 07:50
    assert "08:00 person's planned move<br><b>bowl</b>: cupboard → table<br><b>skipped</b>" in page.replace(
        "\\u003c", "<").replace("\\u003e", ">").replace("\\u2192", "→")
    assert "(robot move at 07:50)" in page
    assert 'id="timeline"' in page and 'id="curve"' in page and 'id="run-table"' in page
    assert "day 5 (train/005, evaluated)" in page  # default: the first evaluated day
    # self-contained: plotly.js inline, nothing fetched from the network
    assert "Plotly.newPlot" in page and len(page) > 1_000_000
    assert not re.search(r"<script[^>]+src=", page) and not re.search(r"<link[^>]+href=", page)
    table = page[page.index('id="run-table"'):]
    assert "<td>Periodic</td><td>100.0</td><td>0.0</td><td>1.000</td>" in table


def test_cli_writes_the_page_for_a_chosen_day(toy_run, capsys):
    assert main(["view", str(toy_run)]) == 0
    out = capsys.readouterr().out
    assert (toy_run / "view-Periodic-day005.html").is_file() and "view-Periodic-day005.html" in out
    assert main(["view", str(toy_run), "--household", "Periodic", "--day", "train/001", "--out",
                 str(toy_run / "d1.html")]) == 0
    page = _unescaped((toy_run / "d1.html").read_text())
    assert "day 1 (train/001, warm-up" in page and _plotly_traces(page)["planned move done as-is"] == 8


@pytest.mark.parametrize("args, message", [
    (["--household", "Z"], "unknown household 'Z'; this run has Periodic"),
    (["--day", "42"], "household Periodic has no day '42' in this run (days 0..6, train/000..train/006)"),
    (["--day", "train/099"], "has no day 'train/099'"),
    (["--out", "/nonexistent-dir/x.html"], "folder /nonexistent-dir does not exist"),
])
def test_bad_household_day_or_out_is_one_line(toy_run, capsys, args, message):
    assert main(["view", str(toy_run), *args]) == 1
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


def test_bad_run_dir_is_one_line(tmp_path, capsys):
    assert main(["view", str(tmp_path / "missing")]) == 1
    assert "no such file or directory" in capsys.readouterr().err
    assert main(["view", str(tmp_path)]) == 1
    assert "no results.json here" in capsys.readouterr().err
    (tmp_path / "results.json").write_text('{"households": {"A": {"net_saved_pct": "x"}}}')
    assert main(["view", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert "results.json: households.A.net_saved_pct: must be a number" in err and err.count("\n") == 1


def test_corrupt_ledger_file_is_one_line(toy_run, capsys):
    (toy_run / "ledgers" / "Periodic.jsonl.gz").write_bytes(b"not gzip")
    assert main(["view", str(toy_run)]) == 1
    err = capsys.readouterr().err
    # results.json names its ledgers by hash (report/store.py): a changed file is not this run's
    assert "ledgers/Periodic.jsonl.gz: missing, or not the ledger results.json names" in err and err.count("\n") == 1
    doc = json.loads((toy_run / "results.json").read_text())
    del doc["ledgers"]  # as results.json written before it named its ledgers: the file itself is read
    (toy_run / "results.json").write_text(json.dumps(doc))
    assert main(["view", str(toy_run)]) == 1
    err = capsys.readouterr().err
    assert "ledgers/Periodic.jsonl.gz: not a readable gzip JSON-lines ledger" in err and err.count("\n") == 1


def test_run_without_ledgers_gets_the_curve_and_a_note(toy_run, capsys):
    shutil.rmtree(toy_run / "ledgers")  # as a run written before ledgers/ existed
    assert main(["view", str(toy_run), "--out", str(toy_run / "old.html")]) == 0
    err = capsys.readouterr().err
    assert "no per-move ledgers" in err and "written before" in err
    page = (toy_run / "old.html").read_text()
    assert 'id="no-ledger"' in page and 'id="timeline"' not in page and 'id="curve"' in page


# -- the page in a browser ----------------------------------------------------------------------------
def _chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        found = shutil.which(name)
        if found:
            return found
    msg = "headless Chromium not found (Debian: apt-get install chromium); the HTML view is checked in a browser"
    if os.environ.get("CI", "").lower() == "true" or os.environ.get("INITIATIVE_REQUIRE_DATA"):
        pytest.fail(msg + " (CI / INITIATIVE_REQUIRE_DATA is set, so this is an error, not a skip)")
    pytest.skip(msg)


def _browser(exe: str, *args: str) -> subprocess.CompletedProcess:
    with tempfile.TemporaryDirectory() as profile:
        return subprocess.run(
            [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
             "--disable-background-networking", "--disable-component-update", "--disable-sync",
             "--hide-scrollbars", f"--user-data-dir={profile}", "--virtual-time-budget=5000",
             "--window-size=1400,1000", *args],
            capture_output=True, text=True, timeout=120)


@pytest.mark.slow
def test_page_renders_in_headless_chromium(toy_run, tmp_path):
    exe = _chromium()
    assert main(["view", str(toy_run), "--out", str(tmp_path / "page.html")]) == 0
    url = (tmp_path / "page.html").resolve().as_uri()
    shot = tmp_path / "shot.png"
    dom = _browser(exe, "--dump-dom", f"--screenshot={shot}", url)  # one launch does both
    assert dom.returncode == 0, dom.stderr[-2000:]
    html = dom.stdout
    # plotly drew both figures (its SVG roots) and their marker traces, and the table is there
    assert html.count('class="main-svg"') >= 4, "plotly did not render (no .main-svg)"
    assert len(re.findall(r'class="trace scatter', html)) >= 5
    assert len(re.findall(r'class="point"', html)) >= 16  # 8 planned moves + 8 robot moves of day 5
    assert 'id="run-table"' in html and "<td>Periodic</td>" in html
    assert shot.is_file(), dom.stderr[-2000:]
    import matplotlib.image as mpimg

    img = (mpimg.imread(str(shot))[..., :3] * 255).astype(int)
    assert img.shape[0] >= 900 and img.shape[1] >= 1300
    colours = {tuple(p) for p in img.reshape(-1, 3)[:: 7]}
    assert len(colours) > 100, f"screenshot looks blank ({len(colours)} colours)"
    ink = (img.sum(axis=2) < 600).mean()
    assert ink > 0.01, "screenshot is nearly all white"
    # the skipped planned moves are drawn in their green (#2ca02c)
    green = (abs(img[..., 0] - 44) < 20) & (abs(img[..., 1] - 160) < 20) & (abs(img[..., 2] - 44) < 20)
    assert green.sum() > 50, "no skipped-move markers in the screenshot"
