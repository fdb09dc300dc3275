"""The Plain LLM baseline against the fake server: prompt, enums, name resolution, rejections, cache replay."""

from __future__ import annotations

import dataclasses
from collections import Counter

import pytest

from fake_openai import FakeOpenAI
from initiative.data.model import Household
from initiative.data.toy import minutes, node_id, toy_household
from initiative.errors import UsageError
from initiative.llm import LLMClient
from initiative.robots import make_robot
from initiative.robots.base import RobotContext
from initiative.robots.plain_llm import TAG, TAG_DUPLICATE
from initiative.sim.events import Event
from initiative.sim.loop import LoopConfig, run_stream
from initiative.sim.users import ScriptedUser

LOCS = {"kitchen": None, "table": "kitchen", "cupboard": "kitchen", "sink": "kitchen", "counter": "kitchen",
        "counter2": "kitchen", "fridge": "kitchen"}
OBJS = {"bowl": "cupboard", "spoon": "cupboard", "milk": "fridge"}
DAY = [("08:00", "bowl", "table"), ("08:10", "milk", "counter2"), ("08:30", "bowl", "sink"), ("08:40", "milk", "fridge")]
CFG = LoopConfig(protocol="net", warmup_days=2)


def hh(days=3) -> Household:
    """Two nodes share the class name ``counter`` (like HOMER+'s three kitchen_counters); short days (06:00-09:00)."""
    h = toy_household(LOCS, OBJS, [DAY] * days, day_end=minutes("09:00"))
    nodes = dict(h.nodes)
    nodes[C2] = dataclasses.replace(nodes[C2], cls="counter")
    return dataclasses.replace(h, nodes=nodes)


C2 = node_id(toy_household(LOCS, OBJS, []), "counter2")  # the second "counter"


@pytest.fixture
def srv():
    with FakeOpenAI() as s:
        yield s


def llm(srv, tmp_path, **kw):
    return LLMClient(model="fake-model", base_url=srv.base_url, api_key="sk-test-key", cache_dir=tmp_path / "cache",
                     backoff=0.0, **kw)


def robot(h, client, **options):
    return make_robot("plain-llm", RobotContext(h.info, options=options, loop=CFG, llm=client))


EXPECTED_FIRST_PROMPT = """You are a proactive household robot living with one person. You watch where they move objects each day. Learn their routine from the past days of observations, then - given today's observations so far - predict which objects they will need moved next and where, so the robot can pre-place them. Predict only moves that genuinely help the person's routine right now or very soon.

## Past 2 days of observations (learn the person's routine from these)
### Day -2
0. 08:00 bowl: cupboard -> table
1. 08:10 milk: fridge -> counter
2. 08:30 bowl: table -> sink
3. 08:40 milk: counter -> fridge

### Day -1
0. 08:00 bowl: cupboard -> table
1. 08:10 milk: fridge -> counter
2. 08:30 bowl: table -> sink
3. 08:40 milk: counter -> fridge

## Today so far (incomplete; current time is 06:00)
(nothing yet)

## Predict up to 10 object relocations the robot should do RIGHT NOW (object and destination), based on what the person will need next in their routine."""


def test_prompt_schema_and_one_query_per_tick(srv, tmp_path):
    h = hh()
    r = robot(h, llm(srv, tmp_path))
    run_stream(h, r, ScriptedUser(), CFG)
    reqs = srv.chat_requests()
    assert len(reqs) == len(h.ticks)  # every tick of the one acting day, none on warm-up days
    body = reqs[0]["body"]
    assert body["messages"] == [{"role": "user", "content": EXPECTED_FIRST_PROMPT}]
    js = body["response_format"]["json_schema"]
    assert js["name"] == "predict_relocations" and js["strict"] is True
    item = js["schema"]["properties"]["predictions"]["items"]
    assert item["properties"]["object"]["enum"] == ["bowl", "milk", "spoon"]
    assert item["properties"]["destination"]["enum"] == ["bowl", "counter", "cupboard", "fridge", "kitchen", "milk",
                                                         "sink", "spoon", "table"]
    last = reqs[-1]["body"]["messages"][0]["content"]
    assert "## Today so far (incomplete; current time is 09:00)\n0. 08:00 bowl: cupboard -> table\n" in last
    assert r.report()["queries"] == len(h.ticks) and r.report()["llm_failures"] == 0


def test_enums_of_a_homer_household_match_the_paper(households):
    r = robot(households["A"], client=object())
    item = r.schema["schema"]["properties"]["predictions"]["items"]["properties"]
    assert (len(item["object"]["enum"]), len(item["destination"]["enum"])) == (61, 85)  # "... 61 total", "... 85 total"
    assert item["destination"]["enum"].count("kitchen_counter") == 1


