"""GAP as a robot of the benchmark: the closed loop on toy households, options, report, ablations."""

from __future__ import annotations

import numpy as np
import pytest
from gap_toys import FakeEmbedder, routine_household

from initiative.errors import UsageError
from initiative.metrics import summarize
from initiative.robots import make_robot
from initiative.robots.base import RobotContext
from initiative.robots.gap.config import PRESETS
from initiative.robots.gap.robot import GapRobot
from initiative.sim.loop import LoopConfig, run_stream
from initiative.sim.users import ScriptedUser

FAST = {"max_epochs": 60, "patience": 10}


def ctx_for(h, llm=None, privileged=False, **opts):
    return RobotContext(h.info, options={**FAST, **opts}, seed=0, loop=LoopConfig(protocol="net"), llm=llm,
                        privileged_days=h.days if privileged else None, embedder=FakeEmbedder())


def run(h, **opts):
    robot = GapRobot(ctx_for(h, **opts))
    ledgers = run_stream(h, robot, ScriptedUser(), LoopConfig(protocol="net"))
    return robot, ledgers, summarize(ledgers)


@pytest.fixture(scope="module")
def routine_run():
    return run(routine_household(15))


def test_gap_helps_on_a_regular_routine_after_the_warm_up(routine_run):
    robot, ledgers, res = routine_run
    assert all(led.counts()["robot_moves"] == 0 for led in ledgers[:5])  # no moves before the first training
    assert res["net_saved_pct"] > 30 and res["perturbed_pct"] < 10 and res["precision"] > 0.8
    assert res["counts"]["rejected"] == 0
    tags = {rm.tag for led in ledgers for rm in led.robot_moves}
    assert tags <= {"current", "future", "routine"} and "current" in tags
    assert set(res["by_tag"]) <= {"current", "future", "routine"}


def test_report_has_what_the_results_need(routine_run):
    robot, _, _ = routine_run
    rep = robot.report()
    assert rep["curator"]["name"] == "offline" and rep["goal_vocabulary_size"] == len(rep["curator"]["goals"]) >= 3
    assert rep["embedder"]["name"].startswith("ctx:") and rep["embedder"]["dim"] == 32
    assert len(rep["gamma_per_retraining"]) == 3 and all(g in (0.85, 0.9, 0.95, 0.98, 1.0)
                                                           for g in rep["gamma_per_retraining"])
    assert rep["retrains"][0]["day"] == 4 and rep["retrains"][-1]["transformer"]["epochs"] >= 1
    assert {"init", "actions_updated"} <= set(rep["lead_time"]) and "pairs" in rep["acceptance"]
    assert sum(rep["moves_by_source"].values()) == sum(len(led.robot_moves) for led in routine_run[1])
    assert rep["train_on"] == "all" and rep["options_changed"] == {**PRESETS["shipped"], **FAST}


def test_runs_are_deterministic():
    h = routine_household(11)
    _, a, _ = run(h)
    _, b, _ = run(h)
    assert [led.counts() for led in a] == [led.counts() for led in b]
    assert [[(r.t, r.obj, r.dst, r.tag) for r in led.robot_moves] for led in a] == \
        [[(r.t, r.obj, r.dst, r.tag) for r in led.robot_moves] for led in b]


def test_label_curator_ablation_reads_labels_through_the_privileged_path():
    h = routine_household(11)
    robot = GapRobot(ctx_for(h, privileged=True, curator="label"))
    res = summarize(run_stream(h, robot, ScriptedUser(), LoopConfig(protocol="net")))
    rep = robot.report()
    assert rep["curator"]["name"] == "label" and rep["curator"]["upper_bound"] is True
    assert "upper bound on grounding" in rep["grounding"]
    assert set(g["name"] for g in rep["curator"]["goals"]) == {"breakfast", "watching_tv", "reading"}
    assert res["net_saved_pct"] > 0
    with pytest.raises(UsageError, match="privileged"):
        GapRobot(ctx_for(h, curator="label"))


def test_train_on_accepted_runs_and_is_reported():
    h = routine_household(11)
    robot, _, res = run(h, train_on="accepted")
    assert robot.report()["train_on"] == "accepted" and res["counts"]["baseline"] > 0


def test_llm_curator_and_openai_embedder_through_a_stand_in_client():
    h = routine_household(6)

    class Client:
        def __init__(self):
            self.chats, self.embeds = 0, 0

        def chat_json(self, messages, schema, *, temperature=0.0, sample=0, validate=None):
            self.chats += 1
            n = messages[0]["content"].count("\n") and int(messages[0]["content"].split("- Group events 0..")[1]
                                                           .split(" ")[0]) + 1
            a = {"segments": [{"first_event_idx": 0, "last_event_idx": 7, "activity_name": "eat_breakfast",
                               "is_new_activity": True},
                              {"first_event_idx": 8, "last_event_idx": n - 1, "activity_name": "tv_and_reading",
                               "is_new_activity": True}],
                 "new_activities": [{"name": "eat_breakfast", "description": "bowl and milk"},
                                    {"name": "tv_and_reading", "description": "remote, book"}],
                 "merges": [], "renames": []}
            if validate:
                validate(a)
            return a

        def embed(self, texts, model="text-embedding-3-small"):
            self.embeds += 1
            return FakeEmbedder(24).encode(list(texts))

    client = Client()
    robot = GapRobot(RobotContext(h.info, options={**FAST, "curator": "llm"}, seed=0, loop=LoopConfig(protocol="net"), llm=client))
    run_stream(h, robot, ScriptedUser(), LoopConfig(protocol="net"))
    rep = robot.report()
    assert client.chats == 5 and client.embeds >= 1  # days 0-4 curated at the first retraining
    assert rep["embedder"] == {"name": "openai:text-embedding-3-small", "dim": 24}
    assert rep["curator"]["name"] == "llm" and rep["goal_vocabulary_size"] == 2


