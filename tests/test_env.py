"""The Gymnasium view of the loop passes the environment checker and scores like the loop."""

from __future__ import annotations

import numpy as np
from gymnasium.utils.env_checker import check_env

from initiative.data.toy import node_id, toy_household
from initiative.env import ProactiveHomeEnv

LOCS = {"kitchen": None, "table": "kitchen", "cupboard": "kitchen", "sink": "kitchen"}
H = toy_household(LOCS, {"bowl": "cupboard", "cup": "cupboard"},
                  [[("08:00", "bowl", "table"), ("08:30", "bowl", "sink"), ("09:00", "cup", "table")]] * 2)


def test_env_checker():
    check_env(ProactiveHomeEnv(H, protocol="net"), skip_render_check=True)


def test_one_day_rewards():
    env = ProactiveHomeEnv(H, protocol="net")
    obs, info = env.reset(seed=1, options={"day": 0})
    assert int(obs["t"]) == 360 and info == {}  # evaluation counts only at the end (docs/env.md)
    bowl, table, cup, sink = (env.index[node_id(H, c)] for c in ("bowl", "table", "cup", "sink"))
    total, done = 0.0, False
    while not done:
        t = int(obs["t"])
        action = ()
        if t == 470:
            action = ((bowl, table),)  # right, just before 08:00
        if t == 520:
            action = ((cup, sink),)  # wrong: the cup goes to the table at 09:00
        obs, r, done, trunc, info = env.step(action)
        total += r
        if t == 470:
            assert obs["events"][0]["actor"] == 1
    assert info["skipped"] == 1 and info["corrected"] == 1 and total == 0.0
    assert info["skipped"] + info["as_is"] + info["corrected"] == info["baseline"]
    assert np.all(obs["arrangement"] < len(env.node_ids))
