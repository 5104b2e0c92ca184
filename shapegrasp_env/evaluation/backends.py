"""A backend-agnostic parallel map for episodes, trials and sweeps: local processes or Ray.

API::

    map_unordered(init, init_args, job, items, *, workers=1, backend="process",
                  in_flight_per_worker=2, retries=1, teardown=None)
        -> Iterator[tuple[item, result | JobFailure]]

- ``init(*init_args)`` runs once per worker (build the env and the policy there, keep them in a
  module-level dict); ``job(item)`` runs one item in a worker and returns a picklable result;
  ``teardown()`` (optional) runs in a worker before it exits. All three must be module-level
  functions (they are pickled by reference), items and results picklable.
- Pairs ``(item, result)`` are yielded as they finish, in completion order, each item once.
- ``job`` raising an ``Exception`` yields ``(item, JobFailure(item, "Type: message"))``; the
  item is not retried (the same seed fails the same way).
- A worker that dies (killed, segfault, out of memory) is replaced; each item it had in flight
  is run again, at most ``retries`` more times, then yielded as a ``JobFailure`` saying so.
- ``init`` raising in a worker re-raises that exception (the original type and message, no
  worker traceback on the terminal) in the caller; a worker that dies during ``init`` is
  replaced at most ``retries`` times in all, then ``WorkerLost`` is raised.
- At most ``in_flight_per_worker`` items are queued on a worker, so an interrupted map loses
  little work; closing the iterator early (``break``, an exception, Ctrl-C) stops the workers.
- ``backend="process"``: ``workers`` spawned processes (``spawn``: no fork after MuJoCo or
  torch state exists). They ignore SIGINT (the caller decides) and die with their parent even
  when it is killed with SIGKILL (``PR_SET_PDEATHSIG`` on Linux, plus a watchdog thread that
  exits when the parent pid changes). ``workers=1`` (or a single item) runs inline in this
  process: no pool, no retry of a crash.
- ``backend="ray"``: ``workers`` Ray actors (1 CPU each) that run ``init`` once, the same
  semantics. ``ray.init()`` is called if Ray is not initialised yet, so ``RAY_ADDRESS``
  spreads the work over a cluster (install this package on every node). Ray is imported only
  here: without it, ``ImportError`` says ``pip install 'shapegrasp[ray]'``.
"""

from __future__ import annotations

import ctypes
import os
import pickle
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from multiprocessing import connection, get_context
from typing import Any, TypeVar

T = TypeVar("T")
R = TypeVar("R")
BACKENDS = ("process", "ray")
_PR_SET_PDEATHSIG = 1  # linux/prctl.h
_WATCHDOG_S = 0.5
_STOP_WAIT_S = 5.0


@dataclass(frozen=True)
class JobFailure:
    """An item whose job raised, or whose worker died more often than ``retries`` allows."""

    item: Any
    error: str


class WorkerLost(RuntimeError):
    """Workers kept dying before they were ready (during ``init``)."""


def check_backend(backend: str) -> str:
    """``backend`` if it is known and usable here (Ray importable), else a clear error."""
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if backend == "ray":
        _import_ray()
    return backend


def map_unordered(
    init: Callable[..., None],
    init_args: tuple,
    job: Callable[[T], R],
    items: Sequence[T],
    *,
    workers: int = 1,
    backend: str = "process",
    in_flight_per_worker: int = 2,
    retries: int = 1,
    teardown: Callable[[], None] | None = None,
) -> Iterator[tuple[T, R | JobFailure]]:
    """``job`` over ``items`` in ``workers`` workers; ``(item, result)`` pairs as they finish."""
    check_backend(backend)
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if in_flight_per_worker < 1:
        raise ValueError(f"in_flight_per_worker must be >= 1, got {in_flight_per_worker}")
    if retries < 0:
        raise ValueError(f"retries must be >= 0, got {retries}")
    items = list(items)
    if not items:
        return iter(())
    if backend == "ray":
        return _ray_map(init, init_args, job, items, workers, in_flight_per_worker, retries,
                        teardown)
    if min(workers, len(items)) == 1:
        return _inline_map(init, init_args, job, items, teardown)
    return _process_map(init, init_args, job, items, min(workers, len(items)),
                        in_flight_per_worker, retries, teardown)


