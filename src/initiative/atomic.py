"""Writes that never leave a half-written or empty result, and output directories checked before any work.

Every result file goes through :func:`atomic_write`: the text goes to a temporary file in the
same directory (``.NAME.initiative.tmpPID``), is flushed and fsynced, and then renamed over the
target, so a kill or a full disk leaves either the previous file or the new one, never a mix. A
process killed between the two steps leaves only its temporary file, which
:func:`remove_stale_temps` deletes on the next run: only names of that shape (this project's suffix and
the pid of the process that wrote it, a pid the system can have) whose process is no longer alive, so
a user's ``export.tmp4000000`` or ``.notes.tmp12`` is never touched.
"""

from __future__ import annotations

import contextlib
import os
import re
from pathlib import Path
from typing import IO, Callable, Iterator

from .errors import UsageError

TEMP_SUFFIX = ".initiative.tmp"
_TEMP = re.compile(r"^\.(?P<name>.+)\.initiative\.tmp(?P<pid>[1-9]\d{0,9})$")
PID_MAX = 2**22  # Linux's PID_MAX_LIMIT; no system gives a larger pid


def temp_path(path: Path) -> Path:
    """This process's temporary name for ``path`` (a file, or a staging folder): ``.NAME.initiative.tmpPID``."""
    path = Path(path)
    return path.with_name(f".{path.name}{TEMP_SUFFIX}{os.getpid()}")


def temp_pid(name: str) -> int | None:
    """The writer's pid when ``name`` is a temporary name this project makes, else None."""
    m = _TEMP.match(name)
    if not m:
        return None
    pid = int(m["pid"])
    return pid if pid <= PID_MAX else None


def is_project_temp(name: str) -> bool:
    return temp_pid(name) is not None


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "w", newline: str | None = None) -> Iterator[IO]:
    """A file object whose content replaces ``path`` only when the block completes."""
    path = Path(path)
    tmp = temp_path(path)
    kwargs = {} if "b" in mode else {"encoding": "utf-8", "newline": newline}
    try:
        with open(tmp, mode, **kwargs) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    fsync_dir(path.parent)


def atomic_write(path: str | os.PathLike, text: str | bytes) -> Path:
    """Replace ``path`` with ``text`` atomically (see the module docstring)."""
    with atomic_open(path, "wb" if isinstance(text, bytes) else "w") as f:
        f.write(text)
    return Path(path)