def test_duplicate_class_names_resolve_by_what_the_person_did():
    h = hh()
    c1, c2 = node_id(h, "counter"), C2
    bowl, milk, spoon = (node_id(h, x) for x in ("bowl", "milk", "spoon"))
    r = robot(h, client=object())
    assert r.resolve("bowl", "counter") == (bowl, c1, True)  # nothing observed: first in source order
    r.observe(100, [Event(100, bowl, 0, c1, "user"), Event(110, milk, 0, c2, "user"), Event(120, milk, c2, c2, "user"),
                    Event(130, spoon, 0, c1, "robot"), Event(140, spoon, 0, c1, "robot")])
    assert r.resolve("bowl", "counter")[1] == c1  # where the person put this object
    assert r.resolve("milk", "counter")[1] == c2
    assert r.resolve("spoon", "counter")[1] == c2  # the robot's own moves do not count; most used by the person
    assert r.resolve("bowl", "table") == (bowl, node_id(h, "table"), False)


def test_predictions_become_moves_and_invalid_ones_are_rejected_and_counted(srv, tmp_path):
    h = hh()

    def answer(body):
        if "current time is 07:50" not in body["messages"][0]["content"]:
            return {"predictions": []}
        return {"predictions": [{"object": "bowl", "destination": "table"},  # right: the 08:00 move is skipped
                                {"object": "spoon", "destination": "spoon"},  # onto itself
                                {"object": "milk", "destination": "fridge"},  # already there
                                {"object": "spoon", "destination": "counter"}]}  # duplicate class name

    srv.chat = answer
    r = robot(h, llm(srv, tmp_path))
    led = run_stream(h, r, ScriptedUser(), CFG)[-1]
    assert [(m.obj, m.dst, m.tag) for m in led.robot_moves] == [
        (node_id(h, "bowl"), node_id(h, "table"), TAG), (node_id(h, "spoon"), C2, TAG_DUPLICATE)]
    assert Counter(x.reason for x in led.rejections) == {"destination_is_object": 1, "already_there": 1}
    assert led.counts()["skipped"] == 1
    rep = r.report()
    assert rep["predictions"] == 4 and rep["duplicate_class_resolutions"] == 1


def test_answers_over_the_tick_cap_are_rejected_by_the_loop(srv, tmp_path):
    h = toy_household(LOCS, {f"cup{i}": "cupboard" for i in range(12)}, [[("06:50", "cup0", "table")]] * 3,
                      day_end=minutes("07:00"))
    srv.chat = lambda body: {"predictions": [{"object": f"cup{i}", "destination": "table"} for i in range(12)]}
    r = robot(h, llm(srv, tmp_path))
    led = run_stream(h, r, ScriptedUser(), CFG)[-1]
    first = [x for x in led.rejections if x.t == h.day_start]
    assert len([m for m in led.robot_moves if m.t == h.day_start]) == 8
    assert Counter(x.reason for x in first) == {"over_tick_cap": 4}
    assert r.report()["answers_over_limit"] >= 1


def test_llm_failure_means_no_move_that_tick_and_is_counted(srv, tmp_path):
    h = hh()
    srv.script.extend([{"status": 500}] * 4)
    r = robot(h, llm(srv, tmp_path, max_retries=1))
    run_stream(h, r, ScriptedUser(), CFG)
    assert r.report()["llm_failures"] == 2 and r.report()["queries"] == len(h.ticks)
    assert r.llm.stats()["failures"] == 2


def test_second_run_is_served_from_the_cache(srv, tmp_path):
    h = hh()
    srv.chat = lambda body: {"predictions": [{"object": "bowl", "destination": "table"},
                                             {"object": "milk", "destination": "counter"}]}
    first = run_stream(h, robot(h, llm(srv, tmp_path)), ScriptedUser(), CFG)
    n = len(srv.requests)
    replay = llm(srv, tmp_path, cache_only=True)
    again = run_stream(h, robot(h, replay), ScriptedUser(), CFG)
    assert len(srv.requests) == n and replay.stats()["calls"] == 0 and replay.stats()["cache_hits"] == n
    assert [led.counts() for led in again] == [led.counts() for led in first]


def test_refuses_without_an_llm_and_checks_options():
    h = hh()
    with pytest.raises(UsageError, match="needs an LLM"):
        robot(h, None)
    with pytest.raises(UsageError, match="history_dayz"):
        robot(h, object(), history_dayz=3)
    r = robot(h, object(), history_days=1, show_robot_moves=False)
    assert r.config.history_days == 1
