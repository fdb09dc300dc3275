"""The Python API: ``initiative.run`` and ``initiative.load_results`` (docs/tutorial.md)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

import initiative
from initiative.errors import InitiativeError, UsageError


def test_api_and_cli_give_the_same_figures(data_root, tmp_path, capsys):
    # first in the file: the module fixture `embedded` below unsets $INITIATIVE_DATA once it is set up
    from initiative.cli import main

    res = initiative.run(robot="markov", households="A", data=data_root, days=7)
    assert main(["run", "--robot", "markov", "--households", "A", "--data", str(data_root), "--days", "7",
                 "--quiet", "--out", str(tmp_path / "cli")]) == 0
    capsys.readouterr()
    cli = initiative.load_results(tmp_path / "cli")
    assert cli["households"]["A"]["counts"] == res["households"]["A"]["counts"]
    assert cli["summary"] == res["summary"]


@pytest.fixture(scope="module")
def embedded(tmp_path_factory):
    """No data configured: the API falls back to the embedded generated household, as `initiative run` does."""
    mp = pytest.MonkeyPatch()
    mp.delenv("INITIATIVE_DATA", raising=False)
    mp.setenv("INITIATIVE_CACHE", str(tmp_path_factory.mktemp("cache")))
    yield
    mp.undo()


@pytest.fixture(scope="module")
def markov(embedded, tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "markov"
    return initiative.run(robot="markov", days=7, out=out), out


def test_import_initiative_stays_light():
    # what the API itself could drag in (the Gymnasium registration may import gymnasium and numpy)
    code = ("import sys, initiative; heavy = [m for m in ('torch', 'plotly', 'matplotlib', 'initiative.experiments', "
            "'initiative.report.view', 'initiative.report.compare') if m in sys.modules]; print(','.join(heavy))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "", f"import initiative loaded {done.stdout.strip()}"
    assert callable(initiative.run) and callable(initiative.load_results)


def test_run_returns_the_results_it_writes(markov):
    res, out = markov
    assert isinstance(res, initiative.Results) and isinstance(res, dict)
    assert res.config["robot"] == "markov" and res.household_keys == ["g0000"]
    on_disk = json.loads((out / "results.json").read_text())
    assert res.to_dict() == on_disk  # the same dict, without the in-memory ledgers
    assert json.dumps(res.to_dict())
    assert res.metric("net_saved_pct") == on_disk["summary"]["net_saved_pct"]["mean"]
    assert res.metric("f1", "g0000") == on_disk["households"]["g0000"]["f1"]
    table = res.table()
    # one household has no spread: its mean row says so instead of printing "± 0.0"
    assert table.splitlines()[2].startswith("| g0000") and "mean (one household: no std)" in table
    assert "±" not in table
    assert [d["day"] for d in res.days("g0000")] == list(range(7))
    assert (out / "ledgers" / "g0000.jsonl.gz").is_file()
    with pytest.raises(InitiativeError, match="unknown metric 'f2'"):
        res.metric("f2")


def test_load_results_reads_a_run_dir_or_its_file(markov):
    res, out = markov
    for path in (out, out / "results.json", str(out)):
        back = initiative.load_results(path)
        assert back == res.to_dict() and back.path == out
    led, led_back = res.ledger("g0000", 5), back.ledger("g0000", "train/005")
    assert led.counts() == led_back.counts() == res.days("g0000")[5]["counts"]
    with pytest.raises(InitiativeError, match="no such file or directory"):
        initiative.load_results(out / "nope")


def test_view_from_memory_and_from_disk(markov, tmp_path):
    res, out = markov
    page = res.view(tmp_path / "p.html", day=6)
    assert page.is_file() and "plotly" in page.read_text()[:10_000_000].lower()
    assert initiative.load_results(out).view() == out / "view-g0000-day005.html"
    fresh = initiative.Results(res.to_dict())  # never saved: needs a file name
    with pytest.raises(InitiativeError, match="give out=FILE.html"):
        fresh.view()


def test_a_robot_class_can_be_passed_directly(embedded):
    from initiative.robots.base import BaseRobot

    class Nothing(BaseRobot):
        def act(self, t, view):
            return []

    res = initiative.run(robot=Nothing, days=6)
    assert res.config["robot"].endswith(":test_a_robot_class_can_be_passed_directly.<locals>.Nothing")
    assert res.metric("net_saved_pct") == 0.0 and res["households"]["g0000"]["counts"]["robot_moves"] == 0
    assert not [k for k in vars(sys.modules["initiative.api"]) if k.startswith("_robot_factory_")]


def test_bad_arguments_are_usage_errors(markov):
    _res, out = markov
    with pytest.raises(UsageError, match="already holds results.json"):
        initiative.run(robot="markov", days=6, out=out)
    with pytest.raises(UsageError, match="unknown loop setting 'max_moves'"):
        initiative.run(robot="markov", days=6, loop={"max_moves": 2})
    with pytest.raises(UsageError, match="unknown robot"):
        initiative.run(robot="no-such-robot", days=6)
    with pytest.raises(UsageError, match="robot=3"):
        initiative.run(robot=3, days=6)
