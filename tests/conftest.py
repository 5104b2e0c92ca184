"""Shared test helpers."""

from __future__ import annotations

import os

import pytest

# Whether the run itself asked for an OpenGL backend (the README's test command and CI set
# MUJOCO_GL=egl). Read here, before the GL test modules default it to egl for bare runs.
GL_REQUESTED = os.environ.get("MUJOCO_GL")


@pytest.fixture
def no_gl_context():
    """Call with the exception of a failed OpenGL render: a failure when the run asked for a
    backend (``MUJOCO_GL`` set), a skip on a bare ``pytest`` run on a machine without GL."""

    def handle(exc: Exception) -> None:
        if GL_REQUESTED:
            pytest.fail(f"MUJOCO_GL={GL_REQUESTED} but no OpenGL context could be made: {exc}")
        pytest.skip(f"no OpenGL context (run with MUJOCO_GL=egl): {exc}")

    return handle
