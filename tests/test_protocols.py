"""The protocol as one object (sim/protocols/): no name test outside it, a third protocol runs a robot."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from initiative.data.toy import node_id
from initiative.errors import UsageError
from initiative.metrics import aggregate, spread_ddof, summarize
from initiative.robots.base import RobotContext
from initiative.robots.oracle import OracleRobot
from initiative.sim import ledger as L
from initiative.sim.loop import LoopConfig, run_stream
from initiative.sim.protocols import PROTOCOLS, get_protocol, protocol_of, register, tick_cap, unregister
from initiative.sim.users import ScriptedUser

from test_loop import hh
from toy_protocol import OneATick

SRC = Path(__file__).resolve().parents[1] / "src" / "initiative"
NAMES = "|".join(re.escape(n) for n in ("net", "paper"))
# a protocol's name compared, tested for membership, or read back with a default
NAME_TEST = re.compile(
    rf"""(==|!=)\s*["']({NAMES})["']|["']({NAMES})["']\s*(==|!=)|\bin\s*[(\[{{]\s*["']({NAMES})["']"""
    r"""|\.get\(\s*["']protocol["']\s*,\s*["']|getattr\([^)]*["']protocol["']\s*,\s*["']|protocol\s*(==|!=)""")


def name_tests(root: Path = SRC) -> list[str]:
    out = []
    for path in sorted(root.rglob("*.py")):
        if (root / "sim" / "protocols") in path.parents:
            continue
        for k, line in enumerate(path.read_text().splitlines(), 1):
            code = line.split("#", 1)[0]
            if NAME_TEST.search(code):
                out.append(f"{path.relative_to(root.parent)}:{k}: {line.strip()}")
    return out


def test_no_protocol_name_is_tested_outside_the_protocols():
    assert name_tests() == []


@pytest.mark.parametrize("line", ['if cfg.protocol == "paper":', 'x = res.get("protocol", "net")',
                                  'paper = "paper" == name', 'ok = p in ("net", "both")',
                                  'getattr(led, "protocol", "net")'])
def test_the_grep_catches_a_name_test(tmp_path, line):
    root = tmp_path / "initiative"
    (root / "report").mkdir(parents=True)
    (root / "report" / "x.py").write_text(line + "\n")
    (root / "sim" / "protocols").mkdir(parents=True)
    (root / "sim" / "protocols" / "y.py").write_text(line + "\n")  # inside the protocols: allowed
    assert [v.split(":")[0] for v in name_tests(root)] == ["initiative/report/x.py"]


@pytest.fixture
def toy_protocol():
    proto = register(OneATick())
    yield proto
    unregister(proto.name)


# two planned moves at 08:10: the Oracle (one tick ahead) would make both at 08:00
def test_a_third_protocol_runs_a_robot_end_to_end(toy_protocol):
    h = hh()
    cfg = LoopConfig(protocol=toy_protocol.name, warmup_days=0)
    assert get_protocol(cfg.protocol) is toy_protocol and cfg.harness_cap == 1
    robot = OracleRobot(RobotContext(h.info, privileged_days=h.days, loop=cfg))
    assert robot.cap == 1  # the one cap rule: the robot asks the protocol
    led = run_stream(h, robot, ScriptedUser(), cfg)[0]
    assert led.protocol == "net"  # the person's ledger: the net person's
    by_t = {}
    for r in led.robot_moves:
        by_t[r.t] = by_t.get(r.t, 0) + 1
    assert max(by_t.values()) == 1
    # bowl 08:00 -> table (at 07:50), one of spoon/milk at 08:00, bowl -> sink (08:20), milk -> fridge (08:30)
    assert led.counts()["skipped"] == 4 and led.counts()["baseline"] == 5
    res = summarize([led])
    assert set(res["counts"]) == set(toy_protocol.count_keys)
    assert spread_ddof(toy_protocol.name) == 1
    summary = aggregate({"a": res, "b": {**res, "net_saved_pct": 0.0}}, ddof=spread_ddof(toy_protocol.name))
    assert summary["net_saved_pct"]["std"] == pytest.approx(res["net_saved_pct"] / 2 ** 0.5)
    assert node_id(h, "bowl") in {r.obj for r in led.robot_moves}


def test_register_refuses_a_known_name_and_the_builtins_stay():
    with pytest.raises(UsageError, match="new name"):
        register(OneATick.__new__(type("Net2", (OneATick,), {"name": "net"})))
    with pytest.raises(UsageError, match="stays registered"):
        unregister("paper")
    with pytest.raises(UsageError, match="must be one of net, paper"):
        get_protocol("nope")


def test_the_protocol_is_read_back_in_one_place():
    assert protocol_of({"protocol": "paper"}).name == "paper"
    assert protocol_of({"config": {"loop": {"protocol": "paper"}}}).name == "paper"  # a results.json's config
    assert protocol_of({"loop": {"protocol": "paper"}}).name == "paper"  # a sweep cell
    assert protocol_of({"config": {"protocol": "offline"}}).name == "net"  # an offline result: no loop protocol
    assert protocol_of({}).name == "net"  # written before protocols were named
    assert protocol_of(L.DayLedger("A", 0, "d", True, 0, protocol="paper")).name == "paper"
    assert protocol_of(LoopConfig(protocol="net")).name == "net"


@pytest.mark.parametrize("protocol,requested,own,expect", [
    ("net", None, False, 8), ("net", 3, False, 3), ("net", 12, False, 8), ("net", None, True, 8),
    ("paper", None, False, None), ("paper", 3, False, 3), ("paper", None, True, 8), ("paper", 12, True, 8),
    (None, None, False, 8), (None, 2, False, 2),
])
def test_one_cap_rule(protocol, requested, own, expect):
    loop = LoopConfig(protocol=protocol) if protocol else None
    assert tick_cap(loop, requested, own=own) == expect


def test_every_registered_protocol_declares_its_parts():
    for name, p in PROTOCOLS.items():
        assert p.name == name and p.count_keys and p.outcome_kinds and p.shapes and p.observations
        assert p.ddof in (0, 1) and p.unit_name
