"""Where a run came from: command line, git commit, package versions, resolved configs.

``run_provenance(configs, command=None)`` returns a JSON-able dict for a run folder's
``run.json`` (evaluation, training, trial collection). It is a record, not a setting: a
``--resume`` compares the run's settings, never this block. Versions come from the installed
distributions' metadata, so nothing heavy (torch) is imported for them.
"""

from __future__ import annotations

import dataclasses
import json
import os
import platform
import shlex
import subprocess
import sys
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Any

# distribution names whose versions a run records (None: not installed)
PACKAGES = ("shapegrasp", "mujoco", "numpy", "scipy", "gymnasium", "stable-baselines3",
            "sb3-contrib", "torch", "coacd", "trimesh", "ray")
_REPO = Path(__file__).resolve().parents[2]
_GIT_TIMEOUT_S = 10.0


def package_versions() -> dict[str, str | None]:
    """Python and the installed version of every package in ``PACKAGES``."""
    versions: dict[str, str | None] = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return versions


def _git(*args: str) -> str | None:
    try:
        done = subprocess.run(["git", "-C", str(_REPO), *args], capture_output=True, text=True,
                              timeout=_GIT_TIMEOUT_S, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


def git_state() -> dict[str, Any]:
    """The source checkout's commit and whether tracked files differ from it (``dirty``);
    both None when the package does not run from a git checkout."""
    commit = _git("rev-parse", "HEAD")
    if commit is None:
        return {"commit": None, "dirty": None}
    status = _git("status", "--porcelain", "--untracked-files=no")
    return {"commit": commit, "dirty": None if status is None else bool(status)}


def jsonable(value: Any) -> Any:
    """Dataclasses as dicts, tuples as lists, paths and other objects as strings."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        value = dataclasses.asdict(value)
    return json.loads(json.dumps(value, default=str))


def command_line() -> str:
    """This process's command line, as a shell would take it."""
    return shlex.join([Path(sys.executable).name, *sys.argv])


def run_provenance(configs: dict[str, Any] | None = None, command: str | None = None
                   ) -> dict[str, Any]:
    """The provenance block of ``run.json``; ``configs``: name -> resolved config (dataclass
    or mapping), e.g. ``{"env": ScenarioConfig, "trial": TrialConfig, ...}``."""
    return {
        "command": command or command_line(),
        "cwd": os.getcwd(),
        "started_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "host": platform.node(),
        "platform": platform.platform(),
        "git": git_state(),
        "versions": package_versions(),
        "configs": {name: jsonable(cfg) for name, cfg in (configs or {}).items()},
    }
