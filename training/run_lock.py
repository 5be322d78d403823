"""An exclusive lock on an output directory, so that two runs never write into the same one.

``with RunLock(out_dir):`` takes ``fcntl.flock(LOCK_EX | LOCK_NB)`` on ``out_dir/.lock`` and
writes into it who holds it (pid, host, start time, command). A second run on the same
directory, in this process or any other on a file system with working ``flock`` (local disks;
NFS only where the server supports it), fails at once with :class:`RunLockedError` naming the
holder, instead of running every episode a second time and writing every line twice. The lock
is the kernel's: it is released when the holder exits, also by ``kill -9``, so a crashed run
never leaves a stale lock behind (its ``.lock`` file may remain; it is reused).

On release the holder removes the file. Removing a lock file races with a process that has
just opened it, so acquisition re-checks after locking that the path still names the file it
locked (same inode) and retries otherwise (docs/reliability.md, "Evaluation runs").

:func:`locked_out_dir` wraps a function whose argument ``out_dir`` is the directory to lock.
"""

from __future__ import annotations

import fcntl
import functools
import inspect
import json
import os
import socket
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

LOCK_FILE = ".lock"
"""Name of the lock file inside the locked directory."""

F = TypeVar("F", bound=Callable[..., Any])


class RunLockedError(ValueError):
    """Another run holds the directory's lock; the message names it (pid, host, start time).

    A ``ValueError`` like the evaluation's other user errors, so the CLI reports it in one line
    and exits non-zero."""


def _holder_text(path: Path) -> str:
    try:
        info = json.loads(path.read_text(encoding="utf-8") or "{}")
    except (OSError, ValueError):
        info = {}
    if not isinstance(info, dict) or "pid" not in info:
        return "another process (its details are not written yet)"
    return (
        f"pid {info.get('pid')} on host {info.get('host')!s}, started {info.get('started')!s}"
        + (f" ({info.get('command')})" if info.get("command") else "")
    )


class RunLock:
    """Exclusive, non-blocking ``flock`` on ``directory/.lock`` (the directory is created).

    Args:
        directory: the directory to lock.

    Raises (on entering):
        RunLockedError: another run holds it.
        OSError: the directory or the lock file cannot be created (read-only, full disk, ...).
    """

    def __init__(self, directory: str | os.PathLike[str]) -> None:
        self.directory = Path(directory)
        self.path = self.directory / LOCK_FILE
        self._fd: int | None = None
        self._created = False

    def acquire(self) -> RunLock:
        """Take the lock (see the class docstring); returns ``self``."""
        if self._fd is not None:
            raise RuntimeError(f"{self.path} is already held by this RunLock")
        self._created = not self.directory.exists()
        self.directory.mkdir(parents=True, exist_ok=True)
        for _ in range(100):
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                raise RunLockedError(
                    f"{self.directory} is in use by another run: {_holder_text(self.path)}; "
                    "wait for it to finish or use another output directory"
                ) from None
            except BaseException:
                os.close(fd)
                raise
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)  # the holder removed the file between our open and our lock: retry
        else:  # pragma: no cover - would need 100 lost races in a row
            raise RunLockedError(f"{self.directory}: could not take the lock (the lock file keeps changing)")
        try:
            info = {
                "pid": os.getpid(),
                "host": socket.gethostname(),
                "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                "command": " ".join(sys.argv)[:500],
            }
            os.ftruncate(fd, 0)
            os.write(fd, json.dumps(info).encode("utf-8"))
        except BaseException:
            os.close(fd)
            raise
        self._fd = fd
        return self

    def release(self) -> None:
        """Remove the lock file, drop the lock, and remove the directory if acquire made it and it
        is empty (a no-op when not held)."""
        if self._fd is None:
            return
        try:
            self.path.unlink()
        except OSError:
            pass  # read-only by now, or already gone: the kernel lock still goes with the fd
        os.close(self._fd)
        self._fd = None
        if self._created:
            try:
                self.directory.rmdir()  # made by acquire and left empty (e.g. the run failed early)
            except OSError:
                pass

    def __enter__(self) -> RunLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


def locked_out_dir(func: F) -> F:
    """Decorator: hold :class:`RunLock` on the call's ``out_dir`` argument for the whole call."""
    signature = inspect.signature(func)

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        out_dir = signature.bind(*args, **kwargs).arguments["out_dir"]
        with RunLock(out_dir):
            return func(*args, **kwargs)

    return wrapper  # type: ignore[return-value]
