"""``initiative.check_robot`` over every registered robot and user, and on five toy robots that each break
one part of the contract (tests/broken_robots.py): each fails with one line naming its check.

Also issue 36's determinism check: the same seed gives the same results.json (timings aside) for every
registered robot on a generated household of three days.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import broken_robots as B
import initiative
from initiative.experiments.check import CHECKS, check_robot, protocol_names
from initiative.robots.spec import ROBOT_SPECS
from initiative.sim.users.spec import USER_SPECS

# a few epochs and particles: the check is of the contract, not of how well a robot learns
FAST = {"gap": {"n_particles": 50, "max_epochs": 5}, "slatepro": {"max_epochs": 3, "warm_epochs": 2},
        "streak": {"max_epochs": 5, "warm_epochs": 3}, "nopa": {"epochs": 3}, "routine-oracle": {"samples": 4}}


@pytest.fixture(scope="module")
def fake_server():
    from fake_openai import FakeOpenAI

    def answer(body):  # every decision schema (the reference person's too) gets its first allowed value
        schema = body["response_format"]["json_schema"]
        if schema["name"] == "predict_relocations":  # one relocation, chosen from the prompt's length
            item = schema["schema"]["properties"]["predictions"]["items"]["properties"]
            objs, dsts = item["object"]["enum"], item["destination"]["enum"]
            n = len(body["messages"][-1]["content"])
            return {"predictions": [{"object": objs[n % len(objs)], "destination": dsts[(n // 7) % len(dsts)]}]}
        decision = schema["schema"]["properties"].get("decision", {}).get("enum", ["allow"])
        return {"decision": "allow" if "allow" in decision else decision[0], "rationale": "fake"}

    with FakeOpenAI() as srv:
        srv.chat = answer
        yield srv


@pytest.fixture(scope="module")
def fake_llm(fake_server, tmp_path_factory):
    from initiative.llm import LLMClient

    return LLMClient(model="fake-model", base_url=fake_server.base_url, api_key="sk-test-key",
                     cache_dir=tmp_path_factory.mktemp("llm-cache"), backoff=0.0)


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    """One generated household (3 days): the routine oracle reads its person model."""
    from initiative.data.generator import generate
    from initiative.data.paths import load_households

    root = tmp_path_factory.mktemp("gen")
    keys = generate(root, households=1, days=3, seed=3)
    return load_households(keys, root)[0]


@pytest.fixture(scope="module")
def generated_root(generated):
    return Path(generated.path).parent


def _options(name: str) -> dict:
    from initiative.robots.registry import robot_options

    known = {o.name for o in robot_options(name)}
    return {k: v for k, v in FAST.get(name, {}).items() if k in known}


def _args(spec, request) -> dict:
    kw: dict = {"options": _options(spec.name)}
    if spec.needs_llm:
        kw["llm"] = request.getfixturevalue("fake_llm")
    if spec.privileged == "model":
        kw["household"] = request.getfixturevalue("generated")
    return kw


# the checks that take longest (10-60 s each on a shared 2-core machine) run in the full suite only
HEAVY = {"gap", "slatepro", "streak", "plain-llm"}
EVERY_ROBOT = [pytest.param(s, id=s.name, marks=[pytest.mark.slow] if s.name in HEAVY else []) for s in ROBOT_SPECS]


@pytest.mark.parametrize("spec", EVERY_ROBOT)
def test_every_registered_robot_passes_its_check(spec, request):
    report = check_robot(spec.name, **_args(spec, request))
    assert report.ok, report.text()
    assert report.protocols, report.text()


@pytest.mark.parametrize("spec", USER_SPECS, ids=lambda s: s.name)
def test_every_registered_user_passes_the_check_with_a_robot_that_moves(spec, request):
    kw = {"llm": request.getfixturevalue("fake_llm")} if spec.needs_llm else {}
    report = check_robot(B.make, user=spec.name, **kw)
    assert report.ok, report.text()
    assert report.protocols == [p for p in protocol_names() if not spec.protocols or p in spec.protocols]


def test_the_good_toy_robot_passes_every_check_and_moves():
    report = check_robot(B.make)
    assert report.ok and report.protocols == protocol_names() and not report.skipped, report.text()
    assert all(f"pass {', '.join(CHECKS)}" in line for line in report.text().splitlines() if "pass" in line)


@pytest.mark.parametrize("broken", sorted(B.BROKEN))
def test_a_broken_robot_fails_with_one_line_naming_the_check(broken):
    cls, check = B.BROKEN[broken]
    report = initiative.check_robot(cls)
    assert not report.ok
    assert report.failed() == {check}, report.failures
    assert all("\n" not in f and f.startswith(f"{check}: ") for f in report.failures)
    assert len(report.failures) <= len(protocol_names())  # one line per protocol at most


def test_the_cli_checks_a_module_factory(capsys):
    from initiative.cli import main

    assert main(["robots", "--check", "broken_robots:make"]) == 0
    out = capsys.readouterr().out
    assert out.rstrip().endswith("ok") and "isolation" in out
    assert main(["robots", "--check", "broken_robots:NotJson"]) == 1
    out = capsys.readouterr().out
    assert "FAIL report: report() is not JSON-serialisable" in out
    assert main(["robots", "--check", "broken_robots:Peek", "--json"]) == 1
    assert json.loads(capsys.readouterr().out)["failures"][0].startswith("isolation: ")


def test_a_robot_that_ignores_the_cap_fails_the_cap_check():
    class Greedy(B.Early):
        def act(self, t, view):  # every object to the table at once
            table = next(n for n, node in self.household.nodes.items() if node.cls == "table")
            return [view.move(o, table) for o in sorted(self.household.objects) if view.arrangement[o] != table]

    report = check_robot(Greedy, protocols=["net"])  # the protocol whose loop has a per-tick cap
    assert report.failed() == {"cap"}, report.text()


# -- issue 36 item 4: same machine, same seed, same results -----------------------------------------


def _timeless(x):
    """The results without wall-clock timings (keys naming seconds or time)."""
    if isinstance(x, dict):
        return {k: _timeless(v) for k, v in x.items() if not any(w in k for w in ("seconds", "time", "elapsed"))}
    if isinstance(x, list):
        return [_timeless(v) for v in x]
    return x


def _two_runs(robot, options: dict, household, root, tmp_path, llm: dict | None = None) -> list[str]:
    texts = []
    for run in ("first", "second"):
        initiative.run(robot=robot, user="adaptive", households=[household.key], data=root, days=3,
                       robot_opts=options, seed=5, loop={"warmup_days": 1, "n_retrain": 1}, llm=llm or {},
                       out=tmp_path / run)
        res = json.loads((tmp_path / run / "results.json").read_text())
        res.pop("llm", None)  # the client's usage: the second run answers from the cache the first one filled
        texts.append(json.dumps(_timeless(res), sort_keys=True))
    return texts


@pytest.mark.parametrize("spec", EVERY_ROBOT)
def test_same_seed_same_results_json_for_every_robot(spec, request, generated, generated_root, tmp_path):
    """Two runs of one robot, same seed, on a generated household of 3 days: results.json alike but for timings."""
    llm = {}
    if spec.needs_llm:
        srv = request.getfixturevalue("fake_server")
        llm = {"model": "fake-model", "base_url": srv.base_url, "api_key": "sk-test-key", "cache_dir": str(tmp_path)}
    first, second = _two_runs(spec.name, _options(spec.name), generated, generated_root, tmp_path, llm)
    assert first == second


def test_the_results_comparison_sees_a_robot_that_is_not_deterministic(generated, generated_root, tmp_path):
    first, second = _two_runs(B.NonDeterministic, {}, generated, generated_root, tmp_path)
    assert first != second
