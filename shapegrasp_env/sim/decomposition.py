"""CoACD convex decomposition of a mesh: in a child process with a time limit, cached on disk.

CoACD (Wei et al. 2022, PyPI ``coacd``) is native code: a call cannot be interrupted from
Python (it ignores SIGALRM, and some parameters make it run for ever), and a mesh takes
seconds to minutes. So ``decompose`` runs it in a child process (``python -m
shapegrasp_env.sim.decomposition IN OUT``) that is killed when the time limit passes, and keeps
each result in a cache folder keyed by a hash of the triangles given to CoACD (the mesh file's
content after scaling) and the parameters: the second load of a mesh reads the parts from disk.
The child dies with its parent (Linux), so a killed run leaves no CoACD process behind.

Cache folder: ``$SHAPEGRASP_CACHE/coacd`` if that variable is set, else
``$XDG_CACHE_HOME/shapegrasp/coacd`` (default ``~/.cache/shapegrasp/coacd``). An unreadable
entry is computed again; a folder that cannot be written only costs the caching (a warning).
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import tempfile
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

CACHE_FORMAT = 1  # bump when the stored layout or the way CoACD is called changes
SECONDS_PER_PART = 1.0  # rough upper guess for the progress message (measured 0.2-0.8 s/part)
_STDERR_TAIL = 600  # characters of the child's stderr quoted in an error


class DecompositionError(RuntimeError):
    """CoACD failed, produced nothing or ran past its time limit; the message says which."""


@dataclass(frozen=True)
class CoacdParams:
    """What CoACD is called with (and what the cache key holds besides the triangles)."""

    concavity: float  # CoACD's ``threshold``
    max_parts: int  # CoACD's ``max_convex_hull``
    seed: int = 0


def cache_dir() -> Path:
    """Where decompositions are kept (see the module docstring)."""
    root = os.environ.get("SHAPEGRASP_CACHE")
    if root:
        return Path(root).expanduser() / "coacd"
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "shapegrasp" / "coacd"


def cache_key(verts: np.ndarray, faces: np.ndarray, params: CoacdParams) -> str:
    """Hex digest of the triangles, the parameters, the CoACD version and the cache format."""
    h = hashlib.sha256()
    h.update(f"{CACHE_FORMAT}|{_coacd_version()}|{params!r}|".encode())
    h.update(np.ascontiguousarray(verts, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(faces, dtype=np.int64).tobytes())
    return h.hexdigest()


def decompose(
    name: str, verts: np.ndarray, faces: np.ndarray, params: CoacdParams, timeout_s: float
) -> list[np.ndarray]:
    """Vertex arrays of the convex parts of the mesh ``verts``/``faces``, from cache or CoACD.

    ``name`` is the mesh's file name, for the progress message and errors.
    """
    path = cache_dir() / f"{cache_key(verts, faces, params)}.npz"
    parts = _read_cache(path)
    if parts is not None:
        return parts
    guess = max(1, round(SECONDS_PER_PART * params.max_parts))
    print(
        f"decomposing {name} with CoACD (first time, up to ~{guess} s; cached after in "
        f"{path.parent})",
        file=sys.stderr,
        flush=True,
    )
    parts = run_coacd_subprocess(name, verts, faces, params, timeout_s)
    _write_cache(path, parts)
    return parts


def run_coacd_subprocess(
    name: str, verts: np.ndarray, faces: np.ndarray, params: CoacdParams, timeout_s: float
) -> list[np.ndarray]:
    """Run CoACD in a child process, killed after ``timeout_s`` seconds."""
    with tempfile.TemporaryDirectory(prefix="shapegrasp_coacd_") as tmp:
        src, dst = Path(tmp) / "in.npz", Path(tmp) / "out.npz"
        np.savez(
            src,
            verts=np.asarray(verts, dtype=np.float64),
            faces=np.asarray(faces, dtype=np.int32),
            concavity=params.concavity,
            max_parts=params.max_parts,
            seed=params.seed,
        )
        try:
            done = subprocess.run(
                worker_command(src, dst),
                capture_output=True,
                text=True,
                timeout=timeout_s,
                env=_child_env(),
            )
        except subprocess.TimeoutExpired as exc:
            raise DecompositionError(
                f"CoACD did not finish {name} within the {timeout_s:g} s limit and was stopped "
                "(raise 'decompose_timeout_s', or a larger 'concavity' / fewer 'max_parts' "
                "decompose faster)"
            ) from exc
        if done.returncode != 0 or not dst.is_file():
            tail = done.stderr.strip()[-_STDERR_TAIL:]
            raise DecompositionError(
                f"CoACD failed on {name} (exit status {done.returncode}): {tail or 'no output'}"
            )
        return _load_parts(dst)


def worker_command(src: Path, dst: Path) -> list[str]:
    """The child's command line (a function so tests can check the limit on a stuck child)."""
    return [
        sys.executable,
        "-m",
        "shapegrasp_env.sim.decomposition",
        str(src),
        str(dst),
        str(os.getpid()),
    ]