def _error_text(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


def _run_job(job: Callable[[T], R], item: T) -> tuple[bool, Any]:
    try:
        return True, job(item)
    except Exception as exc:
        return False, _error_text(exc)


def _inline_map(init, init_args, job, items, teardown) -> Iterator[tuple[Any, Any]]:
    init(*init_args)
    try:
        for item in items:
            ok, value = _run_job(job, item)
            yield item, value if ok else JobFailure(item, value)
    finally:
        if teardown is not None:
            teardown()


# -------------------------------------------------------------------------- process backend
def _die_with_parent(parent_pid: int) -> None:
    """End this process when its parent ends, even by SIGKILL (no orphaned workers)."""
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
        except (OSError, AttributeError):
            pass  # the watchdog below still ends us
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(_WATCHDOG_S)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="parent-watchdog", daemon=True).start()


def _portable(exc: BaseException) -> BaseException:
    """``exc`` if it survives pickling, else a RuntimeError with its text."""
    try:
        pickle.loads(pickle.dumps(exc))
        return exc
    except Exception:
        return RuntimeError(_error_text(exc))


def _worker_main(conn, parent_pid: int, init, init_args, job, teardown) -> None:
    """A worker process: init once, then run ``(key, item)`` messages until ``None``/EOF."""
    _die_with_parent(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C goes to the parent, which stops us
    try:
        init(*init_args)
    except BaseException as exc:
        conn.send(("init_error", _portable(exc)))
        return
    conn.send(("ready", os.getpid()))
    try:
        while True:
            try:
                message = conn.recv()
            except EOFError:
                break
            if message is None:
                break
            key, item = message
            ok, value = _run_job(job, item)
            try:
                conn.send(("done", key, ok, value))
            except Exception as exc:  # an unpicklable result
                conn.send(("done", key, False, f"result not sendable: {_error_text(exc)}"))
    finally:
        if teardown is not None:
            teardown()


class _ProcessWorker:
    def __init__(self, ctx, init, init_args, job, teardown) -> None:
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_worker_main, daemon=True, name="shapegrasp-worker",
                                args=(child, os.getpid(), init, init_args, job, teardown))
        self.proc.start()
        child.close()
        self.ready = False
        self.in_flight: deque[int] = deque()

    def exit_text(self) -> str:
        self.proc.join(timeout=1.0)
        code = self.proc.exitcode
        if code is not None and code < 0:
            try:
                return f"killed by {signal.Signals(-code).name}"
            except ValueError:
                return f"killed by signal {-code}"
        return f"exit code {code}"

    def stop(self, graceful: bool) -> None:
        if graceful and self.proc.is_alive():
            try:
                self.conn.send(None)
            except OSError:
                pass
            self.proc.join(timeout=_STOP_WAIT_S)
        if self.proc.is_alive():
            self.proc.terminate()
            self.proc.join(timeout=1.0)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join(timeout=1.0)
        self.conn.close()


def _process_map(init, init_args, job, items, workers, per_worker, retries, teardown
                 ) -> Iterator[tuple[Any, Any]]:
    ctx = get_context("spawn")
    pending: deque[int] = deque(range(len(items)))
    attempts = [0] * len(items)
    init_deaths = 0
    pool: list[_ProcessWorker] = []
    finished = False
    try:
        while pending or any(w.in_flight for w in pool):
            while pending and len(pool) < workers:  # at the start, and for each one that died
                pool.append(_ProcessWorker(ctx, init, init_args, job, teardown))
            for w in pool:
                while w.ready and pending and len(w.in_flight) < per_worker:
                    try:
                        w.conn.send((key := pending.popleft(), items[key]))
                    except OSError:  # it just died: its sentinel wakes the wait below
                        pending.appendleft(key)
                        break
                    w.in_flight.append(key)
            waitables = {w.conn: w for w in pool} | {w.proc.sentinel: w for w in pool}
            woke = {waitables[x] for x in connection.wait(list(waitables))}
            for w in [w for w in pool if w in woke]:
                dead = False
                try:
                    while w.conn.poll():
                        message = w.conn.recv()
                        if message[0] == "ready":
                            w.ready = True
                        elif message[0] == "init_error":
                            raise message[1]
                        else:
                            _, key, ok, value = message
                            w.in_flight.remove(key)
                            yield items[key], value if ok else JobFailure(items[key], value)
                except (EOFError, OSError):
                    dead = True
                if not (dead or not w.proc.is_alive()):
                    continue
                why = w.exit_text()
                if not w.ready:
                    init_deaths += 1
                    if init_deaths > retries:
                        raise WorkerLost(f"a worker process died during init ({why})")
                for key in w.in_flight:
                    attempts[key] += 1
                    if attempts[key] <= retries:
                        pending.appendleft(key)
                    else:
                        yield items[key], JobFailure(
                            items[key], f"WorkerLost: the worker process died ({why}) while "
                            f"running this item, {attempts[key]} time(s)")
                w.in_flight.clear()
                w.stop(graceful=False)
                pool.remove(w)
        finished = True
    finally:
        for w in pool:
            w.stop(graceful=finished)


