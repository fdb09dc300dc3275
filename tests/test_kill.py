"""SIGKILL at random points: every results file left behind parses, and a rerun completes to the same figures.

Also the write path itself: a failure in the middle of a write (a full disk, a kill between write and
rename) keeps the previous file whole and leaves no temporary file after the next run.
"""

from __future__ import annotations

import csv
import errno
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

import initiative
from initiative.atomic import atomic_write, remove_stale_temps

SRC = str(Path(initiative.__file__).resolve().parents[1])
KILLS = 3


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": SRC, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "initiative", *args, "--quiet"]


def _run_to_end(argv: list[str], cwd: Path) -> float:
    t0 = time.perf_counter()
    subprocess.run(argv, cwd=cwd, env=_env(), check=True, stdout=subprocess.DEVNULL, timeout=300)
    return time.perf_counter() - t0


def kill_at_random(argv: list[str], cwd: Path, seconds: float, rng: random.Random) -> None:
    # its own process group, so that worker processes die with it (as with kill -9 of a whole job)
    p = subprocess.Popen(argv, cwd=cwd, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                         start_new_session=True)
    time.sleep(rng.uniform(0.05, seconds))
    os.killpg(p.pid, signal.SIGKILL)
    p.wait(timeout=30)


def all_results_parse(out: Path) -> None:
    """Every result file present is whole (temporary files of killed writers are allowed, never half files)."""
    for p in out.rglob("*"):
        if not p.is_file() or ".tmp" in p.name:
            continue
        if p.suffix == ".json":
            json.loads(p.read_text())
        elif p.suffix == ".csv":
            rows = list(csv.reader(p.open()))
            assert rows and all(len(r) == len(rows[0]) for r in rows), p
        elif p.suffix == ".md":
            assert p.read_text().endswith("\n"), p


def _no_temp_files(out: Path) -> None:
    assert not [p for p in out.rglob("*") if ".tmp" in p.name]


def _figures(results: dict) -> dict:
    return {k: {m: v[m] for m in ("net_saved_pct", "perturbed_pct", "f1", "counts")}
            for k, v in results["households"].items()}


def test_run_killed_at_random_points(data_root, tmp_path):
    out = tmp_path / "out"
    argv = cmd("run", "--robot", "oracle", "--households", "A", "--days", "4", "--warmup-days", "1",
                "--data", str(data_root), "--out", str(out), "--overwrite")  # each rerun replaces the last
    wall = _run_to_end(argv, tmp_path)
    first = json.loads((out / "results.json").read_text())
    rng = random.Random(12)
    for _ in range(KILLS):
        kill_at_random(argv, tmp_path, wall * 1.2, rng)
        all_results_parse(out)  # the earlier results.json is never destroyed
        assert _figures(json.loads((out / "results.json").read_text())) == _figures(first)
    _run_to_end(argv, tmp_path)
    assert _figures(json.loads((out / "results.json").read_text())) == _figures(first)
    _no_temp_files(out)


def test_sweep_killed_at_random_points(data_root, tmp_path):
    cfg = tmp_path / "k.yaml"
    cfg.write_text(yaml.safe_dump({"name": "k", "robots": ["nothing", "oracle", "markov"], "households": ["A"],
                                   "days": 4, "loop": {"warmup_days": 1}}))
    ref, out = tmp_path / "ref", tmp_path / "out"
    wall = _run_to_end(cmd("sweep", str(cfg), "--data", str(data_root), "--out", str(ref)), tmp_path)
    argv = cmd("sweep", str(cfg), "--data", str(data_root), "--out", str(out))
    rng = random.Random(7)
    for _ in range(KILLS):
        kill_at_random(argv, tmp_path, wall, rng)
        if out.exists():
            all_results_parse(out)
    _run_to_end(argv, tmp_path)
    all_results_parse(out)
    assert (out / "summary.csv").read_text() == (ref / "summary.csv").read_text()
    _no_temp_files(out)


def test_a_failed_write_keeps_the_previous_file(tmp_path, monkeypatch):
    p = tmp_path / "results.json"
    p.write_text('{"good": 1}\n')

    def full_disk(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", full_disk)
    with pytest.raises(OSError):
        atomic_write(p, '{"new": 2}\n' * 1000)
    assert p.read_text() == '{"good": 1}\n' and sorted(x.name for x in tmp_path.iterdir()) == ["results.json"]


def test_temp_files_of_dead_writers_are_removed(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f".results.json.initiative.tmp{dead.pid}"
    stale.write_text("half")
    stage = tmp_path / f".ledgers.initiative.tmp{dead.pid}"  # a killed writer's staging folder
    stage.mkdir()
    (stage / "A.jsonl.gz").write_bytes(b"half")
    mine = tmp_path / f".summary.csv.initiative.tmp{os.getpid()}"
    mine.write_text("being written")
    users = [tmp_path / f".results.json.tmp{dead.pid}", tmp_path / f"abcd.tmp{dead.pid}"]  # not names we make
    for p in users:
        p.write_text("{")
    assert sorted(remove_stale_temps(tmp_path)) == sorted([stale, stage])
    assert mine.exists() and all(p.exists() for p in users)
