"""The output-equivalence check for perception speed work (scripts/perception_equivalence.py)."""

import math
from pathlib import Path

import numpy as np
import pytest
from script_module import load_script

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "perception_equivalence.py"


@pytest.fixture(scope="module")
def equivalence():
    return load_script(SCRIPT.name)


@pytest.fixture(scope="module")
def frames(equivalence):
    return equivalence.synthetic_frames()[:3]  # 320x240, three viewpoints


def test_rerun_of_the_same_code_is_identical(equivalence, frames):
    before = equivalence.snapshot(frames)
    assert sum(len(d["pregrasps"]) for d in before) > 0
    assert equivalence.compare(frames, before) == []


def test_a_changed_detection_is_reported(equivalence, frames):
    before = equivalence.snapshot(frames)
    depth, intrinsics, T = frames[1]
    moved = [frames[0], (depth + np.float32(0.01), intrinsics, T), frames[2]]  # 1 cm farther
    changed = equivalence.compare(moved, before)
    assert [i for i, _ in changed] == [1]


def test_difference_of_nested_results(equivalence):
    diff = equivalence.difference
    assert diff({"a": [1, np.zeros(3)]}, {"a": [1, np.zeros(3)]}) == 0.0
    assert diff([0.5, np.array([1.0, 2.0])], [0.5, np.array([1.0, 2.5])]) == 0.5
    assert math.isinf(diff([np.zeros(3)], [np.zeros(4)]))  # shape
    assert math.isinf(diff([np.zeros(3)], [None]))  # an e_surface that vanished
    assert math.isinf(diff(("sphere",), ("cylinder",)))
    assert math.isinf(diff([1, 2], [1]))


def test_frame_count_mismatch_is_an_error(equivalence, frames):
    with pytest.raises(ValueError, match="snapshot has 3 frames"):
        equivalence.compare(frames[:2], equivalence.snapshot(frames))
