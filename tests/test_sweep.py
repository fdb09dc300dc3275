"""Sweeps: grid expansion, parallel local runs, resume after an interruption, Ray in local mode."""

from __future__ import annotations

import json
import os

import pytest

from initiative.cli import main
from initiative.errors import UsageError
from initiative.experiments.sweep import SweepConfig, finished_cells, group_results, run_cells

TINY = {"name": "tiny", "robots": ["oracle", "nothing"], "users": ["scripted"], "households": ["A", "B"],
        "seeds": [0], "days": 7, "loop": {"warmup_days": 2}}


def test_grid_expansion_and_stable_ids(data_root):
    cfg = SweepConfig.from_dict({**TINY, "grid": {"x": [1, 2]}, "seeds": [0, 1]})
    cells = cfg.cells(str(data_root))
    assert len(cells) == 2 * 2 * 2 * 2  # robots x grid x seeds x households
    assert len({c["id"] for c in cells}) == len(cells)
    again = SweepConfig.from_dict({**TINY, "grid": {"x": [1, 2]}, "seeds": [0, 1]}).cells("/elsewhere")
    assert [c["id"] for c in again] == [c["id"] for c in cells]  # ids do not depend on where the data lives


@pytest.mark.parametrize("bad,msg", [({"robts": ["x"]}, "unknown key"), ({"grid": {"c": 3}}, "non-empty list"),
                                     ({"loop": {"warmup": 1}}, "unknown loop setting")])
def test_bad_config_names_the_problem(bad, msg):
    with pytest.raises(UsageError, match=msg):
        SweepConfig.from_dict({**TINY, **bad})


def test_local_parallel_sweep_and_resume(tmp_path, data_root):
    cfg = SweepConfig.from_dict(TINY)
    cells = cfg.cells(str(data_root))
    out = tmp_path / "sw"
    # "interrupted" run: only the first two cells finished
    run_cells(cells[:2], out, jobs=1, progress=False)
    first = {p.name: p.stat().st_mtime_ns for p in (out / "cells").glob("*.json")}
    assert len(first) == 2
    computed = []
    records = run_cells(cells, out, jobs=2, progress=False, on_done=lambda info: computed.append(info["id"]))
    assert sorted(computed) == sorted(c["id"] for c in cells[2:])  # finished cells were not recomputed
    assert {p.name: p.stat().st_mtime_ns for p in (out / "cells").glob("*.json") if p.name in first} == first
    assert len(records) == 4
    rec = records[cells[0]["id"]]
    assert rec["cell"]["seed"] == 0 and rec["code_version"] and rec["data_version"]
    rows = group_results(records.values())
    assert {r["robot"] for r in rows} == {"oracle", "nothing"}
    oracle = next(r for r in rows if r["robot"] == "oracle")
    assert set(oracle["households"]) == {"A", "B"} and oracle["summary"]["net_saved_pct"]["mean"] > 30


def test_same_cell_same_seed_same_figures(tmp_path, data_root):
    cells = SweepConfig.from_dict({**TINY, "robots": ["oracle"], "households": ["A"]}).cells(str(data_root))
    a = run_cells(cells, tmp_path / "a", progress=False)
    b = run_cells(cells, tmp_path / "b", progress=False)
    ka = a[cells[0]["id"]]["result"]
    kb = b[cells[0]["id"]]["result"]
    assert ka["counts"] == kb["counts"] and ka["f1"] == kb["f1"]


def test_half_written_cell_is_recomputed(tmp_path, data_root):
    cells = SweepConfig.from_dict({**TINY, "robots": ["nothing"], "households": ["A"]}).cells(str(data_root))
    out = tmp_path / "sw"
    (out / "cells").mkdir(parents=True)
    (out / "cells" / f"{cells[0]['id']}.json").write_text('{"format": 1, "cell": {')  # killed mid-write
    assert finished_cells(out) == {}
    assert len(run_cells(cells, out, progress=False)) == 1


def test_sweep_cli(tmp_path, data_root, capsys):
    cfg = tmp_path / "s.yaml"
    cfg.write_text(json.dumps(TINY))  # JSON is YAML
    assert main(["sweep", str(cfg), "--out", str(tmp_path / "o"), "--data", str(data_root), "--jobs", "2",
                 "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "oracle" in out and "4/4 cells" in out
    assert (tmp_path / "o" / "summary.csv").read_text().count("\n") == 7  # header + 2 x (2 households + mean)


@pytest.mark.ray
def test_ray_local_mode(tmp_path, data_root):
    ray = pytest.importorskip("ray", reason="the ray extra is not installed (pip install 'initiative[ray]')")
    os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
    cells = SweepConfig.from_dict({**TINY, "households": ["A"]}).cells(str(data_root))
    try:
        records = run_cells(cells, tmp_path / "ray", jobs=2, backend="ray", progress=False)
    finally:
        ray.shutdown()
    assert len(records) == 2
    local = run_cells(cells, tmp_path / "local", progress=False)
    for cid in records:
        assert records[cid]["result"]["counts"] == local[cid]["result"]["counts"]
