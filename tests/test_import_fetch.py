"""The importer of the published layout, and `data fetch` against a local HTTP server (never the internet)."""

from __future__ import annotations

import functools
import http.server
import json
import shutil
import socket
import threading
import zipfile
from pathlib import Path

import pytest

from initiative.cli import main
from initiative.data import DataError, load_household
from initiative.data.fetch import fetch
from initiative.data.importer import import_tree


def _compare_with_compact(imported_root: Path, data_root: Path):
    got = load_household(imported_root / "householdA")
    ref = load_household(data_root / "householdA")
    assert dict(got.nodes) == dict(ref.nodes)
    assert dict(got.static_parent) == dict(ref.static_parent)
    assert dict(got.initial_arrangement) == dict(ref.initial_arrangement)
    assert got.activities == ref.activities
    assert [d.name for d in got.days] == ["train/000", "train/001"]
    for d in got.days:
        r = ref.days[d.index]
        assert (d.moves, d.activity, d.schedule) == (r.moves, r.activity, r.schedule)
    # the files themselves carry the same fields as the compact form
    for name in ("000", "001"):
        a = json.loads((imported_root / "householdA" / "days" / "train" / f"{name}.json").read_text())
        b = json.loads((data_root / "householdA" / "days" / "train" / f"{name}.json").read_text())
        assert a == b


def test_import_sample_equals_compact(tmp_path, sample_dir, data_root):
    out = tmp_path / "out"
    hs = import_tree(sample_dir, out)
    assert [h.name for h in hs] == ["HouseholdA"]
    _compare_with_compact(out, data_root)
    assert (out / "LICENSE").exists()


def test_import_cli(tmp_path, sample_dir, data_root, capsys):
    assert main(["data", "import", str(sample_dir), str(tmp_path / "o")]) == 0
    assert "HouseholdA: 2 days" in capsys.readouterr().out
    _compare_with_compact(tmp_path / "o", data_root)


def test_import_corrupt_pt_names_the_file(tmp_path, sample_dir, capsys):
    src = tmp_path / "src"
    shutil.copytree(sample_dir, src)
    pt = src / "HouseholdA" / "processed_seqLM_coarse" / "train" / "001.pt"
    pt.chmod(0o644)
    pt.write_bytes(b"not a torch file")
    with pytest.raises(DataError, match="001.pt: cannot read as a torch file"):
        import_tree(src, tmp_path / "out")
    assert main(["data", "import", str(src), str(tmp_path / "out2")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("initiative: error:") and "001.pt" in err and "Traceback" not in err


def test_import_nothing_there(tmp_path):
    with pytest.raises(DataError, match="no HouseholdX"):
        import_tree(tmp_path, tmp_path / "out")


def _archive_of_sample(sample_dir: Path, dest: Path) -> Path:
    """A zip laid out like GitHub's archive of the repository: one top-level folder."""
    z = dest / "HOMER_PLUS.zip"
    with zipfile.ZipFile(z, "w") as zf:
        for p in sorted(sample_dir.rglob("*")):
            if p.is_file():
                zf.write(p, f"HOMER_PLUS-5c05792/{p.relative_to(sample_dir)}")
    return z


@pytest.fixture
def archive_server(tmp_path, sample_dir):
    served = tmp_path / "www"
    served.mkdir()
    _archive_of_sample(sample_dir, served)
    handler = functools.partial(_QuietHandler, directory=str(served))
    srv = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    yield f"http://127.0.0.1:{srv.server_address[1]}"
    srv.shutdown()


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


def test_fetch_from_local_server(tmp_path, archive_server, data_root):
    out = tmp_path / "cache" / "homer_plus"
    hs = fetch(url=f"{archive_server}/HOMER_PLUS.zip", out=out)
    assert [h.name for h in hs] == ["HouseholdA"]
    _compare_with_compact(out, data_root)
    assert "sha256:" in (out / "SOURCE.txt").read_text()
    # then a run finds it through the cache, with no --data
    with pytest.raises(DataError, match="sha256"):
        fetch(url=f"{archive_server}/HOMER_PLUS.zip", out=tmp_path / "x", sha256="00" * 32)


def test_fetch_cli_fills_the_cache_used_by_run(tmp_path, archive_server, monkeypatch, capsys):
    monkeypatch.setenv("INITIATIVE_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv("INITIATIVE_DATA", raising=False)
    assert main(["data", "fetch", "--url", f"{archive_server}/HOMER_PLUS.zip"]) == 0
    assert main(["run", "--robot", "oracle", "--households", "A", "--quiet", "--warmup-days", "0",
                 "--out", str(tmp_path / "run")]) == 0
    res = json.loads((tmp_path / "run" / "results.json").read_text())
    assert res["households"]["A"]["evaluated_days"] == 2


def test_fetch_without_network_says_so_in_one_line(tmp_path, capsys):
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    code = main(["data", "fetch", "--url", f"http://127.0.0.1:{port}/x.zip", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 1  # a data error (the data cannot be had), not a usage error
    assert err.count("\n") == 1 and "cannot reach the server" in err and "data import" in err
    assert not (tmp_path / "o").exists()


def test_fetch_http_error(tmp_path, archive_server):
    with pytest.raises(DataError, match="HTTP 404"):
        fetch(url=f"{archive_server}/missing.zip", out=tmp_path / "o")
