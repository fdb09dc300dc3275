"""Seeds as an axis: seed lists, the spread over seeds and its stratified-bootstrap interval, multi-seed runs and
sweeps, and the reproduce's extra seeds for learned robots only."""

from __future__ import annotations

import json

import pytest

from initiative.cli import main
from initiative.errors import UsageError
from initiative.experiments import seeds as S


def figs(v: float) -> dict:
    return {"net_saved_pct": v, "perturbed_pct": 10.0, "f1": 0.5, "precision": 0.5, "recall": 0.5}


def test_seed_lists_and_counts():
    assert S.parse_seed_list("0-2,7") == [0, 1, 2, 7]
    assert S.resolve_seeds([0], 3) == [0, 1, 2] and S.resolve_seeds([4], 2) == [4, 5]
    assert S.resolve_seeds([0, 3], None) == [0, 3]
    for bad in ("x", "3-1", "-1"):
        with pytest.raises(UsageError, match="--seed"):
            S.parse_seed_list(bad)
    with pytest.raises(UsageError, match="twice"):
        S.resolve_seeds([0, 1], 3)
    with pytest.raises(UsageError, match="--seeds 0"):
        S.resolve_seeds([0], 0)


def test_spread_over_seeds_and_the_stratified_interval_known_exactly():
    # households A, B; seeds 0, 1. Across-household means per seed: (1+2)/2 = 1.5 and (3+6)/2 = 4.5.
    per_seed = {0: {"A": figs(1), "B": figs(2)}, 1: {"A": figs(3), "B": figs(6)}}
    s = S.summarize_seeds(per_seed)["net_saved_pct"]
    assert s["seed_means"] == [1.5, 4.5] and s["mean"] == 3.0
    assert s["sd"] == pytest.approx(2.1213203, abs=1e-6)  # sample sd of 1.5 and 4.5
    # seeds resampled within each household: both households draw their low seed with probability 1/16 > 2.5 %,
    # so the percentile interval's ends are the all-low and the all-high resamples
    assert s["ci95"] == [pytest.approx(1.5), pytest.approx(4.5)]
    # resampling households as well (not stratified) would reach below: a resample A, A of the low seed is 1.0
    assert S.fmt_seeds(s, True) == "3.0 ± 2.1 [1.5, 4.5]"


def test_one_seed_is_a_point_and_a_deterministic_robot_is_marked():
    s = S.summarize_seeds({0: {"A": figs(1), "B": figs(3)}})
    assert s["net_saved_pct"]["ci95"] == [2.0, 2.0] and s["net_saved_pct"]["sd"] == 0.0
    assert not S.is_learned("oracle") and not S.is_learned("markov") and S.is_learned("gap")
    assert S.is_learned("mypkg.robot:make")  # unknown code may draw: seeded
    assert "(deterministic)" in S.seeds_table([("Oracle", s, False)])


def test_is_learned_reads_the_registry_attribute_first(monkeypatch):
    from dataclasses import replace

    from initiative.robots import spec as RS

    assert S.is_learned("nopa")
    monkeypatch.setattr(RS, "robot_spec", lambda name, _orig=RS.robot_spec: replace(_orig(name), learned=False)
                        if name == "nopa" else _orig(name))
    assert not S.is_learned("nopa")


def test_user_seed_only_for_a_stochastic_user():
    assert S.seed_record("gap", "scripted", {}, 3) == {"robot": 3, "user": None, "robot_learned": True}
    assert S.seed_record("oracle", "adaptive", {"noise": 0.2}, 3)["user"] == 3
    assert S.seed_record("oracle", "adaptive", {}, 3)["user"] is None