def test_llm_curator_without_a_client_and_openai_embedder_without_one_refuse():
    h = routine_household(1)
    with pytest.raises(UsageError, match="curator=llm needs an LLM client"):
        GapRobot(ctx_for(h, curator="llm"))
    with pytest.raises(UsageError, match="embedder=openai"):
        GapRobot(ctx_for(h, embedder="openai"))
    with pytest.raises(UsageError, match="unknown GAP option"):
        make_robot("gap", ctx_for(h, c_tresh=0.3))


@pytest.mark.slow
def test_gap_on_real_data_with_the_offline_embedder(households):
    """Household A, 15 days, MiniLM: a short real run (the full check is benchmarks/gap_run.py)."""
    h = households["A"].subset(range(15))
    robot = GapRobot(RobotContext(h.info, options={}, seed=0, loop=LoopConfig(protocol="net")))
    res = summarize(run_stream(h, robot, ScriptedUser(), LoopConfig(protocol="net")))
    rep = robot.report()
    assert rep["embedder"] == {"name": "all-MiniLM-L6-v2", "dim": 384}
    assert res["net_saved_pct"] > 15 and res["precision"] > 0.7, res
    assert np.isfinite(res["f1"])


def test_retime_moves_robot_moves_to_their_expected_time_without_breaking_chains():
    from gap_toys import ev, rev

    from initiative.robots.gap.observations import ObservedDay
    from initiative.robots.gap.robot import retime

    day = ObservedDay.from_events(0, [rev(460, 1, 10, 11), ev(470, 2, 20, 21), rev(480, 3, 30, 31),
                                      ev(490, 3, 31, 32)])
    out = retime(day, {(460, 1): 483.0, (480, 3): 520.0}, 1440)
    # object 1 goes to its expected tick (480); object 3 no later than its next move (490), still before it
    assert [(m.t, m.obj, m.actor) for m in out.moves] == [(470, 2, "user"), (480, 1, "robot"), (490, 3, "robot"),
                                                          (490, 3, "user")]


@pytest.mark.slow
def test_minilm_vector_of_a_name_does_not_depend_on_the_batch():
    """The same run must give the same figures in any process, whatever it embedded before."""
    from initiative.robots.gap.embeddings import MiniLMEmbedder, clear_cache

    clear_cache()
    together = MiniLMEmbedder().encode(["wash_dinner_dishes_at_the_sink", "tv"])
    clear_cache()
    alone = MiniLMEmbedder().encode(["tv"])
    clear_cache()
    assert np.array_equal(together[1], alone[0])


def test_a_placement_stops_holding_its_object_once_the_person_moves_it():
    from initiative.data.toy import node_id
    from initiative.sim.events import ROBOT, USER, Event

    h = routine_household(3)
    robot = GapRobot(ctx_for(h))
    robot.start_day(0, h.initial_arrangement)
    bowl, table, sink = (node_id(h, n) for n in ("bowl", "table", "sink"))
    robot._placed[bowl] = (table, 480.0)  # as act() records a placement
    robot.observe(470, [Event(470, bowl, node_id(h, "cupboard"), table, ROBOT)])
    assert bowl in robot._placed  # our own move does not release it
    robot.observe(500, [Event(500, bowl, table, sink, USER)])
    assert bowl not in robot._placed  # the person has used it: free for the next step


def test_a_placement_counts_as_used_once_the_person_does_another_step_of_its_goal(routine_run):
    from initiative.data.toy import node_id

    robot = routine_run[0]
    h = routine_household(1)
    bowl, milk, remote = (node_id(h, n) for n in ("bowl", "milk", "remote"))
    table, sofa = node_id(h, "table"), node_id(h, "sofa")
    robot._user_today[:] = [(490, milk, table)]  # the person put the milk on the table at 08:10
    assert robot._goal_seen(bowl, table, 470)  # our bowl on the table: breakfast is under way
    assert not robot._goal_seen(bowl, table, 500)  # nothing seen since a placement at 08:20
    assert not robot._goal_seen(remote, sofa, 470)  # the milk is no step of watching TV
    robot._user_today[:] = [(490, bowl, table)]
    assert not robot._goal_seen(bowl, table, 470)  # the object itself does not count
    robot._user_today.clear()
