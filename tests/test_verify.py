"""``reproduce --verify``: which published rows a subset names, the tolerance per kind of robot, and a rerun
against a hand-made results.csv (a figure moved by 0.001 is a miss for a deterministic robot)."""

from __future__ import annotations

import csv

import pytest

from initiative.cli import main
from initiative.errors import UsageError
from initiative.experiments import verify as V

HEAD = ["experiment", "robot", "user", "robot_options", "warmup_days", "household", "net_saved_pct",
        "perturbed_pct", "f1", "precision", "recall", "seed"]


def row(exp, robot, hh, net, seed=0, user="scripted", pert=10.0, f1=0.5):
    return dict(zip(HEAD, [exp, robot, user, "{}", "5", hh, f"{net:.6g}", f"{pert:.6g}", f"{f1:.6g}", "0.5", "0.5",
                           str(seed)]))


def write(path, rows):
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, HEAD)
        w.writeheader()
        w.writerows(rows)
    return path


def test_subset_selection(tmp_path):
    p = write(tmp_path / "r.csv", [row("paper_table2", "oracle", "A", 51), row("paper_table2", "oracle", "B", 50),
                                   row("paper_table2", "gap", "A", 44), row("paper_table2", "gap", "mean", 44),
                                   row("paper_table2__seeds", "gap", "A", 45, seed=1)])
    rows = V.read_published(p)
    assert len(V.select(rows, None)) == 3  # seed-0 household rows only
    assert [r["household"] for r in V.select(rows, "paper_table2:oracle")] == ["A", "B"]
    assert len(V.select(rows, "paper_table2:gap:scripted:A")) == 1
    with pytest.raises(UsageError, match="no such cell"):
        V.select(rows, "table2:gap")
    assert set(V.published_seeds(rows, V.select(rows, "paper_table2:gap")[0])) == {0, 1}


def test_tolerances():
    pub = {m: f"{v:.6g}" for m, v in (("net_saved_pct", 40.0), ("perturbed_pct", 10.0), ("f1", 0.5))}
    got = {"net_saved_pct": 40.0, "perturbed_pct": 10.0, "f1": 0.5}
    assert V.judge(pub, {}, got, exact=True)[0]
    assert not V.judge(pub, {}, {**got, "f1": 0.5001}, exact=True)[0]
    seeds = {s: {"net_saved_pct": v, "perturbed_pct": 10.0, "f1": 0.5} for s, v in enumerate((40.0, 42.0, 44.0))}
    ok, text = V.judge(pub, seeds, {**got, "net_saved_pct": 45.9}, exact=False)  # sd 2: [38, 46]
    assert ok and "net_saved_pct 45.9 in [38.0, 46.0]" in text
    assert not V.judge(pub, seeds, {**got, "net_saved_pct": 46.5}, exact=False)[0]
    ok, text = V.judge(pub, {0: pub}, {**got, "net_saved_pct": 41.9}, exact=False)
    assert ok and "no published seed spread" in text
    assert not V.judge(pub, {0: pub}, {**got, "net_saved_pct": 42.1}, exact=False)[0]


def test_verify_reruns_and_compares(tmp_path, data_root, capsys):
    from initiative.experiments.reproduce import Plan, ReproduceOptions
    from initiative.experiments.sweep import run_cells

    plan = Plan(ReproduceOptions(households="A", days=6), ["A"], 6, have_llm=False)
    (cell,) = [c for c in plan.cells(str(data_root))["paper_table2"] if c["robot"] == "oracle"
               and c["user"] == "scripted"]
    res = run_cells([cell], tmp_path / "ref", progress=False)[cell["id"]]["result"]
    good = write(tmp_path / "good.csv", [row("paper_table2", "oracle", "A", res["net_saved_pct"],
                                             pert=res["perturbed_pct"], f1=res["f1"])])
    base = ["reproduce", "--verify", "--cells", "paper_table2:oracle:scripted:A", "--days", "6", "--jobs", "1",
            "--quiet", "--data", str(data_root)]
    assert main([*base, "--against", str(good), "--out", str(tmp_path / "v1")]) == 0
    out = capsys.readouterr().out
    assert "ok    paper_table2:oracle:scripted:A: exact (deterministic)" in out and "verify: PASS: 1 of 1" in out
    bad = write(tmp_path / "bad.csv", [row("paper_table2", "oracle", "A", res["net_saved_pct"] + 0.001,
                                           pert=res["perturbed_pct"], f1=res["f1"])])
    assert main([*base, "--against", str(bad), "--out", str(tmp_path / "v2")]) == 1
    out = capsys.readouterr().out
    assert "MISS  paper_table2:oracle:scripted:A" in out and "verify: FAIL: 0 of 1" in out


def test_cells_without_verify_is_a_usage_error(capsys):
    assert main(["reproduce", "--cells", "ci"]) == 2
    assert "--cells: only with --verify" in capsys.readouterr().err