# ------------------------------------------------------------------------------ Ray backend
def _import_ray():
    try:
        import ray
    except ImportError as exc:
        raise ImportError(
            "backend 'ray' needs Ray: pip install 'shapegrasp[ray]' (or pip install 'ray>=2.9')"
        ) from exc
    return ray


class _RayWorker:
    """Body of a Ray actor: init once, then one job per call (the process worker's twin)."""

    def __init__(self, init, init_args, job, teardown) -> None:
        self._job, self._teardown, self._init_error = job, teardown, None
        try:
            init(*init_args)
        except BaseException as exc:
            self._init_error = _portable(exc)

    def ready(self) -> BaseException | None:
        return self._init_error

    def run(self, item: Any) -> tuple[bool, Any]:
        return _run_job(self._job, item)

    def close(self) -> None:
        if self._teardown is not None and self._init_error is None:
            self._teardown()


def _ray_map(init, init_args, job, items, workers, per_worker, retries, teardown
             ) -> Iterator[tuple[Any, Any]]:
    ray = _import_ray()
    if not ray.is_initialized():
        ray.init()  # RAY_ADDRESS (if set) names the cluster to join
    actor_cls = ray.remote(num_cpus=1, max_restarts=0, max_task_retries=0)(_RayWorker)

    class Actor:
        def __init__(self) -> None:
            self.handle = actor_cls.remote(init, init_args, job, teardown)
            self.ready_ref = self.handle.ready.remote()
            self.ready = False
            self.in_flight: dict[Any, int] = {}  # object ref -> item key

    workers = min(workers, len(items))
    pending: deque[int] = deque(range(len(items)))
    attempts = [0] * len(items)
    init_deaths = 0
    actors: list[Actor] = []
    finished = False
    try:
        while pending or any(a.in_flight for a in actors):
            while pending and len(actors) < workers:  # at the start, and for each one that died
                actors.append(Actor())
            for a in actors:
                while a.ready and pending and len(a.in_flight) < per_worker:
                    key = pending.popleft()
                    a.in_flight[a.handle.run.remote(items[key])] = key
            owner = {a.ready_ref: a for a in actors if not a.ready}
            owner |= {ref: a for a in actors for ref in a.in_flight}
            [ref], _ = ray.wait(list(owner), num_returns=1)
            a = owner[ref]
            try:
                value = ray.get(ref)
            except ray.exceptions.RayError as exc:
                why = f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
                if not a.ready:
                    init_deaths += 1
                    if init_deaths > retries:
                        raise WorkerLost(f"a Ray worker died during init ({why})") from None
                for key in a.in_flight.values():
                    attempts[key] += 1
                    if attempts[key] <= retries:
                        pending.appendleft(key)
                    else:
                        yield items[key], JobFailure(
                            items[key], f"WorkerLost: the Ray worker died ({why}) while "
                            f"running this item, {attempts[key]} time(s)")
                ray.kill(a.handle)
                actors.remove(a)
                continue
            if not a.ready:
                if value is not None:
                    raise value
                a.ready = True
                continue
            key = a.in_flight.pop(ref)
            ok, result = value
            yield items[key], result if ok else JobFailure(items[key], result)
        finished = True
    finally:
        if finished:
            closing = [a.handle.close.remote() for a in actors if a.ready]
            try:
                ray.get(closing, timeout=_STOP_WAIT_S)
            except Exception:
                pass  # teardown is best effort; the actors are killed next
        for a in actors:
            ray.kill(a.handle)