def _child_env() -> dict[str, str]:
    """The parent's environment, with this package importable even if it is not installed."""
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH")) if p)
    return env


def _load_parts(path: Path) -> list[np.ndarray]:
    with np.load(path) as data:
        count = int(data["count"])
        return [np.asarray(data[f"part{i}"], dtype=np.float64) for i in range(count)]


def _save_parts(target, parts: list[np.ndarray]) -> None:
    """Save ``parts`` to ``target`` (a path ending in .npz, or an open binary file)."""
    arrays = {f"part{i}": np.asarray(p, dtype=np.float64) for i, p in enumerate(parts)}
    np.savez(target, count=len(parts), **arrays)


def _read_cache(path: Path) -> list[np.ndarray] | None:
    if not path.is_file():
        return None
    try:
        parts = _load_parts(path)
    except Exception:  # a truncated or foreign file: compute it again
        return None
    if not parts or any(p.ndim != 2 or p.shape[1] != 3 or not np.isfinite(p).all() for p in parts):
        return None
    return parts


def _write_cache(path: Path, parts: list[np.ndarray]) -> None:
    """Write atomically (a temporary file in the same folder, then a rename)."""
    tmp_name = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path.parent, suffix=".tmp", delete=False) as f:
            tmp_name = f.name
            _save_parts(f, parts)
        os.replace(tmp_name, path)
    except OSError as exc:
        if tmp_name is not None:
            Path(tmp_name).unlink(missing_ok=True)
        warnings.warn(f"cannot cache the CoACD decomposition in {path.parent}: {exc}", stacklevel=3)


def _coacd_version() -> str:
    try:
        from importlib.metadata import version

        return version("coacd")
    except Exception:
        return "unknown"


def _die_with_parent(parent_pid: int) -> None:
    """Linux: have the kernel kill this child when its parent dies (no orphaned CoACD runs).

    A parent that died before the request took effect is noticed by the changed parent id.
    """
    if sys.platform.startswith("linux"):
        import ctypes
        import signal

        pr_set_pdeathsig = 1
        try:
            ctypes.CDLL("libc.so.6", use_errno=True).prctl(pr_set_pdeathsig, signal.SIGKILL)
        except OSError:
            pass
    if os.getppid() != parent_pid:
        os._exit(1)


def _worker(src: str, dst: str, parent_pid: int) -> None:
    """Child process: read the mesh and parameters from ``src``, write the parts to ``dst``."""
    _die_with_parent(parent_pid)
    import coacd

    with np.load(src) as data:
        verts, faces = data["verts"], data["faces"]
        concavity, max_parts, seed = (
            float(data["concavity"]),
            int(data["max_parts"]),
            int(data["seed"]),
        )
    coacd.set_log_level("error")
    result = coacd.run_coacd(
        coacd.Mesh(verts, faces), threshold=concavity, max_convex_hull=max_parts, seed=seed
    )
    _save_parts(Path(dst), [np.asarray(v, dtype=np.float64) for v, _ in result])


if __name__ == "__main__":
    _worker(sys.argv[1], sys.argv[2], int(sys.argv[3]))
