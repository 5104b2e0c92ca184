"""One live run per output folder: ``DIR/.lock`` holds an ``flock`` for the run's lifetime.

The lock file keeps the PID of the run that holds (or last held) it. The kernel releases an
``flock`` when its process ends, however it ends, so a lock left by a killed run is simply
taken over; a second live run into the same folder gets ``RunLocked`` naming the first's PID.
The lock is re-entrant within one process (a CLI may hold it around a runner that takes it
again), never across processes.
"""

from __future__ import annotations

import fcntl
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

LOCK_FILE = ".lock"
_HELD: dict[Path, int] = {}  # folders this process holds -> nesting depth


class RunLocked(FileExistsError):
    """Another live process is running into this folder."""


@contextmanager
def run_lock(folder: str | Path) -> Iterator[Path]:
    """Hold ``folder``'s lock while the block runs (the folder is created if needed)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / LOCK_FILE
    key = folder.resolve()
    if key in _HELD:
        _HELD[key] += 1
        try:
            yield path
        finally:
            _HELD[key] -= 1
        return
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 64, 0).decode(errors="replace").strip() or "unknown"
            raise RunLocked(
                f"{folder} is in use by a live run (PID {holder}); wait for it to end, stop it, "
                "or choose another --out"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        _HELD[key] = 1
        try:
            yield path
        finally:
            del _HELD[key]
    finally:
        os.close(fd)  # releases the flock; the file stays (removing it would race)
