"""Hostile input, data side (issue 35, items 3-6, 8, 11, the archive caps of 13 and three of 17).

Each test is named after what it guards. Malformed script_lines.json variants are built from a tiny generated
household (seconds); archives from the two-day official sample. Every malformed input must end in one clear
error line (file, day, field), never a traceback or exit 0, and must change nothing outside the data root
being written.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tarfile
import zipfile
from pathlib import Path

import pytest

from initiative.cli import main
from initiative.data import DataError, load_household
from initiative.data import fetch as fetch_mod
from initiative.data import script_lines as sl
from initiative.data.compact import household_dirs
from initiative.data.fetch import extract, fetch, is_download
from initiative.data.generator import generate
from initiative.data.importer import import_tree
from initiative.data.script_lines import load_script_lines

import initiative  # noqa: E402

SRC = str(Path(initiative.__file__).resolve().parents[1])  # subprocesses run the code under test


def one_error_line(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("initiative: error:") and "Traceback" not in err, err
    return err


def dead_pid() -> int:
    """The pid of a process that has ended (so no live process can own a leftover named by it)."""
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def snapshot(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


# ---------------------------------------------------------------------------------------------------------------
# item 11: script_lines.json gets the day files' checks and more

@pytest.fixture(scope="module")
def generated(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("gen")
    generate(root, households=1, days=6, seed=5)
    return root / "householdg0000"


@pytest.fixture
def hh(generated, tmp_path):
    """A private copy of the generated household: (its folder, its script_lines document)."""
    d = tmp_path / "root" / "householdg0000"
    shutil.copytree(generated, d)
    return d, json.loads((d / "script_lines.json").read_text())


def _busy_day(d: Path) -> str:
    h = load_household(d)
    return max(h.days, key=lambda day: len(day.moves)).name


def _node_line(doc: dict, day: str, d: Path) -> int:
    """Index of the first line of ``day`` whose object is a node (so class checks apply)."""
    nodes = load_household(d).nodes
    return next(i for i, r in enumerate(doc["days"][day]) if r[1] in nodes)


def _write(d: Path, doc: dict | str) -> None:
    (d / "script_lines.json").write_text(doc if isinstance(doc, str) else json.dumps(doc))


def _variants():
    """(id, mutate(doc, day, i, d) -> doc or raw text, regex the error must match)."""
    def setf(path, value):
        def f(doc, day, i, d):
            obj = doc
            for k in path[:-1]:
                obj = obj[k(day, i) if callable(k) else k]
            last = path[-1]
            obj[last(day, i) if callable(last) else last] = value
            return doc
        return f

    def row(field, value):
        return lambda doc, day, i, d: (doc["days"][day][i].__setitem__(field, value), doc)[1]

    def text_replace(old, new):
        return lambda doc, day, i, d: json.dumps(doc).replace(old, new, 1)

    def dup_day(doc, day, i, d):
        text = json.dumps(doc)
        key = json.dumps(day)
        return text.replace(f"{key}: ", f"{key}: [], {key}: ", 1)

    def all_empty(doc, day, i, d):
        doc["days"] = {k: [] for k in doc["days"]}
        return doc

    def one_empty(doc, day, i, d):
        doc["days"][day] = []
        return doc

    def swap_days(doc, day, i, d):
        other = next(k for k in doc["days"] if k != day and doc["days"][k] != doc["days"][day])
        doc["days"][day], doc["days"][other] = doc["days"][other], doc["days"][day]
        return doc

    def out_of_order(doc, day, i, d):
        rows = doc["days"][day]
        rows[0][0], rows[-1][0] = rows[-1][0], rows[0][0]
        return doc

    def reroute_last(doc, day, i, d):  # the day's last node line goes to another place: the day ends elsewhere
        h = load_household(d)
        rows = doc["days"][day]
        k = max(j for j, r in enumerate(rows) if r[1] in h.nodes)
        place = next(n for n in h.nodes.values() if n.kind == "furniture" and n.id != rows[k][3])
        rows[k][3], rows[k][4] = place.id, place.cls
        return doc

    def off_graph_two_classes(doc, day, i, d):
        rows = doc["days"][day]
        rows.insert(0, [rows[0][0], 777777, "towel", rows[i][3], rows[i][4]])
        rows.insert(1, [rows[0][0], 777777, "blanket", rows[i][3], rows[i][4]])
        return doc

    def static_obj(doc, day, i, d):
        h = load_household(d)
        table = next(n for n in h.nodes.values() if n.kind == "furniture")
        doc["days"][day][i][1], doc["days"][day][i][2] = table.id, table.cls
        return doc

    def into_itself(doc, day, i, d):
        r = doc["days"][day][i]
        r[3], r[4] = r[1], r[2]
        return doc

    def unknown_dest(doc, day, i, d):
        doc["days"][day][i][3] = 424242
        return doc

    def missing_day(doc, day, i, d):
        del doc["days"][day]
        return doc

    def unknown_day(doc, day, i, d):
        doc["days"]["train/999"] = doc["days"][day]
        return doc

    def not_split_day(doc, day, i, d):
        doc["days"]["holiday"] = []
        return doc

    def drop_household(doc, day, i, d):
        del doc["household"]
        return doc

    return [
        ("household_from_B", setf(["household"], "HouseholdB"), r"household: says 'HouseholdB'"),
        ("household_removed", drop_household, r"household: missing field"),
        ("household_null", setf(["household"], None), r"household: says None"),
        ("every_day_empty", all_empty, r"days\.[a-z]+/\d+: disagrees with the day record.*no line of the day"),
        ("one_day_empty", one_empty, r"days\.{day}: disagrees with the day record.*no line of the day moves it"),
        ("duplicate_day_key", dup_day, r"not valid JSON \(duplicate key"),
        ("day_missing", missing_day, r"days\.{day}: missing"),
        ("day_key_unknown", unknown_day, r"days\.train/999: not a day of the household"),
        ("day_key_not_a_day", not_split_day, r"days\.holiday: not a day of the household"),
        ("days_not_an_object", setf(["days"], [1, 2]), r"days: expected an object"),
        ("day_not_a_list", setf(["days", lambda day, i: day], {"t": 1}), r"days\.{day}: expected a list"),
        ("times_out_of_order", out_of_order, r"days\.{day}\[\d+\]\.t: lines out of time order"),
        ("time_negative", row(0, -5.0), r"days\.{day}\[{i}\]\.t: time -5\.0 is outside the day"),
        ("time_past_the_days_end", row(0, 1441.5), r"days\.{day}\[{i}\]\.t: time 1441\.5 is outside the day"),
        ("time_1e308", row(0, 1e308), r"days\.{day}\[{i}\]\.t: time 1e\+308 is outside the day"),
        ("time_a_string", row(0, "x"), r"days\.{day}\[{i}\]: expected \[t"),
        ("infinity_literal", text_replace('"days": {', '"x": Infinity, "days": {'), r"Infinity is not a JSON number"),
        ("time_nan_literal", text_replace('"days": {', '"nan": NaN, "days": {'), r"not valid JSON \(NaN"),
        ("time_overflowing_literal", text_replace('"days": {', '"big": 1e999, "days": {'), r"not valid JSON \(number 1e999"),
        ("time_bool", row(0, True), r"days\.{day}\[{i}\]: expected \[t"),
        ("row_too_short", row(4, None), r"days\.{day}\[{i}\]: expected \[t"),
        ("object_id_a_string", row(1, "42"), r"days\.{day}\[{i}\]: expected \[t"),
        ("destination_home_root", row(3, -1), r"days\.{day}\[{i}\]\.to: destination -1 .*home root"),
        ("destination_unknown", unknown_dest, r"days\.{day}\[{i}\]\.to: .*not a node of the household"),
        ("destination_itself", into_itself, r"days\.{day}\[{i}\]\.to: .*goes into itself"),
        ("object_static", static_obj, r"days\.{day}\[{i}\]\.obj: .*not movable"),
        ("object_class_disagrees_with_meta", row(2, "spaceship"), r"days\.{day}\[{i}\]\.obj_class: says 'spaceship'"),
        ("destination_class_disagrees_with_meta", row(4, "volcano"), r"days\.{day}\[{i}\]\.to_class: says 'volcano'"),
        ("off_graph_object_two_classes", off_graph_two_classes, r"days\.{day}\[1\]\.obj_class: says 'blanket'"),
        ("lines_of_another_day", swap_days, r"days\.[a-z]+/\d+: disagrees with the day record"),
        ("lines_end_the_day_elsewhere", reroute_last, r"days\.{day}: disagrees with the day record.*day's end"),
        ("format_wrong", setf(["format"], "homer_plus_compact"), r"format: expected"),
        ("fields_wrong", setf(["fields"], ["t"]), r"fields: expected"),
        ("not_an_object", lambda doc, day, i, d: "[1, 2]", r"expected a JSON object"),
        ("not_utf8", lambda doc, day, i, d: None, r"not UTF-8"),
        ("truncated", lambda doc, day, i, d: json.dumps(doc)[:-40], r"not valid JSON"),
        ("nested_deeply", lambda doc, day, i, d: "[" * 100000 + "]" * 100000, r"not valid JSON"),
    ]


VARIANTS = _variants()


@pytest.mark.parametrize("name,mutate,pattern", VARIANTS, ids=[v[0] for v in VARIANTS])
def test_malformed_script_lines_is_one_error_naming_file_day_and_field(hh, name, mutate, pattern):
    d, doc = hh
    day = _busy_day(d)
    i = _node_line(doc, day, d)
    new = mutate(doc, day, i, d)
    if name == "not_utf8":
        (d / "script_lines.json").write_bytes(b'{"format": "\xff"}')
    else:
        _write(d, new)
    h = load_household(d)
    with pytest.raises(DataError) as exc:
        load_script_lines(h)
    msg = str(exc.value)
    assert msg.startswith(str(d / "script_lines.json")), msg
    assert __import__("re").search(pattern.format(day=day, i=i), msg), msg


def test_script_lines_over_the_size_cap_is_refused_before_it_is_read(hh, monkeypatch):
    d, _doc = hh
    size = (d / "script_lines.json").stat().st_size
    monkeypatch.setattr(sl, "MAX_FILE_BYTES", size - 1)  # the 64 MiB cap, made testable without writing 64 MiB
    with pytest.raises(DataError, match=rf"script_lines.json: file is {size} bytes, more than the {size - 1}"):
        load_script_lines(load_household(d))
    monkeypatch.setattr(sl, "MAX_FILE_BYTES", size)
    load_script_lines(load_household(d))


def test_a_day_with_too_many_lines_is_refused(hh, monkeypatch):
    d, doc = hh
    day = _busy_day(d)
    n = len(doc["days"][day])
    monkeypatch.setattr(sl, "MAX_LINES_PER_DAY", n - 1)  # a million-line day, without a million lines
    with pytest.raises(DataError, match=rf"days\.{day}: {n} lines, more than the {n - 1}"):
        load_script_lines(load_household(d))


def test_homer_plus_and_generated_plans_pass_every_check(households, generated):
    for h in households.values():  # HOMER+ A, B, C as shared
        lines = load_script_lines(h)
        assert set(lines) == {d.name for d in h.days} and all(lines.values())
    h = load_household(generated)
    assert set(load_script_lines(h)) == {d.name for d in h.days}


def test_a_corrupt_plan_stops_the_run_before_any_robot_runs(tmp_path, capsys, monkeypatch):
    from initiative.experiments import runner

    ran = []
    real = runner.run_household
    monkeypatch.setattr(runner, "run_household", lambda spec, h, **k: ran.append(h.key) or real(spec, h, **k))
    root = tmp_path / "g"
    generate(root, households=2, days=6, seed=5)
    doc = json.loads((root / "householdg0001" / "script_lines.json").read_text())
    doc["household"] = "HouseholdB"
    (root / "householdg0001" / "script_lines.json").write_text(json.dumps(doc))
    before = snapshot(root)
    out = tmp_path / "run"
    rc = main(["run", "--robot", "oracle", "--data", str(root), "--out", str(out), "--days", "6"])
    assert rc == 1
    err = one_error_line(capsys)
    assert "householdg0001/script_lines.json: household: says 'HouseholdB'" in err
    assert ran == [] and not (out / "results.json").exists()  # g0000 never ran: g0001's plan was checked first
    assert snapshot(root) == before


# ---------------------------------------------------------------------------------------------------------------
# items 3, 4, 13, 17: archives and imports are verified before anything is swapped in

def _zip_of(sample_dir: Path, dest: Path, rename: str = "HouseholdA", prefix: str = "HOMER_PLUS-5c05792") -> Path:
    z = dest / f"{rename or 'empty'}.zip"
    with zipfile.ZipFile(z, "w") as zf:
        for p in sorted(sample_dir.rglob("*")):
            if p.is_file():
                rel = p.relative_to(sample_dir).as_posix().replace("HouseholdA", rename, 1)
                zf.write(p, f"{prefix}/{rel}")
    return z


def test_fetch_of_a_household_with_an_empty_key_keeps_the_earlier_good_cache(tmp_path, sample_dir, capsys):
    out = tmp_path / "cache" / "homer_plus"
    good = _zip_of(sample_dir, tmp_path)
    fetch(url=good.as_uri(), out=out)
    before = snapshot(out)
    bad = _zip_of(sample_dir, tmp_path, rename="Household")
    assert main(["data", "fetch", "--url", bad.as_uri(), "--out", str(out)]) == 1
    assert "key in its name" in one_error_line(capsys)
    assert snapshot(out) == before and is_download(out)
    assert load_household(out / "householdA").days
    assert sorted(p.name for p in out.parent.iterdir()) == ["homer_plus"]  # no staging folder, no lock left


@pytest.mark.parametrize("existing,incoming", [(None, "Household"), ("A", "Householda")],
                         ids=["empty_key", "case_twin_of_an_existing_household"])
def test_import_refuses_households_that_would_make_the_root_unusable(tmp_path, sample_dir, capsys, existing, incoming):
    out = tmp_path / "out"
    if existing:
        import_tree(sample_dir, out)
    before = snapshot(out) if out.exists() else None
    src = tmp_path / "src"
    shutil.copytree(sample_dir / "HouseholdA", src / incoming)
    assert main(["data", "import", str(src), str(out)]) == 1
    err = one_error_line(capsys)
    assert ("key in its name" if not existing else "the same household key as householdA") in err
    assert (snapshot(out) if out.exists() else None) == before  # not even an empty OUT is created
    if out.exists():
        household_dirs(out)  # the root is still usable


def test_archive_extraction_is_capped_while_writing(tmp_path, monkeypatch):
    z = tmp_path / "bomb.zip"
    with zipfile.ZipFile(z, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("HOMER_PLUS-x/HouseholdA/processed_seqLM_coarse/train/000.pt", b"\0" * (4 << 20))
    assert z.stat().st_size < 64 << 10  # a small archive that extracts to 4 MB
    monkeypatch.setattr(fetch_mod, "MAX_EXTRACTED_BYTES", 1 << 20)
    with pytest.raises(DataError, match="declare 4194304 bytes, more than the 1048576"):
        extract(z, tmp_path / "x")
    assert sum(p.stat().st_size for p in (tmp_path / "x").rglob("*") if p.is_file()) == 0  # before writing

    # a member whose header understates its size is stopped by the bytes actually written
    info = zipfile.ZipFile(z).infolist()[0]
    monkeypatch.setattr(fetch_mod, "MAX_EXTRACTED_BYTES", info.file_size + 1)
    real_open = zipfile.ZipFile.open

    def lying_open(self, name, *a, **k):
        f = real_open(self, name, *a, **k)
        orig = f.read
        f.read = lambda n=-1: orig(n) or (b"\0" * (1 << 20))  # never ends: a stream that lies about its length
        return f

    monkeypatch.setattr(zipfile.ZipFile, "open", lying_open)
    with pytest.raises(DataError, match="extracts to more than"):
        extract(z, tmp_path / "y")
    assert sum(p.stat().st_size for p in (tmp_path / "y").rglob("*") if p.is_file()) <= info.file_size + 1


def test_download_is_capped(tmp_path, sample_dir, capsys, monkeypatch):
    z = _zip_of(sample_dir, tmp_path)
    monkeypatch.setattr(fetch_mod, "MAX_DOWNLOAD_BYTES", z.stat().st_size // 2)
    out = tmp_path / "cache" / "homer_plus"
    assert main(["data", "fetch", "--url", z.as_uri(), "--out", str(out)]) == 1
    assert "more than" in one_error_line(capsys)
    assert list((tmp_path / "cache").iterdir()) == []  # no cache, no staging folder, no lock left


def test_an_unsafe_tar_member_is_named_unsafe_not_a_bad_archive(tmp_path):
    t = tmp_path / "evil.tar.gz"
    payload = tmp_path / "payload"
    payload.write_text("x")
    with tarfile.open(t, "w:gz") as tf:
        tf.add(payload, "../escape/processed_seqLM_coarse/train/000.pt")
    with pytest.raises(DataError, match=r"unsafe path in archive"):
        extract(t, tmp_path / "x")
    assert not (tmp_path / "escape").exists()
    s = tmp_path / "link.tar"
    with tarfile.open(s, "w") as tf:
        info = tarfile.TarInfo("H/HouseholdA/processed_seqLM_coarse/common_data.json")
        info.type, info.linkname = tarfile.SYMTYPE, "/etc/passwd"
        tf.addfile(info)
    with pytest.raises(DataError, match=r"a link or device in the archive"):
        extract(s, tmp_path / "y")


def test_zip_member_check_is_a_path_test_not_a_string_prefix(tmp_path):
    z = tmp_path / "prefix.zip"
    dest = tmp_path / "src"
    with zipfile.ZipFile(z, "w") as zf:  # ../src2 starts with the string of .../src
        zf.writestr("../src2/HouseholdA/processed_seqLM_coarse/common_data.json", "{}")
    with pytest.raises(DataError, match="unsafe path in archive"):
        extract(z, dest)
    assert not (tmp_path / "src2").exists()
    assert fetch_mod._inside(dest, "a/b") and not fetch_mod._inside(dest, "../src2/a")


def test_a_dangling_meta_json_symlink_is_named_as_such(tmp_path, capsys):
    h = tmp_path / "root" / "householdA"
    h.mkdir(parents=True)
    (h / "meta.json").symlink_to(tmp_path / "gone.json")
    for data in (tmp_path / "root", h):
        assert main(["data", "info", "--data", str(data)]) == 1
        err = one_error_line(capsys)
        assert "meta.json: a symbolic link to" in err and "no HOMER+ households" not in err


# ---------------------------------------------------------------------------------------------------------------
# items 5, 6: a killed writer's leftovers are cleaned on the next start; one writer per data root

def test_a_kill_between_imports_renames_is_repaired_by_the_next_import(tmp_path, sample_dir, capsys):
    from initiative.data.root import clean_leftovers

    out = tmp_path / "out"
    import_tree(sample_dir, out)
    before = snapshot(out / "householdA")
    pid = dead_pid()
    os.replace(out / "householdA", out / f".householdA.old{pid}")  # the state a SIGKILL between the renames leaves
    (out / f".import.tmp{pid}" / "householdA").mkdir(parents=True)
    (out / ".import.tmp77x").mkdir()  # not a name this project makes: left alone
    (out / "notes.old1").write_text("mine")
    assert clean_leftovers(out) == [f"put back householdA from .householdA.old{pid}", f"removed .import.tmp{pid}"]
    assert snapshot(out / "householdA") == before
    assert sorted(p.name for p in out.iterdir()) == [".import.tmp77x", "LICENSE", "householdA", "notes.old1"]
    mine = out / f".householdB.old{os.getpid()}"  # a live process's: never touched
    mine.mkdir()
    clean_leftovers(out)
    assert mine.exists()


def test_a_killed_fetch_leaves_nothing_forever_and_its_earlier_download_comes_back(tmp_path, sample_dir, capsys):
    from initiative.data.root import clean_leftovers

    out = tmp_path / "cache" / "homer_plus"
    z = _zip_of(sample_dir, tmp_path)
    fetch(url=z.as_uri(), out=out)
    before = snapshot(out)
    pid = dead_pid()
    staging = out.parent / f".homer_plus.fetch-{pid}-abc"
    staging.mkdir()
    os.replace(out, staging / "previous")  # killed between fetch's two renames
    (staging / "archive").write_bytes(b"\0" * 1000)
    old_style = out.parent / ".homer_plus.fetch-q1w2e3"  # a leftover of a version before the pid was recorded
    old_style.mkdir()
    (out.parent / ".other.fetch-1-x").mkdir()  # another target's: left alone
    clean_leftovers(out)
    assert snapshot(out) == before and is_download(out)
    assert sorted(p.name for p in out.parent.iterdir()) == [".other.fetch-1-x", "homer_plus"]


def test_concurrent_writers_to_one_data_root_the_second_fails_with_one_line(tmp_path):
    from initiative.data.root import lock_data_root

    root = tmp_path / "G"
    env = {**os.environ, "PYTHONPATH": SRC}
    with lock_data_root(root, "test"):  # a writer holds the root (as a running `data generate` does)
        for argv in (["data", "generate", "--count", "1", "--days", "2", "--seed", "2", "--out", str(root)],
                     ["data", "fetch", "--url", (tmp_path / "x.zip").as_uri(), "--out", str(root)]):
            p = subprocess.run([sys.executable, "-m", "initiative", *argv], env=env, capture_output=True, text=True,
                               timeout=120)
            assert p.returncode == 2, (argv, p.stderr)
            assert p.stderr.count("\n") == 1 and "another `initiative data` command" in p.stderr, p.stderr
            assert "Traceback" not in p.stderr
    assert not root.exists() or not household_dirs(root)


def test_concurrent_import_into_a_locked_root_fails_with_one_line(tmp_path, sample_dir):
    from initiative.data.root import lock_data_root

    root = tmp_path / "R"
    env = {**os.environ, "PYTHONPATH": SRC}
    with lock_data_root(root, "test"):
        p = subprocess.run([sys.executable, "-m", "initiative", "data", "import", str(sample_dir), str(root)],
                           env=env, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "another `initiative data` command" in p.stderr and "Traceback" not in p.stderr
    assert not household_dirs(root)


# ---------------------------------------------------------------------------------------------------------------
# item 8: generated households are not added to a root the generator did not write

def test_generate_refuses_a_homer_plus_root_without_add(tmp_path, data_root, capsys):
    root = tmp_path / "homer_plus"
    shutil.copytree(data_root / "householdA", root / "householdA")
    before = snapshot(root)
    argv = ["data", "generate", "--count", "1", "--days", "2", "--out", str(root), "--quiet"]
    assert main(argv) == 2
    err = one_error_line(capsys)
    assert "holds households that `initiative data generate` did not write (householdA" in err and "--add" in err
    assert snapshot(root) == before
    assert main([*argv, "--add"]) == 0
    assert sorted(household_dirs(root)) == ["A", "g0000"]


def test_generate_refuses_a_folder_it_did_not_create_without_add(tmp_path, capsys):
    root = tmp_path / "mine"
    root.mkdir()
    (root / "thesis.tex").write_text("years of work")
    assert main(["data", "generate", "--count", "1", "--days", "2", "--out", str(root), "--quiet"]) == 2
    assert "not written by `initiative data generate`" in one_error_line(capsys)
    assert sorted(p.name for p in root.iterdir()) == ["thesis.tex"]
    fresh = tmp_path / "fresh"
    assert main(["data", "generate", "--count", "1", "--days", "2", "--out", str(fresh), "--quiet"]) == 0
    assert main(["data", "generate", "--count", "1", "--days", "2", "--out", str(fresh), "--quiet"]) == 0  # its own


def test_a_corrupt_plan_stops_a_sweep_before_any_cell_runs(tmp_path, capsys):
    import yaml

    root = tmp_path / "g"
    generate(root, households=2, days=6, seed=5)
    doc = json.loads((root / "householdg0001" / "script_lines.json").read_text())
    doc["days"]["train/999"] = []
    (root / "householdg0001" / "script_lines.json").write_text(json.dumps(doc))
    (tmp_path / "s.yaml").write_text(yaml.safe_dump({"name": "s", "robots": ["oracle"], "users": ["scripted"],
                                                     "households": ["all"], "days": 6}))
    out = tmp_path / "out"
    assert main(["sweep", str(tmp_path / "s.yaml"), "--data", str(root), "--out", str(out), "--quiet"]) == 1
    assert "householdg0001/script_lines.json: days.train/999: not a day" in one_error_line(capsys)
    assert not list(out.glob("cells/*.json"))


def test_three_generators_at_once_never_mix_seeds(tmp_path):
    """Three `data generate --count 3 --seed S --out G` started together: each either writes the whole root or
    stops with the lock's one line; the households and generated.json always name one seed."""
    root = tmp_path / "G"
    env = {**os.environ, "PYTHONPATH": SRC}
    procs = [subprocess.Popen([sys.executable, "-m", "initiative", "data", "generate", "--count", "3", "--days", "30",
                               "--seed", str(s), "--out", str(root), "--quiet"], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for s in (1, 2, 3)]
    results = [(p.wait(timeout=300), p.stderr.read()) for p in procs]
    for p in procs:
        p.stdout.close()
        p.stderr.close()
    assert any(rc == 0 for rc, _ in results), results
    for rc, err in results:
        assert rc in (0, 2) and "Traceback" not in err, err
        if rc == 2:
            assert err.count("\n") == 1 and "another `initiative data` command" in err, err
    index = json.loads((root / "generated.json").read_text())
    seeds = {json.loads((root / f"household{k}" / "meta.json").read_text())["source"]["seed"]
             for k in index["keys"]}
    assert seeds == {index["seed"]}, (seeds, index)
