"""The routine generator: determinism, valid households, scenarios visible in the data, clear library errors."""

from __future__ import annotations

import hashlib
import json
import statistics
from pathlib import Path

import pytest

from initiative.cli import main
from initiative.data.compact import household_dirs, load_household
from initiative.data.errors import DataError
from initiative.data.generator import generate, generator_metadata, load_library, parse_scenario
from initiative.errors import UsageError


def _digest(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*.json"))}


def test_same_seed_same_bytes_whatever_the_jobs(tmp_path):
    generate(tmp_path / "a", households=3, days=8, seed=7)
    generate(tmp_path / "b", households=3, days=8, seed=7, jobs=2)
    generate(tmp_path / "c", households=3, days=8, seed=8)
    a, b, c = (_digest(tmp_path / x) for x in "abc")
    assert a == b
    assert a["householdg0000/meta.json"] != c["householdg0000/meta.json"]


def test_household_does_not_depend_on_how_many_are_generated(tmp_path):
    generate(tmp_path / "two", households=2, days=5, seed=3)
    generate(tmp_path / "five", households=5, days=5, seed=3)
    two, five = _digest(tmp_path / "two"), _digest(tmp_path / "five")
    assert all(five[k] == v for k, v in two.items() if k.startswith("householdg0001/"))


def test_every_household_of_a_seed_range_validates(tmp_path):
    """Loading validates every event by replay (sources, cycles, one move per object and tick, the grid)."""
    for seed in range(6):
        generate(tmp_path / str(seed), households=2, days=10, seed=seed)
        for key, path in household_dirs(tmp_path / str(seed)).items():
            h = load_household(path, key=key)
            n_movable = sum(n.movable for n in h.nodes.values())
            assert 60 <= len(h.nodes) <= 120, (seed, key, len(h.nodes))
            assert 30 <= n_movable <= 50, (seed, key, n_movable)
            assert len(h.days) == 10 and all(len(d.activity) == 109 for d in h.days)
            assert statistics.fmean(len(d.moves) for d in h.days) > 20


def test_generated_metadata_stays_out_of_the_loaded_household(tmp_path):
    generate(tmp_path, households=1, days=6, seed=1, scenarios=["away:day=2,days=1"])
    path = household_dirs(tmp_path)["g0000"]
    assert generator_metadata(path)["scenarios"][0]["name"] == "away"
    h = load_household(path)
    assert "generator" not in h.info.__dict__ and not hasattr(h, "generator")


def test_cli_generate_then_info(tmp_path, capsys):
    assert main(["data", "generate", "--households", "2", "--days", "4", "--out", str(tmp_path), "--quiet"]) == 0
    assert main(["data", "info", "--data", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "Householdg0000" in out and "Householdg0001" in out


def test_malformed_library_names_file_and_entry(tmp_path):
    lib = load_library()
    original = Path(lib.path).read_text()
    text = original.replace("{at: 0, obj: bowl, to: kitchen_counter}", "{at: 0, obj: bowll, to: kitchen_counter}", 1)
    assert text != original
    bad = tmp_path / "lib.yaml"
    bad.write_text(text)
    with pytest.raises(DataError) as err:
        load_library(bad)
    msg = str(err.value)
    assert str(bad) in msg and "activities.breakfast" in msg and "steps[0].obj" in msg and "bowll" in msg


def test_library_errors_for_other_mistakes(tmp_path):
    cases = {
        "not yaml": "format: [",
        "wrong format": "format: nope\nversion: 1\n",
    }
    for i, text in enumerate(cases.values()):
        p = tmp_path / f"l{i}.yaml"
        p.write_text(text)
        with pytest.raises(DataError, match=str(p)):
            load_library(p)
    lib = json.loads(json.dumps(__import__("yaml").safe_load(Path(load_library().path).read_text())))
    lib["activities"]["lunch"]["start"] = "25:00"
    p = tmp_path / "time.json"
    p.write_text(json.dumps(lib))
    with pytest.raises(DataError, match=r"activities\.lunch\.start.*HH:MM"):
        load_library(p)


def test_bad_scenarios_are_usage_errors():
    assert parse_scenario("shift:day=3,minutes=-60").options == (("day", 3), ("minutes", -60))
    for text, match in (("nope", "unknown scenario"), ("shift:dya=3", "KEY one of"), ("away:days=0", ">= 1"),
                        ("shift:day=x", "must be int")):
        with pytest.raises(UsageError, match=match):
            parse_scenario(text)
