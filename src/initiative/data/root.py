"""One writer per data root, its own leftovers cleaned on the next start, and a root verified before it is used.

``data fetch``, ``data import`` and ``data generate`` write into a data root; each holds the root's lock
(:func:`lock_data_root`) for the whole command, so a second writer into the same root stops with one line
instead of mixing households of two runs. The lock is an ``flock`` on ``.NAME.initiative-lock`` beside the root
(not inside it: fetch renames the root as a whole, and an empty target must stay empty), so the kernel drops it
when its holder dies and a killed writer never blocks the next one.

Under the lock, :func:`clean_leftovers` removes what a killed writer of this project left, and only those
names, only of processes that are no longer alive: ``.householdX.old<pid>`` (put back when its household is
missing: the kill fell between an import's two renames), ``.householdX.tmp<pid>`` (the generator's staging),
``.import.tmp<pid>`` (the importer's staging) in the root, and ``.NAME.fetch-<pid>-*`` (fetch's staging, with
the earlier download put back when the kill fell between fetch's two renames) beside it.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
from pathlib import Path
from typing import Iterator

from ..atomic import take_flock
from ..errors import UsageError
from .errors import DataError

_IN_ROOT = re.compile(r"^(?:\.(?P<house>household[^/]*)\.(?P<what>old|tmp)|\.import\.tmp)(?P<pid>\d{1,12})$")
_held: dict[Path, int] = {}


def fetch_prefix(root: Path) -> str:
    """The staging folder name prefix of a fetch into ``root``: it records the writer's pid."""
    return f".{Path(root).resolve().name}.fetch-{os.getpid()}-"


def _fetch_leftover(root: Path) -> re.Pattern:
    return re.compile(rf"^\.{re.escape(root.name)}\.fetch-(?:(?P<pid>\d{{1,12}})-)?.+$")


def pid_alive(pid: int) -> bool:
    """Whether ``pid`` names a live process (a number no process can have is dead, not an OverflowError)."""
    if pid == os.getpid():
        return True
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except (OverflowError, OSError):
        return False
    return True


def lock_path(root: Path) -> Path:
    root = Path(root).resolve()  # one lock whichever spelling of the path (a symlink, ./G) names the root
    return root.parent / f".{root.name}.initiative-lock"


@contextlib.contextmanager
def lock_data_root(root: str | os.PathLike, command: str) -> Iterator[Path]:
    """Hold the data root's lock for the block; a second writer is a :class:`UsageError` naming the holder."""
    root = Path(root)
    lock = lock_path(root)
    key = lock
    if key in _held:  # re-entrant within one process (generate called by a command that holds the lock)
        yield root
        return
    try:
        lock.parent.mkdir(parents=True, exist_ok=True)
        fd = take_flock(lock, lambda who: f"{command} {root}: another `initiative data` command ({who}) is writing "
                        "this data root; wait for it to finish, then run this again")
    except OSError as exc:
        raise UsageError(f"{command} {root}: cannot create the lock file {lock} ({exc.strerror or exc})") from None
    if fd is None:  # pragma: no cover - not POSIX: no locking, as before
        yield root
        return
    try:
        _held[key] = fd
        try:
            yield root
        finally:
            _held.pop(key, None)
            with contextlib.suppress(OSError):
                lock.unlink()  # only while we hold it: the next writer creates its own
    finally:
        os.close(fd)


def clean_leftovers(root: str | os.PathLike) -> list[str]:
    """Remove (or put back) what killed writers of this project left in and beside ``root``; what was done."""
    root = Path(root)
    done: list[str] = []
    if root.is_dir():
        for p in sorted(root.iterdir()):
            m = _IN_ROOT.match(p.name)
            if not m or p.is_symlink() or not p.is_dir() or pid_alive(int(m["pid"])):
                continue
            final = root / m["house"] if m["house"] else None
            if m["what"] == "old" and final is not None and not final.exists() and not final.is_symlink():
                os.replace(p, final)  # the kill fell between the two renames: the earlier household goes back
                done.append(f"put back {final.name} from {p.name}")
            else:
                shutil.rmtree(p, ignore_errors=True)
                done.append(f"removed {p.name}")
    parent = root.resolve().parent
    pattern = _fetch_leftover(root.resolve())
    if parent.is_dir():
        for p in sorted(parent.iterdir()):
            m = pattern.match(p.name)
            if not m or p.is_symlink() or not p.is_dir() or (m["pid"] and pid_alive(int(m["pid"]))):
                continue
            previous = p / "previous"
            if previous.is_dir() and not root.exists() and not root.is_symlink():
                from .fetch import is_download

                if is_download(previous):
                    os.replace(previous, root)  # killed between fetch's two renames: the earlier download goes back
                    done.append(f"put back {root.name} from {p.name}")
            shutil.rmtree(p, ignore_errors=True)
            done.append(f"removed {p.name}")
    return done


def check_keys(root: Path, keys: list[str], existing: list[str] = (), where: Path | None = None) -> None:
    """New household keys: non-empty, and distinct from each other and from the root's others ignoring case."""
    seen: dict[str, str] = {k.lower(): k for k in existing}
    for k in keys:
        if not k:
            raise DataError(where or root, "Household", "a household folder needs its key in its name (e.g. "
                            "HouseholdA); one named just 'Household' could be selected by no --households value; "
                            "nothing was written")
        twin = seen.get(k.lower())
        if twin is not None and twin != k:
            raise DataError(where or root, f"Household{k}", f"the same household key as household{twin} (keys are "
                            "matched ignoring case); nothing was written")
        seen[k.lower()] = k


def verify_root(root: Path, require_all_days: bool = True) -> list:
    """Load every household under ``root`` and its script lines (when it has them) as a run would."""
    from .compact import household_dirs, load_household
    from .script_lines import FILENAME, load_script_lines

    dirs = household_dirs(root)  # empty or case-twin keys are a DataError here
    if not dirs:
        raise DataError(root, None, "no households were written")
    out = []
    for key, d in dirs.items():
        h = load_household(d, key=key)
        if not h.days:
            raise DataError(d, None, "holds no days")
        if (d / FILENAME).exists():
            load_script_lines(h, require_all_days=require_all_days)
        out.append(h)
    return out


__all__ = ["check_keys", "clean_leftovers", "fetch_prefix", "lock_data_root", "lock_path", "pid_alive",
           "verify_root"]
