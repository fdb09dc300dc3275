"""The cell store beside the published report (experiments/reproduce/store.py): byte-exact, deterministic,
pruned to the report's cells, and a bad stored file is named and recomputed, never trusted."""

from __future__ import annotations

import gzip
import json

import pytest

from initiative.errors import UsageError
from initiative.experiments.reproduce.store import pack, unpack


def _out(tmp_path, cells: dict[str, dict], offline: dict[str, dict] | None = None):
    out = tmp_path / "out"
    (out / "cells").mkdir(parents=True)
    for name, body in cells.items():
        (out / "cells" / f"{name}.json").write_text(json.dumps(body, indent=1))
    for name, body in (offline or {}).items():
        (out / "offline").mkdir(exist_ok=True)
        (out / "offline" / f"{name}.json").write_text(json.dumps(body))
    return out


def test_pack_is_byte_exact_and_deterministic(tmp_path):
    out = _out(tmp_path, {"aa": {"x": 1}, "bb": {"y": [1, 2]}}, {"gap-A": {"f1": 0.5}})
    store = tmp_path / "store"
    res = pack(out, store)
    assert (res.written, res.unchanged, res.removed) == (3, 0, 0)
    assert gzip.decompress((store / "aa.json.gz").read_bytes()) == (out / "cells" / "aa.json").read_bytes()
    first = (store / "bb.json.gz").read_bytes()
    again = pack(out, store)
    assert (again.written, again.unchanged) == (0, 3)
    assert (store / "bb.json.gz").read_bytes() == first  # no timestamp: same cell, same bytes


def test_pack_prunes_what_the_report_no_longer_has_and_skips_a_torn_file(tmp_path):
    out = _out(tmp_path, {"aa": {"x": 1}, "bb": {"y": 2}})
    store = tmp_path / "store"
    pack(out, store)
    (out / "cells" / "bb.json").unlink()
    (out / "cells" / "cc.json").write_text('{"half": ')
    res = pack(out, store)
    assert res.removed == 1 and not (store / "bb.json.gz").exists()
    assert len(res.skipped) == 1 and "cc.json" in res.skipped[0] and not (store / "cc.json.gz").exists()
    kept = pack(_out(tmp_path / "other", {"dd": {}}), store, prune=False)
    assert kept.removed == 0 and (store / "aa.json.gz").exists()


def test_unpack_fills_only_what_out_lacks_and_names_a_bad_file(tmp_path):
    src = _out(tmp_path / "a", {"aa": {"x": 1}, "bb": {"y": 2}}, {"gap-A": {"f1": 0.5}})
    store = tmp_path / "store"
    pack(src, store)
    (store / "zz.json.gz").write_bytes(b"not gzip")
    out = tmp_path / "fresh"
    (out / "cells").mkdir(parents=True)
    (out / "cells" / "aa.json").write_text('{"mine": true}')
    res = unpack(store, out)
    assert (res.copied, res.present) == (2, 1)
    assert json.loads((out / "cells" / "aa.json").read_text()) == {"mine": True}  # OUT's own file wins
    assert json.loads((out / "cells" / "bb.json").read_text()) == {"y": 2}
    assert json.loads((out / "offline" / "gap-A.json").read_text()) == {"f1": 0.5}
    assert len(res.bad) == 1 and "zz.json.gz" in res.bad[0] and "recomputed" in res.bad[0]
    assert not (out / "cells" / "zz.json").exists()


def test_unpack_and_pack_refuse_what_is_not_a_store_or_an_output(tmp_path):
    with pytest.raises(UsageError, match="no such folder"):
        unpack(tmp_path / "missing", tmp_path / "out")
    (tmp_path / "empty").mkdir()
    with pytest.raises(UsageError, match="holds no stored cells"):
        unpack(tmp_path / "empty", tmp_path / "out")
    with pytest.raises(UsageError, match="not a reproduce output folder"):
        pack(tmp_path / "empty", tmp_path / "store")


def test_reuse_is_refused_with_verify(capsys):
    from initiative.cli import main

    assert main(["reproduce", "--verify", "--reuse", "docs/results/cells"]) == 2
    assert "--reuse: not with --verify" in capsys.readouterr().err


def test_pack_leaves_out_an_output_folders_cells_that_are_not_the_reports(tmp_path):
    """An output folder keeps the cells of earlier plans (a chain step whose options changed); given the report's
    cell ids (results.json's ``cell_ids``), pack stores only those and prunes an old one from the store."""
    out = _out(tmp_path, {"aa": {"x": 1}, "bb": {"y": 2}, "old": {"z": 3}}, {"gap-A": {"f1": 0.5}})
    store = tmp_path / "store"
    pack(out, store)  # an older publish that stored everything
    assert (store / "old.json.gz").is_file()
    res = pack(out, store, cell_ids=["aa", "bb"])
    assert res.unplanned == 1 and res.removed == 1 and not (store / "old.json.gz").exists()
    assert sorted(p.name for p in store.glob("*.json.gz")) == ["aa.json.gz", "bb.json.gz"]
    assert (store / "offline" / "gap-A.json.gz").is_file()  # offline results are not cells: kept
