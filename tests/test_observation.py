"""What a robot observes (the protocol's observation rule): each object's net change per tick under the paper
protocol by default, as the reference's robots see it (``_observe_human_moves``), or every line (``lines``)."""

from __future__ import annotations

import argparse

import numpy as np
import pytest

from initiative.data.toy import node_id
from initiative.env import ProactiveHomeEnv
from initiative.errors import UsageError
from initiative.sim.events import ROBOT, USER, Event
from initiative.sim.loop import LoopConfig, run_stream
from initiative.sim.protocols import get_protocol
from initiative.sim.protocols.base import net_change
from initiative.sim.users import ScriptedUser

from test_loop import ScriptRobot
from test_paper_protocol import paper_household

# one tick (08:10, t=490) with three lines of the bowl, a cup moved away and back, and a lid the robot moves
# at that tick and the person's line then takes elsewhere
LINES = [(481, "bowl", "table"), (482, "cup", "table"), (483, "bowl", "sink"), (484, "cup", "cupboard"),
         (485, "bowl", "counter"), (486, "lid", "sink")]
ROBOT_MOVES = {(0, "08:10"): [("lid", "table")]}


class Watcher(ScriptRobot):
    """Records the view's events at every act as well as what observe and end_of_day get."""

    def __init__(self, household, script):
        super().__init__(household, script)
        self.views = {}

    def act(self, t, view):
        self.views[t] = tuple(view.events_today)
        return super().act(t, view)


def expected(h, observe):
    n = lambda x: node_id(h, x)  # noqa: E731
    lid, bowl, cup = n("lid"), n("bowl"), n("cup")
    cb, table, sink, counter = n("cupboard"), n("table"), n("sink"), n("counter")
    robot = Event(490, lid, cb, table, ROBOT)
    if observe == "ticks":  # the robot's own move, then each object's net change; the cup's round trip: nothing
        return (robot, Event(490, lid, cb, sink, USER), Event(490, bowl, cb, counter, USER))
    return (robot, Event(490, bowl, cb, table, USER), Event(490, cup, cb, table, USER),
            Event(490, bowl, table, sink, USER), Event(490, cup, table, cb, USER),
            Event(490, bowl, sink, counter, USER), Event(490, lid, table, sink, USER))


@pytest.mark.parametrize("observe", ["ticks", "lines"])
def test_every_robot_hook_gets_the_setting_s_events(tmp_path, observe):
    h = paper_household(tmp_path, [LINES])
    robot = Watcher(h, ROBOT_MOVES)
    cfg = LoopConfig(warmup_days=0, protocol="paper", **({} if observe == "ticks" else {"observe": observe}))
    assert cfg.observe == observe and cfg.to_dict()["observe"] == observe  # recorded in results.json's loop
    led = run_stream(h, robot, ScriptedUser(), cfg)[0]
    want = expected(h, observe)
    assert tuple(e for e in robot.seen if e.t == 490) == want  # robot.observe
    assert robot.views[500] == want  # view.events_today at the next tick
    assert robot.logs[-1].events == want  # DayLog.events
    # the ledger (what is scored) is the same under both settings
    assert led.outcomes == ["done_as_is", "done_as_is", "done_as_is", "done_as_is", "done_as_is", "corrected"]


@pytest.mark.parametrize("observe", ["ticks", "lines"])
def test_the_gymnasium_env_observes_the_same(tmp_path, observe):
    h = paper_household(tmp_path, [LINES])
    env = ProactiveHomeEnv(h, loop=LoopConfig(warmup_days=0, protocol="paper", observe=observe))
    env.reset(options={"day": 0})
    idx = env.index
    lid, table = idx[node_id(h, "lid")], idx[node_id(h, "table")]
    for t in env.ticks:
        obs, *_ = env.step([(lid, table)] if t == 490 else [])
        if t == 490:
            break
    got = tuple(Event(490, env.node_ids[e["obj"]], env.node_ids[e["src"]], env.node_ids[e["dst"]],
                      ROBOT if e["actor"] else USER) for e in obs["events"])
    assert got == expected(h, observe)
    assert isinstance(obs["arrangement"], np.ndarray)


def test_an_undone_robot_move_leaves_only_the_robot_s_event():
    # the reference logs its own emitted move; the frames before and after the tick are equal: no person event
    ev = (Event(10, 5, 1, 2, ROBOT), Event(10, 5, 2, 1, USER))
    assert net_change(ev) == (Event(10, 5, 1, 2, ROBOT),)
    # a robot move left standing is not repeated as a person's event
    assert net_change((Event(10, 5, 1, 2, ROBOT),)) == (Event(10, 5, 1, 2, ROBOT),)


def test_the_net_protocol_observes_ticks_only_and_is_unchanged():
    assert get_protocol("net").observations == ("ticks",)
    assert LoopConfig(protocol="net").observe == "ticks"
    ev = [Event(10, 5, 1, 2, ROBOT), Event(10, 5, 2, 1, USER)]
    assert get_protocol("net").observe(ev, "ticks") == tuple(ev)  # its events are already one per move
    with pytest.raises(UsageError, match="observe='lines'.*needs protocol=paper"):
        LoopConfig(protocol="net", observe="lines")
    from initiative.cli.common import protocol_settings

    with pytest.raises(UsageError, match="--observe lines: needs --protocol paper"):
        protocol_settings(argparse.Namespace(protocol="net", shape=None, observe="lines"))
    assert protocol_settings(argparse.Namespace(protocol=None, shape=None, observe="lines")) == {"observe": "lines"}
