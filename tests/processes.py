"""A command's processes under test, from /proc (Linux): its children, whether one lives, and
its end by SIGTERM."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from collections.abc import Callable
from pathlib import Path


def children(pid: int) -> list[int]:
    """The processes whose parent is ``pid``."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                parent = (entry / "stat").read_text().rsplit(")", 1)[1].split()[1]
            except (OSError, IndexError):
                continue
            if int(parent) == pid:
                found.append(int(entry.name))
    return found


def alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie has ended)."""
    try:
        os.kill(pid, 0)
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (ProcessLookupError, OSError, IndexError):
        return False
    return state != "Z"


def terminate_when(process: subprocess.Popen, ready: Callable[[], bool], timeout_s: float,
                   settle_s: float = 0.0) -> tuple[list[int], str]:
    """Wait until ``ready()`` (at most ``timeout_s``) and ``settle_s`` more, then SIGTERM the
    command: its worker processes at that moment (at least two) and its stderr."""
    try:
        deadline = time.monotonic() + timeout_s
        while not ready() and time.monotonic() < deadline:
            time.sleep(0.5)
        time.sleep(settle_s)
        workers = children(process.pid)
        assert len(workers) >= 2, workers
        process.send_signal(signal.SIGTERM)
        _, err = process.communicate(timeout=60)
    finally:
        process.kill()
    return workers, err
