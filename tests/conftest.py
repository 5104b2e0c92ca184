"""Shared test helpers."""

from __future__ import annotations

import os

import pytest

# Whether the run itself asked for an OpenGL backend (the README's test command and CI set
# MUJOCO_GL=egl). Read here, before the GL test modules default it to egl for bare runs.
GL_REQUESTED = os.environ.get("MUJOCO_GL")


@pytest.fixture
def no_gl_context():
    """Call with the exception of a failed OpenGL render: the test fails, saying which
    backend was asked for (``MUJOCO_GL``) or that none was (the renderer checks need one:
    a run without it would test nothing)."""

    def handle(exc: Exception) -> None:
        if GL_REQUESTED:
            pytest.fail(f"MUJOCO_GL={GL_REQUESTED} but no OpenGL context could be made: {exc}")
        pytest.fail(f"no OpenGL context (MUJOCO_GL unset; run with MUJOCO_GL=egl): {exc}")

    return handle
