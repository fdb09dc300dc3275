"""The paper protocol (the authors' harness): per-line outcomes on tiny hand-made days, and the Oracle targets."""

from __future__ import annotations

import dataclasses
import json

import pytest

from initiative.data.errors import DataError
from initiative.data.script_lines import FIELDS, FORMAT, load_script_lines
from initiative.data.toy import node_id, toy_household
from initiative.errors import UsageError
from initiative.metrics import figures, summarize
from initiative.robots.base import RobotContext
from initiative.robots.oracle import OracleRobot
from initiative.sim import ledger as L
from initiative.sim.loop import LoopConfig, run_stream
from initiative.sim.users import REDIRECT, Reaction, ScriptedUser, make_user

from test_loop import ScriptRobot

LOCS = {"kitchen": None, "table": "kitchen", "cupboard": "kitchen", "sink": "kitchen", "counter": "kitchen"}
OBJS = {"bowl": "cupboard", "spoon": "cupboard", "cup": "cupboard", "lid": "cupboard"}
TOWEL = 9999  # an object that is not a node of the household (the reference scores its lines too)
PAPER = LoopConfig(warmup_days=0, protocol="paper")


def paper_household(tmp_path, line_days, net_days=None):
    """A toy household whose script_lines.json holds ``line_days``: [[(minutes, obj, dst), ...], ...].

    Without ``net_days`` the day records are the lines' net change per tick (graph objects only), so that the
    plan passes load_script_lines' cross-check against the day records.
    """
    h = toy_household(LOCS, OBJS, net_days or [net_of(lines) for lines in line_days])
    ids = lambda x: x if isinstance(x, int) else node_id(h, x)  # noqa: E731
    days = {}
    for day, lines in zip(h.days, line_days):
        days[day.name] = [[float(t), ids(o), str(o), ids(d), str(d)] for t, o, d in lines]
    doc = {"format": FORMAT, "format_version": 1, "household": h.name, "source": {}, "fields": FIELDS, "days": days}
    (tmp_path / "script_lines.json").write_text(json.dumps(doc))
    return dataclasses.replace(h, path=str(tmp_path))


