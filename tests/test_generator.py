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
    assert main(["data", "generate", "--count", "2", "--days", "4", "--out", str(tmp_path), "--quiet"]) == 0
    assert main(["data", "info", "--data", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "Householdg0000" in out and "Householdg0001" in out


def test_malformed_library_names_file_and_entry(tmp_path):
    lib = load_library()
    original = Path(lib.path).read_text()
    text = original.replace("{at: 0, obj: bowl, to: table}", "{at: 0, obj: bowll, to: table}", 1)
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


def test_library_first_move_share_must_be_a_range_of_shares(tmp_path):
    lib = json.loads(json.dumps(__import__("yaml").safe_load(Path(load_library().path).read_text())))
    lib["person"]["first_move_share"] = [0.4, 1.2]
    p = tmp_path / "share.json"
    p.write_text(json.dumps(lib))
    with pytest.raises(DataError, match=r"person\.first_move_share"):
        load_library(p)


def test_first_move_share_lands_near_each_persons_target(tmp_path):
    """The reuse habit is settled on the written days (up to two replays): the share ends within the tolerance
    of the person's target unless the habit is at the end of its range or the replays ran out."""
    from initiative.data.generator.household import FINAL_TOLERANCE, REUSE_RANGE
    from initiative.data.stats import household_stats

    keys = generate(tmp_path, households=6, days=40, seed=11)
    misses = []
    for key in keys:
        person = generator_metadata(tmp_path / f"household{key}")["persons"][0]
        share = household_stats(load_household(tmp_path / f"household{key}"))["first_move_share"]
        if person["reuse_habit"] not in REUSE_RANGE:
            misses.append(abs(share - person["target_first_move_share"]))
    assert misses and sum(m > FINAL_TOLERANCE + 1e-9 for m in misses) <= 1
    assert max(misses) <= 2 * FINAL_TOLERANCE, misses


def test_bad_scenarios_are_usage_errors():
    assert parse_scenario("shift:day=3,minutes=-60").options == (("day", 3), ("minutes", -60))
    for text, match in (("nope", "unknown scenario"), ("shift:dya=3", "KEY one of"), ("away:days=0", ">= 1"),
                        ("shift:day=x", "must be int")):
        with pytest.raises(UsageError, match=match):
            parse_scenario(text)


# ------------------------------------------------------------------------------------------------
# scenarios: each one's effect shows in the recorded moves at the day the metadata names


def _one(tmp_path, scenario: str, days: int = 16, seed: int = 5):
    generate(tmp_path, households=1, days=days, seed=seed, scenarios=[scenario])
    path = household_dirs(tmp_path)["g0000"]
    return load_household(path), generator_metadata(path)["scenarios"][0]


def test_shift_moves_the_start_times_at_day_k(tmp_path):
    h, rec = _one(tmp_path, "shift:day=8,minutes=120,activities=breakfast|lunch|dinner")
    assert rec["day"] == 8 and rec["minutes"] == 120

    def starts(days, name):
        return [s.start for d in days for s in d.schedule if s.name == name]

    # the person's moves, not only the annotation: cooking (the first move onto a stove after 15:00) comes later
    def cooking(days):
        return [min((m.t for m in d.moves if m.t >= 15 * 60 and h.nodes[m.dst].cls == "stove"), default=None)
                for d in days]

    before, after = h.days[:8], h.days[8:]
    # (less than the full 120 where the old dinner waited for the person to come home from work)
    shift = statistics.median(starts(after, "dinner")) - statistics.median(starts(before, "dinner"))
    assert 60 <= shift <= 180, shift
    no_shift = statistics.median(starts(before[4:], "dinner")) - statistics.median(starts(before[:4], "dinner"))
    assert abs(no_shift) < 45, no_shift
    ev_b = [t for t in cooking(before) if t]
    ev_a = [t for t in cooking(after) if t]
    assert statistics.median(ev_a) - statistics.median(ev_b) >= 60


def test_away_days_have_no_moves(tmp_path):
    h, rec = _one(tmp_path, "away:day=5,days=3")
    assert [len(d.moves) == 0 for d in h.days] == [5 <= i < 8 for i in range(16)]
    assert rec["last_day"] == 7


def test_new_object_takes_over_at_day_k(tmp_path):
    h, rec = _one(tmp_path, "new_object:day=8")
    old, new = rec["old"], rec["new"]
    assert h.nodes[new].cls == h.nodes[old].cls and h.initial_arrangement[new] == h.initial_arrangement[old]
    used = lambda days, o: sum(m.obj == o for d in days for m in d.moves)  # noqa: E731
    assert used(h.days[:8], old) > 0 and used(h.days[:8], new) == 0
    assert used(h.days[8:], new) > 0 and used(h.days[8:], old) == 0


def test_destination_changes_where_the_object_is_put_away(tmp_path):
    h, rec = _one(tmp_path, "destination:day=8")
    obj, old_place, new_place = rec["object"], rec["old_place"], rec["new_place"]
    to = lambda days, place: sum(m.obj == obj and m.dst == place for d in days for m in d.moves)  # noqa: E731
    # put away in the old place before day 8, never after; the new place takes over (it may also have been a
    # place the object was used at before, hence "more than before" rather than "never before")
    assert to(h.days[:8], old_place) > 0 and to(h.days[8:], old_place) == 0
    assert to(h.days[8:], new_place) >= to(h.days[:8], new_place) + 4


def test_second_person_adds_a_routine_from_day_k(tmp_path):
    h, rec = _one(tmp_path, "second_person:day=8,share=0.8")
    per_day = [len(d.moves) for d in h.days]
    assert statistics.fmean(per_day[8:]) > 1.3 * statistics.fmean(per_day[:8])
    assert rec["repertoire"]


def test_scenarios_compose(tmp_path):
    generate(tmp_path, households=1, days=12, seed=2,
             scenarios=["away:day=3,days=1", "shift:day=6,minutes=-60", "second_person"])
    path = household_dirs(tmp_path)["g0000"]
    names = [r["name"] for r in generator_metadata(path)["scenarios"]]
    assert names == ["away", "shift", "second_person"]
    h = load_household(path)
    assert len(h.days[3].moves) == 0 and len(h.days[4].moves) > 0


def test_scenario_day_past_the_end_is_a_usage_error(tmp_path):
    with pytest.raises(UsageError, match="past the last day"):
        generate(tmp_path, households=1, days=5, scenarios=["shift:day=9"])


def test_data_stats_rows_and_closed_loop(tmp_path, capsys):
    generate(tmp_path / "g", households=2, days=8, seed=4)
    assert main(["data", "stats", str(tmp_path / "g"), "--days", "7", "--json", str(tmp_path / "s.json")]) == 0
    out = capsys.readouterr().out
    assert "g0000" in out and "g0001" in out and "generated, min-max (2)" in out
    rows = json.loads((tmp_path / "s.json").read_text())
    for r in rows:
        assert 0 < r["first_move_share"] < 1 and r["moves_per_day_mean"] > 20
        assert r["oracle_net_saved_pct"] > r["markov_net_saved_pct"] - 5  # the ceiling is a ceiling
        assert r["oracle_rejected"] == 0 and r["oracle_unresolved"] == 0


# ------------------------------------------------------------------------------------------------
# use everywhere: the embedded default, reproduce --generated, sweeps on Ray


def test_embedded_default_when_no_data(monkeypatch, tmp_path, capsys):
    monkeypatch.delenv("INITIATIVE_DATA", raising=False)
    monkeypatch.setenv("INITIATIVE_CACHE", str(tmp_path / "cache"))
    from initiative.data import paths

    monkeypatch.setattr(paths, "EMBEDDED_DAYS", 8)  # the shipped default has 75 days; 8 keep this test fast
    assert main(["run", "--robot", "oracle", "--quiet", "--out", str(tmp_path / "r")]) == 0
    captured = capsys.readouterr()
    assert captured.err.count("no HOMER+ data found; using the generated household g0000") == 1
    assert "g0000" in captured.out
    # explicit HOMER+ keys get a hint instead of a bare "unknown household"
    assert main(["run", "--robot", "oracle", "--households", "A", "--quiet", "--out", str(tmp_path / "r2")]) == 2
    assert "initiative data fetch" in capsys.readouterr().err
    # the strict library call still says what to do
    with pytest.raises(DataError, match="initiative data fetch"):
        paths.resolve_data_root(None)


def test_reproduce_generated_tables_and_figure(tmp_path):
    from initiative.experiments.generated import reproduce_generated

    names = {"oracle": "Oracle", "markov": "time-of-day Markov", "nothing": "do nothing"}
    g = reproduce_generated(list(names), names, 2, 14, tmp_path, jobs=1, progress=False, log=lambda _m: None)
    md = (tmp_path / "generated.md").read_text()
    assert "**Generalisation**" in md and "**Routine shift**" in md and (tmp_path / "figures" / "routine_shift.png").exists()
    gen = g["generalisation"]
    assert gen["oracle"]["net_saved_pct"]["mean"] > gen["markov"]["net_saved_pct"]["mean"] > 0
    assert gen["nothing"]["net_saved_pct"]["mean"] == 0
    assert g["shift_day"] == 7 and set(g["shift"]) == set(names)
    # resumable: a rerun reuses the generated sets and the finished cells
    again = reproduce_generated(list(names), names, 2, 14, tmp_path, jobs=1, progress=False, log=lambda _m: None)
    assert again["generalisation"] == gen


@pytest.mark.ray
def test_sweep_over_generated_households_on_local_ray(tmp_path):
    ray = pytest.importorskip("ray", reason="the ray extra is not installed (pip install 'initiative[ray]')")
    import os

    from initiative.experiments.sweep import SweepConfig, run_cells

    os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
    keys = generate(tmp_path / "data", households=2, days=8, seed=11)
    cells = SweepConfig(robots=["oracle", "markov"], households=keys).cells(str(tmp_path / "data"))
    try:
        records = run_cells(cells, tmp_path / "ray", jobs=2, backend="ray", progress=False)
    finally:
        ray.shutdown()
    assert len(records) == 4
    local = run_cells(cells, tmp_path / "local", progress=False)
    for cid in records:
        assert records[cid]["result"]["counts"] == local[cid]["result"]["counts"]


def test_sweep_households_all_on_generated_data(tmp_path, capsys):
    generate(tmp_path / "data", households=2, days=6, seed=12)
    cfg = tmp_path / "s.yaml"
    cfg.write_text("name: g\nrobots: [oracle]\nusers: [scripted]\nhouseholds: all\n")
    assert main(["sweep", str(cfg), "--data", str(tmp_path / "data"), "--out", str(tmp_path / "o"), "--quiet"]) == 0
    assert "2/2 cells" in capsys.readouterr().out


def test_library_that_generates_invalid_days_is_named(tmp_path, capsys):
    """A library can pass its own checks and still describe days the loader refuses (here an
    activity lasting ~70 days): generate says so, naming the library, and writes no household."""
    lib = json.loads(json.dumps(__import__("yaml").safe_load(Path(load_library().path).read_text())))
    for act in lib["activities"].values():
        act["duration"] = [100000, 100000]
    p = tmp_path / "long.json"
    p.write_text(json.dumps(lib))
    out = tmp_path / "out"
    assert main(["data", "generate", "--count", "1", "--days", "3", "--library", str(p), "--out", str(out),
                 "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err and str(p) in err and "not valid data" in err
    assert not any(out.glob("household*"))


def test_generated_script_lines_are_the_moves_behind_the_day_records(tmp_path):
    """The generator writes the person's minute-level moves as script_lines.json, so the paper protocol (the
    default) runs on generated households: every net event of a tick is the last line of its object in that
    tick, and the paper-protocol Oracle runs on them."""
    from initiative.data.script_lines import load_script_lines
    from initiative.robots import RobotContext, make_robot
    from initiative.sim.loop import LoopConfig, run_stream
    from initiative.sim.users import ScriptedUser

    generate(tmp_path, households=1, days=8, seed=2)
    h = load_household(tmp_path / "householdg0000")
    lines = load_script_lines(h)
    assert set(lines) == {d.name for d in h.days}
    for day in h.days:
        ls = lines[day.name]
        assert all(a.t <= b.t for a, b in zip(ls, ls[1:])) and len(ls) >= len(day.moves)
        for m in day.moves:
            last = [ln for ln in ls if ln.obj == m.obj and m.t - h.dt < ln.t <= m.t]
            assert last and last[-1].dst == m.dst, (day.name, m)
    cfg = LoopConfig(protocol="paper")
    oracle = make_robot("oracle", RobotContext(h.info, loop=cfg, privileged_days=h.days))
    led = run_stream(h, oracle, ScriptedUser(), cfg)[-1]
    assert led.protocol == "paper" and led.counts()["skipped"] > 0
