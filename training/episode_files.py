"""``episodes.jsonl``: one JSON record per finished episode, appended and fsync'ed one by one.

:class:`EpisodeWriter` appends; :func:`read_episodes` reads, and with ``repair`` drops a
truncated last line left by a killed run (docs/reliability.md).
"""

from __future__ import annotations

import json
import math
import os
import re
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import IO, Any

from marine_cas_env.atomic_io import write_text_atomic

Record = dict[str, Any]
"""One line of ``episodes.jsonl``."""


def run_dir_name(policy: str) -> str:
    """A directory name for a policy spec (``ppo:runs/a.zip`` -> ``ppo_runs_a.zip``)."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", policy).strip("_") or "policy"


def finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def jsonable(value: Any) -> Any:
    """``value`` with numpy scalars made Python numbers and non-finite floats made None."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, (bool, str)) or value is None:
        return value
    if isinstance(value, int):
        return int(value)
    if isinstance(value, float):
        return finite_or_none(value)
    if hasattr(value, "item"):
        return jsonable(value.item())
    return value


def _record_line(record: Mapping[str, Any]) -> str:
    return json.dumps(record, sort_keys=True, allow_nan=False) + "\n"


def read_episodes(path: Path, repair: bool = False) -> list[Record]:
    """The complete records of an ``episodes.jsonl`` (a missing file has none).

    A trailing line without its newline (a write cut short) and lines that are not a JSON
    object with an ``episode_id`` are dropped, with a warning; a repeated ``episode_id`` keeps
    its first record. With ``repair=True`` and anything dropped, the file is rewritten with the
    kept records only (temporary file + ``os.replace``), so appends continue a clean file.
    """
    path = Path(path)
    if not path.exists():
        return []
    data = path.read_bytes()
    chunks = data.split(b"\n")
    tail = chunks.pop()  # b"" when the file ends with a newline
    records: list[Record] = []
    seen: set[str] = set()
    dropped = 1 if tail else 0
    for chunk in chunks:
        try:
            record = json.loads(chunk)
        except ValueError:
            record = None
        if not (isinstance(record, dict) and isinstance(record.get("episode_id"), str)):
            dropped += 1
            continue
        if record["episode_id"] in seen:
            dropped += 1
            continue
        seen.add(record["episode_id"])
        records.append(record)
    if dropped:
        warnings.warn(
            f"{path}: dropped {dropped} incomplete or duplicate line(s) (an interrupted write)",
            RuntimeWarning,
            stacklevel=2,
        )
        if repair:
            write_text_atomic(path, "".join(_record_line(r) for r in records))
    return records


class EpisodeWriter:
    """Appends records to ``episodes.jsonl``, one whole line per write, flushed and fsync'ed."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._fh: IO[str] = open(self.path, "a", encoding="utf-8", newline="")

    def write(self, record: Mapping[str, Any]) -> None:
        """Append ``record`` as one line and make it durable before returning."""
        self._fh.write(_record_line(record))
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        """Close the file."""
        self._fh.close()

    def __enter__(self) -> EpisodeWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
