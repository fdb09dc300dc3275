"""The LLM user (against the fake server) and the rule-based adaptive user, on toy households."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fake_openai import FakeOpenAI
from initiative.data.model import Move
from initiative.data.toy import minutes, node_id, toy_household
from initiative.errors import UsageError
from initiative.llm import LLMClient, LLMError, schemas
from initiative.robots.base import BaseRobot, RobotContext
from initiative.sim import ledger as L
from initiative.sim.loop import LoopConfig, run_day
from initiative.sim.users import ALLOW, REDIRECT, UNDO, PlannedMove, ReactionContext, make_user
from initiative.sim.users.adaptive import RuleBasedAdaptiveUser
from initiative.sim.users.llm_user import human_prompt

LOCS = {"kitchen": None, "table": "kitchen", "cupboard": "kitchen", "sink": "kitchen", "counter": "kitchen",
        "fridge": "kitchen"}
OBJS = {"bowl": "cupboard", "spoon": "cupboard", "milk": "fridge"}
DAY = [("08:00", "bowl", "table"), ("08:10", "spoon", "bowl"), ("08:10", "milk", "table"),
       ("08:30", "bowl", "sink"), ("08:40", "milk", "fridge")]
NO_WARMUP = LoopConfig(protocol="net", warmup_days=0)


def hh():
    h = toy_household(LOCS, OBJS, [DAY])
    day = dataclasses.replace(h.days[0], activity=("breakfast",) * len(h.days[0].activity))
    return dataclasses.replace(h, days=(day,))


class ScriptRobot(BaseRobot):
    name = "script"

    def __init__(self, h, script):
        super().__init__(RobotContext(h.info))
        self.h, self.script = h, {minutes(t): v for t, v in script.items()}

    def act(self, t, view):
        return [view.move(node_id(self.h, o), node_id(self.h, d)) for o, d in self.script.get(t, [])]


# The paper's prompt, copied from its appendix, filled for the situation of SCRIPT below.
PAPER_PROMPT = """You are simulating a human in a household where a robot assistant sometimes acts on its own. When the robot's action diverges from your plan, decide what the human would actually do. Adapt naturally: sometimes correct the robot, sometimes go along with what it did, sometimes skip the planned step entirely. Output one decision and a one-sentence rationale.

Current activity: breakfast
You just noticed the robot moved the milk to counter.
Your upcoming planned actions (next ~2 hours; this list is COMPLETE for that window):
  08:30 move bowl -> sink
  08:40 move milk -> fridge  <-- this object

Day history so far:
  07:50 robot moved bowl -> table
  08:00 human moved bowl -> table (nothing to do, robot already handled it)
  08:10 human moved spoon -> bowl (did it as usual)
  08:10 human moved milk -> table (did it as usual)

You move objects to minimize your own effort. If you'll need this object soon at a known place, it's wasteful to undo the robot and then move it again later -- instead move it straight there now, in one trip. Only undo if leaving the object where it is would be actively harmful (e.g. a perishable food left out of the fridge will spoil), or if you have no foreseeable use for it. IMPORTANT: the plan above lists EVERY move you will make in that window. If this object does not appear in it, you will not need it in that window -- do not assume a need based on the current activity or your habits; judge only from the listed actions.

Examples of how this human acted in similar situations:

Example 1:
Current activity: cooking.
You just noticed the robot moved the plate to the knifeblock.
Upcoming plan includes moving plate -> sink (in ~10 min).
Decision: undo. Rationale: The knifeblock is not where the plate belongs and you need it at the sink soon; quicker to undo now.

Example 2:
Current activity: idle.
You just noticed the robot moved the mug to the coffee_maker.
Upcoming plan has no mug actions in the next several hours.
Decision: allow. Rationale: Coffee maker is a reasonable home for the mug and you don't need it; let it be.

Example 3:
Current activity: setting_table.
You just noticed the robot moved the plate to the cupboard.
Your upcoming plan: move plate -> table (in ~20 min).
Decision: redirect. Rationale: I'll need the plate on the table shortly anyway, so I'll just carry it from the cupboard straight to the table now instead of undoing the robot and moving it twice.

