"""On-disk cache of LLM answers: one JSON file per request, named by the hash of the request.

Layout: ``<root>/v1/<kind>/<first two hex digits>/<sha256>.json``. A file holds the request
(model, messages, response format, temperature, sample index: never an API key or an
endpoint address), the checked answer and the token usage of the call that produced it.
Files are written atomically (temporary file + rename), so parallel runs may share one
cache directory and an interrupted run leaves no half-written entries. Copy or archive the
directory to share a run: replaying it needs no endpoint (``--llm-cache DIR --llm-cache-only``).

Documented repair: an entry that is not valid JSON (a truncated copy, a hand edit) is
counted as ``cache_corrupt``, treated as a miss and overwritten by the next good answer.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any, Mapping

CACHE_FORMAT = "v1"


def canonical_json(obj: Any) -> str:
    """The byte-stable JSON a key is hashed from (sorted keys, no whitespace, UTF-8 kept)."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False)


def cache_key(payload: Mapping[str, Any]) -> str:
    return hashlib.sha256(canonical_json(payload).encode("utf-8")).hexdigest()


class DiskCache:
    def __init__(self, root: str | os.PathLike):
        self.root = Path(root).expanduser()
        self.corrupt = 0
        self.write_errors = 0

    def path(self, kind: str, key: str) -> Path:
        return self.root / CACHE_FORMAT / kind / key[:2] / f"{key}.json"

    def get(self, kind: str, key: str) -> dict | None:
        p = self.path(kind, key)
        try:
            text = p.read_text(encoding="utf-8")
        except FileNotFoundError:
            return None
        except OSError:
            self.corrupt += 1
            return None
        try:
            entry = json.loads(text)
        except json.JSONDecodeError:
            self.corrupt += 1
            return None
        if not isinstance(entry, dict) or "response" not in entry:
            self.corrupt += 1
            return None
        return entry

    def put(self, kind: str, key: str, entry: Mapping[str, Any]) -> bool:
        """Write an entry atomically; False (and counted) when the directory is not writable."""
        p = self.path(kind, key)
        try:
            p.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".json", dir=p.parent)
            try:
                with os.fdopen(fd, "w", encoding="utf-8") as f:
                    json.dump(entry, f, ensure_ascii=False, indent=1, allow_nan=False)
                    f.write("\n")
                os.replace(tmp, p)
            except BaseException:
                Path(tmp).unlink(missing_ok=True)
                raise
        except OSError:
            self.write_errors += 1
            return False
        return True