def test_run_with_seeds_writes_one_results_per_seed_and_a_summary(tmp_path, data_root, capsys):
    out = tmp_path / "r"
    assert main(["run", "--robot", "oracle", "--user", "adaptive", "--user-opt", "noise=0.3", "--households", "A,B",
                 "--days", "7", "--warmup-days", "2", "--protocol", "net", "--seeds", "3", "--data", str(data_root),
                 "--quiet", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "mean ± sd over seeds [95 %]" in text and "seed 2" in text
    per = {s: json.loads((out / f"seed-{s}" / "results.json").read_text()) for s in range(3)}
    assert [per[s]["seeds"] for s in range(3)] == [{"robot": s, "user": s, "robot_learned": False} for s in range(3)]
    summary = json.loads((out / "summary.json").read_text())
    ns = summary["summary"]["net_saved_pct"]
    assert summary["summary"]["seeds"] == [0, 1, 2] and summary["user_stochastic"]
    assert ns["seed_means"] == [pytest.approx(per[s]["summary"]["net_saved_pct"]["mean"]) for s in range(3)]
    assert ns["ci95"][0] <= ns["mean"] <= ns["ci95"][1]
    assert "environment" in per[0] and per[0]["environment"]["numpy"]


def test_sweep_seeds_option_summarizes_over_seeds(tmp_path, data_root, capsys):
    cfg = tmp_path / "s.yaml"
    cfg.write_text(json.dumps({"name": "t", "robots": ["oracle"], "users": ["scripted"], "households": ["A", "B"],
                               "days": 7, "loop": {"warmup_days": 2, "protocol": "net"}}))
    assert main(["sweep", str(cfg), "--seeds", "2", "--out", str(tmp_path / "o"), "--data", str(data_root),
                 "--jobs", "1", "--quiet"]) == 0
    assert "2 (deterministic)" in capsys.readouterr().out
    groups = json.loads((tmp_path / "o" / "summary.json").read_text())["groups"]
    assert len(groups) == 1 and groups[0]["summary"]["seeds"] == [0, 1]
    assert groups[0]["summary"]["net_saved_pct"]["sd"] == 0.0  # the Oracle and the scripted user draw nothing


def test_reproduce_adds_seeds_for_learned_robots_only(data_root):
    from initiative.experiments.reproduce import Plan, ReproduceOptions
    from initiative.experiments.reproduce.plan import SEED_TABLES

    def plan(n):
        p = Plan(ReproduceOptions(households="A"), ["A"], 75, have_llm=False)
        S.add_seed_sweeps(p.sweeps, n, SEED_TABLES)
        return p

    one, three = plan(1), plan(3)
    extra = {n: c for n, c in three.sweeps.items() if n.endswith(S.SEED_SUFFIX)}
    assert "paper_table2__seeds" in extra and "paper_act_reset__seeds" in extra
    for cfg in extra.values():
        assert cfg.seeds == [1, 2] and all(S.is_learned(r) for r in cfg.robots)
    assert "oracle" not in extra["paper_table2__seeds"].robots and "gap" in extra["paper_table2__seeds"].robots
    # Table II under both protocols (issue: every learned robot of it on >= 3 seeds), both users
    assert {"table2__seeds", "table2_streak__seeds", "table2_streak_guarded__seeds",
            "table2_gap_paper__seeds"} <= set(extra)
    assert set(extra["table2__seeds"].robots) == {"slatepro", "nopa", "gap"}
    assert set(extra["table2__seeds"].users) == {"scripted", "adaptive"}
    # seed 0 is the sweep itself: its cells (and their ids) are what they were without seeds
    root = str(data_root)
    assert {n: [c["id"] for c in cc] for n, cc in one.cells(root).items()} == \
        {n: [c["id"] for c in cc] for n, cc in three.cells(root).items() if not n.endswith(S.SEED_SUFFIX)}


def test_differences_outside_the_spread():
    a = {"net_saved_pct": {"mean": 40.0, "ci95": [39.0, 41.0]}}
    b = {"net_saved_pct": {"mean": 30.0, "ci95": [29.0, 31.0]}}
    c = {"net_saved_pct": {"mean": 30.5, "ci95": [29.5, 31.5]}}
    text = " ".join(S.differences({"A": a, "B": b, "C": c}))
    assert "outside the seed spread (95 % intervals apart): A − C +9.5; A − B +10.0." in text
    assert "Within it" in text and "C − B +0.5" in text


@pytest.mark.slow
# a `--protocol paper` reproduce writes no net Table II, which the schema requires (as before this test)
@pytest.mark.results_schema_exempt
def test_reproduce_with_seeds_reports_the_spread(tmp_path, data_root):
    out = tmp_path / "report"
    argv = ["reproduce", "--quick", "--days", "6", "--protocol", "paper", "--seeds", "2", "--jobs", "2", "--quiet",
            "--data", str(data_root), "--out", str(out)]
    assert main(argv) == 0
    md = (out / "report.md").read_text()
    assert f"- command: `initiative {' '.join(argv)}`" in md
    assert "the closed-loop cells' compute time:" in md and "cells computed by this invocation" in md
    assert "The headline tables over seeds" in md and "1 (deterministic)" in md
    rows = (out / "results.csv").read_text().splitlines()
    assert rows[0].endswith(",seed")
    assert any(r.startswith("paper_table2__seeds,gap,scripted,") and r.endswith(",1") for r in rows)
    rep = json.loads((out / "results.json").read_text())
    gap = rep["seed_spread"]["Table II (paper protocol), scripted user"]["GAP"]
    assert gap["seeds"] == [0, 1] and gap["learned"]
    assert rep["seed_spread"]["Table II (paper protocol), scripted user"]["Oracle"]["seeds"] == [0]
    fp = json.loads((out / "fingerprints.json").read_text())
    assert "paper_table2__seeds/gap/scripted/A/seed1" in fp["cells"]
    assert "robots/oracle.py" in fp["sets"][fp["cells"]["paper_table2/oracle/scripted/A/seed0"]]
    # resumed: nothing recomputed, and the header says so
    assert main(argv) == 0
    assert "0 of" in (out / "report.md").read_text().split("cells computed by this invocation")[0].rsplit(";", 1)[1]
