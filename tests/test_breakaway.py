"""Premature breakaway (shapegrasp_env.evaluation.breakaway): the detail on hand-made contact
logs, the summary's counts, and in physics: a breakaway torque at the free-motion load stops
every finger with no contact, the default one only on the object."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from shapegrasp_env.evaluation import breakaway, probe
from shapegrasp_env.evaluation.findings import best_slot
from shapegrasp_env.sim.hand import HandConfig


def _log(n: int = 5) -> dict[str, np.ndarray]:
    t = np.arange(n) * 0.01
    z = np.zeros((n, 3), dtype=bool)
    return {"t": t, "inner_obj": z.copy(), "outer_obj": z.copy(), "inner_env": z.copy(),
            "outer_env": z.copy(), "inner_force": np.tile(np.linspace(0.0, 1.0, n)[:, None],
                                                          (1, 3)),
            "inner_q": np.tile(np.linspace(0.0, 1.0, n)[:, None], (1, 3))}


def test_breakaway_on_the_object_is_not_premature_elsewhere_it_is() -> None:
    log = _log()
    log["inner_obj"][2:, 0] = True  # f1's inner link on the object from 0.02 s
    log["outer_env"][3, 1] = True  # f2's tip on the table at 0.03 s, never on the object
    log["outer_obj"][4, 2] = True  # f3 touches the object only after its breakaway at 0.02 s
    fingers = breakaway.classify_breakaways({"f1": 0.02, "f2": 0.03, "f3": 0.02}, log)
    assert fingers["f1"]["premature"] is False and fingers["f1"]["touching"] == "object"
    assert fingers["f2"]["premature"] is True and fingers["f2"]["touching"] == "environment"
    assert fingers["f3"]["premature"] is True and fingers["f3"]["touching"] == "nothing"
    assert fingers["f2"]["inner_force"] == pytest.approx(0.75)
    assert fingers["f2"]["force_step"] == pytest.approx(0.25)
    assert breakaway.premature_count(fingers) == 2
    # f3's inner joint at its stop (1.0 rad at 0.04 s): touching the object there counts as
    # the object; touching nothing there, it closed fully and missed: not premature
    at_stop = breakaway.classify_breakaways({"f1": None, "f2": None, "f3": 0.04}, log,
                                            inner_limit=1.0)
    assert at_stop["f3"]["touching"] == "object"  # it touches the ball then: not premature
    log["outer_obj"][4, 2] = False
    at_stop = breakaway.classify_breakaways({"f1": None, "f2": None, "f3": 0.04}, log,
                                            inner_limit=1.0)
    assert at_stop["f3"] == {**at_stop["f3"], "touching": "joint_limit", "premature": False}
    short = breakaway.classify_breakaways({"f1": None, "f2": None, "f3": 0.02}, log,
                                          inner_limit=1.0)
    assert short["f3"]["touching"] == "nothing" and short["f3"]["premature"]


def test_no_breakaway_is_not_premature_and_a_time_before_the_log_is_an_error() -> None:
    log = _log()
    fingers = breakaway.classify_breakaways({"f1": None, "f2": None, "f3": None}, log)
    assert breakaway.premature_count(fingers) == 0
    assert not any(v["broke_away"] for v in fingers.values())
    with pytest.raises(ValueError, match="f1 broke away"):
        breakaway.classify_breakaways({"f1": -0.01, "f2": None, "f3": None}, log)


def _record(preshape: str, torque: float, success: bool, premature: int) -> dict:
    fingers = {f: {"broke_away": True, "premature": i < premature,
                   "touching": "nothing" if i < premature else "object",
                   "inner_force": 1.2 * torque, "force_step": 0.1}
               for i, f in enumerate(("f1", "f2", "f3"))}
    return {"preshape": preshape, "torque": torque, "success": success, "fingers": fingers,
            "premature_fingers": premature}


def test_summary_counts_rates_and_the_firing_force() -> None:
    records = [_record("spherical", 0.1, False, 3), _record("spherical", 0.1, True, 0),
               _record("spherical", 0.8, True, 0), _record("cylindrical", 0.1, True, 1),
               {"object": "x", "skipped": "no pre-grasp of the strategy"}]
    s = breakaway.summarize(records)
    cell = s["cells"]["spherical"]["0.1"]
    assert (cell["trials"], cell["premature"], cell["successes"]) == (2, 1, 1)
    assert cell["premature_rate"] == 0.5
    assert cell["success_rate_premature"] == 0.0 and cell["success_rate_clean"] == 1.0
    assert cell["touching"] == {"object": 3, "environment": 0, "joint_limit": 0, "nothing": 3}
    assert cell["fired_at_min"] == cell["fired_at_max"] == pytest.approx(0.12)
    assert s["cells"]["cylindrical"]["0.1"]["premature_fingers"] == 1
    assert s["skipped"] == 1 and s["trials"] == 4
    assert s["firing"]["force_over_threshold_median"] == pytest.approx(1.2)


def test_torques_must_be_positive() -> None:
    with pytest.raises(ValueError, match="positive"):
        breakaway.run_experiment(None, [], torques=(0.8, 0.0))


def test_low_breakaway_torque_stops_fingers_with_no_contact() -> None:
    """At 0.05 N m (the free-motion load) every finger breaks away off the ball; at the
    default 0.8 N m the ball grasp holds, each finger broke away on the ball or the table."""
    env = gym.make("shapegrasp_env:ShapeGrasp-Table-v0", fast=True, hold_s=0.5)
    try:
        obs, _ = env.reset(seed=0, options={"object": "tennis_ball", "placement": "upright"})
        slot = best_slot(np.asarray(obs["candidates"]), "sphere",
                         env.unwrapped.config.slots_per_strategy)
        assert slot is not None
        snap = probe.snapshot(env)
        low = breakaway.hand_placed_trial(env, slot, "spherical", 0.05)
        probe.restore(env, snap)
        default = breakaway.hand_placed_trial(env, slot, "spherical", 0.8)
        restored = env.unwrapped._scene.config.hand.breakaway_torque
    finally:
        env.close()
    assert low["premature_fingers"] == 3
    assert {v["touching"] for v in low["fingers"].values()} <= {"nothing", "environment"}
    assert not low["success"]
    # at the default the grasp holds and fewer fingers break away off the ball; since the
    # guarded approach (the hand rests on the table when closing starts) finger 3 may break
    # away on the table: the paper's premature breakaway, now seen at the default too
    assert default["success"]
    assert default["premature_fingers"] < low["premature_fingers"]
    assert all(v["touching"] != "nothing" for v in default["fingers"].values())
    assert restored == HandConfig().breakaway_torque  # the override was for the trial only
