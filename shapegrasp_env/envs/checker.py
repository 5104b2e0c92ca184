"""Gymnasium's passive env checker, made to survive a ``reset()`` or ``step()`` that raises.

``gymnasium.wrappers.PassiveEnvChecker`` checks the first ``reset()`` and the first ``step()``,
and compares their data. It marks a call as checked before making it, so when that first
``reset()`` raises (an object that cannot be placed, a bad option) it has no reset data, and
every later ``step()`` fails in the checker with ``TypeError: cannot unpack non-iterable
NoneType`` although the env recovered (Gymnasium 1.4). ``ShapeGraspEnvChecker`` is the same
checker, except that a call that raised counts as not checked: the next one is checked instead.

The ShapeGrasp ids are registered with it in place of Gymnasium's (``disable_env_checker=True``
plus this wrapper in ``additional_wrappers``), so ``gym.make(id)`` checks the env as usual.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
from gymnasium.envs.registration import EnvSpec
from gymnasium.wrappers import PassiveEnvChecker


class ShapeGraspEnvChecker(PassiveEnvChecker):
    """``PassiveEnvChecker`` whose first-call checks are retried after a call that raised."""

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        first = not self.checked_reset
        try:
            return super().reset(seed=seed, options=options)
        except BaseException:
            if first:
                self.checked_reset = False
            raise

    def step(self, action: Any):
        first = not self.checked_step
        try:
            return super().step(action)
        except BaseException:
            if first:
                self.checked_step = False
            raise

    @property
    def spec(self) -> EnvSpec | None:
        """The env's spec with this wrapper in ``additional_wrappers``, so that
        ``gym.make(env.spec)`` makes it again (Gymnasium's checker would put itself instead)."""
        return gym.Wrapper.spec.fget(self)
