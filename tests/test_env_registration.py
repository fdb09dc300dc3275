"""The Gymnasium ids: registered by ``import initiative`` without importing anything heavy; check_env passes."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parents[1] / "docs" / "env.md"


def _py(code: str, **env) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                          env={**os.environ, **env})


def test_import_is_cheap_and_registers_when_gymnasium_comes_later():
    r = _py("import sys, initiative\n"
            "heavy = [m for m in ('torch', 'gymnasium', 'numpy') if m in sys.modules]\n"
            "assert not heavy, heavy\n"
            "import gymnasium as gym\n"
            "print(gym.spec('initiative/HomerPlus-v0').entry_point, gym.spec('initiative/Generated-v0').entry_point)\n"
            "assert 'torch' not in sys.modules and 'initiative.env' not in sys.modules\n")
    assert r.returncode == 0, r.stderr
    assert "initiative.env:make_homer_plus initiative.env:make_generated" in r.stdout


def test_registers_when_gymnasium_came_first():
    r = _py("import gymnasium as gym, initiative; print(gym.spec('initiative/Generated-v0').id)")
    assert r.returncode == 0, r.stderr
    assert "initiative/Generated-v0" in r.stdout


def test_homer_plus_done_when_command(data_root):
    r = _py("import gymnasium as gym, initiative; e = gym.make('initiative/HomerPlus-v0', household='A'); "
            "e.reset(seed=0); import sys; print('torch' in sys.modules)", INITIATIVE_DATA=str(data_root))
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "False"


def test_check_env_homer_plus(data_root):
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    import initiative  # noqa: F401

    env = gym.make("initiative/HomerPlus-v0", household="B", data=str(data_root))
    check_env(env.unwrapped, skip_render_check=True)
    assert env.unwrapped.household.key == "B"


def test_check_env_generated_and_seeds_differ():
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    import initiative  # noqa: F401

    env = gym.make("initiative/Generated-v0", seed=5, days=3)
    check_env(env.unwrapped, skip_render_check=True)
    other = gym.make("initiative/Generated-v0", seed=6, days=3).unwrapped.household
    assert len(env.unwrapped.household.days) == 3
    assert [d.moves for d in other.days] != [d.moves for d in env.unwrapped.household.days]


def test_generated_is_the_household_the_generator_writes(tmp_path):
    import gymnasium as gym

    import initiative  # noqa: F401
    from initiative.data.compact import load_household
    from initiative.data.generator import generate

    generate(tmp_path, households=2, days=2, seed=4)
    want = load_household(tmp_path / "householdg0001", key="g0001")
    got = gym.make("initiative/Generated-v0", seed=4, index=1, days=2).unwrapped.household
    assert [d.moves for d in got.days] == [d.moves for d in want.days]


def test_bad_household_is_a_usage_error(data_root):
    import gymnasium as gym

    import initiative  # noqa: F401
    from initiative.errors import UsageError

    with pytest.raises(UsageError, match="unknown household"):
        gym.make("initiative/HomerPlus-v0", household="Z", data=str(data_root))


def test_the_doc_snippet_runs():
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S)
    assert blocks, "docs/env.md lost its snippet"
    r = _py(blocks[0])
    assert r.returncode == 0, r.stderr
    t, total, baseline, as_is = r.stdout.split()
    assert int(t) == 1430 and float(total) == 0.0 and int(baseline) == int(as_is) > 0  # paper protocol: to 14:30
