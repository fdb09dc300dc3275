"""`initiative reproduce --quick` end to end, and the Theorem 1 check."""

from __future__ import annotations

import json
import math
import random
from pathlib import Path

import numpy as np
import pytest

from initiative.cli import main
from initiative.experiments.theory import check_theorem, degradation_times, t_deg


def test_t_deg_matches_the_closed_form():
    eps0, k, delta = 0.1, 0.1, 0.05
    s, L = (1 - eps0) / k, math.log(1 / delta)
    t = t_deg(eps0, k, delta)
    lam = math.sqrt(t / 2 * L)  # the proof's lambda at that t
    assert t == pytest.approx((s + lam) / eps0)


def test_degradation_simulation_counts_errors():
    # eps0 = 1: every step is an error and the robot is degraded at once
    assert np.all(degradation_times(0.999, 0.5, 10, 50, np.random.default_rng(0)) == 1)
    # k so small that the rate never reaches 1 within the horizon
    assert np.all(degradation_times(0.01, 1e-6, 20, 50, np.random.default_rng(0)) == 21)


def test_theorem_holds_in_monte_carlo():
    for c in check_theorem(runs=2000):
        assert c.holds and c.p_degraded >= c.bound


# Six days (the first five observed without acting) keep the end-to-end runs to seconds, not minutes.
QUICK = ["reproduce", "--quick", "--days", "6", "--jobs", "2", "--quiet"]


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory, data_root) -> Path:
    out = tmp_path_factory.mktemp("quick") / "report"
    assert main([*QUICK, "--data", str(data_root), "--out", str(out)]) == 0
    return out


@pytest.mark.slow
def test_reproduce_quick(quick_report, data_root):
    out = quick_report
    md = (out / "report.md").read_text()
    assert "## Table II" in md and "## Theorem 1" in md and "Oracle" in md
    assert (out / "figures" / "timeline.png").stat().st_size > 10_000
    assert (out / "figures" / "theorem1.png").exists()
    res = json.loads((out / "results.json").read_text())
    assert res["table2"]["oracle"]["scripted"]["net_saved_pct"]["mean"] > 30
    assert (out / "results.csv").read_text().startswith("experiment,robot,user")
    # the default threshold's point of the sweep is Table II's GAP row, not a second run of the same cell
    assert res["cthresh"]["0.1"] == res["table2"]["gap"]["scripted"]
    assert set(res["cthresh"]) == {"0.05", "0.1", "0.3"}
    assert "Table II alone:" in md and res["worker_seconds"]["table2"] > 0
    # Table I: the drop with its interval, and one verdict sentence per method
    assert "drop from window F1 (scripted)" in md
    for m in ("slatepro", "streak"):
        t1 = res["table1"][m]
        assert "collapse" in t1["verdict"] and f"**{'SLaTe-PRO' if m == 'slatepro' else 'STREAK'}**" in md
        lo, hi = t1["drop"]["window"]["scripted"]["ci"]
        assert -1 <= lo <= hi <= 1
    # a second run finds every cell on disk and recomputes nothing
    cells = sorted(p.stat().st_mtime_ns for p in (out / "cells").glob("*.json"))
    csv_before = (out / "results.csv").read_text()
    assert main([*QUICK, "--data", str(data_root), "--out", str(out)]) == 0
    assert sorted(p.stat().st_mtime_ns for p in (out / "cells").glob("*.json")) == cells
    assert (out / "results.csv").read_text() == csv_before


@pytest.mark.slow
def test_reproduce_killed_at_random_points_then_resumed(quick_report, data_root, tmp_path):
    """SIGKILL twice (early, then later), every file left parses, and the resumed run gives the same figures."""
    from test_kill import all_results_parse, cmd, kill_at_random

    out = tmp_path / "report"
    argv = cmd(*QUICK[:-1], "--data", str(data_root), "--out", str(out))
    rng = random.Random(5)
    for seconds in (6.0, 20.0):
        kill_at_random(argv, tmp_path, seconds, rng)
        if out.exists():
            all_results_parse(out)
    assert main([*QUICK, "--data", str(data_root), "--out", str(out)]) == 0
    all_results_parse(out)
    assert (out / "results.csv").read_text() == (quick_report / "results.csv").read_text()
    assert json.loads((out / "results.json").read_text())["table2"] == \
        json.loads((quick_report / "results.json").read_text())["table2"]
    assert not [p for p in out.rglob("*") if ".tmp" in p.name]


@pytest.mark.slow
def test_reproduce_from_a_cell_store_recomputes_only_a_changed_cell(quick_report, data_root, tmp_path):
    """Issue 36: `--reuse STORE` (the published cells, docs/results/cells) on a fresh clone recomputes only the
    cells whose imported files changed: here none but one whose stored fingerprint names a file that differs."""
    from initiative.experiments.reproduce.store import pack

    store = tmp_path / "store"
    res = pack(quick_report, store)
    n_cells = len(list((quick_report / "cells").glob("*.json")))
    assert res.written == n_cells + len(list((quick_report / "offline").glob("*.json"))) and not res.skipped
    # one stored cell as if a file it imported had changed since it was computed
    import gzip

    victim = sorted(store.glob("*.json.gz"))[0]
    rec = json.loads(gzip.decompress(victim.read_bytes()))
    first = sorted(rec["fingerprint"])[0]
    rec["fingerprint"][first] = "0" * 64
    victim.write_bytes(gzip.compress(json.dumps(rec).encode()))

    out = tmp_path / "fresh"
    assert main([*QUICK, "--data", str(data_root), "--out", str(out), "--reuse", str(store)]) == 0
    report = json.loads((out / "results.json").read_text())
    assert report["cells_computed_now"] == 1
    # the report names its own cells (what publish packs): every stored cell, since the plan is the same
    assert report["cell_ids"] == sorted(p.name.removesuffix(".json.gz") for p in store.glob("*.json.gz"))
    assert (out / "results.csv").read_text() == (quick_report / "results.csv").read_text()
    recomputed = json.loads((out / "cells" / victim.name.removesuffix(".gz")).read_text())
    assert recomputed["fingerprint"][first] != "0" * 64


