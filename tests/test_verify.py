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
    seeds = {s: {"net_saved_pct": v, "perturbed_pct": 10.0 + s, "f1": 0.5 + s / 100} for s, v in
             enumerate((40.0, 42.0, 44.0))}
    # mean 42, sd 2, n 3: 42 ± t(2, 0.975) 4.303 x 2 x sqrt(4/3) = 42 ± 9.94
    lo, hi = V.prediction_interval([40.0, 42.0, 44.0])
    assert lo == pytest.approx(32.063, abs=1e-3) and hi == pytest.approx(51.937, abs=1e-3)
    ok, text, (n, out) = V.judge(pub, seeds, {**got, "perturbed_pct": 11.0, "f1": 0.51, "net_saved_pct": 51.9},
                                 exact=False)
    assert ok and (n, out) == (3, 0) and "net_saved_pct 51.9 in [32.1, 51.9]" in text and "prediction interval" in text
    ok, text, (n, out) = V.judge(pub, seeds, {**got, "perturbed_pct": 11.0, "f1": 0.51, "net_saved_pct": 52.0},
                                 exact=False)
    assert not ok and (n, out) == (3, 1) and "MISS" in text
    ok, text, counted = V.judge(pub, {0: pub}, {**got, "net_saved_pct": 41.9}, exact=False)
    assert ok and "no published seed spread" in text and counted == (0, 0)
    assert not V.judge(pub, {0: pub}, {**got, "net_saved_pct": 42.1}, exact=False)[0]


def test_the_prediction_interval_covers_a_new_draw_95_times_in_100():
    """Calibration: from 3 draws of a normal distribution, the next draw falls inside 95 % of the time (the
    seeds' range widened by one sd, the rule before, covered about 76 %)."""
    import numpy as np

    rng = np.random.default_rng(0)
    x = rng.normal(5.0, 2.0, size=(4000, 4))
    inside = [lo <= r[3] <= hi for r in x for lo, hi in [V.prediction_interval(list(r[:3]))]]
    assert float(np.mean(inside)) == pytest.approx(0.95, abs=0.012)


def test_allowed_misses_is_the_binomial_count_a_correct_reproduction_exceeds_at_most_one_time_in_a_hundred():
    from scipy.stats import binom

    assert V.allowed_misses(0) == 0 and V.allowed_misses(3) == 1
    for n in (3, 18, 300, 750):
        k = V.allowed_misses(n)
        assert binom.sf(k, n, 0.05) <= 0.01 < binom.sf(k - 1, n, 0.05), n


def test_the_verdict_allows_chance_misses_of_learned_figures_but_no_deterministic_one(tmp_path, data_root,
                                                                                     monkeypatch, capsys):
    """One learned figure outside its interval in a single cell (3 figures): a chance a correct reproduction
    shows (at most 1 of 3 expected at 1 % false alarm), so PASS; two of three: FAIL; a deterministic miss: FAIL."""
    from initiative.experiments import sweep

    seeds = [row("paper_table2", "gap", "A", v, seed=s, pert=10.0 + s, f1=0.5 + s / 100)
             for s, v in enumerate((40.0, 42.0, 44.0))]
    for r in seeds[1:]:
        r["experiment"] = "paper_table2__seeds"
    csv_path = write(tmp_path / "pub.csv", seeds)
    base = ["reproduce", "--verify", "--cells", "paper_table2:gap:scripted:A", "--days", "6", "--jobs", "1",
            "--quiet", "--data", str(data_root), "--against", str(csv_path), "--out", str(tmp_path / "v")]

    def rerun(figures):
        def fake(cells, out, **kw):
            return {c["id"]: {"result": dict(figures)} for c in cells}
        monkeypatch.setattr(sweep, "run_cells", fake)
        code = main(base)
        return code, capsys.readouterr().out

    code, out = rerun({"net_saved_pct": 60.0, "perturbed_pct": 11.0, "f1": 0.51})
    assert code == 0 and "MISS  paper_table2:gap" in out and "1 of 3 figure(s) outside" in out
    assert "verify: PASS" in out and "at most 1 expected by chance" in out
    code, out = rerun({"net_saved_pct": 60.0, "perturbed_pct": 30.0, "f1": 0.51})
    assert code == 1 and "verify: FAIL" in out and "2 of 3 figure(s) outside" in out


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


