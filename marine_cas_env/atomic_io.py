# SPDX-License-Identifier: MIT
"""Atomic file writes, checked reads of small JSON files and one-line I/O error messages, shared by every layer.

Every file this project writes for a user appears complete or not at all: it is written to a
temporary file in the same directory, flushed and fsync'ed, then renamed over the target with
``os.replace`` (atomic on POSIX and Windows), and the directory is fsync'ed so the rename
survives a crash (docs/reliability.md). This module sits at the bottom of the import graph
(docs/architecture.md): it imports nothing from the package, so the env, the figures, the
evaluation harness and the command line can all use it.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")


def fsync_dir(path: Path) -> None:
    """Make a rename in ``path`` durable (best effort; not every platform allows it)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_bytes_atomic(path: Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file, fsync and ``os.replace``; return ``path``.

    The parent directory is created if needed. The file gets the permissions a plain ``open``
    would give it (``0o666`` less the umask), not ``mkstemp``'s private ``0o600``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    fsync_dir(path.parent)
    return path


def write_text_atomic(path: Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically (:func:`write_bytes_atomic`)."""
    return write_bytes_atomic(path, text.encode("utf-8"))


def write_json_atomic(path: Path, payload: Any, *, allow_nan: bool = False) -> Path:
    """Write ``payload`` as indented, key-sorted JSON to ``path`` atomically.

    ``allow_nan=False`` (the default) refuses NaN and infinities, which are not JSON; the
    per-episode metrics of ``marine-cas run`` pass ``True`` because an empty scene has an
    infinite clearance, written as ``Infinity`` as Python's ``json`` does.
    """
    text = json.dumps(payload, indent=2, sort_keys=True, allow_nan=allow_nan) + "\n"
    return write_text_atomic(path, text)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success rename it over ``path``.

    For writers that take a file name rather than bytes (matplotlib, imageio). The temporary
    file keeps ``path``'s suffix (writers choose the format from it). On error it is removed
    and ``path`` is left untouched. The parent directory must exist.

    Raises:
        FileNotFoundError: the parent directory of ``path`` does not exist.
    """
    target = Path(path)
    parent = target.parent if str(target.parent) else Path(".")
    if not parent.is_dir():
        raise FileNotFoundError(f"cannot write {target}: directory {parent} does not exist")
    fd, tmp_name = tempfile.mkstemp(prefix=f".{target.stem}.", suffix=target.suffix, dir=parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def os_error_text(exc: OSError) -> str:
    """One line for an I/O error (read-only or full disk, missing permission): what and where.

    Everything written before the error is durable (records are fsync'ed one by one and files
    replaced atomically), so rerunning the same command resumes (docs/reliability.md).
    """
    where = f" ({exc.filename})" if exc.filename else ""
    return f"I/O error: {exc.strerror or exc}{where}; fix it and rerun the same command to resume"


def read_json_file(path: Path, parse: Callable[[Any], T], max_bytes: int = 65536) -> T:
    """``parse(json.loads(path's text))``, with every failure a ``ValueError`` naming the file.

    A file over ``max_bytes`` is refused before it is read (the small config files of a
    checkpoint are a few hundred bytes). ``parse`` raises ``ValueError`` or ``TypeError`` on
    bad contents; its message is kept after the path.
    """
    size = path.stat().st_size
    if size > max_bytes:
        raise ValueError(f"{path}: {size} bytes; this file is at most {max_bytes} bytes")
    try:
        raw = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise ValueError(f"{path}: not valid JSON ({err})") from err
    try:
        return parse(raw)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{path}: {err}") from err
