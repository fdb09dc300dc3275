"""Bad input to `data import`, `data fetch`, `data generate` and `data stats`: one clear line, never a traceback.

Each case corrupts a copy of the official-layout sample beside the data root (the fuzzer's
reproductions, see the importer's checks) and expects the file and field at fault in the error line.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Callable

import pytest

from test_bad_inputs import assert_one_clear_line, cli

CD = "processed_seqLM_coarse/common_data.json"
PT = "processed_seqLM_coarse/train/000.pt"
SC = "converted_scripts_train/000.json"


@pytest.fixture
def src(tmp_path, sample_dir) -> Path:
    """A writable copy of the official-layout sample (copyfile: the shared copy may be read-only)."""
    dst = tmp_path / "src"
    shutil.copytree(sample_dir, dst, copy_function=shutil.copyfile)
    return dst


def _json(rel: str, fn: Callable[[object], object]) -> Callable[[Path], None]:
    def mutate(h: Path) -> None:
        p = h / rel
        obj = json.loads(p.read_text())
        new = fn(obj)
        p.write_text(json.dumps(obj if new is None else new))
    return mutate


def _bytes(rel: str, fn: Callable[[bytes], bytes]) -> Callable[[Path], None]:
    def mutate(h: Path) -> None:
        (h / rel).write_bytes(fn((h / rel).read_bytes()))
    return mutate


def _pt(fn: Callable[[dict], object]) -> Callable[[Path], None]:
    def mutate(h: Path) -> None:
        import torch

        d = torch.load(h / PT, weights_only=True)
        new = fn(d)
        torch.save(d if new is None else new, h / PT)
    return mutate


def _non_finite(d: dict, key: str, at, value: float) -> None:
    d[key] = d[key].double()
    d[key][at] = value


def _damaged_record(h: Path) -> None:
    """One byte of a tensor record flipped: torch.load reads it as a wrong value, the zip CRC catches it."""
    import struct
    import zipfile

    p = h / PT
    with zipfile.ZipFile(p) as z:
        info = max((i for i in z.infolist() if "/data/" in i.filename), key=lambda i: i.file_size)
    b = bytearray(p.read_bytes())
    name_len, extra_len = struct.unpack("<HH", b[info.header_offset + 26:info.header_offset + 30])
    b[info.header_offset + 30 + name_len + extra_len + info.file_size // 2] ^= 0xFF
    p.write_bytes(bytes(b))


def _zeros_2d(d: dict) -> None:
    import torch

    d["edges"] = torch.zeros(109, 93)


def _import_fails(src: Path, tmp_path: Path, capsys, needles: tuple[str, ...]) -> None:
    code, _out, err = cli(["data", "import", str(src), str(tmp_path / "out")], capsys)
    assert_one_clear_line(code, err, needles, 1)


@pytest.mark.parametrize("mutate, field", [
    (_bytes(CD, lambda b: b"\xff" + b), "not valid JSON"),
    (_json(CD, lambda d: [1]), "expected a JSON object"),
    (_json(CD, lambda d: d.update(node_ids=5)), "node_ids"),
    (_json(CD, lambda d: d.update(activities=5)), "activities"),
    (_json(CD, lambda d: d.update(static_nodes=None)), "static_nodes"),
    (_json(CD, lambda d: d.update(dt="abc")), "dt"),
    (_json(CD, lambda d: d.update(dt=0)), "dt"),
    (_json(CD, lambda d: d.update(node_classes=d["node_classes"][:5])), "node_classes"),
], ids=["nonutf8", "list", "node_ids_int", "activities_int", "static_null", "dt_str", "dt_zero", "classes_short"])
def test_bad_common_data(src, tmp_path, capsys, mutate, field):
    mutate(src / "HouseholdA")
    _import_fails(src, tmp_path, capsys, ("common_data.json", field))


@pytest.mark.parametrize("mutate, field", [
    (_pt(lambda d: __import__("torch").zeros(3)), "expected a dict of tensors"),
    (_pt(lambda d: d.update(times=[1, 2])), "times"),
    (_pt(lambda d: d.update(edges=d["edges"][:5])), "edges"),
    (_pt(_zeros_2d), "edges"),
    (_pt(lambda d: d.update(activity=d["activity"][:5])), "activity"),  # was reported against the written output
    (_pt(lambda d: _non_finite(d, "times", 3, float("nan"))), "non-finite"),
    (_pt(lambda d: _non_finite(d, "edges", (2, 0, 0), float("inf"))), "the first at index [2, 0, 0]"),
    (_damaged_record, "CRC-32"),
], ids=["bare_tensor", "times_list", "edges_short", "edges_2d", "activity_short", "times_nan", "edges_inf",
        "damaged_record"])
def test_bad_pt(src, tmp_path, capsys, mutate, field):
    mutate(src / "HouseholdA")
    _import_fails(src, tmp_path, capsys, ("train/000.pt", field))


def test_pt_not_named_by_a_number(src, tmp_path, capsys):
    pt = src / "HouseholdA" / PT
    pt.rename(pt.with_name("abc.pt"))
    _import_fails(src, tmp_path, capsys, ("train/abc.pt", "day's number"))


@pytest.mark.parametrize("mutate, field", [
    (_json(SC, lambda d: [1]), "expected a JSON object"),
    (_json(SC, lambda d: d.update(schedule=5)), "schedule"),
    (_bytes(SC, lambda b: b"\xff" + b), "not valid JSON"),
    (_json(SC, lambda d: d["schedule"][0].update(start="abc")), "schedule[0].start"),  # named the output before
], ids=["list", "schedule_int", "nonutf8", "start_str"])
def test_bad_script(src, tmp_path, capsys, mutate, field):
    mutate(src / "HouseholdA")
    _import_fails(src, tmp_path, capsys, ("converted_scripts_train/000.json", field))


@pytest.mark.parametrize("where", ["file", "under_file"])
def test_import_out_not_a_directory(sample_dir, tmp_path, capsys, where):
    f = tmp_path / "afile"
    f.write_text("keep\n")
    out = f if where == "file" else f / "sub"
    code, _out, err = cli(["data", "import", str(sample_dir), str(out)], capsys)
    assert_one_clear_line(code, err, ("OUT", str(out)), 2)
    assert f.read_text() == "keep\n"


def test_import_tree_out_cannot_be_created(sample_dir, tmp_path):
    from initiative.data.importer import import_tree
    from initiative.errors import UsageError

    f = tmp_path / "afile"
    f.write_text("")
    with pytest.raises(UsageError, match="cannot create"):
        import_tree(sample_dir, f / "sub")


def test_generate_out_is_a_file(tmp_path, capsys):
    f = tmp_path / "afile"
    f.write_text("keep\n")
    code, _out, err = cli(["data", "generate", "--count", "1", "--days", "3", "--out", str(f), "--quiet"], capsys)
    assert_one_clear_line(code, err, ("--out", str(f)), 2)
    assert f.read_text() == "keep\n"


@pytest.mark.parametrize("url", ["notaurl", "local_zip"])
def test_fetch_url_not_a_url(tmp_path, capsys, url):
    if url == "local_zip":
        url = str(tmp_path / "x.zip")
        Path(url).write_bytes(b"")
    code, _out, err = cli(["data", "fetch", "--url", url, "--out", str(tmp_path / "o")], capsys)
    assert_one_clear_line(code, err, ("--url", url), 2)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("where", ["dir", "missing_parent"])
def test_stats_json_not_writable(data_root, tmp_path, capsys, where):
    target = tmp_path if where == "dir" else tmp_path / "nowhere" / "y.json"
    code, _out, err = cli(["data", "stats", str(data_root), "--no-closed-loop", "--json", str(target)], capsys)
    assert_one_clear_line(code, err, ("--json", str(target)), 2)


def test_stats_days_message_names_its_own_options(data_root, capsys):
    code, _out, err = cli(["data", "stats", str(data_root), "--days", "1"], capsys)
    assert_one_clear_line(code, err, ("--days 1", "--no-closed-loop"), 2)
    assert "--warmup-days" not in err  # `data stats` has no such option
