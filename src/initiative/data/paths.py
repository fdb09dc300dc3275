"""Where the data is: ``--data``, then ``$INITIATIVE_DATA``, then the user cache that ``data fetch`` fills.

Commands that run experiments (``run``, ``sweep``, ``reproduce``, ``evaluate-offline``) pass
``allow_embedded=True``: with no HOMER+ anywhere they fall back to the *embedded default*, one generated
household created deterministically in the user cache on first use (and say so in one line), so a fresh
install runs without a download. Library callers get the strict behaviour unless they ask.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

from .compact import household_dirs, load_household
from ..errors import UsageError
from .errors import DataError
from .model import Household

ENV_DATA = "INITIATIVE_DATA"
ENV_CACHE = "INITIATIVE_CACHE"
# The embedded default: household g0000 of seed 0, 75 days (HOMER+'s length). Its folder is named by the
# generator's version (a hash of its code and library: embedded_version), so a changed generator makes a
# new default instead of reusing an old cache under the same name.
EMBEDDED_SEED = 0
EMBEDDED_HOUSEHOLDS = 1
EMBEDDED_DAYS = 75
_announced: set[str] = set()


def cache_dir() -> Path:
    """The user cache directory of the project (``$INITIATIVE_CACHE``, else the XDG cache)."""
    if os.environ.get(ENV_CACHE):
        return Path(os.environ[ENV_CACHE]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "initiative"


def default_data_dir() -> Path:
    return cache_dir() / "homer_plus"


def embedded_version() -> str:
    """The embedded default's version: the first 16 hex digits of the generator's version."""
    from .generator import generator_version

    return generator_version()[:16]


def embedded_data_dir() -> Path:
    days = "" if EMBEDDED_DAYS == 75 else f"-d{EMBEDDED_DAYS}"
    return cache_dir() / "generated" / f"default-{embedded_version()}{days}"


def __getattr__(name: str):
    if name == "EMBEDDED_VERSION":  # the old constant, now derived from the generator
        return embedded_version()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def embedded_data_root(announce: bool = True) -> Path:
    """The embedded default data root, generated on first use (about a second)."""
    import sys

    root = embedded_data_dir()
    if not household_dirs(root):
        from .generator import generate

        tmp = root.parent / f".{root.name}.tmp{os.getpid()}"
        generate(tmp, households=EMBEDDED_HOUSEHOLDS, days=EMBEDDED_DAYS, seed=EMBEDDED_SEED)
        try:
            os.replace(tmp, root)
        except OSError:  # another process made it first: use theirs
            import shutil

            shutil.rmtree(tmp, ignore_errors=True)
    if announce and str(root) not in _announced:
        _announced.add(str(root))
        print(f"initiative: no HOMER+ data found; using the generated household g0000 (seed {EMBEDDED_SEED}, "
              f"{EMBEDDED_DAYS} days) in {root} (`initiative data fetch` gets HOMER+)", file=sys.stderr)
    return root


def _as_root(path: Path) -> Path | None:
    """Accept the compact root itself, its parent (holding ``homer_plus/``), or one household directory."""
    for cand in (path, path / "homer_plus"):
        if household_dirs(cand):
            return cand
    meta = path / "meta.json"
    if meta.is_symlink() and not meta.exists():  # not "no households here": the household is there, its file is not
        raise DataError(meta, None, f"a symbolic link to {os.readlink(meta)}, which does not exist")
    if meta.exists():
        return path.parent
    return None


def resolve_data_root(cli_value: str | os.PathLike | None = None, allow_embedded: bool = False) -> Path:
    """The compact data root to use, or a :class:`DataError` that tells the user what to do.

    With ``allow_embedded`` and nothing configured or cached, the embedded generated default instead.
    """
    tried = []
    if cli_value:
        p = Path(cli_value).expanduser()
        root = _as_root(p)
        if root is None:
            raise DataError(p, None, "no HOMER+ households here (expected householdA/meta.json or homer_plus/householdA/...)")
        return root
    env = os.environ.get(ENV_DATA)
    if env:
        p = Path(env).expanduser()
        root = _as_root(p)
        if root is None:
            raise DataError(p, None, f"${ENV_DATA} points here but no HOMER+ households were found")
        return root
    tried.append(f"${ENV_DATA} (unset)")
    cached = default_data_dir()
    root = _as_root(cached)
    if root is not None:
        return root
    tried.append(str(cached))
    if allow_embedded:
        return embedded_data_root()
    raise DataError(
        "data",
        None,
        "no HOMER+ data found (looked at " + ", ".join(tried) + "). "
        "Run `initiative data fetch` to download it, or pass --data DIR / set INITIATIVE_DATA.",
    )


def parse_households(spec: str | Sequence[str] | None, root: Path) -> list[str]:
    """``"A,B,C"`` -> ``["A", "B", "C"]``, checked against what exists under ``root``."""
    available = household_dirs(root)
    if spec is None or spec == "" or spec == "all":
        return list(available)
    parts = spec.split(",") if isinstance(spec, str) else list(spec)
    if not all(isinstance(k, str) for k in parts):
        raise UsageError(f"--households {spec!r}: expected household keys such as A,B,C")
    keys = [k.strip() for k in parts]
    if not any(keys) or "" in keys:
        raise UsageError(f"--households {spec!r}: an empty household key (available: {', '.join(available) or 'none'})")
    norm = []
    for k in keys:
        kk = k[len("household"):] if k.lower().startswith("household") else k
        match = [a for a in available if a.lower() == kk.lower()]
        if not match:
            hint = ""
            if Path(root).resolve() == embedded_data_dir().resolve():
                hint = "; this is the generated default because no HOMER+ data was found: `initiative data fetch` gets it"
            raise UsageError(f"--households: unknown household {k!r} (available: {', '.join(available) or 'none'}){hint}")
        if match[0] in norm:
            raise UsageError(f"--households {spec!r}: household {match[0]} is listed twice")
        norm.append(match[0])
    return norm


def load_households(keys: Sequence[str], root: Path) -> list[Household]:
    dirs = household_dirs(root)
    return [load_household(dirs[k], key=k) for k in keys]
