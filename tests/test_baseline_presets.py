"""STREAK, SLaTe-PRO and NOPA ``preset=harness``, their new knobs, SLaTe-PRO's window-bounded candidate space and the
measured chain (experiments/chain.py) whose cause line the report prints."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from initiative.data.toy import periodic_household
from initiative.errors import UsageError
from initiative.experiments import chain
from initiative.experiments.offline import feed_training_days
from initiative.robots import make_robot, needs_privileged, privileged_days, resolved_options
from initiative.robots.base import RobotContext
from initiative.robots.nopa import NopaConfig
from initiative.robots.predict import parse_options
from initiative.robots.slatepro import SlateProConfig
from initiative.robots.streak import StreakConfig
from initiative.sim.loop import LoopConfig

CONFIGS = {"streak": StreakConfig, "slatepro": SlateProConfig, "nopa": NopaConfig}


@pytest.mark.parametrize("name", list(CONFIGS))
def test_harness_preset_sets_its_values_and_explicit_options_win(name):
    cls = CONFIGS[name]
    cfg = parse_options(cls, {"preset": "harness"}, name)
    for k, v in cls.PRESETS["harness"].items():
        assert getattr(cfg, k) == v, k
    assert cfg.preset == "harness"
    shipped = parse_options(cls, {}, name)
    assert shipped.preset == "shipped" and shipped == cls()  # the shipped robot is the dataclass defaults
    assert any(getattr(shipped, k) != v for k, v in cls.PRESETS["harness"].items())
    key, value = next(iter(cls.PRESETS["harness"].items()))
    other = {bool: (not value) if isinstance(value, bool) else None}.get(type(value))
    if other is not None:
        assert getattr(parse_options(cls, {"preset": "harness", key: other}, name), key) == other
    with pytest.raises(UsageError, match="preset='paperr'"):
        parse_options(cls, {"preset": "paperr"}, name)


def test_privileged_presets_get_the_labels_and_say_so():
    assert needs_privileged("slatepro", {"preset": "harness"}) and needs_privileged("nopa", {"preset": "harness"})
    assert not needs_privileged("streak", {"preset": "harness"})
    assert not needs_privileged("slatepro", {}) and not needs_privileged("nopa", {})
    assert not needs_privileged("slatepro", {"preset": "harness", "activity_input": False})
    assert resolved_options("nopa", {"preset": "harness"})["episodes"] == "labels"
    h = periodic_household(3)
    with pytest.raises(UsageError, match="activity_input"):
        make_robot("slatepro", RobotContext(h.info, options={"activity_input": True}, seed=0))
    robot = make_robot("slatepro", RobotContext(h.info, options={"activity_input": True}, seed=0,
                                                privileged_days=privileged_days("slatepro", {"activity_input": True},
                                                                                h.days)))
    assert robot.privileged and robot.report()["privileged"] is True
    assert set(robot._privileged_activity) == {d.index for d in h.days}


def test_streak_l2_penalty_is_the_plain_squared_distance_and_fixed_epochs_train_every_day():
    h = periodic_household(7)
    robot = make_robot("streak", RobotContext(h.info, options={"cl": "l2", "ewc_lambda": 4.0, "early_stop": False,
                                                               "max_epochs": 2, "warm_epochs": 2, "buffer": 0,
                                                               "batch": 64}, seed=0, loop=LoopConfig(protocol="net")))
    assert float(robot._penalty()) == 0.0  # no anchor before the first round
    feed_training_days(robot, h, h.days[:5])
    assert robot.train_pending()
    assert robot.fisher is None and robot.anchor is not None  # L2 needs no Fisher information
    assert [t["epochs"] for t in robot.train_log] == [2]
    with torch.no_grad():
        for p in robot.net.parameters():
            p.add_(0.5)
    n = sum(p.numel() for p in robot.net.parameters())
    assert float(robot._penalty().detach()) == pytest.approx(0.5 * 4.0 * n * 0.25, rel=1e-5)
    with pytest.raises(UsageError, match="cl='x'"):
        parse_options(StreakConfig, {"cl": "x"}, "streak")


def test_nopa_lm_in_plan_steps_is_the_min_rank_over_particles():
    from initiative.robots.nopa import Particle

    h = periodic_household(3)
    robot = make_robot("nopa", RobotContext(h.info, options={"lm_units": "steps", "lm_reduce": "min", "T_prop": 2,
                                                             "L_max": 100.0}, seed=0))

    class Ep:
        s0 = np.zeros(len(robot.objects), dtype=np.int64)

    class Tracker:
        current = Ep()
        robot_placed: dict = {}

    robot._tracker = Tracker()
    state = np.zeros(len(robot.objects), dtype=np.int64)
    o = list(range(min(3, len(robot.objects))))
    if len(o) < 3:
        pytest.skip("toy household with fewer than three objects")
    # particle 1 plans o0 then o1 then o2; particle 2 plans o1 first
    p1 = Particle({o[0]: 7, o[1]: 8, o[2]: 9}, {(o[0], 7): 10.0, (o[1], 8): 20.0, (o[2], 9): 30.0}, set())
    p2 = Particle({o[1]: 8}, {(o[1], 8): 50.0}, set())
    robot._particles = [p1, p2]
    lm = {(c[1], c[2]): c[5] for c in robot.candidates(0, state)}
    assert lm[(o[0], 7)] == 1.0 and lm[(o[1], 8)] == 1.0  # min over particles: p2 has o1 as its next step
    assert lm[(o[2], 9)] == 100.0  # beyond the T_prop = 2 checked steps: L_max
    robot.cfg.lm_reduce = "mean"
    assert {(c[1], c[2]): c[5] for c in robot.candidates(0, state)}[(o[1], 8)] == 1.5


def test_slatepro_window_candidates_keep_only_the_windows_pairs_and_are_inert_on_a_full_window():
    h = periodic_household(8)
    opts = {"max_epochs": 1, "patience": 1, "warm_epochs": 1, "batch_days": 4}

    def fitted(train_window, days, old_pair: bool, **extra):
        robot = make_robot("slatepro", RobotContext(h.info, options={**opts, "train_window": train_window, **extra},
                                                    seed=0, loop=LoopConfig(protocol="net")))
        feed_training_days(robot, h, h.days[:days])
        if old_pair:  # the first day (outside a 3-day window) put object 0 somewhere no later day does
            robot.traces[0].parents[3:, 0] = spare
            robot.space.add(robot.traces[0].parents)
        assert robot.train_pending()
        return robot

    probe = make_robot("slatepro", RobotContext(h.info, options=opts, seed=0))
    j0 = probe.space.index
    spare = next(n for n in h.info.nodes if j0[n] in probe.space.allowed[0] and j0[n] not in probe.space.cands[0])
    kept = fitted(3, 6, True, window_candidates=False)
    assert j0[spare] in kept.space.cands[0]  # without the bound every pair ever seen stays
    bounded = fitted(3, 6, True)
    assert j0[spare] not in bounded.space.cands[0]  # a windowed retraining keeps only the window's pairs
    assert all(b <= a for a, b in zip(kept.space.cands, bounded.space.cands))
    # a window that holds every day changes nothing (every run up to 75 days with the default train_window)
    full = fitted(75, 6, True)
    off = fitted(75, 6, True, window_candidates=False)
    assert [set(c) for c in full.space.cands] == [set(c) for c in off.space.cands] and j0[spare] in full.space.cands[0]
    for a, b in zip(full.net.parameters(), off.net.parameters()):
        assert torch.equal(a, b)


def test_chain_groups_cover_each_harness_preset_exactly():
    for m in ("streak", "slatepro", "nopa"):
        steps = chain.chain_steps(m)
        assert steps[0].slug == "shipped" and steps[0].options == {}
        assert dict(steps[-1].options) == chain.harness_preset(m)  # the last group is preset=harness
    gap = chain.chain_steps("gap")
    assert gap[-1].options == {"preset": "harness"}
    assert chain.chain_steps("slatepro")[2].privileged and not chain.chain_steps("slatepro")[1].privileged


def _fake(net_perturbed: list[tuple[float, float]]) -> list[dict]:
    labels = ["shipped", "act", "activity", "fresh"]
    return [{"step": s, "label": s, "privileged": False,
             "summary": {"net_saved_pct": {"mean": n}, "perturbed_pct": {"mean": p}, "f1": {"mean": 0.3}}}
            for s, (n, p) in zip(labels, net_perturbed)]


def test_cause_line_is_generated_from_the_measured_chain():
    a = chain.cause_line("slatepro", _fake([(25.0, 22.0), (20.0, 15.0), (19.5, 14.8), (16.0, 12.0)]), top=1)
    b = chain.cause_line("slatepro", _fake([(25.0, 22.0), (24.0, 21.0), (14.0, 11.0), (16.0, 12.0)]), top=1)
    assert "act (-5.0 net saved, -7.0 perturbed)" in a and "activity" not in a.split(";")[0]
    assert "activity (-10.0 net saved, -10.0 perturbed)" in b
    assert a != b
    assert "net saved -0.6" in a  # 16.0 against the reference's 16.6
    assert "to preset=harness" in a
    partial = chain.cause_line("slatepro", _fake([(25.0, 22.0), (20.0, 15.0)]))
    assert "to 'act' (the later steps were not run)" in partial


def test_the_report_prints_the_chain_generated_cause():
    from initiative.experiments.reproduce import _paper_differences

    rows = {"paper_table2": [{"robot": "slatepro", "user": "scripted", "robot_options": {},
                              "summary": _fake([(25.0, 22.0)])[0]["summary"]}]}
    for st, (n, p) in zip(chain.chain_steps("slatepro")[1:], [(20.0, 15.0), (19.0, 14.0), (16.0, 12.0)]):
        rows[chain.sweep_name("slatepro", st)] = [{"robot": "slatepro", "user": "scripted",
                                                  "robot_options": dict(st.options),
                                                  "summary": _fake([(n, p)])[0]["summary"]}]
    md, causes = chain.chain_section(rows, ["slatepro"])
    assert causes["slatepro"] == chain.cause_line("slatepro", chain.measured_chain("slatepro", rows))
    assert any("reference harness" in line for line in md)
    table = {"slatepro": {"scripted": {k: {"mean": v, "std": 0.0} for k, v in
                                       (("net_saved_pct", 25.0), ("perturbed_pct", 22.0), ("f1", 0.3))}}}
    text = "\n".join(_paper_differences(table, causes))
    assert "measured chain from shipped to preset=harness" in text.lower()
    assert "fine-tunes" not in text and "capped at 8" not in text


def test_stored_reference_windows_have_provenance_and_sum_to_the_cells_totals():
    from initiative.experiments import windows

    ref = windows.reference_windows()
    assert ref["source"]["repo"] == "Maithili/GAP" and len(ref["source"]["commit"]) == 40
    assert ref["source"]["path"].startswith("results_final/")
    for m in ("streak", "slatepro", "nopa", "gap"):
        assert set(ref["methods"][m]) == {"A", "B", "C"}
        for h, e in ref["methods"][m].items():
            assert sorted(map(int, e["windows"])) == list(range(5, 75, 5))  # 14 windows of 5 scored days
            sums = [sum(w[i] for w in e["windows"].values()) for i in range(len(ref["fields"]))]
            assert sums == e["totals"], (m, h)
    # the reference's STREAK A: 27.4 net saved, 28.8 perturbed (recomputed from its results_final counts)
    from initiative.metrics import paper_figures

    e = ref["methods"]["streak"]["A"]
    c = dict(zip(ref["fields"], e["totals"])) | {"accepted": 0, "done_early": 0, "corrected_despite_correct": 0,
                                                 "undo": 0, "redirected": 0}
    fig = paper_figures(c)
    assert round(fig["net_saved_pct"], 1) == 27.4 and round(fig["perturbed_pct"], 1) == 28.8
    # the reference's GAP cell (hybrid_scripted): its totals give the Table II row the reference reports
    from initiative.experiments.paper import REFERENCE_TABLE2

    figs = [paper_figures(dict(zip(ref["fields"], ref["methods"]["gap"][h]["totals"]))
                          | {"accepted": 0, "done_early": 0, "corrected_despite_correct": 0, "undo": 0,
                             "redirected": 0}) for h in "ABC"]
    for k in ("net_saved_pct", "perturbed_pct"):
        mean = sum(f[k] for f in figs) / 3
        assert round(mean, 1) == REFERENCE_TABLE2["gap"]["scripted"][k][0], k
    assert round(figs[0]["net_saved_pct"], 1) == 37.1 and round(figs[0]["perturbed_pct"], 1) == 9.6


def test_window_figure_pools_a_runs_days_into_the_references_windows(tmp_path):
    from initiative.experiments import windows

    def day(i, skipped, corrected, as_is):
        c = {"skipped": skipped, "skipped_repeated": 0, "corrected": corrected, "corrected_repeated": 0,
             "corrected_despite_correct": 0, "done_as_is": as_is, "done_early": 0, "accepted": 0,
             "no_need_to_move": 0, "undo": 0, "redirected": 0, "robot_moves": skipped + corrected}
        return {"day": i, "evaluated": i >= 5, "counts": c}

    fake = {"days": [day(i, 1, 0, 9) for i in range(0, 10)] + [day(i, 5, 5, 0) for i in range(10, 15)]}
    series = windows.our_series(fake)
    assert [w["start"] for w in series] == [5, 10]
    assert series[0]["net_saved_pct"] == pytest.approx(10.0) and series[1]["perturbed_pct"] == pytest.approx(50.0)
    assert series[0]["robot_moves"] == 5
    path = windows.window_figure("nopa", {"A": fake}, tmp_path / "w.png")
    assert path.is_file() and path.stat().st_size > 1000
    rows = {chain.harness_sweep("nopa"): [{"user": "scripted", "households": {"A": fake}}]}
    md = windows.window_section(rows, tmp_path, sweep_of={"nopa": chain.harness_sweep("nopa")})
    assert "![nopa per window against the reference](figures/windows_nopa.png)" in md
    assert (tmp_path / "figures" / "windows_nopa.png").is_file()
    # the reproduce draws every stored method from its Table II harness row (the last chain step it runs), so
    # STREAK and SLaTe-PRO, whose final chain steps are --chain-full only, get a figure that says what it lacks
    from initiative.experiments.reproduce import Plan, ReproduceOptions

    default = Plan(ReproduceOptions(), ["A"], 75, have_llm=False)
    for m in windows.reference_methods():
        assert chain.table_harness_sweep(m) in default.sweeps, m
    label = chain.table_harness_label("streak", "ours")
    assert "without" in label
    rows = {chain.table_harness_sweep("streak"): [{"user": "scripted", "households": {"A": fake}}]}
    md = windows.window_section(rows, tmp_path, sweep_of={"streak": chain.table_harness_sweep("streak")},
                                label_of={"streak": label})
    assert f"*streak*: {label}." in md and (tmp_path / "figures" / "windows_streak.png").is_file()


def test_the_full_reproduce_runs_every_chain_step_and_the_core_none():
    from initiative.experiments.reproduce import Plan, ReproduceOptions

    full = Plan(ReproduceOptions(chain_full=True), ["A"], 75, have_llm=False)
    default = Plan(ReproduceOptions(), ["A"], 75, have_llm=False)
    steps = {st.slug: st for st in chain.chain_steps("streak")}
    # 500 epochs at batch 1: about 16 CPU h a household; the steps before it, minutes a cell
    assert chain.sweep_name("streak", steps["epochs"]) not in default.sweeps
    for slug in ("act", "l2", "model", "destinations"):
        assert chain.sweep_name("streak", steps[slug]) in default.sweeps
    assert [st.slug for st in chain.chain_steps("streak")][-2:] == ["destinations", "epochs"]
    assert chain.harness_sweep("nopa") in default.sweeps
    assert any("500 epochs at batch 1" in s for s in default.skipped)
    for m in chain.METHODS:
        for st in chain.chain_steps(m)[1:]:
            name = chain.sweep_name(m, st)
            if m == "gap" and st.slug == "harness":
                assert name not in full.sweeps  # Table II's own GAP preset=harness cell is that step
                continue
            cfg = full.sweeps[name]
            assert cfg.robot_options == dict(st.options) and cfg.users == ["scripted"]
            assert cfg.loop == {"protocol": "paper"}
    core = Plan(ReproduceOptions(paper_core=True), ["A"], 75, have_llm=False)
    assert not any(n.startswith("paper_chain_") for n in core.sweeps)


def test_chain_full_is_a_reproduce_flag_and_the_skip_line_names_it(monkeypatch):
    """`reproduce --chain-full` reaches ReproduceOptions (no Python needed to run the expensive steps)."""
    from initiative.cli import reproduce as cli_reproduce
    from initiative.cli import build_parser

    seen = {}
    monkeypatch.setattr(cli_reproduce, "reproduce", lambda opts: seen.setdefault("opts", opts) and
                        {"wall_seconds": 0.0})
    args = build_parser().parse_args(["reproduce", "--chain-full", "--out", "x"])
    assert args.func(args) == 0 and seen["opts"].chain_full
    args = build_parser().parse_args(["reproduce", "--out", "x"])
    seen.clear()
    assert args.func(args) == 0 and not seen["opts"].chain_full
    assert all("`reproduce --chain-full` runs it" in s for s in chain.not_run(["streak", "slatepro"]))


def _summary(n: float, p: float, f1: float = 0.3) -> dict:
    return {k: {"mean": v, "std": 0.5} for k, v in (("net_saved_pct", n), ("perturbed_pct", p), ("f1", f1))}


def test_table2_has_a_harness_row_for_every_learned_method_under_both_users(data_root):
    """Issue 32: Table II prints shipped and harness rows for every learned method; a baseline's harness row is
    its chain's last step that runs (under the scripted user the chain's own cells), named by what it lacks."""
    from initiative.experiments.reproduce import Plan, ReproduceOptions
    from initiative.experiments.reproduce.paper_sections import _paper_table2_section
    from initiative.experiments.reproduce.plan import SEED_TABLES, STREAK_SAFEGUARDS

    p = Plan(ReproduceOptions(), ["A"], 75, have_llm=False)
    for m in ("slatepro", "streak", "nopa"):
        step, left = chain.last_run_step(m)
        cfg = p.sweeps[chain.table_harness_sweep(m)]
        assert cfg.robot_options == dict(step.options) and cfg.loop == {"protocol": "paper"}
        assert ("adaptive" in cfg.users) == (m != "streak")
        assert (m == "nopa") == (not left)  # NOPA's whole preset runs; STREAK's and SLaTe-PRO's last step does not
        assert any(chain.table_harness_sweep(m) in names for names, _u in SEED_TABLES.values())
    guarded = p.sweeps["paper_table2_streak_harness_guarded"]
    assert guarded.users == ["adaptive"] and guarded.robot_options["max_moves"] == STREAK_SAFEGUARDS["max_moves"]
    # the scripted harness cells are the chain's own: the same ids, run once
    root = str(data_root)
    ids = {n: {c["id"] for c in cfg.cells(root) if c["user"] == "scripted"} for n, cfg in p.sweeps.items()}
    for m in ("slatepro", "streak", "nopa"):
        step, _left = chain.last_run_step(m)
        assert ids[chain.table_harness_sweep(m)] == ids[chain.sweep_name(m, step)]
    assert "without: 500 epochs at batch 1" in chain.table_harness_label("streak", "STREAK")
    assert chain.table_harness_label("nopa", "NOPA") == "NOPA (reference knobs, preset=harness)"
    assert chain.table_harness_label("streak", "STREAK", include_expensive=True).endswith("preset=harness)")

    rows = {"paper_table2": [{"robot": m, "user": u, "robot_options": {}, "summary": _summary(20.0, 10.0)}
                             for m in ("oracle", "slatepro", "nopa") for u in ("scripted", "adaptive")],
            "paper_table2_nopa_harness": [{"robot": "nopa", "user": u, "robot_options": {"w_m": 5.0},
                                           "summary": _summary(11.0, 8.0)} for u in ("scripted", "adaptive")]}
    rep: dict = {}
    md = "\n".join(_paper_table2_section(rows, rep))
    lines = [ln for ln in md.splitlines() if ln.startswith("| NOPA")]
    assert len(lines) == 2 and "11.0 ± 0.5" in lines[1] and "20.0 ± 0.5" in lines[0]
    assert rep["table2"]["nopa-harness"]["adaptive"]["net_saved_pct"]["mean"] == 11.0
    label = p.row_label({"robot": "streak", "robot_options": {**chain.last_run_step("streak")[0].options,
                                                               **STREAK_SAFEGUARDS}})
    assert label.startswith("STREAK (reference knobs without:") and label.endswith("(safeguards)")
    # household A's counts beside the reference cell's (the stored totals: NOPA A corrected_repeated 93)
    from initiative.experiments.reproduce.paper_sections import _counts_section

    counts = {"skipped": 600, "skipped_repeated": 50, "corrected": 300, "corrected_repeated": 90,
              "done_as_is": 4000, "robot_moves": 2000, "unseen": 300}
    rows["paper_table2_nopa_harness"][0]["households"] = {"A": {"counts": counts}}
    table = "\n".join(_counts_section(rows))
    line = next(ln for ln in table.splitlines() if ln.startswith("| NOPA"))
    assert [c.strip() for c in line.strip("|").split("|")][1:5] == ["600 / 588", "50 / 52", "300 / 374", "90 / 93"]
    assert _counts_section({}) == []


def test_the_shipped_line_is_generated_from_the_chain_and_keeps_the_default_honestly():
    stronger = chain.shipped_line("slatepro", _fake([(25.0, 10.0), (20.0, 15.0), (19.5, 14.8), (16.0, 12.0)]))
    weaker = chain.shipped_line("slatepro", _fake([(10.0, 20.0), (20.0, 15.0), (19.5, 14.8), (16.0, 12.0)]))
    assert "+9.0 net saved, -2.0 perturbed (the shipped robot is the stronger here" in stronger
    assert "-6.0 net saved, +8.0 perturbed (the reference's knobs are the stronger here" in weaker
    assert "step that moves it most is 'act'" in stronger and "fitted to the scored households" in weaker
    partial = chain.shipped_line("slatepro", _fake([(25.0, 10.0), (20.0, 15.0)]))
    assert "shipped against 'act'" in partial


def test_flood_rule_names_the_references_streak_floods_and_a_hand_made_one():
    """The report's flood line (docs/baselines-harness.md): the reference's STREAK B and C flood from day 25,
    its A does not; ours is judged by the same rule, per seed and household."""
    from initiative.experiments import windows

    starts = {h: windows.flood_start([w["robot_moves"] for w in windows.reference_series("streak", h)])
              for h in "ABC"}
    assert starts["A"] is None and starts["B"] == 4 and starts["C"] == 4  # window 4 = days 25-29
    assert windows.flood_start([100, 100, 100, 399, 1101]) == 4  # 4x the first three and 1,000 more
    assert windows.flood_start([100, 100, 100, 1000, 1099]) is None  # 4x, but not 1,000 more
    calm = [{"start": 5 + 5 * i, "robot_moves": 50, "net_saved_pct": 0.0, "perturbed_pct": 0.0} for i in range(14)]
    wild = [dict(w, robot_moves=50 if i < 6 else 5000) for i, w in enumerate(calm)]
    line = windows.flood_line("streak", [(0, "A", calm), (1, "A", wild)])
    assert "ours A, seed 1 from day 35" in line and "the reference B from day 25; C from day 25" in line
    assert "ours none on seed 0, largest window 50 moves" in windows.flood_line("streak", [(0, "A", calm)])


def test_the_counts_table_is_printed_for_every_household_the_reference_has_counts_for():
    """GAP's reference counts on B and C come from its stored windows (hybrid_scripted), as A's do."""
    from initiative.experiments.reproduce.paper_sections import _counts_section, reference_counts

    assert reference_counts("gap", "A")["corrected_repeated"] == 185
    assert reference_counts("gap", "B") == {"skipped": 1484, "skipped_repeated": 190, "corrected": 459,
                                            "corrected_repeated": 65, "done_as_is": 2832, "no_need_to_move": 935,
                                            "robot_moves": 3537, "unseen": 1182}
    counts = {k: 1 for k in ("skipped", "skipped_repeated", "corrected", "corrected_repeated", "done_as_is",
                             "robot_moves", "unseen")}
    rows = {"paper_table2_gap_harness": [{"robot": "gap", "user": "scripted", "robot_options": {"preset": "harness"},
                                          "households": {"B": {"counts": counts}}}]}
    md = "\n".join(_counts_section(rows, household="B"))
    assert "Household B's counts" in md and "1 / 1,484" in md and "1 / 65" in md
    assert _counts_section(rows, household="A") == []  # no cell of ours on A: nothing to set beside it
