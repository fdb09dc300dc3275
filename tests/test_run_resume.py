"""`initiative run --resume`: a run saves its state after every day; killed (SIGKILL) in the middle and resumed,
it writes the results of an uninterrupted run, timings apart."""

from __future__ import annotations

import json
import os
import pickle
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import initiative
from initiative.cli import main
from initiative.data.generator import generate

SRC = str(Path(initiative.__file__).resolve().parents[1])
TIMINGS = {"wall_seconds", "seconds", "environment"}  # and every key ending in _seconds


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": SRC, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Path:
    """Two generated households of 8 days: small, and no HOMER+ needed."""
    root = tmp_path_factory.mktemp("tiny") / "data"
    generate(root, households=2, days=8, seed=3)
    return root


@pytest.fixture(scope="module")
def longer(tmp_path_factory) -> Path:
    """Two generated households of 30 days: the kill must land inside the second household, and on a loaded
    machine 8 days of Markov left the 5 ms poll too short a window to see it there."""
    root = tmp_path_factory.mktemp("longer") / "data"
    generate(root, households=2, days=30, seed=3)
    return root


def _argv(data: Path, out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "initiative", "run", "--robot", "markov", "--data", str(data), "--warmup-days", "2",
            "--out", str(out), "--quiet", *extra]


def _without_timings(x):
    if isinstance(x, dict):
        return {k: _without_timings(v) for k, v in x.items() if k not in TIMINGS and not k.endswith("_seconds")}
    if isinstance(x, list):
        return [_without_timings(v) for v in x]
    return x


def _state(path: Path) -> dict | None:
    try:
        return pickle.loads(path.read_bytes())
    except (OSError, EOFError, pickle.UnpicklingError):
        return None


def test_a_run_killed_mid_household_resumes_to_the_uninterrupted_results(longer, tmp_path):
    ref, out = tmp_path / "ref", tmp_path / "out"
    subprocess.run(_argv(longer, ref), env=_env(), check=True, capture_output=True, timeout=300)
    keys = list(json.loads((ref / "results.json").read_text())["households"])
    assert len(keys) == 2 and not (ref / "checkpoint.pkl").exists()  # removed once results.json is written

    p = subprocess.Popen(_argv(longer, out), env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                         start_new_session=True)
    killed_at = None
    deadline = time.monotonic() + 240
    while p.poll() is None and time.monotonic() < deadline:
        st = _state(out / "checkpoint.pkl")
        # the second household in progress, the first finished: both kinds of state must survive the kill
        if st and st["finished"] and st["current"] and len(st["current"]["ledgers"]) >= 2:
            os.killpg(p.pid, signal.SIGKILL)
            killed_at = (list(st["finished"]), st["current"]["key"], len(st["current"]["ledgers"]))
            break
        time.sleep(0.005)
    p.wait(timeout=30)
    assert killed_at is not None, "the run ended before it could be killed mid-household"
    assert killed_at[0] == keys[:1] and killed_at[1] == keys[1]
    assert not (out / "results.json").exists()

    r = subprocess.run(_argv(longer, out), env=_env(), capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "pass --resume to go on" in r.stderr  # never silently started again

    r = subprocess.run(_argv(longer, out, "--resume"), env=_env(), capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    a = json.loads((ref / "results.json").read_text())
    b = json.loads((out / "results.json").read_text())
    assert not _diff(_without_timings(a), _without_timings(b)), _diff(_without_timings(a), _without_timings(b))[:5]
    for f in sorted((ref / "ledgers").iterdir()):
        assert (out / "ledgers" / f.name).read_bytes() == f.read_bytes(), f.name
    assert not (out / "checkpoint.pkl").exists()


def test_resume_refuses_other_settings_and_a_finished_run(tiny, tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["run", "--robot", "markov", "--data", str(tiny), "--households", "0", "--warmup-days", "2", "--quiet"]
    keys = sorted(p.name[len("household"):] for p in tiny.iterdir() if p.name.startswith("household"))
    argv[argv.index("0")] = keys[0]
    assert main([*argv, "--out", str(out)]) == 0
    capsys.readouterr()
    assert main([*argv, "--out", str(out), "--resume"]) == 2
    assert "holds no checkpoint.pkl: the run there finished" in capsys.readouterr().err
    assert main([*argv, "--resume"]) == 2
    assert "--resume needs --out DIR" in capsys.readouterr().err
    # a checkpoint from a run with another seed is not resumed with this one
    from initiative.experiments.runner import RunSpec, run
    from initiative.sim.loop import LoopConfig

    other = tmp_path / "other"
    other.mkdir()
    spec = RunSpec(robot="markov", households=keys[0], data=str(tiny), loop=LoopConfig(warmup_days=2, seed=1))
    run(spec, progress=False, checkpoint_dir=other)
    assert (other / "checkpoint.pkl").is_file()
    assert main([*argv, "--out", str(other), "--resume"]) == 2
    err = capsys.readouterr().err
    assert "other settings (loop differ)" in err and err.count("\n") == 1


def _diff(a, b, path=""):
    """The paths where two JSON values differ (for a readable failure)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return [d for k in sorted(set(a) | set(b)) for d in _diff(a.get(k), b.get(k), f"{path}.{k}")]
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in _diff(x, y, f"{path}[{i}]")]
    return [] if a == b else [f"{path}: {str(a)[:80]} != {str(b)[:80]}"]


@pytest.mark.slow
def test_gap_resumes_to_the_uninterrupted_results(tiny, tmp_path, monkeypatch):
    """The default robot holds a torch model built inside a function: it is pickled by its weights."""
    from initiative.experiments import runner
    from initiative.experiments.runner import RunSpec, run, strip_private
    from initiative.sim.loop import LoopConfig

    key = sorted(p.name[len("household"):] for p in tiny.iterdir() if p.name.startswith("household"))[0]
    spec = RunSpec(robot="gap", households=key, data=str(tiny), days=5, loop=LoopConfig(warmup_days=2, n_retrain=1))
    a = strip_private(run(spec, progress=False))
    write = runner.Checkpoint._write
    calls = []

    def interrupted(self, now):
        write(self, now)
        calls.append(now)
        if len(calls) == 3:
            raise KeyboardInterrupt

    monkeypatch.setattr(runner.Checkpoint, "_write", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run(spec, progress=False, checkpoint_dir=tmp_path)
    assert (tmp_path / "checkpoint.pkl").is_file()  # not "no checkpoints for this run"
    monkeypatch.setattr(runner.Checkpoint, "_write", write)
    b = strip_private(run(spec, progress=False, checkpoint_dir=tmp_path, resume=True))
    assert not _diff(_without_timings(a), _without_timings(b)), _diff(_without_timings(a), _without_timings(b))[:5]
