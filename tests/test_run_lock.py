"""The out-dir lock of ``evaluate`` and its I/O-error handling: one run per directory, who holds
it, released by kill -9, and a one-line CLI error on a write failure that leaves the run resumable."""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from marine_cas_env.cli import main as cli_main
from training import evaluate as evaluate_module
from training.evaluate import deterministic_part, evaluate, read_episodes
from training.run_lock import LOCK_FILE, RunLock, RunLockedError

REPO = Path(__file__).resolve().parents[1]

HOLDER = textwrap.dedent(
    """
    import sys, time
    from training.run_lock import RunLock
    with RunLock(sys.argv[1]):
        print("held", flush=True)
        time.sleep(60)
    """
)


def _start_holder(directory: Path) -> subprocess.Popen:
    proc = subprocess.Popen(
        [sys.executable, "-c", HOLDER, str(directory)], cwd=REPO, stdout=subprocess.PIPE, text=True
    )
    assert proc.stdout is not None and proc.stdout.readline().strip() == "held"
    return proc


def test_second_lock_in_the_same_process_names_the_holder(tmp_path: Path) -> None:
    with RunLock(tmp_path / "out"):
        info = json.loads((tmp_path / "out" / LOCK_FILE).read_text())
        assert info["pid"] == os.getpid() and info["host"] and info["started"]
        with pytest.raises(RunLockedError, match=rf"in use by another run: pid {os.getpid()} on host"):
            RunLock(tmp_path / "out").acquire()
    assert not (tmp_path / "out").exists()  # made by the lock, left empty: removed
    with RunLock(tmp_path / "out"):  # free again
        pass


def test_lock_held_by_another_process_then_released_by_kill_9(tmp_path: Path) -> None:
    proc = _start_holder(tmp_path)
    try:
        with pytest.raises(RunLockedError, match=rf"pid {proc.pid} on host .* started "):
            RunLock(tmp_path).acquire()
        with pytest.raises(RunLockedError):
            evaluate("paper", "path_following", tmp_path, episodes=1, progress=False)
        assert not (tmp_path / "episodes.jsonl").exists()  # the refused run wrote nothing
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    with RunLock(tmp_path):  # the kernel dropped the dead holder's lock (its file stays; reused)
        pass
    assert tmp_path.exists()  # not made by the lock: kept


def test_cli_exits_non_zero_with_one_line_when_locked(tmp_path: Path, capsys) -> None:
    proc = _start_holder(tmp_path)
    try:
        rc = cli_main(["evaluate", "--suite", "paper", "--policy", "path_following", "--out", str(tmp_path)])
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1
    assert f"pid {proc.pid}" in err and "in use by another run" in err


def test_disk_full_gives_one_line_and_the_run_resumes_identically(tmp_path: Path, capsys, monkeypatch) -> None:
    reference = tmp_path / "ref"
    evaluate("imazu", "path_following", reference, episodes=3, progress=False)
    out = tmp_path / "out"
    real_write = evaluate_module.EpisodeWriter.write
    calls = {"n": 0}

    def failing_write(self, record) -> None:
        calls["n"] += 1
        if calls["n"] == 2:  # the second record: a partial line, then the disk is full
            self._fh.write('{"episode_id": "imazu/')
            self._fh.flush()
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self.path))
        real_write(self, record)

    monkeypatch.setattr(evaluate_module.EpisodeWriter, "write", failing_write)
    args = ["evaluate", "--suite", "imazu", "--policy", "path_following", "--out", str(out)]
    rc = cli_main([*args, "--episodes", "3", "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 1 and len(err.splitlines()) == 1, err
    assert "No space left on device" in err and "rerun the same command to resume" in err
    assert not (out / LOCK_FILE).exists()  # the lock went with the failed run
    monkeypatch.setattr(evaluate_module.EpisodeWriter, "write", real_write)
    with pytest.warns(RuntimeWarning, match="incomplete"):  # the partial line is repaired on resume
        resumed = evaluate("imazu", "path_following", out, episodes=3, progress=False)
    assert resumed.resumed == 1 and resumed.ran == 2
    got = {r["episode_id"]: deterministic_part(r) for r in read_episodes(out / "episodes.jsonl")}
    want = {r["episode_id"]: deterministic_part(r) for r in read_episodes(reference / "episodes.jsonl")}
    assert got == want


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only directories")
def test_read_only_out_dir_gives_one_line(tmp_path: Path, capsys) -> None:
    out = tmp_path / "ro"
    out.mkdir()
    out.chmod(0o500)
    try:
        rc = cli_main(["evaluate", "--suite", "paper", "--policy", "path_following", "--out", str(out)])
    finally:
        out.chmod(0o700)
    err = capsys.readouterr().err.strip()
    assert rc == 1 and len(err.splitlines()) == 1 and "Permission denied" in err


def test_read_only_file_system_gives_one_line(tmp_path: Path, capsys, monkeypatch) -> None:
    # Root ignores permission bits, so the read-only file system is simulated where the first
    # write happens (creating the lock file); the error must reach the CLI as one line.
    import training.run_lock as run_lock

    def read_only(path, *args, **kwargs):
        raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(path))

    monkeypatch.setattr(run_lock.os, "open", read_only)
    rc = cli_main(["evaluate", "--suite", "paper", "--policy", "path_following", "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip()
    assert rc == 1 and len(err.splitlines()) == 1 and "Read-only file system" in err, err
    assert LOCK_FILE in err
