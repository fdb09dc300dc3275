"""Resumed sweeps reuse a cell only when the data and code it was computed with match; no credentials on disk."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import yaml

from initiative.cli import main
from initiative.data import load_household

SWEEP = {"name": "r", "robots": ["oracle"], "users": ["scripted"], "households": ["A"], "days": 3,
         "loop": {"warmup_days": 1, "protocol": "net"}}  # _mini copies the days only, not the script lines


def _mini(data_root: Path, dst: Path) -> Path:
    root = dst / "homer_plus"
    h = root / "householdA"
    (h / "days" / "train").mkdir(parents=True)
    meta = json.loads((data_root / "householdA" / "meta.json").read_text())
    meta["days"] = {"train": ["000", "001", "002"]}
    (h / "meta.json").write_text(json.dumps(meta))
    for n in meta["days"]["train"]:
        shutil.copy(data_root / "householdA" / "days" / "train" / f"{n}.json", h / "days" / "train" / f"{n}.json")
    return root


def _sweep(cfg: Path, data: Path, out: Path, capsys, *extra: str) -> tuple[dict, str]:
    assert main(["sweep", str(cfg), "--data", str(data), "--out", str(out), "--quiet", *extra]) == 0
    err = capsys.readouterr().err
    (cell,) = [json.loads(p.read_text()) for p in (out / "cells").glob("*.json")]
    return cell, err


def test_other_data_or_code_is_recomputed_and_said(data_root, tmp_path, capsys):
    cfg = tmp_path / "s.yaml"
    cfg.write_text(yaml.safe_dump(SWEEP))
    one = _mini(data_root, tmp_path / "one")
    two = _mini(data_root, tmp_path / "two")
    day = two / "householdA" / "days" / "train" / "001.json"
    d = json.loads(day.read_text())
    d["events"] = d["events"][:10]  # the same household, other (valid) data
    d["num_events"] = 10
    day.write_text(json.dumps(d))
    out = tmp_path / "out"
    first, _ = _sweep(cfg, one, out, capsys)
    assert first["data_version"] == load_household(one / "householdA").data_version
    again, err = _sweep(cfg, one, out, capsys)
    assert again == first and "recomputing" not in err  # same data, same code: reused as it is
    other, err = _sweep(cfg, two, out, capsys)
    assert other["data_version"] == load_household(two / "householdA").data_version != first["data_version"]
    assert "recomputing 1 cell" in err and "data" in err
    assert other["result"]["counts"] != first["result"]["counts"]
    # a cell from other code is not reused either: a package file it imported differs (its fingerprint), or, for
    # a cell written before fingerprints, its code version
    (path,) = (out / "cells").glob("*.json")
    rec = json.loads(path.read_text())
    name = next(iter(rec["fingerprint"]))
    rec["fingerprint"][name] = "0" * 64
    path.write_text(json.dumps(rec))
    fresh, err = _sweep(cfg, two, out, capsys)
    assert "recomputing 1 cell" in err and name in err
    assert fresh["result"]["counts"] == other["result"]["counts"]
    rec = json.loads(path.read_text())
    del rec["fingerprint"]
    rec["code_version"] = "0.0.1+gdeadbeef"
    path.write_text(json.dumps(rec))
    fresh, err = _sweep(cfg, two, out, capsys)
    assert "recomputing 1 cell" in err and "code" in err and fresh["code_version"] != "0.0.1+gdeadbeef"
    assert fresh["result"]["counts"] == other["result"]["counts"]


def test_sweep_files_never_hold_llm_credentials(data_root, tmp_path, capsys):
    cfg = tmp_path / "s.yaml"
    cfg.write_text(yaml.safe_dump(SWEEP))
    out = tmp_path / "out"
    url = "http://user:hunter2@127.0.0.1:9/v1?token=SECRET-TOKEN"
    cell, _ = _sweep(cfg, _mini(data_root, tmp_path / "d"), out, capsys, "--llm-base-url", url,
                     "--llm-cache", str(tmp_path / "cache"))
    text = "".join(p.read_text() for p in out.rglob("*") if p.is_file())
    assert "hunter2" not in text and "SECRET-TOKEN" not in text and "user:" not in text
    assert cell["cell"]["llm"]["base_url"] == "http://127.0.0.1:9/v1"
    assert json.loads((out / "config.json").read_text())["config"]["llm"]["base_url"] == "http://127.0.0.1:9/v1"
