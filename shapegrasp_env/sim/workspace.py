"""Named scratch arrays reused from call to call.

An image-sized float32 temporary (300 KB at 320 x 240) is above the allocator's mmap
threshold, so every fresh one costs page faults, more than the arithmetic done on it; the
sensor's per-frame passes write into these arrays instead.
"""

from __future__ import annotations

import numpy as np


class Workspace:
    """Arrays by (name, shape, dtype), made on first use and then handed out again."""

    def __init__(self) -> None:
        self._arrays: dict[tuple, np.ndarray] = {}

    def get(self, name: str, shape: int | tuple[int, ...], dtype=np.float32) -> np.ndarray:
        """The array ``name`` of this shape and dtype (contents: whatever was left in it)."""
        key = (name, shape if isinstance(shape, tuple) else (shape,), np.dtype(dtype))
        array = self._arrays.get(key)
        if array is None:
            array = self._arrays[key] = np.empty(key[1], dtype=key[2])
        return array