def test_the_seed_cost_line_counts_the_cells_a_reused_store_leaves_to_compute(data_root, tmp_path, monkeypatch):
    """`--reuse` fills OUT before the line that says how many seed cells are still to compute (it once said all
    180 of a fully stored report were)."""
    import initiative.experiments.reproduce.run as run
    from initiative.experiments.reproduce.plan import ReproduceOptions

    calls: list[str] = []

    class Stop(Exception):
        pass

    monkeypatch.setattr(run, "_fill_from_store", lambda *a, **k: calls.append("fill"))
    monkeypatch.setattr(run, "_log_seed_cost", lambda *a, **k: calls.append("seed cost"))

    def stop(*a, **k):
        raise Stop

    monkeypatch.setattr(run, "run_cells", stop)
    opts = ReproduceOptions(out=tmp_path / "report", data=str(data_root), reuse=str(tmp_path / "store"),
                            households="A", days=8, progress=False)
    with pytest.raises(Stop):
        run.reproduce(opts, log=lambda line: None)
    assert calls == ["fill", "seed cost"]


def test_the_header_wall_time_says_what_the_generated_part_took():
    from initiative.experiments.reproduce.write import _time_lines

    rep = {"wall_seconds": 4000.0, "jobs": 2, "environment": {"cpus": 2}}
    assert "generated" not in _time_lines(rep)[0]
    line = _time_lines({**rep, "wall_seconds_generated": 3600.0})[0]
    assert line.startswith("- wall time: 4000 s (66.7 min)") and "3600 s (60.0 min) of it for the generated" in line


def test_the_header_counts_the_generated_cells_compute_time_and_what_this_invocation_computed():
    from initiative.experiments.reproduce.write import _time_lines

    rep = {"wall_seconds": 40.0, "jobs": 2, "environment": {"cpus": 2}, "wall_seconds_generated": 5.0,
           "generated_compute_seconds": 14400.0, "generated_cells_total": 430, "generated_cells_computed_now": 0}
    line = _time_lines(rep)[0]
    assert "the generated households' cells: 14400 s of worker time (about 120.0 min on 2 worker(s)), 0 of 430" in line


def test_collected_cells_gathers_every_run_current_cells_record_nested_blocks_included(monkeypatch, tmp_path):
    from initiative.experiments import closure, runner, sweep

    monkeypatch.setattr(runner, "code_version", lambda: "v")
    monkeypatch.setattr(closure, "set_aside_stale", lambda *a, **k: [])
    monkeypatch.setattr(closure, "cell_data_versions", lambda cells: {})
    monkeypatch.setattr(sweep, "run_cells", lambda cells, out, **k: {c["id"]: {"wall_seconds": 2.0, "extra": 1}
                                                                      for c in cells} | {"other": {}})
    assert closure._collected is None
    with closure.collected_cells() as outer:
        closure.run_current_cells([{"id": "a"}], tmp_path / "x")
        with closure.collected_cells() as inner:
            closure.run_current_cells([{"id": "b"}, {"id": "c"}], tmp_path / "x")
        closure.run_current_cells([{"id": "a"}], tmp_path / "y")  # one id in another experiment's folder: kept
    assert sorted(i for _, i in inner) == ["b", "c"]  # "other" was not asked for
    assert sorted(i for _, i in outer) == ["a", "a", "b", "c"]
    assert closure._collected is None
    closure.run_current_cells([{"id": "d"}], tmp_path)  # outside a block nothing is kept
    assert len(outer) == 4


def test_a_generated_set_regenerated_into_an_old_folder_does_not_reuse_the_old_sets_cells(tmp_path):
    """A cell id leaves its data out, so the generated experiments' pools must check each cell's data version:
    the same key (g0000) of another set is another household."""
    from initiative.data.generator import generate
    from initiative.experiments.closure import run_current_cells
    from initiative.experiments.sweep import SweepConfig

    root, out = tmp_path / "data", tmp_path / "exp"
    cfg = SweepConfig(name="x", robots=["oracle"], users=["scripted"], households=["g0000"], days=7,
                      loop={"protocol": "net"})

    def run(seed: int) -> dict:
        import shutil

        shutil.rmtree(root, ignore_errors=True)
        assert generate(root, households=1, days=7, seed=seed) == ["g0000"]
        (cell,) = cfg.cells(str(root.resolve()))
        return run_current_cells([cell], out, jobs=1, progress=False)[cell["id"]]

    first = run(9000)
    again = run(9000)
    assert again["finished"] == first["finished"]  # the same set: reused, not recomputed
    other = run(9001)
    assert other["data_version"] != first["data_version"]  # recomputed on the new set's household
    assert other["result"]["counts"]["baseline"] != first["result"]["counts"]["baseline"]
