"""End-to-end runs on the real data: the do-nothing floor, the Oracle ceiling, results.json names."""

from __future__ import annotations

import json

import pytest

from initiative.cli import main
from initiative.experiments.runner import RunSpec, run
from initiative.sim.loop import LoopConfig

NET = LoopConfig(protocol="net")  # these check the net protocol's invariant; the paper protocol's: test_paper_protocol


def test_do_nothing_is_zero_on_all_households(data_root):
    res = run(RunSpec(robot="nothing", households="A,B,C", data=data_root, loop=NET), progress=False)
    for key, h in res["households"].items():
        assert h["net_saved_pct"] == 0 and h["perturbed_pct"] == 0 and h["recall"] == 0, key
        c = h["counts"]
        assert c["as_is"] == c["baseline"] > 0 and c["robot_moves"] == 0
        assert h["evaluated_days"] == 70


def test_oracle_on_household_a(data_root):
    res = run(RunSpec(robot="oracle", households="A", data=data_root, loop=NET), progress=False)
    h = res["households"]["A"]
    c = h["counts"]
    assert c["skipped"] + c["as_is"] + c["corrected"] == c["baseline"]
    # every evaluated day's planned moves; warm-up days excluded
    assert c["baseline"] == sum(d["counts"]["baseline"] for d in h["days"] if d["evaluated"])
    assert c["robot_moves"] == c["baseline"]  # one robot move per planned move, none rejected
    assert c["rejected"] == 0 and c["undo"] == 0
    # the one-tick-ahead ceiling saves most moves but perturbs those that move in consecutive ticks
    assert 40 < h["net_saved_pct"] < 80 and 5 < h["perturbed_pct"] < 25
    assert h["by_tag"]["untagged"]["moves"] == c["robot_moves"]


def test_cli_run_writes_stable_results(tmp_path, data_root, capsys):
    out = tmp_path / "run"
    assert main(["run", "--robot", "oracle", "--user", "scripted", "--households", "A,B", "--data", str(data_root),
                 "--out", str(out), "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "mean ± std" in printed and "Net Saved" in printed
    res = json.loads((out / "results.json").read_text())
    assert set(res) >= {"config", "code_version", "data_version", "households", "summary"}
    assert res["config"]["robot"] == "oracle" and res["config"]["user"] == "scripted"
    assert res["config"]["loop"]["warmup_days"] == 5
    for key in ("A", "B"):
        h = res["households"][key]
        for k in ("net_saved_pct", "perturbed_pct", "precision", "recall", "f1", "counts", "days"):
            assert k in h
        # the paper protocol (the default): every outcome count of the reference's effort ledger
        assert {"baseline", "skipped", "skipped_repeated", "corrected", "corrected_repeated", "done_as_is",
                "no_need_to_move", "undo", "redirected", "robot_moves", "rejected", "unresolved"} <= set(h["counts"])
        assert len(h["days"]) == 75
    for k in ("net_saved_pct", "perturbed_pct", "f1", "precision", "recall"):
        assert set(res["summary"][k]) == {"mean", "std"}


@pytest.mark.parametrize("argv,msg", [
    (["run", "--robot", "nope"], "unknown robot 'nope'"),
    (["run", "--user", "nope"], "unknown user 'nope'"),
    (["run", "--robot-opt", "novalue"], "expects KEY=VALUE"),
    (["run", "--households", "Q"], "unknown household 'Q'"),
])
def test_cli_errors_are_one_line(argv, msg, data_root, capsys):
    code = main(argv + ["--data", str(data_root), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and msg in err and "Traceback" not in err


def test_help_texts(capsys):
    for argv in (["--help"], ["run", "--help"], ["data", "--help"], ["data", "fetch", "--help"], ["list", "--help"]):
        with pytest.raises(SystemExit) as e:
            main(argv)
        assert e.value.code == 0
    assert "closed loop" in capsys.readouterr().out
