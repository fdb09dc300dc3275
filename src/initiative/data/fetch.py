"""``initiative data fetch``: download the public HOMER+ archive, import it into the cache, verify it.

This is the only command of the project that uses the network (besides an LLM endpoint
the user configured).

It never deletes what it did not write. The target is checked before any download: it may be
missing, empty, or an earlier download of ours, recognised by the marker file ``.initiative-fetch``
(or the ``SOURCE.txt`` that versions before the marker wrote) and holding nothing a download does
not write; anything else is an error naming it. The new download is built in a temporary folder
beside the target (``.NAME.fetch-PID-*``), verified completely (household keys, every day file, the script
lines) and only then renamed into place; only then is the earlier download, moved aside into that temporary
folder, removed with it. The command holds the root's lock and first cleans a killed fetch's leftovers
(``data.root``). Download and extraction are capped (:data:`MAX_DOWNLOAD_BYTES`, :data:`MAX_EXTRACTED_BYTES`).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import sys
import tarfile
import tempfile
import urllib.error
import urllib.parse
import urllib.request
import zipfile
from pathlib import Path

from ..errors import UsageError
from .errors import DataError
from .importer import SOURCE_COMMIT, SOURCE_URL, import_tree
from .model import Household
from .paths import default_data_dir
from .root import clean_leftovers, fetch_prefix, lock_data_root, verify_root

DEFAULT_URL = f"{SOURCE_URL}/archive/{SOURCE_COMMIT}.zip"
ENV_URL = "INITIATIVE_DATA_URL"

MARKER = ".initiative-fetch"  # written into every download: the proof that a folder is ours to replace
LEGACY_MARKER = "SOURCE.txt"  # what downloads wrote before the marker existed ("url: ...\nsha256: ...\n")
_OURS = {MARKER, LEGACY_MARKER, "LICENSE"}  # plus household*/ folders: everything a download writes

# Caps, checked before and while writing: a whole fetch's staging folder (archive and extracted members) is
# about 1.2 GB (issue 35); more than ten times that is not this data set, and a crafted archive must not fill the
# disk first.
MAX_DOWNLOAD_BYTES = 16 * 1024**3
MAX_EXTRACTED_BYTES = 24 * 1024**3

# Only these members are needed; the archive also holds large raw routines we never read.
_WANTED = ("processed_seqLM_coarse/", "converted_scripts_train/", "converted_scripts_test/", "LICENSE")


def _wanted(name: str) -> bool:
    if name.endswith("/LICENSE") or name == "LICENSE":
        return True
    return any(f"/{w}" in name or name.startswith(w) for w in _WANTED[:-1]) and not name.endswith("/")


def download(url: str, dest: Path, timeout: float = 60.0) -> str:
    """Download ``url`` to ``dest`` with a progress bar; return the sha256 of the bytes."""
    from tqdm import tqdm

    h = hashlib.sha256()
    req = urllib.request.Request(url, headers={"User-Agent": "initiative-data-fetch"})
    try:
        resp = urllib.request.urlopen(req, timeout=timeout)
    except urllib.error.HTTPError as exc:
        raise DataError(url, None, f"download failed: HTTP {exc.code} {exc.reason}") from None
    except (urllib.error.URLError, OSError) as exc:
        reason = getattr(exc, "reason", exc)
        raise DataError(
            url,
            None,
            f"cannot reach the server ({reason}). No network? Download the archive on a machine that has one, "
            "then run `initiative data import ARCHIVE_OR_DIR OUT` here, or point --data / INITIATIVE_DATA at a copy.",
        ) from None
    try:
        total = int(resp.headers.get("Content-Length") or 0) or None
    except ValueError:
        total = None
    if total is not None and total > MAX_DOWNLOAD_BYTES:
        resp.close()
        raise DataError(url, None, f"the server announces {total} bytes, more than the {MAX_DOWNLOAD_BYTES} an "
                        "archive of this data set may have; nothing was written")
    got = 0
    with resp, open(dest, "wb") as f, tqdm(total=total, unit="B", unit_scale=True, desc="download", leave=False, disable=None) as bar:
        while True:
            chunk = resp.read(1 << 20)
            if not chunk:
                break
            got += len(chunk)
            if got > MAX_DOWNLOAD_BYTES:
                raise DataError(url, None, f"the download passed {MAX_DOWNLOAD_BYTES} bytes, more than an archive "
                                "of this data set may have; stopped, and nothing was kept")
            f.write(chunk)
            h.update(chunk)
            bar.update(len(chunk))
    return h.hexdigest()


def _inside(dest: Path, name: str) -> bool:
    """Whether member ``name`` lands inside ``dest`` (a path test, not a string prefix: ``/x/src2`` is not in
    ``/x/src``)."""
    target = (dest / name).resolve()
    return target == dest or dest in target.parents


def _copy_capped(src, dst_path: Path, budget: list[int], archive: Path, name: str) -> None:
    """Copy one member, counting its bytes against the extraction budget as they are written."""
    dst_path.parent.mkdir(parents=True, exist_ok=True)
    with open(dst_path, "wb") as out:
        while True:
            chunk = src.read(1 << 20)
            if not chunk:
                break
            budget[0] -= len(chunk)
            if budget[0] < 0:
                raise DataError(archive, name, f"extracts to more than {MAX_EXTRACTED_BYTES} bytes, more than this "
                                "data set has; stopped, and nothing was kept")
            out.write(chunk)


def extract(archive: Path, dest: Path) -> None:
    """Extract the members the importer needs from a .zip or .tar(.gz) archive.

    Every member is checked before anything is written: it must land inside ``dest``, be a regular file (tar),
    and the declared sizes must fit :data:`MAX_EXTRACTED_BYTES`; the bytes written are counted too, so an archive
    whose headers lie stops at the cap, not at a full disk.
    """
    dest.mkdir(parents=True, exist_ok=True)
    dest = dest.resolve()
    budget = [MAX_EXTRACTED_BYTES]
    if zipfile.is_zipfile(archive):
        try:
            with zipfile.ZipFile(archive) as z:
                infos = [i for i in z.infolist() if _wanted(i.filename)]
                for i in infos:
                    if not _inside(dest, i.filename) or Path(i.filename).is_absolute():
                        raise DataError(archive, i.filename, "unsafe path in archive (it would land outside the "
                                        "extraction folder); nothing was extracted")
                declared = sum(i.file_size for i in infos)
                if declared > MAX_EXTRACTED_BYTES:
                    raise DataError(archive, None, f"its members declare {declared} bytes, more than the "
                                    f"{MAX_EXTRACTED_BYTES} this data set may extract to; nothing was extracted")
                for i in infos:
                    with z.open(i) as src:
                        _copy_capped(src, dest / i.filename, budget, archive, i.filename)
        except (zipfile.BadZipFile, zipfile.LargeZipFile, NotImplementedError, EOFError) as exc:
            raise DataError(archive, None, f"damaged zip archive ({exc})") from None
        return
    try:
        t = tarfile.open(archive)
    except tarfile.TarError as exc:
        raise DataError(archive, None, f"not a zip or tar archive ({exc})") from None
    try:
        with t:
            members = [m for m in t.getmembers() if _wanted(m.name)]
            for m in members:
                if not _inside(dest, m.name) or Path(m.name).is_absolute():
                    raise DataError(archive, m.name, "unsafe path in archive (it would land outside the extraction "
                                    "folder); nothing was extracted")
                if m.issym() or m.islnk() or m.isdev():
                    raise DataError(archive, m.name, "a link or device in the archive, where the data set has "
                                    "regular files; nothing was extracted")
            members = [m for m in members if m.isfile()]
            declared = sum(m.size for m in members)
            if declared > MAX_EXTRACTED_BYTES:
                raise DataError(archive, None, f"its members declare {declared} bytes, more than the "
                                f"{MAX_EXTRACTED_BYTES} this data set may extract to; nothing was extracted")
            for m in members:
                src = t.extractfile(m)
                if src is None:
                    continue
                with src:
                    _copy_capped(src, dest / m.name, budget, archive, m.name)
    except tarfile.TarError as exc:
        raise DataError(archive, None, f"damaged tar archive ({exc})") from None


def _swap_in(staged: Path, out: Path, tmpd: Path) -> None:
    """Rename ``staged`` to ``out``; an earlier download there goes into ``tmpd`` (deleted with it), never more."""
    state = check_target(out)  # again: something may have appeared there during the download
    if state == "empty":
        out.rmdir()  # removes an empty folder only
    previous = tmpd / "previous"
    if state == "ours":
        os.rename(out, previous)
    try:
        os.rename(staged, out)
    except OSError as exc:
        if state == "ours":
            os.rename(previous, out)  # put the earlier download back
        raise DataError(out, None, f"cannot move the new download into place ({exc.strerror or exc}); "
                        "nothing was changed") from None


def _check_url(url: str, option: str) -> None:
    """A URL urllib can open (http, https, ftp or file); a bare path or word is a usage error, not a crash."""
    scheme = urllib.parse.urlsplit(url).scheme.lower()
    if scheme not in ("http", "https", "ftp", "file"):
        hint = f" (for this local archive give file://{Path(url).resolve()})" if Path(url).is_file() else ""
        raise UsageError(f"{option} {url!r}: not an http(s), ftp or file URL{hint}; "
                         "to import a directory already on disk use `initiative data import`")


def is_download(folder: Path) -> bool:
    """Whether ``folder`` carries the marker of a download by `initiative data fetch` (or its older SOURCE.txt)."""
    try:
        if (folder / MARKER).is_file():
            return json.loads((folder / MARKER).read_text()).get("written_by") == "initiative data fetch"
        text = (folder / LEGACY_MARKER).read_text() if (folder / LEGACY_MARKER).is_file() else ""
    except (OSError, ValueError, AttributeError):
        return False
    lines = text.splitlines()
    return len(lines) == 2 and lines[0].startswith("url: ") and lines[1].startswith("sha256: ")


def check_target(out: Path) -> str:
    """``"new"``, ``"empty"`` or ``"ours"`` (an earlier download); any other target is a DataError naming it."""
    if not out.exists() and not out.is_symlink():
        return "new"
    keep = "nothing was changed; move it away or give --out a new or empty folder"
    if out.is_symlink() or not out.is_dir():
        raise DataError(out, None, f"exists and is not a folder; {keep}")
    try:
        entries = sorted(out.iterdir())
    except OSError as exc:
        raise DataError(out, None, f"cannot be read ({exc.strerror or exc}); {keep}") from None
    if not entries:
        return "empty"
    if not is_download(out):
        raise DataError(out, None, f"is not empty and is not a download of `initiative data fetch` (it has no "
                        f"{MARKER} marker; first entry: {entries[0].name}); {keep}")
    for e in entries:
        if not (e.name in _OURS or (e.name.startswith("household") and e.is_dir() and not e.is_symlink())):
            raise DataError(out, e.name, f"an earlier download holds this, which `initiative data fetch` does not "
                            f"write; {keep}")
    return "ours"


def fetch(url: str | None = None, out: Path | None = None, sha256: str | None = None, keep_archive: bool = False) -> list[Household]:
    """Download, extract, import and verify; the cache holds the result only when everything passed."""
    from tqdm import tqdm

    option = "--url" if url else f"${ENV_URL}" if os.environ.get(ENV_URL) else "the default URL"
    url = url or os.environ.get(ENV_URL) or DEFAULT_URL
    _check_url(url, option)
    out = Path(out) if out else default_data_dir()
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise DataError(out, None, f"cannot create its parent folder ({exc.strerror or exc})") from None
    with lock_data_root(out, "data fetch --out"):
        for line in clean_leftovers(out):  # a fetch or import killed earlier: its own leftovers only
            print(f"initiative: {line} (left by a killed `initiative data` command)", file=sys.stderr)
        check_target(out)  # before any download: a target we may not replace costs nothing
        kept = out.parent / f"{out.name}_archive"
        if keep_archive and (kept.exists() or kept.is_symlink()):
            raise DataError(kept, None, "exists; nothing was changed (the archive is kept only where nothing is)")
        with tempfile.TemporaryDirectory(dir=out.parent, prefix=fetch_prefix(out)) as tmp:
            tmpd = Path(tmp)
            archive = tmpd / "archive"
            digest = download(url, archive)
            if sha256 and digest != sha256.lower():
                raise DataError(url, "sha256", f"archive checksum {digest} does not match the expected {sha256}")
            extract(archive, tmpd / "src")
            staged = tmpd / "homer_plus"
            import_tree(tmpd / "src", staged, progress=lambda xs: tqdm(xs, desc="import", unit="day", leave=False,
                                                                       disable=None))
            # verification before the swap: keys, every day file and the script lines re-read as a run reads them;
            # a bad download stops here and the earlier cache stays as it was
            verify_root(staged, require_all_days=False)
            (staged / LEGACY_MARKER).write_text(f"url: {url}\nsha256: {digest}\n")
            (staged / MARKER).write_text(json.dumps({"written_by": "initiative data fetch", "url": url,
                                                     "sha256": digest}, indent=1) + "\n")
            if keep_archive:
                shutil.copy(archive, kept)
            _swap_in(staged, out, tmpd)
    from .paths import load_households, parse_households

    return load_households(parse_households(None, out), out)
