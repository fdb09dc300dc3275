"""On-disk cache of LLM answers: one JSON file per request, named by the hash of the request.

Layout: ``<root>/v1/<kind>/<first two hex digits>/<sha256>.json``. A file holds the request
(model, messages, response format, temperature, sample index: never an API key or an
endpoint address), the checked answer and the token usage of the call that produced it.
Files are written atomically (temporary file + rename), so parallel runs may share one
cache directory and an interrupted run leaves no half-written entries. Copy or archive the
directory to share a run: replaying it needs no endpoint (``--llm-cache DIR --llm-cache-only``).

Documented repair: an entry that is not valid UTF-8 JSON (a truncated copy, a hand edit) is
counted as ``cache_corrupt``, treated as a miss and overwritten by the next good answer. Where
no endpoint may be asked (``--llm-cache-only``), the miss names the corrupt file instead.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any, Mapping

from ..errors import UsageError

CACHE_FORMAT = "v1"


def canonical_json(obj: Any) -> str:
    """The byte-stable JSON a key is hashed from (sorted keys, no whitespace, UTF-8 kept)."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False)


def cache_key(payload: Mapping[str, Any]) -> str:
    return hashlib.sha256(canonical_json(payload).encode("utf-8")).hexdigest()


class DiskCache:
    def __init__(self, root: str | os.PathLike):
        self.root = Path(root).expanduser()
        if self.root.exists() and not self.root.is_dir():
            raise UsageError(f"LLM cache {self.root} (--llm-cache / $INITIATIVE_LLM_CACHE) is not a directory")
        self.corrupt = 0
        self.write_errors = 0

    def path(self, kind: str, key: str) -> Path:
        return self.root / CACHE_FORMAT / kind / key[:2] / f"{key}.json"

    def get(self, kind: str, key: str) -> dict | None:
        return self.read(kind, key)[0]

    def read(self, kind: str, key: str) -> tuple[dict | None, str | None]:
        """``(entry, None)``; ``(None, None)`` when absent; ``(None, why)`` for a corrupt entry (counted)."""
        p = self.path(kind, key)
        try:
            entry = json.loads(p.read_text(encoding="utf-8"))
        except FileNotFoundError:
            return None, None
        except OSError as exc:
            return self.bad(f"unreadable ({exc.strerror or exc})")
        except UnicodeDecodeError as exc:
            return self.bad(f"not UTF-8 text (byte {exc.start})")
        except json.JSONDecodeError as exc:
            return self.bad(f"not valid JSON ({exc.msg} at line {exc.lineno})")
        if not isinstance(entry, dict) or "response" not in entry:
            return self.bad("not a cache entry (no field 'response')")
        return entry, None

    def bad(self, why: str) -> tuple[None, str]:
        """Count a corrupt entry; the caller treats it as a miss."""
        self.corrupt += 1
        return None, why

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