def net_of(lines, dt=10, day_start=360):
    """The day record a line list implies: each object's position at every tick it changed (lines at t run at
    the first tick >= t; a line at the day's first tick shows at the next one)."""
    state = {o: loc for o, loc in OBJS.items()}
    at_tick: dict[int, dict] = {}
    for t, obj, dst in lines:
        if isinstance(obj, str):
            tick = max(day_start + dt, day_start + -(-(t - day_start) // dt) * dt)
            at_tick.setdefault(tick, {})[obj] = dst
    net = []
    for tick in sorted(at_tick):
        for obj, dst in at_tick[tick].items():
            if state[obj] != dst:
                net.append((tick, obj, dst))
                state[obj] = dst
    return net


# one day exercising every scripted outcome; t in minutes (a line at t runs at the first tick >= t)
LINES = [
    (485, "bowl", "table"), (487, "bowl", "table"),      # robot put it there: skipped, skipped_repeated
    (495, "spoon", "table"), (496, "spoon", "sink"),     # robot put it elsewhere: corrected, corrected_repeated
    (505, "cup", "table"), (515, "cup", "table"),        # no robot: done_as_is, then no_need_to_move
    (535, "bowl", "counter"), (536, "bowl", "sink"),     # corrected, then the quirk: skipped_repeated, not done
    (600, TOWEL, "table"), (610, TOWEL, "sink"),         # not a node: starts at its first line's destination
    (625, "spoon", "lid"),                               # would put the spoon inside the lid on it: skipped
    (1435, "cup", "counter"),                            # after the last tick (1430): never run
]
ROBOT = {(0, "08:00"): [("bowl", "table"), ("spoon", "counter")], (0, "08:40"): [("bowl", "sink")],
         (0, "09:20"): [("cup", "counter")], (0, "09:30"): [("cup", "sink")], (0, "10:20"): [("lid", "spoon")]}


def test_every_reference_outcome_on_a_hand_made_day(tmp_path):
    h = paper_household(tmp_path, [LINES])
    robot = ScriptRobot(h, ROBOT)
    led = run_stream(h, robot, ScriptedUser(), PAPER)[0]
    assert led.protocol == "paper"
    assert led.outcomes == ["skipped", "skipped_repeated", "corrected", "corrected_repeated", "done_as_is",
                            "no_need_to_move", "corrected", "skipped_repeated", "no_need_to_move", "done_as_is",
                            "done_as_is", None]
    c = led.counts()
    assert (c["skipped"], c["skipped_repeated"], c["corrected"], c["corrected_repeated"], c["done_as_is"],
            c["no_need_to_move"], c["not_run"]) == (1, 2, 2, 1, 3, 2, 1)
    assert (c["robot_moves"], c["unseen"], c["unresolved"], c["human_cycle_skipped"]) == (6, 1, 2, 1)
    assert c["baseline"] == 1 + 2 + 2 + 1 + 3  # solo leaves no_need_to_move out
    # why each line done as-is was missed: the towel is no node (no robot can move it); the cup's first line and
    # the spoon's cycle-closing line had no robot move in their window
    assert [(i, why) for i, why, _first in led.misses] == [(4, "not_attempted"), (9, "not_a_node"),
                                                            (10, "not_attempted")]
    fates = [r.fate for r in led.robot_moves]
    assert fates == [L.HELPFUL, L.CAUSED_CORRECTION, L.CAUSED_CORRECTION, L.SUPERSEDED, L.UNRESOLVED, L.UNRESOLVED]
    # the quirk: the bowl stays where the corrected line put it although the script moves it on to the sink
    arr = dict(led_world(h, robot))
    assert arr[node_id(h, "bowl")] == node_id(h, "counter")
    assert arr[node_id(h, "spoon")] == node_id(h, "sink")  # the cycle-closing line was skipped at no cost
    f = figures(c)
    assert f["net_saved_pct"] == pytest.approx(100 * 3 / 9)
    assert f["perturbed_pct"] == pytest.approx(100 * 3 / 9)
    assert f["f1"] == pytest.approx(2 * 1 / (2 * 1 + 2 + 3))
    # the robot sees the person's executed lines as user moves, never the towel
    assert all(e.obj != TOWEL for e in robot.seen)


def led_world(h, robot):
    return robot.logs[-1].final_arrangement.items()


def test_world_carries_over_in_retrain_and_is_reset_in_act_reset(tmp_path):
    day = [(485, "bowl", "table")]
    h = paper_household(tmp_path, [day, day])
    leds = run_stream(h, ScriptRobot(h, {}), ScriptedUser(), PAPER)
    assert [led.outcomes for led in leds] == [["done_as_is"], ["no_need_to_move"]]  # no reset between days
    cfg = LoopConfig(protocol="paper", shape="act-reset", act_days=1)
    leds = run_stream(h, ScriptRobot(h, {}), ScriptedUser(), cfg)
    assert [led.outcomes for led in leds] == [["done_as_is"], ["done_as_is"]]
    assert [led.evaluated for led in leds] == [False, True]


def test_schedules_of_the_shapes():
    retrain = LoopConfig(protocol="paper").schedule(75)
    assert [p for p, (a, r, _) in enumerate(retrain) if r] == list(range(4, 70, 5))  # after days 4, 9, ..., 69
    assert sum(a for a, _, _ in retrain) == 70 and [p for p, (_, _, z) in enumerate(retrain) if z] == [0]
    act = LoopConfig(protocol="paper", shape="act-reset").schedule(75)
    assert [p for p, (_, r, _) in enumerate(act) if r] == [64] and sum(a for a, _, _ in act) == 10
    assert all(z for _, _, z in act)
    with pytest.raises(UsageError, match="needs protocol=paper"):
        LoopConfig(protocol="net", shape="act-reset")
    with pytest.raises(UsageError, match="protocol"):
        LoopConfig(protocol="exact")


def test_oracle_no_free_tick_under_the_paper_protocol_only(tmp_path):
    net = [[("08:00", "bowl", "table"), ("08:10", "bowl", "sink"), ("08:30", "spoon", "table")]]
    lines = [[(475, "bowl", "table"), (485, "bowl", "sink"), (505, "spoon", "table")]]
    h = paper_household(tmp_path, lines, net)
    oracle = OracleRobot(RobotContext(h.info, loop=PAPER, privileged_days=h.days))
    led = run_stream(h, oracle, ScriptedUser(), PAPER)[0]
    assert led.outcomes == ["skipped", "done_as_is", "skipped"]  # the chained bowl->sink has no free tick
    assert [(r.t, r.dst) for r in led.robot_moves] == [(470, node_id(h, "table")), (500, node_id(h, "table"))]
    net_cfg = LoopConfig(protocol="net", warmup_days=0)
    net_oracle = OracleRobot(RobotContext(h.info, loop=net_cfg, privileged_days=h.days))
    assert run_stream(h, net_oracle, ScriptedUser(), net_cfg)[0].counts()["robot_moves"] == 3


def test_adaptive_user_redirect_is_done_early_and_an_unplanned_object_is_undone(tmp_path):
    lines = [[(485, "bowl", "table"), (700, "cup", "table")]]  # the cup's line is beyond the 2-hour window
    h = paper_household(tmp_path, lines, [[("08:10", "bowl", "table"), ("11:40", "cup", "table")]])
    robot = ScriptRobot(h, {(0, "08:00"): [("bowl", "counter"), ("cup", "counter")]})
    led = run_stream(h, robot, make_user("adaptive"), PAPER)[0]
    assert led.queries == 2  # asked about every robot move
    assert led.outcomes == ["done_early", "done_as_is"]
    c = led.counts()
    assert (c["redirected"], c["undo"], c["done_early"]) == (1, 1, 1)
    f = figures(c)
    assert f["net_saved_pct"] == pytest.approx(100 * (1 - 1 - 1) / 2)
    assert f["perturbed_pct"] == pytest.approx(100 * 1 / 2)


class AlwaysRedirect:
    name, adaptive = "always-redirect", True

    def start_day(self, household, day, rng):
        pass

    def react(self, ctx):
        return Reaction(REDIRECT, "", "rule")

    def report(self):
        return {}


def test_redirect_without_a_planned_line_is_an_undo_and_to_the_robot_destination_an_allow(tmp_path):
    lines = [[(485, "bowl", "table")]]
    h = paper_household(tmp_path, lines)
    robot = ScriptRobot(h, {(0, "08:00"): [("bowl", "table"), ("cup", "counter")]})
    led = run_stream(h, robot, AlwaysRedirect(), PAPER)[0]
    assert led.decisions["redirect_without_plan"] == 1 and led.decisions["redirect_to_robot_destination"] == 1
    assert led.outcomes == ["skipped"]
    assert led.counts()["undo"] == 1


def test_missing_or_bad_script_lines_are_clear_errors(tmp_path):
    h = dataclasses.replace(toy_household(LOCS, OBJS, [[]]), path=str(tmp_path))
    with pytest.raises(DataError, match="script_lines.json.*paper protocol.*--protocol net"):
        run_stream(h, ScriptRobot(h, {}), ScriptedUser(), PAPER)
    h = paper_household(tmp_path, [[(485, "bowl", "table")]])
    doc = json.loads((tmp_path / "script_lines.json").read_text())
    doc["days"]["train/000"][0][3] = 4242
    (tmp_path / "script_lines.json").write_text(json.dumps(doc))
    with pytest.raises(DataError, match=r"days\.train/000\[0\]\.to.*not a node"):
        load_script_lines(h)


def test_the_reference_oracle_counts_on_homer_plus(households):
    """The reference's results_final/oracle_scripted counts, to the line (docs/protocols.md, "The Oracle, against the reference's raw counts")."""
    want = {"A": (2699, 449, 563, 103, 2325, 919), "B": (2243, 367, 423, 13, 2050, 869),
            "C": (2259, 238, 344, 0, 2027, 891)}
    keys = ("skipped", "skipped_repeated", "corrected", "corrected_repeated", "done_as_is", "no_need_to_move")
    for k, expected in want.items():
        h = households[k]
        robot = OracleRobot(RobotContext(h.info, loop=LoopConfig(protocol="paper"), privileged_days=h.days))
        res = summarize(run_stream(h, robot, ScriptedUser(), LoopConfig(protocol="paper")))
        assert tuple(res["counts"][x] for x in keys) == expected, k
    # act+reset: the reference reports 54.7 / 12.4 / 0.686 (means over A-C)
    cfg = LoopConfig(protocol="paper", shape="act-reset")
    figs = []
    for k in "ABC":
        h = households[k]
        robot = OracleRobot(RobotContext(h.info, loop=cfg, privileged_days=h.days))
        figs.append(summarize(run_stream(h, robot, ScriptedUser(), cfg)))
    assert sum(f["net_saved_pct"] for f in figs) / 3 == pytest.approx(54.7, abs=0.05)
    assert sum(f["perturbed_pct"] for f in figs) / 3 == pytest.approx(12.4, abs=0.05)
    assert sum(f["f1"] for f in figs) / 3 == pytest.approx(0.686, abs=0.0005)


def test_import_of_the_official_sample_reproduces_the_shared_script_lines(sample_dir, data_root, tmp_path):
    from initiative.data.importer import import_tree

    import_tree(sample_dir, tmp_path / "out")
    got = json.loads((tmp_path / "out" / "householdA" / "script_lines.json").read_text())
    shared = json.loads((data_root / "householdA" / "script_lines.json").read_text())
    assert sorted(got["days"]) == ["train/000", "train/001"]
    for day, rows in got["days"].items():
        assert rows == shared["days"][day], day
        assert got["source"]["sha256"][day] == shared["source"]["sha256"][day]


def test_cli_run_records_the_protocol_and_every_outcome_count(data_root, tmp_path, capsys):
    from initiative.cli import main

    out = tmp_path / "run"
    assert main(["run", "--robot", "oracle", "--protocol", "paper", "--households", "A,B", "--days", "10",
                 "--data", str(data_root), "--out", str(out), "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "protocol=paper shape=retrain" in printed and "A: skipped " in printed
    res = json.loads((out / "results.json").read_text())
    assert res["protocol"] == "paper" and res["shape"] == "retrain" and res["summary_std"] == "sample"
    assert res["config"]["loop"]["protocol"] == "paper"
    c = res["households"]["A"]["counts"]
    assert {"skipped_repeated", "corrected_repeated", "no_need_to_move", "done_early", "accepted",
            "corrected_despite_correct", "unseen"} <= set(c)
    vals = [res["households"][k]["f1"] for k in "AB"]
    assert res["summary"]["f1"]["std"] == pytest.approx(abs(vals[0] - vals[1]) / 2 ** 0.5)  # sample sd
    # paper is the default: no --protocol gives the same run; a shape needs the paper protocol
    assert main(["run", "--robot", "oracle", "--households", "A,B", "--days", "10", "--data", str(data_root),
                 "--out", str(tmp_path / "default"), "--quiet"]) == 0
    default = json.loads((tmp_path / "default" / "results.json").read_text())
    assert default["protocol"] == "paper" and default["households"]["A"]["counts"] == c
    capsys.readouterr()
    assert main(["run", "--robot", "oracle", "--protocol", "net", "--shape", "act-reset", "--data", str(data_root),
                 "--out", str(tmp_path / "x"), "--quiet"]) == 2
    assert "needs --protocol paper" in capsys.readouterr().err


def test_env_and_sweep_select_the_protocol_by_one_setting(households, tmp_path):
    from initiative.env import ProactiveHomeEnv
    from initiative.experiments.sweep import SweepConfig, group_results, run_cells

    env = ProactiveHomeEnv(households["A"], protocol="paper")
    env.reset(options={"day": 0})
    done, info = False, {}
    while not done:
        _, _, done, _, info = env.step([])
    assert info["done_as_is"] + info["no_need_to_move"] == info["lines"] == 105  # train/000's TELEPORT lines
    cfg = SweepConfig.from_dict({"name": "p", "robots": ["oracle"], "households": ["A", "B"], "days": 7,
                                 "loop": {"protocol": "paper"}})
    cells = cfg.cells(str(households["A"].path.rsplit("/", 1)[0]))
    records = run_cells(cells, tmp_path, jobs=1, progress=False)
    (row,) = group_results(records.values())
    from initiative.experiments.sweep import write_summary

    csv_path, _ = write_summary([row], tmp_path)
    assert "oracle,scripted" in csv_path.read_text()
    vals = [row["households"][k]["net_saved_pct"] for k in "AB"]
    assert row["summary"]["net_saved_pct"]["std"] == pytest.approx(abs(vals[0] - vals[1]) / 2 ** 0.5)


class Decider:
    """A user that decides at script time (the reference's LLM person's two decision points), scripted here."""

    name, adaptive = "decider", False

    def __init__(self, at_dest, unexpected):
        self.at_dest, self.unexpected, self.seen = at_dest, unexpected, []

    def start_day(self, household, day, rng):
        pass

    def react(self, ctx):  # pragma: no cover - not adaptive
        raise AssertionError

    def decide_at_dest(self, d):
        self.seen.append(("at_dest", d.line.obj))
        return self.at_dest[d.line.obj_class]

    def decide_unexpected(self, d):
        self.seen.append(("unexpected", d.line.obj, d.found))
        return self.unexpected[d.line.obj_class]

    def report(self):
        return {}


def test_script_time_decisions_give_accepted_and_corrected_despite_correct(tmp_path):
    lines = [[(485, "bowl", "table"), (495, "spoon", "table"), (505, "cup", "table"), (515, "lid", "table")]]
    h = paper_household(tmp_path, lines)
    robot = ScriptRobot(h, {(0, "08:00"): [("bowl", "table"), ("spoon", "counter"), ("cup", "counter")]})
    user = Decider({"bowl": "correct"}, {"spoon": "accept", "cup": "correct"})
    led = run_stream(h, robot, user, PAPER)[0]
    assert led.outcomes == ["corrected_despite_correct", "accepted", "corrected", "done_as_is"]
    assert [k for k, *_ in user.seen] == ["at_dest", "unexpected", "unexpected"]  # never asked without a robot move
    assert [r.fate for r in led.robot_moves] == [L.CAUSED_CORRECTION, L.ACCEPTED, L.CAUSED_CORRECTION]
    f = figures(led.counts())
    assert f["net_saved_pct"] == pytest.approx(100 * 1 / 4)  # accepted saves a trip
    assert f["perturbed_pct"] == pytest.approx(100 * 2 / 4)  # corrected + corrected_despite_correct
    assert f["precision"] == pytest.approx(1 / 3) and f["recall"] == pytest.approx(1 / 2)
    arr = dict(robot.logs[-1].final_arrangement)
    assert arr[node_id(h, "spoon")] == node_id(h, "counter") and arr[node_id(h, "cup")] == node_id(h, "table")


def test_the_reference_llm_person_on_a_fake_server(tmp_path):
    """Every decision point with its strict schema, a system message, redirect-without-target -> undo, replay."""
    from fake_openai import FakeOpenAI

    from initiative.llm import LLMClient
    from initiative.llm.client import LLMError

    lines = [[(485, "bowl", "table"), (495, "spoon", "table"), (505, "cup", "table"), (515, "lid", "sink")]]
    h = paper_household(tmp_path, lines)
    moves = {(0, "08:00"): [("bowl", "table"), ("spoon", "counter"), ("cup", "counter")],
             (0, "08:20"): [("lid", "counter")]}
    answers = {"human_decision_observe_redirect": "allow", "human_decision_at_dest": "correct",
               "human_decision_unexpected": "accept"}

    def chat(body):
        name = body["response_format"]["json_schema"]["name"]
        user = body["messages"][1]["content"]
        if name == "human_decision_observe_redirect" and "the lid to counter" in user:
            return {"decision": "redirect", "rationale": "r"}  # a line of the lid is in the window: carried there
        if name == "human_decision_observe_redirect" and "the cup to counter" in user:
            return {"decision": "redirect", "rationale": "r"}
        return {"decision": answers[name], "rationale": "r"}

    with FakeOpenAI() as srv:
        srv.chat = chat
        client = LLMClient(model="fake-model", base_url=srv.base_url, api_key="sk-test", cache_dir=tmp_path / "c",
                           backoff=0.0)
        led = run_stream(h, ScriptRobot(h, moves), make_user("llm-paper", client=client), PAPER)[0]
        reqs = srv.chat_requests()
        kinds = [r["body"]["response_format"]["json_schema"]["name"] for r in reqs]
        assert kinds.count("human_decision_observe_redirect") == 4  # every robot move, matching ones included
        assert "human_decision_at_dest" in kinds and "human_decision_unexpected" in kinds
        for r in reqs:
            msgs = r["body"]["messages"]
            assert [m["role"] for m in msgs] == ["system", "user"] and msgs[0]["content"].startswith("You are")
            assert r["body"]["response_format"]["json_schema"]["strict"] is True
        first = reqs[0]["body"]["messages"][1]["content"]
        assert "08:05 move bowl -> table  <-- this object" in first and "robot moved bowl -> table" in first
        # bowl: at its destination, the person "corrects" anyway; spoon: accepted where the robot put it;
        # cup: redirect to its 08:25 line (done early); lid: redirect then its line is done early too
        assert led.outcomes == ["corrected_despite_correct", "accepted", "done_early", "done_early"]
        c = led.counts()
        assert (c["redirected"], c["undo"], c["accepted"], c["corrected_despite_correct"]) == (2, 0, 1, 1)
        # replaying the cache makes no calls and gives the same day
        replay = LLMClient(model="fake-model", base_url=srv.base_url, api_key="sk-test", cache_dir=tmp_path / "c",
                           backoff=0.0, cache_only=True)
        again = run_stream(h, ScriptRobot(h, moves), make_user("llm-paper", client=replay), PAPER)[0]
        assert replay.stats()["calls"] == 0 and again.outcomes == led.outcomes
        # a redirect with no line of the object in the window is an undo; an LLM failure stops the run
        srv.chat = lambda body: {"decision": "redirect", "rationale": "r"} if "observe" in \
            body["response_format"]["json_schema"]["name"] else {"decision": "skip", "rationale": "r"}
        (tmp_path / "two").mkdir()
        h2 = paper_household(tmp_path / "two", [[(900, "bowl", "table")]])
        led2 = run_stream(h2, ScriptRobot(h2, {(0, "08:00"): [("cup", "counter")]}),
                          make_user("llm-paper", client=LLMClient(model="fake-model", base_url=srv.base_url,
                                                                  api_key="sk-test", backoff=0.0)), PAPER)[0]
        assert led2.decisions["redirect_without_plan"] == 1 and led2.counts()["undo"] == 1
        srv.chat = None
        srv.script.extend([{"status": 500}] * 20)
        with pytest.raises(LLMError):
            run_stream(h2, ScriptRobot(h2, {(0, "08:00"): [("cup", "counter")]}),
                       make_user("llm-paper", client=LLMClient(model="fake-model", base_url=srv.base_url,
                                                               api_key="sk-test", backoff=0.0, max_retries=1)), PAPER)


def test_reproduce_plans_the_paper_protocol_beside_the_net_one():
    from initiative.experiments.reproduce import Plan, ReproduceOptions

    net = Plan(ReproduceOptions(protocol="net"), ["A"], 75, have_llm=False)
    assert not any(n.startswith("paper") for n in net.sweeps)
    assert all(cfg.loop["protocol"] == "net" for cfg in net.sweeps.values())  # said, not left to the default
    both = Plan(ReproduceOptions(), ["A"], 75, have_llm=False)
    assert set(net.sweeps) < set(both.sweeps)
    # the default runs the whole paper part: every method, both users, act-reset, c_thresh sweep, ablations
    assert both.sweeps["paper_table2"].robots == ["oracle", "markov", "slatepro", "nopa", "gap"]
    assert both.sweeps["paper_table2"].users == ["scripted", "adaptive"]
    assert both.sweeps["paper_act_reset"].loop == {"protocol": "paper", "shape": "act-reset"}
    assert both.sweeps["paper_act_reset"].robots == ["oracle", "markov", "slatepro", "streak", "nopa", "gap"]
    assert {"paper_cthresh", "paper_ablation_no_pf", "paper_ablation_no_prep"} <= set(both.sweeps)
    core = Plan(ReproduceOptions(paper_core=True), ["A"], 75, have_llm=False)
    assert core.sweeps["paper_table2"].robots == ["oracle", "markov", "gap"]
    assert "paper_cthresh" not in core.sweeps and any("--paper-core" in s for s in core.skipped)
    assert "paper_cthresh" not in Plan(ReproduceOptions(quick=True), ["A"], 20, have_llm=False).sweeps
    paper_only = Plan(ReproduceOptions(protocol="paper"), ["A"], 75, have_llm=False)
    assert not any(not n.startswith("paper") for n in paper_only.sweeps)
    assert set(paper_only.sweeps) == {n for n in both.sweeps if n.startswith("paper")}


def test_explain_view_and_compare_read_a_paper_run(data_root, tmp_path, capsys):
    """The paper protocol is the default, so the tools that read a run must read its per-line outcomes."""
    from initiative.cli import main
    from initiative.report.compare import compare
    from initiative.report.results import read_results

    out = tmp_path / "run"
    assert main(["run", "--robot", "markov", "--households", "A", "--days", "8", "--data", str(data_root),
                 "--out", str(out), "--quiet"]) == 0
    res = read_results(out)
    h = res["households"]["A"]
    # every line done as-is has a reason; lines on objects that are not nodes are named as such
    assert sum(h["missed_by_reason"].values()) == h["counts"]["done_as_is"] > 0
    capsys.readouterr()
    assert main(["explain", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "script lines done as-is" in printed and "not_attempted" in printed
    # the view's plan is the day's script lines, one per outcome
    head, days = res.ledger_records("A")
    rec = days[6]
    assert len(rec["plan"]) == len(rec["ledger"]["outcomes"]) and rec["plan"][0][2] is None
    page = tmp_path / "day.html"
    assert main(["view", str(out), "--day", "6", "--out", str(page)]) == 0
    text = page.read_text()
    assert "line done as-is" in text and "planned move done as-is" not in text
    # compare's intervals use the effort ledger: every point estimate lies in its interval
    cmp = compare([out])
    for m, per in cmp.estimates[0].items():
        for k, e in per.items():
            assert e.lo - 1e-9 <= e.value <= e.hi + 1e-9, (m, k, e)
