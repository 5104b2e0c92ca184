"""findings_report on hand-made probe records: the threshold table and curve, the tripod
base-plate classification, the friction table and the paired refinement counts."""

from __future__ import annotations

import pytest

from shapegrasp_env.evaluation import findings_report as fr


def _rec(obj: str, strategy: str, score: float | None, success: bool, reason: str | None = None,
         z: float = 0.5, viewpoint: int = 0, seed: int = 0, friction=None,
         approach_z: float = -1.0) -> dict:
    r = {"object": obj, "strategy": strategy, "best_score": score, "seed": seed,
         "options": {"object": obj, "viewpoint": viewpoint}, "friction": friction}
    if score is not None:
        r.update(success=success, reason=None if success else reason,
                 primitive={"center": [0.6, 0.1, z], "lowest_z": z - 0.01},
                 approach=[0.0, 0.0, approach_z], diagnosis={}, contacts={})
    return r


def test_threshold_table_counts_workcell_failures_apart_and_curve_goes_below_it() -> None:
    rows = [_rec("a", "box", 0.9, True), _rec("a", "box", 0.6, False, "unreachable"),
            _rec("b", "box", 0.7, False, "collision"), _rec("b", "box", 0.3, True),
            _rec("c", "box", None, False)]
    t = fr.predicted_table(rows, ["box"], threshold=0.5)["box"]
    assert (t["setups"], t["predicted"], t["successes"], t["kinematic_failures"]) == (5, 3, 1, 2)
    assert t["success_given_predicted"] == pytest.approx(1 / 3)
    assert t["success_given_predicted_and_reached"] == 1.0
    curve = {c["threshold"]: c for c in fr.threshold_curve(rows, "box", [0.0, 0.5, 0.8])}
    assert (curve[0.0]["predicted"], curve[0.0]["successes"]) == (4, 2)  # below 0.5 measured
    assert (curve[0.8]["predicted"], curve[0.8]["successes"]) == (1, 1)


def test_tripod_kinematics_separates_base_plate_fits_from_the_object() -> None:
    rows = [_rec("a", "box", 0.6, False, "collision", z=0.02),
            _rec("a", "box", 0.6, False, "unreachable", z=0.02),
            _rec("b", "box", 0.8, True, z=0.55), _rec("b", "box", 0.8, False, "dropped", z=0.55)]
    rows[1]["diagnosis"] = {"unreachable": "pre-grasp"}
    k = fr.tripod_kinematics(rows, ["box"])["box"]
    assert (k["fitted_to_base_plate"], k["fitted_to_base_plate_successes"]) == (2, 0)
    assert k["fitted_to_base_plate_reasons"] == {"collision": 1, "unreachable": 1}
    assert (k["on_the_object"], k["on_the_object_successes"]) == (2, 1)
    assert k["unreachable_pose"] == {"pre-grasp": 1}


def test_friction_effect_follows_the_descriptor_choice_per_friction() -> None:
    rows = [_rec("globe", "sphere", 0.9, True, friction=None),
            _rec("globe", "box", 0.6, False, "slipped", friction=None),
            _rec("globe", "sphere", 0.9, False, "dropped", friction=0.01),
            _rec("globe", "box", 0.6, True, friction=0.01)]
    f = fr.friction_effect(rows)["globe"]
    assert f["default"]["descriptor_successes"] == 1
    assert f["0.01"]["descriptor_successes"] == 0  # the sphere scores higher: its trial counts
    assert f["0.01"]["descriptor_reasons"] == {"dropped": 1}
    assert f["0.01"]["sphere_top_down"] == 1


def test_paired_refinement_counts_discordant_set_ups() -> None:
    with_r = [_rec("a", "sphere", 0.9, True, seed=s, viewpoint=v) for s in range(2)
              for v in range(3)]
    without = [_rec("a", "sphere", 0.9, s == 0 and v == 0, "slipped", seed=s, viewpoint=v)
               for s in range(2) for v in range(3)]
    p = fr.paired_refinement(with_r, without, ["sphere"])
    assert p["sphere"]["pairs"] == 6 and p["sphere"]["only_with"] == 5
    assert p["sphere"]["only_without"] == 0
    assert p["sphere"]["mcnemar_p"] == pytest.approx(2 / 2**5)
