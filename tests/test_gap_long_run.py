"""Bounded retraining for long deployments (docs/long-run.md): GAP's and the learned baselines' train_window."""

from __future__ import annotations

import pytest
from gap_toys import routine_household
from test_gap_robot import run

from initiative.errors import UsageError
from initiative.robots.base import RobotContext
from initiative.robots.simple import MarkovRobot
from initiative.sim.loop import LoopConfig, run_stream
from initiative.sim.users import ScriptedUser


def test_train_window_fits_on_the_newest_days_and_is_inactive_when_the_history_is_shorter():
    h = routine_household(12)
    robot, ledgers, _ = run(h, train_window=4, retrain_stride=1)
    assert [r.get("window_days") for r in robot.retrains] == [4, 4]  # retrainings at days 4 and 9 (5 and 10 seen)
    assert robot.retrains[-1]["days"] == 10
    cur = robot.curator.curation
    window_segments = sum(len(cur.days[d]) for d in (6, 7, 8, 9))
    assert sum(len(s) for s in robot.graphs.starts) == window_segments < sum(len(v) for v in cur.days.values())
    # a window at least as long as the history changes nothing
    a, la, _ = run(h, train_window=10)
    b, lb, _ = run(h, train_window=None)
    assert [[(m.t, m.obj, m.dst) for m in x.robot_moves] for x in la] == \
        [[(m.t, m.obj, m.dst) for m in x.robot_moves] for x in lb]
    assert all("window_days" not in r for r in a.retrains)


def _markov_fits(h, **opts):
    robot = MarkovRobot(RobotContext(h.info, options=opts, seed=0, loop=LoopConfig(protocol="net")))
    seen = []
    fit = robot.fit

    def spy(traces, warm):
        seen.append(len(traces))
        return fit(traces, warm)

    robot.fit = spy
    ledgers = run_stream(h, robot, ScriptedUser(), LoopConfig(protocol="net"))
    return seen, [[(m.t, m.obj, m.dst) for m in x.robot_moves] for x in ledgers]


def test_learned_baselines_retrain_on_the_newest_train_window_days():
    h = routine_household(16)
    seen, _ = _markov_fits(h, train_window=7)
    assert seen == [5, 7, 7]  # retrainings after days 4, 9 and 14
    all_days, moves_all = _markov_fits(h, train_window=0)
    assert all_days == [5, 10, 15]
    _, moves_default = _markov_fits(h)  # the default (75) is longer than this history: nothing changes
    assert moves_default == moves_all
    with pytest.raises(UsageError, match="train_window"):
        MarkovRobot(RobotContext(h.info, options={"train_window": -1}, seed=0, loop=LoopConfig(protocol="net")))


def test_retrain_stride_skips_retrainings_only_once_the_history_outgrew_the_window():
    robot, _, _ = run(routine_household(16), train_window=9, retrain_stride=2)
    # asked at days 4, 9 and 14: at day 4 (5 days seen) the window is not reached; day 9 (10 days > 9) is the first
    # retraining of a long history (skipped), day 14 the second (made)
    assert [r["day"] for r in robot.retrains] == [4, 14]
    with pytest.raises(UsageError, match="retrain_stride"):
        run(routine_household(6), retrain_stride=0)
