"""Property: whatever a day file holds, the loader returns a household that replays consistently, or raises
the project's DataError; never any other exception, never a silently inconsistent household."""

from __future__ import annotations

import json
import shutil

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from initiative.data import DataError, load_household
from initiative.data.model import HOME_ID, is_ancestor
from initiative.robots.base import BaseRobot, RobotContext
from initiative.sim.loop import LoopConfig, check_invariants, run_day
from initiative.sim.users import ScriptedUser


@pytest.fixture(scope="module")
def one_day(tmp_path_factory, data_root) -> tuple[dict, dict]:
    """meta.json (one train day listed) and that day's content, from household A."""
    meta = json.loads((data_root / "householdA" / "meta.json").read_text())
    meta["days"] = {"train": ["000"]}
    day = json.loads((data_root / "householdA" / "days" / "train" / "000.json").read_text())
    return meta, day


json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-(10**20), 10**20) | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=8),
    lambda children: st.lists(children, max_size=3) | st.dictionaries(st.text(max_size=5), children, max_size=3),
    max_leaves=6,
)
FIELDS = ["t", "obj", "from", "to", "index", "events", "activity", "schedule", "num_events", "start", "end", "name",
          "split", "household"]


def _containers(obj, out):
    if isinstance(obj, dict):
        out.append(obj)
        for v in obj.values():
            _containers(v, out)
    elif isinstance(obj, list):
        out.append(obj)
        for v in obj:
            _containers(v, out)
    return out


@st.composite
def mutated_day(draw, day: dict) -> bytes:
    d = json.loads(json.dumps(day))
    for _ in range(draw(st.integers(1, 3))):
        spots = _containers(d, [])
        target = spots[draw(st.integers(0, len(spots) - 1))]
        op = draw(st.sampled_from(["set", "delete", "duplicate", "swap", "nudge"]))
        if isinstance(target, dict):
            keys = list(target) or ["x"]
            key = draw(st.sampled_from(keys + FIELDS))
            if op == "delete":
                target.pop(key, None)
            elif op == "nudge" and isinstance(target.get(key), int) and not isinstance(target.get(key), bool):
                target[key] += draw(st.sampled_from([-10, -1, 1, 10, 3]))
            elif op == "duplicate" and key in target and isinstance(target.get("to"), int):
                target[key] = target["to"]  # e.g. from == to, t == to, ...
            else:
                target[key] = draw(json_values)
        elif target:
            i = draw(st.integers(0, len(target) - 1))
            if op == "delete":
                target.pop(i)
            elif op == "duplicate":
                target.insert(i, json.loads(json.dumps(target[i])))
            elif op == "swap":
                j = draw(st.integers(0, len(target) - 1))
                target[i], target[j] = target[j], target[i]
            else:
                target[i] = draw(json_values)
    raw = json.dumps(d).encode()
    if draw(st.booleans()) and draw(st.booleans()):  # sometimes also damage the bytes
        pos = draw(st.integers(0, len(raw)))
        raw = raw[:pos] + draw(st.binary(max_size=3)) + raw[pos + draw(st.integers(0, 3)):]
    return raw


def _replays_consistently(h) -> None:
    """Every move starts where the replay has its object, goes elsewhere, and never makes a cycle."""
    for day in h.days:
        state = {**h.static_parent, **h.initial_arrangement}
        last = h.day_start
        for m in day.moves:
            assert h.day_start < m.t <= h.day_end and (m.t - h.day_start) % h.dt == 0 and m.t >= last
            last = m.t
            assert h.nodes[m.obj].movable and state[m.obj] == m.src and m.dst != m.src and m.dst != HOME_ID
            state[m.obj] = m.dst
            assert not is_ancestor(state, m.obj, m.dst)
        assert len(day.activity) == len(h.ticks) and all(a in h.activities for a in day.activity)
        assert all(h.day_start <= s.start <= s.end <= h.day_start + 1440 for s in day.schedule)
        # and the loop runs it: the do-nothing robot saves nothing and the ledger balances
        led = run_day(h, day, BaseRobot(RobotContext(h.info)), ScriptedUser(), LoopConfig(protocol="net", warmup_days=0))
        check_invariants(led)
        assert led.counts()["skipped"] == 0 and led.counts()["as_is"] == len(day.moves)


@pytest.mark.parametrize("seed_part", ["events", "anywhere"])
def test_loader_returns_a_consistent_household_or_a_data_error(seed_part, one_day, tmp_path_factory):
    meta, day = one_day
    if seed_part == "events":  # focus the mutations on the moves, where silent errors cost most
        base = {"events": day["events"][:12], **{k: v for k, v in day.items() if k != "events"}}
        base["num_events"] = len(base["events"])
    else:
        base = day
    root = tmp_path_factory.mktemp("prop") / "householdA"
    (root / "days" / "train").mkdir(parents=True)
    (root / "meta.json").write_text(json.dumps(meta))
    target = root / "days" / "train" / "000.json"
    outcomes = {"loaded": 0, "refused": 0}

    @settings(max_examples=120, deadline=None, database=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    @given(mutated_day(base))
    def check(raw: bytes) -> None:
        target.write_bytes(raw)
        try:
            h = load_household(root)
        except DataError as exc:
            assert exc.path.endswith(("000.json", "meta.json")) and "\n" not in str(exc)
            outcomes["refused"] += 1
            return
        _replays_consistently(h)
        outcomes["loaded"] += 1

    check()
    assert outcomes["refused"] > 0  # the mutations do reach the validation
    shutil.rmtree(root.parent)
