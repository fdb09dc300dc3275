"""GAP's ``upcoming=reference`` (the reference harness's ``_prep_branch``), ``upcoming_open`` and
``history_prepared``, on a hand-made next-goal distribution with exactly known output."""

from __future__ import annotations

import numpy as np
import pytest
from gap_toys import FakeEmbedder

from initiative.errors import UsageError
from initiative.robots.gap.anticipation import AnticipationModel, FutureGoal
from initiative.robots.gap.config import GapConfig
from initiative.robots.gap.robot import GapRobot

TICKS = np.arange(600, 1001, 10)  # 41 ticks, 10:00 to 16:40
HIST = ((5, 540, 580),)


def _model() -> AnticipationModel:
    """A model whose prediction after HIST is set by hand: P(next) 0.3 / 0.3 / 0.15 and 0.25 for the day's end
    (0.4 / 0.4 / 0.2 given a next goal); goal 0 starts at 620 or 680, goal 1 at 640 or 840, goal 2 at 650."""
    m = AnticipationModel(FakeEmbedder(8).encode(["a", "b", "c"]), TICKS, seed=0)
    p_tick = np.zeros((3, len(TICKS)))
    k = {int(t): i for i, t in enumerate(TICKS)}
    p_tick[0, [k[620], k[680]]] = 0.5
    p_tick[1, [k[640], k[840]]] = 0.5
    p_tick[2, k[650]] = 1.0
    m._cache[HIST] = (np.array([0.3, 0.3, 0.15]), p_tick, 0.25)
    return m


def test_reference_rule_one_step_ahead_weighted_by_p_next():
    m = _model()
    got = m.next_goals(HIST, t=630, horizon=60, min_conf=0.39)
    # goal 0: E[start | start >= 630] = 680, 50 min away: kept with P(next) = 0.4; goal 1: E = (640 + 840) / 2 =
    # 740, 110 min away: left out although half its mass is inside the horizon; goal 2: P 0.2 < 0.39
    assert got == [FutureGoal(0, pytest.approx(0.4), 680.0, 0)]
    assert m.next_goals(HIST, t=630, horizon=110, min_conf=0.39) == [
        FutureGoal(0, pytest.approx(0.4), 680.0, 0), FutureGoal(1, pytest.approx(0.4), 740.0, 0)]
    assert m.next_goals(HIST, t=630, horizon=60, min_conf=0.39, exclude={0}) == []  # upcoming_open=false
    assert m.next_goals(HIST, t=630, horizon=60, min_conf=0.41) == []
    # past the day's last tick the start is now
    assert m.next_goals(HIST, t=1010, horizon=60, min_conf=0.39) == [
        FutureGoal(0, pytest.approx(0.4), 1010.0, 0), FutureGoal(1, pytest.approx(0.4), 1010.0, 0)]
    # the chain on the same prediction: P(next | not started by 630) = 0.3*0.5 / (0.15 + 0.3 + 0.15 + 0.25)
    ch = m.upcoming(HIST, 630, 60, 0.15, 1.0, 1, np.zeros(3))
    assert [(f.goal, f.start) for f in ch] == [(0, 680.0)] and ch[0].prob == pytest.approx(0.15 / 0.85)


class _PF:
    def map_history(self):
        return [(2, 500, 560), (3, 700, 720)]  # (goal, start, end), an open goal's end its last step


@pytest.mark.parametrize("prepared, expected", [
    (True, [(2, 500, 560), (4, 610, 640), (3, 700, 720)]),
    (False, [(2, 500, 560), (3, 700, 720)]),
])
def test_history_with_and_without_the_prepared_goals(prepared, expected):
    robot = GapRobot.__new__(GapRobot)
    robot.cfg = GapConfig.from_options({"history_prepared": prepared})
    robot.pf = _PF()
    robot._prepared = {4: (610, 640), 3: (705, 730)}  # goal 3 is the filter's already (within lead_max)
    assert robot._history() == expected


def test_options_default_to_the_chain_and_are_checked():
    cfg = GapConfig()
    assert (cfg.upcoming, cfg.upcoming_open, cfg.history_prepared) == ("chain", False, True)
    with pytest.raises(UsageError):
        GapConfig.from_options({"upcoming": "greedy"})
