"""Cell fingerprints: a cell lists the package files it imported; it is stale when one of them changes and only
then (tested on a copy of the package, so that no test edits the source it runs)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import pytest

from initiative.experiments import fingerprint as F
from initiative.experiments.sweep import SweepConfig, finished_cells, run_cells

TINY = {"name": "fp", "users": ["scripted"], "households": ["A"], "days": 7,
        "loop": {"warmup_days": 2, "protocol": "net"}}


@pytest.fixture
def cells(tmp_path, data_root):
    """A Markov, an Oracle and a do-nothing cell, run by one worker process (Markov first, then the Oracle)."""
    cfg = SweepConfig.from_dict({**TINY, "robots": ["markov", "oracle", "nothing"]})
    cc = {c["robot"]: c for c in cfg.cells(str(data_root))}
    out = tmp_path / "sw"
    # one worker-like process runs the three in order, as a loky worker of a reproduce does
    code = ("import json, sys; from initiative.experiments.sweep import run_cell; "
            "[run_cell(c, sys.argv[1], None, True) for c in json.loads(sys.argv[2])]")
    subprocess.run([sys.executable, "-c", code, str(out), json.dumps(list(cc.values()))], check=True,
                   env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    recs = run_cells(list(cc.values()), out, jobs=1, progress=False)  # all finished: read back
    return out, {r: recs[c["id"]] for r, c in cc.items()}


@pytest.fixture
def package_copy(tmp_path, monkeypatch):
    """A copy of the installed package that the fingerprint checks read instead of the real one."""
    copy = tmp_path / "pkg"
    shutil.copytree(F.PACKAGE_DIR, copy, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(F, "PACKAGE_DIR", copy)
    return copy


def reusable(out) -> dict[str, str]:
    stale: list[str] = []
    kept = finished_cells(out, code="another-code-version", stale=stale)
    return {**{rec["cell"]["robot"]: "kept" for rec in kept.values()},
            **{_robot_of(out, line.split(":", 1)[0]): line for line in stale}}


def _robot_of(out, cid: str) -> str:
    import json

    return json.loads((out / "cells" / f"{cid}.json").read_text())["cell"]["robot"]


def test_a_cell_lists_what_it_imported_and_not_an_earlier_cells_robot(cells):
    _, recs = cells
    oracle, markov = recs["oracle"]["fingerprint"], recs["markov"]["fingerprint"]
    assert "robots/oracle.py" in oracle and "sim/loop.py" in oracle and "experiments/runner.py" in oracle
    assert "robots/simple.py" in markov
    # the Markov cell ran first in this process: its module was dropped before the Oracle's cell
    assert "robots/simple.py" not in oracle and "robots/gap/robot.py" not in oracle
    assert all(len(v) == 64 for v in oracle.values())
    assert recs["oracle"]["environment"]["numpy"]


def test_changing_an_imported_file_makes_the_cell_stale_and_an_unimported_one_does_not(cells, package_copy):
    out, _ = cells
    assert reusable(out) == {"oracle": "kept", "markov": "kept", "nothing": "kept"}  # other code version, same files
    gap = package_copy / "robots" / "gap" / "robot.py"
    gap.write_text(gap.read_text() + "\n# an edit no cell imported\n")
    assert reusable(out) == {"oracle": "kept", "markov": "kept", "nothing": "kept"}
    loop = package_copy / "sim" / "loop.py"
    loop.write_text(loop.read_text() + "\n# every cell imported this\n")
    got = reusable(out)
    assert all("changed since it ran: sim/loop.py" in got[r] for r in ("oracle", "markov", "nothing"))


def test_changing_one_robots_module_marks_only_its_cells_stale(cells, package_copy):
    out, _ = cells
    simple = package_copy / "robots" / "simple.py"
    simple.write_text(simple.read_text() + "\n# Markov's module\n")
    got = reusable(out)
    assert got["oracle"] == "kept" and got["nothing"] == "kept"
    assert "robots/simple.py" in got["markov"]


def test_a_cell_without_a_fingerprint_falls_back_to_the_code_version(cells):
    import json

    out, recs = cells
    p = out / "cells" / f"{recs['oracle']['cell']['id']}.json"
    rec = json.loads(p.read_text())
    del rec["fingerprint"]
    p.write_text(json.dumps(rec))
    stale: list[str] = []
    finished_cells(out, code="another", stale=stale)
    assert any(s.startswith(recs["oracle"]["cell"]["id"]) and "code " in s for s in stale)


def test_module_factory_robot_source_is_hashed(tmp_path, data_root, monkeypatch):
    import hashlib
    import json

    from initiative.cli import main

    (tmp_path / "myrobot.py").write_text("from initiative.robots.nothing import make\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    out = tmp_path / "r"
    assert main(["run", "--robot", "myrobot:make", "--households", "A", "--days", "3", "--warmup-days", "1",
                 "--protocol", "net", "--data", str(data_root), "--quiet", "--out", str(out)]) == 0
    res = json.loads((out / "results.json").read_text())
    want = hashlib.sha256((tmp_path / "myrobot.py").read_bytes()).hexdigest()
    assert res["robot_source"] == {"module": "myrobot", "file": str((tmp_path / "myrobot.py").resolve()),
                                   "sha256": want}
    sys.modules.pop("myrobot", None)


def test_environment_names_the_cpu_and_libraries(tmp_path):
    info = tmp_path / "cpuinfo"
    info.write_text("processor\t: 0\nmodel name\t: Test CPU 9000\nflags\t\t: fpu sse4_2 avx avx2 fma\n")
    assert F._cpu(str(info)) == {"cpu_model": "Test CPU 9000", "cpu_flags": ["sse4_2", "avx", "avx2", "fma"]}
    env = F.environment()
    assert {"python", "platform", "numpy", "blas", "cpu_model"} <= set(env)


def _timeless(obj):
    """results.json without what measures time (wall_seconds, robot_report.seconds, retrain timings)."""
    if isinstance(obj, dict):
        return {k: _timeless(v) for k, v in obj.items()
                if not (k in ("wall_seconds", "seconds", "environment") or k.endswith("_seconds") or k == "s")}
    if isinstance(obj, list):
        return [_timeless(v) for v in obj]
    return obj


@pytest.mark.slow
@pytest.mark.parametrize("robot", ["oracle", "markov", "fremen", "nothing", "nopa", "slatepro", "streak", "gap"])
def test_same_seed_same_results_for_every_robot(robot, data_root):
    """Same machine, same seed: the same results.json apart from timings (plain-llm needs an LLM endpoint and
    routine-oracle a generated household's person model; both are covered by their own tests)."""
    from initiative.experiments.runner import RunSpec, run, strip_private
    from initiative.robots import ROBOTS
    from initiative.sim.loop import LoopConfig

    assert set(ROBOTS) - {"plain-llm", "routine-oracle"} == {"oracle", "markov", "fremen", "nothing", "nopa",
                                                             "slatepro", "streak", "gap"}  # a new robot joins here
    spec = RunSpec(robot=robot, households=["A"], days=8, data=data_root,
                   loop=LoopConfig(warmup_days=5, n_retrain=2, seed=3))
    a, b = (_timeless(strip_private(run(spec, progress=False))) for _ in range(2))
    assert a == b


def test_an_offline_evaluation_is_reused_across_commits_until_a_file_it_imported_changes(tmp_path, data_root,
                                                                                          monkeypatch):
    """Table I's offline results are fingerprinted as cells are: another code version keeps them, an edit to a
    file they imported recomputes them, and one without a fingerprint is kept only at its own code version."""
    import json

    from initiative.experiments.offline import offline_to_file
    from initiative.experiments.reproduce import run as R

    from initiative.experiments.runner import code_version

    want = {"data_version": "d", "code_version": code_version(), "days": 8}
    path = tmp_path / "offline" / "markov-A.json"
    # in a fresh process, as a reproduce worker runs it: the report's own code is not among its files
    code = ("import sys; from initiative.experiments.offline import offline_to_file; "
            "offline_to_file('markov', 'A', sys.argv[1], 8, sys.argv[2], {})")
    subprocess.run([sys.executable, "-c", code, str(data_root), str(path)], check=True,
                   env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    fp = json.loads(path.read_text())["fingerprint"]
    assert "robots/simple.py" in fp and "robots/gap/robot.py" not in fp
    assert not [f for f in fp if f.startswith("experiments/reproduce/")], sorted(fp)
    offline_to_file("markov", "A", str(data_root), 8, str(path), want)
    assert R._reusable(path, want) and R._reusable(path, {**want, "code_version": "0.3.0+gbbbb"})
    assert not R._reusable(path, {**want, "days": 9})
    package_copy = tmp_path / "pkg"  # then its checks read a copy of the package, edited below
    shutil.copytree(F.PACKAGE_DIR, package_copy, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(F, "PACKAGE_DIR", package_copy)
    gap = package_copy / "robots" / "gap" / "robot.py"
    gap.write_text(gap.read_text() + "\n# not imported by a Markov evaluation\n")
    assert R._reusable(path, {**want, "code_version": "0.3.0+gbbbb"})
    simple = package_copy / "robots" / "simple.py"
    simple.write_text(simple.read_text() + "\n# Markov's module\n")
    assert not R._reusable(path, want)
    rec = json.loads(path.read_text())
    del rec["fingerprint"]
    path.write_text(json.dumps(rec))
    assert R._reusable(path, want) and not R._reusable(path, {**want, "code_version": "0.3.0+gbbbb"})
    assert R.offline_fingerprints(tmp_path, ["A"]) == {}


def test_a_worker_that_gives_back_a_hidden_module_records_less_than_the_cell_ran_and_the_closure_adds_it():
    """The hole experiments/closure.py closes: GAP imported a second time in one worker comes back from the stash
    without running, so its top-level imports (the planner) are not in sys.modules and not in the record."""
    code = ("import json; from initiative.experiments import fingerprint as F; import initiative.robots.gap.robot; "
            "first = F.fingerprint(); F.fresh_robot_modules(); import initiative.robots.gap.robot; "
            "print(json.dumps([sorted(first), sorted(F.fingerprint())]))")
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}).stdout
    first, second = json.loads(out.splitlines()[-1])
    assert "robots/gap/planner.py" in first and "robots/gap/robot.py" in second
    assert "robots/gap/planner.py" not in second  # what the recording alone misses
    from initiative.experiments import closure

    needed = closure.needed_files(second)
    assert {"robots/gap/planner.py", "robots/gap/taskgraph.py"} <= needed
    assert needed <= set(first) | set(second), sorted(needed - set(first))  # nothing it did not run at import
    assert "robots/simple.py" not in needed and "robots/slatepro.py" not in needed


def test_an_edit_to_a_file_a_cell_ran_but_did_not_record_makes_it_stale(tmp_path, monkeypatch):
    from initiative.experiments import closure

    rec = {"fingerprint": {"robots/gap/robot.py": F.file_sha256(F.PACKAGE_DIR / "robots" / "gap" / "robot.py")},
           "code_version": "0.2.0+gabcdef123456"}  # run on committed code (its blobs are faked below)
    original = {rel: closure._blob_id(F.PACKAGE_DIR / rel) for rel in closure.needed_files(rec["fingerprint"])}
    # the package as it was at the cell's commit: here, the files as they are now (a git checkout or not)
    monkeypatch.setattr(closure, "_blobs_at", lambda sha: original)
    assert closure.closure_stale(rec) is None
    copy = tmp_path / "pkg"
    shutil.copytree(F.PACKAGE_DIR, copy, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(F, "PACKAGE_DIR", copy)
    planner = copy / "robots" / "gap" / "planner.py"
    planner.write_text(planner.read_text() + "\n# an edit the record cannot see\n")
    assert "robots/gap/planner.py" in (closure.closure_stale(rec) or "")
    # set aside (kept) so that the next run recomputes it; a cell it finds current stays
    cells = tmp_path / "out" / "cells"
    cells.mkdir(parents=True)
    (cells / "abc.json").write_text(json.dumps(rec))
    (cells / "ok.json").write_text(json.dumps({"fingerprint": {}, "code_version": "x"}))
    # a run that will not compute it (another plan over the same store) leaves it where it is
    assert closure.set_aside_stale(tmp_path / "out", only={"ok", "other"}) == []
    assert (cells / "abc.json").is_file()
    assert closure.set_aside_stale(tmp_path / "out") == ["abc"]
    assert (cells / "stale" / "abc.json").is_file() and (cells / "ok.json").is_file()
    # without a readable commit the cell is stale unless it ran the installed code version
    monkeypatch.setattr(closure, "_blobs_at", lambda sha: None)
    assert closure.closure_stale(rec, installed_code="another") is not None


def test_the_packages_blobs_at_its_own_commit_match_an_unchanged_file():
    from initiative.experiments import closure
    from initiative.experiments.runner import code_version

    m = closure._SHA.search(code_version())
    if m is None:
        pytest.skip("not a git checkout: the code version names no commit")
    blobs = closure._blobs_at(m.group(1))
    assert blobs is not None and "robots/gap/planner.py" in blobs
    if not m.group(2):  # a clean checkout: every file is as at that commit
        assert blobs["robots/gap/planner.py"] == closure._blob_id(F.PACKAGE_DIR / "robots" / "gap" / "planner.py")


def test_a_cell_that_ran_on_the_installed_uncommitted_code_is_current(monkeypatch):
    """Its code version names the commit and the hash of the uncommitted diff: the same version is the same
    files, as the closure module's docstring says, so a resumed run on a dirty tree keeps it."""
    from initiative.experiments import closure

    rec = {"fingerprint": {"robots/gap/robot.py": F.file_sha256(F.PACKAGE_DIR / "robots" / "gap" / "robot.py")},
           "code_version": "0.2.0+gabcdef123456.dirty.0badcafe"}
    assert closure.closure_stale(rec, installed_code=rec["code_version"]) is None
    assert closure.closure_stale(rec, installed_code="0.2.0+gabcdef123456.dirty.12345678") is not None