def atomic_save(path: str | os.PathLike, save: Callable[[Path], None]) -> Path:
    """Atomically produce ``path`` with a writer that takes a file name (e.g. a figure's ``savefig``).

    The temporary name keeps the suffix, so writers that pick the format from it still do.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.tmp{os.getpid()}{path.suffix}")
    try:
        save(tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    return path


def fsync_dir(d: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(d, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError):
        return True  # someone else's, or not a pid at all: never ours to remove
    return True


def remove_stale_temps(directory: str | os.PathLike) -> list[Path]:
    """Delete what killed writers of this project left in ``directory``: temporary files and staging folders
    named by :func:`temp_path` whose process is gone (never a live process's, never a link, never a name of
    another shape)."""
    import shutil

    removed = []
    d = Path(directory)
    if not d.is_dir():
        return removed
    for p in d.iterdir():
        pid = temp_pid(p.name)
        if pid is None or p.is_symlink() or _alive(pid):
            continue
        with contextlib.suppress(OSError):
            if p.is_dir():
                shutil.rmtree(p)
            elif p.is_file():
                p.unlink()
            else:
                continue
            removed.append(p)
    return removed


def check_output_dir(path: str | os.PathLike, option: str = "--out") -> Path:
    """Prove now, before a run spends any time, that ``path`` can become the output directory.

    Creates nothing: an existing directory gets a probe file written and removed; a missing one
    needs its nearest existing ancestor to be a writable directory. Raises a :class:`UsageError`
    naming the option when the path is a file, lies under a file, or cannot be written.
    """
    p = Path(path)
    for parent in [p, *p.parents]:
        if parent.exists() or parent.is_symlink():
            if not parent.is_dir():
                what = "is not a directory" if parent == p else f"lies under {parent}, which is not a directory"
                raise UsageError(f"{option} {p}: {what}")
            if parent == p:
                try:
                    probe = temp_path(p / "write-test")  # a killed run's probe is a stale temp like any other
                    probe.write_bytes(b"")
                    probe.unlink()
                except OSError as exc:
                    raise UsageError(f"{option} {p}: cannot write there ({exc.strerror or exc})") from None
            elif not os.access(parent, os.W_OK | os.X_OK):
                raise UsageError(f"{option} {p}: cannot create it ({parent} is not writable)")
            break
    return p


def ensure_output_dir(path: str | os.PathLike, option: str = "--out") -> Path:
    """Check the output directory (:func:`check_output_dir`) and create it."""
    p = check_output_dir(path, option)
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"{option} {p}: cannot create it ({exc.strerror or exc})") from None
    return p


# --------------------------------------------------------------------------------------------
# One writer per output directory

LOCK_NAME = ".initiative.lock"
_locks: dict[Path, tuple[int, bool]] = {}  # directory -> (fd of its lock file, whether we created the directory)


def lock_output_dir(path: str | os.PathLike, option: str = "--out") -> Path:
    """Check and create the output directory and hold ``DIR/.initiative.lock`` until :func:`release_output_locks`
    (the CLI calls it when the command ends; also at exit). A second run into the same directory while the first
    is alive is a :class:`UsageError` naming it and the other process. The lock is an ``flock`` on the file, so
    the kernel drops it when its holder dies: a lock file left by a killed run (a dead pid) is simply taken over.
    Re-entrant within one process (a resumed run in the same process, a test calling the CLI twice).
    """
    p = ensure_output_dir(path, option)
    key = p.resolve()
    if key in _locks:
        return p
    created = not any(True for _ in p.iterdir())
    fd = take_flock(p / LOCK_NAME, lambda who: f"{option} {p}: another run ({who}) is writing there; wait for it to "
                    f"finish or choose another {option}")
    if fd is not None:
        _locks[key] = (fd, created)
    return p


def take_flock(lock: Path, busy: Callable[[str], str]) -> int | None:
    """Open ``lock`` and hold an exclusive ``flock`` on it with our pid and host written in: its descriptor (None
    where there is no flock: not POSIX, no locking). Another live holder is a :class:`UsageError` with the message
    ``busy(who)``; the kernel drops a dead holder's lock, so a killed writer's file is simply taken over."""
    import socket

    try:
        import fcntl
    except ImportError:  # pragma: no cover - not a POSIX system
        return None
    for _ in range(10):
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            try:
                holder = os.read(fd, 200).decode(errors="replace").split()
            finally:
                os.close(fd)
            raise UsageError(busy(f"pid {holder[0]} on {holder[1]}" if len(holder) >= 2 else "another process")) \
                from None
        try:
            same = os.stat(lock).st_ino == os.fstat(fd).st_ino  # not a file its last holder unlinked meanwhile
        except FileNotFoundError:
            same = False
        if same:
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()} {socket.gethostname()}\n".encode())
            return fd
        os.close(fd)
    raise UsageError(f"{lock}: cannot take the lock (it keeps changing)")  # pragma: no cover


def release_output_locks() -> None:
    """Remove the lock files this process holds (and a directory it created that stayed empty)."""
    for key, (fd, created) in list(_locks.items()):
        with contextlib.suppress(OSError):
            (key / LOCK_NAME).unlink()
        with contextlib.suppress(OSError):
            os.close(fd)
        if created:
            with contextlib.suppress(OSError):
                key.rmdir()  # only when empty
        _locks.pop(key, None)


import atexit  # noqa: E402 - registered beside the state it cleans up

atexit.register(release_output_locks)
