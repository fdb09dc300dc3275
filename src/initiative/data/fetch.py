"""``initiative data fetch``: download the public HOMER+ archive, import it into the cache, verify it.

This is the only command of the project that uses the network (besides an LLM endpoint
the user configured).
"""

from __future__ import annotations

import hashlib
import os
import shutil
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

DEFAULT_URL = f"{SOURCE_URL}/archive/{SOURCE_COMMIT}.zip"
ENV_URL = "INITIATIVE_DATA_URL"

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
    total = int(resp.headers.get("Content-Length") or 0) or None
    with resp, open(dest, "wb") as f, tqdm(total=total, unit="B", unit_scale=True, desc="download", leave=False, disable=None) as bar:
        while True:
            chunk = resp.read(1 << 20)
            if not chunk:
                break
            f.write(chunk)
            h.update(chunk)
            bar.update(len(chunk))
    return h.hexdigest()


def extract(archive: Path, dest: Path) -> None:
    """Extract the members the importer needs from a .zip or .tar(.gz) archive."""
    dest = dest.resolve()
    if zipfile.is_zipfile(archive):
        with zipfile.ZipFile(archive) as z:
            for m in z.namelist():
                if _wanted(m):
                    target = (dest / m).resolve()
                    if not str(target).startswith(str(dest)):
                        raise DataError(archive, m, "unsafe path in archive")
                    z.extract(m, dest)
        return
    try:
        with tarfile.open(archive) as t:
            members = [m for m in t.getmembers() if m.isfile() and _wanted(m.name)]
            t.extractall(dest, members=members, filter="data")
    except tarfile.TarError as exc:
        raise DataError(archive, None, f"not a zip or tar archive ({exc})") from None


def _check_url(url: str, option: str) -> None:
    """A URL urllib can open (http, https, ftp or file); a bare path or word is a usage error, not a crash."""
    scheme = urllib.parse.urlsplit(url).scheme.lower()
    if scheme not in ("http", "https", "ftp", "file"):
        hint = f" (for this local archive give file://{Path(url).resolve()})" if Path(url).is_file() else ""
        raise UsageError(f"{option} {url!r}: not an http(s), ftp or file URL{hint}; "
                         "to import a directory already on disk use `initiative data import`")


def fetch(url: str | None = None, out: Path | None = None, sha256: str | None = None, keep_archive: bool = False) -> list[Household]:
    """Download, extract, import and verify; the cache holds the result only when everything passed."""
    from tqdm import tqdm

    option = "--url" if url else f"${ENV_URL}" if os.environ.get(ENV_URL) else "the default URL"
    url = url or os.environ.get(ENV_URL) or DEFAULT_URL
    _check_url(url, option)
    out = Path(out) if out else default_data_dir()
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out.parent, prefix=".fetch-") as tmp:
        tmpd = Path(tmp)
        archive = tmpd / "archive"
        digest = download(url, archive)
        if sha256 and digest != sha256.lower():
            raise DataError(url, "sha256", f"archive checksum {digest} does not match the expected {sha256}")
        extract(archive, tmpd / "src")
        staged = tmpd / "homer_plus"
        households = import_tree(tmpd / "src", staged, progress=lambda xs: tqdm(xs, desc="import", unit="day", leave=False, disable=None))
        for hh in households:  # verification: the loader re-reads and replays every written day
            if not hh.days:
                raise DataError(staged, hh.name, "imported no days")
        (staged / "SOURCE.txt").write_text(f"url: {url}\nsha256: {digest}\n")
        if keep_archive:
            shutil.copy(archive, out.parent / "homer_plus_archive")
        if out.exists():
            shutil.rmtree(out)
        shutil.move(str(staged), str(out))
    from .paths import load_households, parse_households

    return load_households(parse_households(None, out), out)