def test_a_sweep_point_that_is_table_twos_cell_is_verified_as_that_cell(tmp_path, data_root, monkeypatch, capsys):
    """The c_thresh sweep's default threshold has no cell of its own (the report copies Table II's GAP row into
    it): verify reruns Table II's cell once and says the sweep row is that cell, instead of naming it missing."""
    import json

    from initiative.experiments import sweep
    from initiative.robots.gap.config import GapConfig

    default = {**row("cthresh", "gap", "A", 40.0), "robot_options": json.dumps({"c_thresh": GapConfig().c_thresh})}
    other = {**row("cthresh", "gap", "A", 30.0), "robot_options": json.dumps({"c_thresh": 0.5})}
    csv_path = write(tmp_path / "pub.csv", [row("table2", "gap", "A", 40.0), default, other])
    ran: list[dict] = []

    def fake(cells, out, **kw):
        ran.extend(cells)
        net = lambda c: 30.0 if c["robot_options"].get("c_thresh") == 0.5 else 40.0  # noqa: E731
        return {c["id"]: {"result": {"net_saved_pct": net(c), "perturbed_pct": 10.0, "f1": 0.5}} for c in cells}

    monkeypatch.setattr(sweep, "run_cells", fake)
    base = ["reproduce", "--verify", "--days", "6", "--jobs", "1", "--quiet", "--data", str(data_root),
            "--against", str(csv_path)]
    assert main([*base, "--cells", "cthresh:gap:scripted:A", "--out", str(tmp_path / "v1")]) == 0
    out = capsys.readouterr().out
    assert "no such cell" not in out and "same  cthresh:gap:scripted:A" in out and "of table2:gap:scripted:A" in out
    # Table II's cell (for the default's row) and the 0.5 point; nothing named missing
    assert sorted(c["robot_options"].get("c_thresh", -1) for c in ran) == [-1, 0.5]
    ran.clear()
    main([*base, "--cells", "table2:gap:scripted:A,cthresh:gap:scripted:A", "--out", str(tmp_path / "v2")])
    out = capsys.readouterr().out
    assert len(ran) == 2 and "verify: PASS: 2 of 2" in out  # Table II's cell once, not twice


def test_a_single_seed_learned_cell_is_judged_by_its_robots_pooled_seed_spread(tmp_path):
    """A chain step or Table III cell has one published seed: the within-cell seed sd of the same robot's
    multi-seed cells (same protocol and user), pooled, gives the interval of a new draw around it."""
    import math

    from scipy.stats import t

    rows = V.read_published(write(tmp_path / "p.csv", [
        row("paper_table2", "streak", "A", 20.0, pert=10.0), row("paper_table2__seeds", "streak", "A", 22.0, seed=1,
                                                                 pert=12.0),
        row("paper_table2", "streak", "B", 30.0, pert=10.0), row("paper_table2__seeds", "streak", "B", 34.0, seed=1,
                                                                 pert=10.0),
        row("table2", "streak", "A", 0.0), row("table2__seeds", "streak", "A", 50.0, seed=1),  # other protocol
        row("paper_chain_streak_act", "streak", "A", 25.0, pert=11.0)]))
    # the protocol each experiment ran under (verify asks the plan: Plan.protocol_of)
    proto = {"paper_table2": "paper", "paper_chain_streak_act": "paper", "table2": "net"}.get
    pools = V.pooled_spreads(rows, proto)
    # deviations from the cell means: (±1, ±2) for net saved: sum of squares 2 + 8 over df 2
    sd, df = pools[("streak", "scripted", "paper")]["net_saved_pct"]
    assert df == 2 and sd == pytest.approx(math.sqrt(5))
    assert pools[("streak", "scripted", "net")]["net_saved_pct"][0] == pytest.approx(math.sqrt(1250))
    half = t.ppf(0.975, 2) * math.sqrt(5) * math.sqrt(2)  # 13.6
    (chain,) = V.select(rows, "paper_chain_streak_act")
    got = {"net_saved_pct": 25.0 + half - 0.01, "perturbed_pct": 11.0, "f1": 0.5}
    ok, text, counted = V.judge(chain, V.published_seeds(rows, chain), got, False, pools[V._pool_key(chain, proto)])
    assert ok and counted == (3, 0) and "pooled seed sd" in text
    ok, text, counted = V.judge(chain, V.published_seeds(rows, chain), {**got, "net_saved_pct": 25.0 + half + 0.01},
                                False, pools[V._pool_key(chain, proto)])
    assert not ok and counted == (3, 1) and "MISS" in text
    # a GAP probe (module:factory) pools with GAP
    probe = {**chain, "robot": "initiative.robots.gap.probes:heaviest_particle"}
    assert V._pool_key(probe, proto) == ("gap", "scripted", "paper")



def test_the_plan_says_which_protocol_each_published_experiment_ran_under():
    """What verify pools seed spreads by: the sweep's own loop, not its name."""
    from initiative.experiments.reproduce import Plan, ReproduceOptions

    plan = Plan(ReproduceOptions(households="A"), ["A"], 75, have_llm=False)
    assert plan.protocol_of("paper_chain_streak_act") == "paper" and plan.protocol_of("paper_act_reset") == "paper"
    assert plan.protocol_of("table2") == "net" and plan.protocol_of("table2__seeds") == "net"
    assert plan.protocol_of("table3") == "net" and plan.protocol_of("no_such_experiment") is None
