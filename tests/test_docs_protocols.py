"""The docs' per-protocol facts are the code's: the formulas, the sd rule and the tick range that
scripts/mkdocs_hooks.py prints into the pages (``<!-- generated: protocols -->``) are checked here against what
the code computes on real runs, and the pages that state them use the generated section, not typed copies."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import numpy as np
import pytest

from initiative import metrics
from initiative.data import load_households, parse_households
from initiative.data.generator import generate
from initiative.robots.base import BaseRobot
from initiative.sim import ledger as L
from initiative.sim.loop import LoopConfig, run_stream

ROOT = Path(__file__).resolve().parent.parent
MARKER = "<!-- generated: protocols -->"
PAGES = ["metrics.md", "tutorial.md", "protocols.md", "env.md"]


def _hooks():
    spec = importlib.util.spec_from_file_location("mkdocs_hooks", ROOT / "scripts" / "mkdocs_hooks.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


HOOKS = _hooks()
FACTS = {f["protocol"]: f for f in HOOKS.protocol_facts()}


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    root = tmp_path_factory.mktemp("gen") / "data"
    generate(root, households=2, days=3, seed=5)
    return load_households(parse_households(None, root), root)


def _value(terms: dict[str, int], counts: dict) -> int:
    return sum(coef * counts[name] for name, coef in terms.items())


@pytest.mark.parametrize("protocol", ["paper", "net"])
def test_the_printed_formulas_give_the_codes_figures(protocol):
    rng = np.random.default_rng(1)
    keys = metrics.PAPER_COUNT_KEYS if protocol == "paper" else metrics.COUNT_KEYS
    terms = FACTS[protocol]["terms"]
    for _ in range(200):
        c = {k: int(v) for k, v in zip(keys, rng.integers(0, 40, len(keys)))}
        got = metrics.figures(c)
        base, tp, fp, fn = (_value(terms[k], c) for k in ("base", "tp", "fp", "fn"))
        assert got["net_saved_pct"] == pytest.approx(100 * _value(terms["saved"], c) / base if base else 0.0)
        assert got["perturbed_pct"] == pytest.approx(100 * _value(terms["hard"], c) / base if base else 0.0)
        assert got["precision"] == pytest.approx(tp / (tp + fp) if tp + fp else 0.0)
        assert got["recall"] == pytest.approx(tp / (tp + fn) if tp + fn else 0.0)
        assert got["f1"] == pytest.approx(2 * tp / (2 * tp + fp + fn) if tp + fp + fn else 0.0)


def test_the_default_protocol_comes_first_and_is_the_loops_default():
    facts = HOOKS.protocol_facts()
    assert facts[0]["default"] and facts[0]["protocol"] == LoopConfig().protocol
    assert not any(f["default"] for f in facts[1:])


class _Clock(BaseRobot):
    """Records the ticks it is asked to act at."""

    def __init__(self, ctx=None):
        self.ticks: list[int] = []

    def act(self, t, view):
        self.ticks.append(t)
        return []


@pytest.mark.parametrize("protocol", ["paper", "net"])
def test_the_printed_tick_range_is_the_loops_and_the_envs(tiny, protocol):
    f = FACTS[protocol]
    h = tiny[0].subset([0, 1])
    robot = _Clock()
    run_stream(h, robot, __import__("initiative.sim.users", fromlist=["make_user"]).make_user("scripted"),
               LoopConfig(protocol=protocol, warmup_days=0))
    day = robot.ticks[: len(robot.ticks) // 2]
    assert (day[0], day[-1], len(day), day[1] - day[0]) == (f["first"], f["last"], f["n_ticks"], f["dt"])
    from initiative.env import ProactiveHomeEnv

    env = ProactiveHomeEnv(h, protocol=protocol)
    env.reset(seed=0, options={"day": 0})
    steps, done = 0, False
    while not done:
        _, _, terminated, truncated, _ = env.step(())
        steps, done = steps + 1, terminated or truncated
    assert steps == f["n_ticks"]


@pytest.mark.parametrize("protocol", ["paper", "net"])
def test_the_printed_sd_rule_is_the_runs(tiny, tmp_path, protocol):
    from initiative.experiments.runner import RunSpec, run

    spec = RunSpec(robot="oracle", households="all", data=str(Path(tiny[0].path).parent), days=3,
                   loop=LoopConfig(protocol=protocol, warmup_days=1))
    res = run(spec, progress=False)
    f = FACTS[protocol]
    assert res["summary_std"] == f["sd"]
    vals = [h["net_saved_pct"] for h in res["households"].values()]
    assert len(vals) == 2 and vals[0] != vals[1]
    assert res["summary"]["net_saved_pct"]["std"] == pytest.approx(float(np.std(vals, ddof=f["ddof"])))


def test_the_pages_print_the_generated_facts_and_type_none_of_them():
    for page in PAGES:
        text = (ROOT / "docs" / page).read_text(encoding="utf-8")
        assert MARKER in text, f"docs/{page}: state the protocols' facts with {MARKER}"
        typed = re.findall(r"net saved %? ?= ?\(.*", text)
        assert not typed, f"docs/{page}: a typed formula {typed[0]!r}: use {MARKER} instead"
    section = HOOKS.protocols_reference()
    for f in FACTS.values():
        assert f"net saved % = 100 × ({f['text']['saved']})" in section
        assert f"**{f['sd']}** standard deviation" in section and f"{f['n_ticks']} ticks a day" in section
    # the sentences env.md and loop.md type around the section say the same
    env = (ROOT / "docs" / "env.md").read_text(encoding="utf-8")
    loop = (ROOT / "docs" / "loop.md").read_text(encoding="utf-8")
    for f in FACTS.values():
        hhmm = HOOKS._hhmm(f["last"])
        assert f"{f['n_ticks']} steps" in env and f"t = {f['last']} ({hhmm})" in env
        assert f"t = {f['last']}, {f['n_ticks']} ticks" in loop
    assert "14:30" not in env + loop + (ROOT / "docs" / "protocols.md").read_text(encoding="utf-8")


def test_every_page_has_a_written_nav_title():
    import yaml

    cfg = yaml.safe_load((ROOT / "mkdocs.yml").read_text(encoding="utf-8").replace("!!python/name:", ""))
    cfg["docs_dir"] = str(ROOT / "docs")
    HOOKS.on_config(cfg)
    titles = []

    def walk(items):
        for item in items:
            for title, v in item.items():
                if isinstance(v, list):
                    walk(v)
                else:
                    titles.append((title, v))

    walk(cfg["nav"])
    assert not any(list(i) == ["More"] for i in cfg["nav"]), "a page outside the nav: give it a title in mkdocs.yml"
    for title, path in titles:
        assert "_" not in title, (title, path)
    assert L.P_AS_IS  # the paper protocol's outcome names are the ones the formulas print
