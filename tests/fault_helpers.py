"""Helpers of the fault tests: jobs for ``map_unordered`` (module-level, so workers can import
them) and a /proc view of a process tree (Linux)."""

from __future__ import annotations

import os
import time
from pathlib import Path

STATE: dict[str, object] = {}


def init(offset: int, marker_dir: str | None = None) -> None:
    STATE.update(offset=offset, marker_dir=marker_dir, pid=os.getpid())


def failing_init(*_: object) -> None:
    raise ValueError("mesh 'bad.obj' is flat or degenerate")


def square(x: int) -> tuple[int, int]:
    """x * x + offset and the worker's pid; x == 4 raises; with a marker folder, the worker
    running x == 3 kills itself the first time (SIGKILL), and x == 5 always does."""
    marker = STATE["marker_dir"]
    if marker is not None and x == 3:
        flag = Path(str(marker)) / "killed_once"
        if not flag.exists():
            flag.touch()
            os.kill(os.getpid(), 9)
    if marker is not None and x == 5 and Path(str(marker), "always").exists():
        os.kill(os.getpid(), 9)
    if x == 4:
        raise KeyError("four")
    return x * x + int(STATE["offset"]), os.getpid()


def slow_square(x: int) -> tuple[int, int]:
    time.sleep(0.1)
    return square(x)


def report_pid_and_sleep(x: int) -> int:
    """Writes this worker's pid into the marker folder, then sleeps (for kill tests)."""
    Path(str(STATE["marker_dir"]), f"worker_{os.getpid()}").touch()
    time.sleep(60)
    return x


# ------------------------------------------------------------------------------ processes
def _stat(pid: int) -> list[str] | None:
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return text[text.rindex(")") + 2:].split()  # fields from `state` on


def alive(pid: int) -> bool:
    """Running (a zombie waiting for its reaper counts as dead)."""
    fields = _stat(pid)
    return fields is not None and fields[0] not in ("Z", "X")


def descendants(pid: int) -> set[int]:
    """Every live process below ``pid``."""
    parents: dict[int, int] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            fields = _stat(int(entry))
            if fields is not None:
                parents[int(entry)] = int(fields[1])
    found: set[int] = set()
    frontier = {pid}
    while frontier:
        frontier = {p for p, pp in parents.items() if pp in frontier} - found
        found |= frontier
    return {p for p in found if alive(p)}


def spawned_workers(pid: int) -> set[int]:
    """The live multiprocessing ``spawn`` workers below ``pid`` (not its resource tracker)."""
    found = set()
    for p in descendants(pid):
        try:
            if b"spawn_main" in Path(f"/proc/{p}/cmdline").read_bytes():
                found.add(p)
        except OSError:
            pass
    return found


def wait_until(condition, timeout_s: float, every_s: float = 0.1) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if condition():
            return True
        time.sleep(every_s)
    return condition()
