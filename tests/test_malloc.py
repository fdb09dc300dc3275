"""initiative/malloc.py: the glibc settings apply to the command and its workers, can be switched off, leave a
user's own MALLOC_* values alone, and change no result (the figures of a STREAK run are identical either way)."""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import pytest

SRC = str(Path(__file__).resolve().parent.parent / "src")
GLIBC = platform.system() == "Linux" and platform.libc_ver()[0] == "glibc"
KEYS = ("MALLOC_MMAP_MAX_", "MALLOC_TRIM_THRESHOLD_", "INITIATIVE_MALLOC")


def _env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in KEYS}
    env.update({"PYTHONPATH": SRC, "OMP_NUM_THREADS": "1"}, **extra)
    return env


def _python(code: str, **extra: str) -> list[str]:
    done = subprocess.run([sys.executable, "-c", code], env=_env(**extra), capture_output=True, text=True,
                          check=True)
    return done.stdout.split()


def _timeless(x):
    if isinstance(x, dict):
        return {k: _timeless(v) for k, v in x.items() if not any(w in k for w in ("seconds", "time", "elapsed"))}
    return [_timeless(v) for v in x] if isinstance(x, list) else x


# what the command sets, then what a worker process it starts sees in its environment
PROBE = ("import os, subprocess, sys\n"
         "from initiative.cli import main\n"
         "main(['robots'])\n"
         "child = 'import os; print(os.environ.get(\"MALLOC_MMAP_MAX_\"), os.environ.get(\"MALLOC_TRIM_THRESHOLD_\"))'\n"
         "sys.stdout.flush()\n"
         "print('CHILD', subprocess.run([sys.executable, '-c', child], capture_output=True, text=True).stdout)\n")


@pytest.mark.skipif(not GLIBC, reason="the settings are glibc's; elsewhere tune() does nothing")
def test_the_command_tunes_malloc_and_its_worker_processes_inherit_the_settings():
    from initiative import malloc

    out = _python(PROBE)
    assert out[-3:] == ["CHILD", "0", str(malloc.TRIM_THRESHOLD)]
    assert _python("from initiative import malloc; print(malloc.tune())") == ["tuned"]


def test_the_switch_and_a_users_own_values_leave_malloc_alone():
    code = "import os; from initiative import malloc; print(malloc.tune(), os.environ.get('MALLOC_TRIM_THRESHOLD_'))"
    assert _python(code, INITIATIVE_MALLOC="system") == ["system", "None"]
    assert _python(code, MALLOC_MMAP_MAX_="65536") == ["user", "None"]


@pytest.mark.skipif(not GLIBC, reason="the settings are glibc's; elsewhere tune() does nothing")
def test_a_streak_run_gives_the_same_results_with_and_without_the_settings(tmp_path):
    from initiative.data.generator import generate

    root = tmp_path / "gen"
    (key,) = generate(root, households=1, days=4, seed=3)
    texts = []
    for side, extra in (("system", {"INITIATIVE_MALLOC": "system"}), ("tuned", {})):
        out = tmp_path / side
        cmd = [sys.executable, "-m", "initiative", "run", "--robot", "streak", "--user", "scripted", "--households",
               key, "--data", str(root), "--days", "4", "--warmup-days", "2", "--out", str(out), "--quiet",
               "--robot-opt", "candidates=all", "--robot-opt", "max_epochs=4", "--robot-opt", "warm_epochs=2"]
        done = subprocess.run(cmd, env=_env(**extra), capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
        res = json.loads((out / "results.json").read_text())
        texts.append(json.dumps(_timeless({k: res[k] for k in ("households", "summary", "ledgers")}), sort_keys=True))
    assert texts[0] == texts[1]