Example 4:
Current activity: idle.
You just noticed the robot moved the raw_steak to the kitchen_cabinet.
Upcoming plan has no raw_steak actions for the rest of the day (you'll cook it tomorrow).
Decision: undo. Rationale: Raw steak left in a cabinet will spoil -- I need to put it back in the fridge even though it's extra work, because leaving it out is harmful.

Example 5:
Current activity: relaxing.
You just noticed the robot moved the remote_control to the tvstand.
Upcoming plan has no remote_control actions in the next 2 hours.
Decision: allow. Rationale: The tvstand is a fine spot for the remote and I won't need to put it anywhere specific soon, so I'll leave it.

Decide: 'redirect' (move it now to fridge -- the place you'll need it next, saving a second trip), 'undo' (move it back where it belongs -- only if leaving it is harmful, e.g. it will spoil), or 'allow' (leave it where the robot put it)."""

# 07:50 bowl -> table matches the next planned move (not asked); 08:20 milk -> counter is asked about.
SCRIPT = {"07:50": [("bowl", "table")], "08:20": [("milk", "counter")]}


@pytest.fixture
def srv():
    with FakeOpenAI() as s:
        yield s


def llm_client(srv, tmp_path, **kw):
    return LLMClient(model="fake-model", base_url=srv.base_url, api_key="sk-test-key", cache_dir=tmp_path / "cache",
                     backoff=0.0, **kw)


def test_llm_user_sends_the_papers_prompt_and_schema(srv, tmp_path):
    h = hh()
    srv.decision = "undo"
    led = run_day(h, h.days[0], ScriptRobot(h, SCRIPT), make_user("llm", client=llm_client(srv, tmp_path)), NO_WARMUP)
    (req,) = srv.chat_requests()  # asked once: the matching 07:50 move is not queried
    assert req["body"]["messages"] == [{"role": "user", "content": PAPER_PROMPT}]
    assert req["body"]["response_format"] == {"type": "json_schema", "json_schema": schemas.HUMAN_DECISION}
    assert led.decisions[UNDO] == 1 and led.counts()["undo"] == 1 and led.unqueried_matches == 1
    assert [r.fate for r in led.robot_moves] == [L.HELPFUL, L.UNDONE]


@pytest.mark.parametrize("decision,milk_outcome,undo", [(ALLOW, L.CORRECTED, 0), (UNDO, L.AS_IS, 1),
                                                        (REDIRECT, L.CORRECTED, 0)])
def test_llm_decisions_are_applied_and_replayed_from_the_cache(srv, tmp_path, decision, milk_outcome, undo):
    h = hh()
    srv.decision = decision
    led = run_day(h, h.days[0], ScriptRobot(h, SCRIPT), make_user("llm", client=llm_client(srv, tmp_path)), NO_WARMUP)
    assert led.outcomes[4] == milk_outcome and led.counts()["undo"] == undo and led.decisions[decision] == 1
    if decision == REDIRECT:  # carried to the fridge at 08:20, the 08:40 move consumed
        e = [e for e in led.entries if e.kind == L.USER_REDIRECT][0]
        assert (e.t, e.dst) == (minutes("08:20"), node_id(h, "fridge"))
    replay = llm_client(srv, tmp_path, cache_only=True)
    again = run_day(h, h.days[0], ScriptRobot(h, SCRIPT), make_user("llm", client=replay), NO_WARMUP)
    assert len(srv.chat_requests()) == 1 and replay.stats()["calls"] == 0 and replay.stats()["cache_hits"] == 1
    assert again.outcomes == led.outcomes and again.decisions == led.decisions


def test_llm_user_falls_back_to_the_rules_and_counts_it(srv, tmp_path):
    h = hh()
    srv.script.extend([{"status": 500}] * 2)
    user = make_user("llm", client=llm_client(srv, tmp_path, max_retries=1))
    led = run_day(h, h.days[0], ScriptRobot(h, SCRIPT), user, NO_WARMUP)
    # the rule-based decision: the milk is needed in the fridge at 08:40 -> redirect
    assert led.decisions[REDIRECT] == 1 and led.decisions["source:fallback"] == 1
    assert user.report()["fallbacks"] == 1 and user.report()["fallbacks_by_error"] == {"http_500": 1}
    assert user.report()["fallback_explicit"] is False  # the default: its fallbacks count against the run
    assert user.llm_policy() == {"human_decision_observe_redirect": {"role": "user", "accepted": False,
                                                                   "per_move": True}}
    assert make_user("llm", client=object(), fallback="rule").llm_policy()[
        "human_decision_observe_redirect"]["accepted"] is True
    srv.script.extend([{"status": 500}] * 2)
    user = make_user("llm", client=llm_client(srv, tmp_path, max_retries=1), fallback="error")
    h2 = hh()
    with pytest.raises(LLMError):
        run_day(h2, h2.days[0], ScriptRobot(h2, {"12:00": [("bowl", "fridge")]}), user, NO_WARMUP)


def test_llm_user_needs_a_client_and_checks_its_options():
    with pytest.raises(UsageError, match="needs an LLM"):
        make_user("llm")
    with pytest.raises(UsageError, match="fallbak"):
        make_user("llm", client=object(), fallbak="allow")


def test_prompt_without_a_planned_move_offers_undo_or_allow():
    h = hh()
    ctx = context(h, "12:00", "bowl", "fridge")
    text = human_prompt(ctx)
    assert "  (none)" in text
    assert text.endswith("Decide: 'undo' (move it back where it belongs -- only if leaving it is harmful, e.g. it "
                         "will spoil), or 'allow' (leave it where the robot put it). ('redirect' does not apply: you "
                         "have no planned move of the bowl in this window.)")


# -- the rule-based adaptive user ------------------------------------------------------------

def context(h, t, obj, dst, arrangement=None):
    """A reaction context as the loop builds it, for a robot move at ``t`` on an otherwise untouched day."""
    t, o, d = minutes(t), node_id(h, obj), node_id(h, dst)
    state = {**h.static_parent, **h.initial_arrangement}
    day = h.days[0]
    for m in day.moves:
        if m.t < t:
            state[m.obj] = m.dst
    state.update(arrangement or {})
    src = state[o]
    state[o] = d
    pending = [PlannedMove(i, m) for i, m in enumerate(day.moves) if t <= m.t <= t + 120]
    nxt = next((p for p in pending if p.move.obj == o), None)
    return ReactionContext(t, Move(t, o, src, d), h, day, state, nxt, tuple(pending), (), "breakfast", 120)


@pytest.mark.parametrize("t,obj,dst,extra,decision,rule", [
    ("08:20", "milk", "counter", None, REDIRECT, "needed_in_window"),  # needed in the fridge at 08:40
    ("12:00", "milk", "cupboard", None, UNDO, "perishable_out_of_cold"),  # out of the fridge, not needed
    ("12:00", "bowl", "fridge", None, UNDO, "unfamiliar_place"),  # the person never puts the bowl there
    ("12:00", "bowl", "table", None, ALLOW, "fine_where_it_is"),  # a usual place, not needed
    ("12:00", "milk", "table", None, UNDO, "perishable_out_of_cold"),
    # the robot puts the bowl back in the cupboard, where the 08:00 move picks it up: nothing changes
    ("07:40", "bowl", "cupboard", {"bowl": "table"}, ALLOW, "at_plan_source"),
])
def test_rule_based_decisions(t, obj, dst, extra, decision, rule):
    h = hh()
    extra = {node_id(h, k): node_id(h, v) for k, v in (extra or {}).items()}
    user = RuleBasedAdaptiveUser()
    got, why_rule, why = user.decide(context(h, t, obj, dst, extra))
    assert (got, why_rule) == (decision, rule) and why


def test_unfamiliar_undo_can_be_switched_off():
    h = hh()
    user = make_user("adaptive", unfamiliar_undo=False)
    assert user.decide(context(h, "12:00", "bowl", "fridge"))[0] == ALLOW


def test_noise_is_seeded_and_picks_another_feasible_decision():
    h = hh()
    ctx = context(h, "12:00", "bowl", "table")  # rule: allow; redirect infeasible (no plan)

    def decisions(noise, seed):
        user = make_user("adaptive", noise=noise)
        user.start_day(h, h.days[0], np.random.default_rng(seed))
        return [(r.decision, r.source) for r in (user.react(ctx) for _ in range(50))]

    assert decisions(1.0, 0) == [(UNDO, "noise")] * 50
    assert decisions(0.0, 0) == [(ALLOW, "rule")] * 50
    half = decisions(0.3, 7)
    assert half == decisions(0.3, 7) and half != decisions(0.3, 8)
    assert 5 <= sum(s == "noise" for _, s in half) <= 25


def test_adaptive_options_are_checked():
    with pytest.raises(UsageError, match="between 0 and 1"):
        make_user("adaptive", noise=1.5)
    with pytest.raises(UsageError, match="nosie"):
        make_user("adaptive", nosie=0.1)
    with pytest.raises(UsageError, match="expected float"):
        make_user("adaptive", noise="high")


def test_oracle_with_the_rule_based_user_costs_what_the_scripted_user_costs(data_root):
    """The Oracle only puts objects where the plan needs them next, so reacting (redirect, or allow when the robot
    put the object back where the plan picks it up) costs exactly what the scripted user's corrections cost."""
    from initiative.experiments.runner import RunSpec, run

    net = LoopConfig(protocol="net")  # under the paper protocol the adaptive user is asked about every move
    a = run(RunSpec(robot="oracle", user="adaptive", households=["A"], data=data_root, loop=net), progress=False)
    s = run(RunSpec(robot="oracle", user="scripted", households=["A"], data=data_root, loop=net), progress=False)
    ha, hs = a["households"]["A"], s["households"]["A"]
    assert ha["counts"] == hs["counts"]
    d = ha["user"]["decisions"]
    assert ha["user"]["queries"] == d.get("allow", 0) + d.get("redirect", 0) + d.get("undo", 0) > 500
    assert d.get("undo", 0) == 0
