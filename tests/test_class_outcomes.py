"""``scripts/class_outcomes.py``: recorded trials grouped by the generated object's class,
shape and mass, each object rebuilt from its name by the generator."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from script_module import load_script

from shapegrasp_env.sim.generator import generate_object


def _module():
    return load_script("class_outcomes")


def _trials() -> dict[str, np.ndarray]:
    """A 40 g generated fruit (two sphere trials, one held), a 488 g generated box (box held,
    centroid slipped) and a mesh-folder object of unknown mass (one cylinder trial,
    no_contact)."""
    fruit, box = generate_object(3, 2).name, generate_object(3, 1).name
    rows = [(fruit, "sphere", True, ""), (fruit, "sphere", False, "dropped"),
            (box, "box", True, ""), (box, "centroid", False, "slipped"),
            ("blob012", "cylinder", False, "no_contact")]
    return {"object": np.array([r[0] for r in rows]), "strategy": np.array([r[1] for r in rows]),
            "success": np.array([r[2] for r in rows]), "reason": np.array([r[3] for r in rows])}


def test_a_generated_name_gives_its_class_shape_and_mass() -> None:
    facts = _module().object_facts
    assert facts(generate_object(3, 2).name) == ("round", "fruit",
                                                 pytest.approx(generate_object(3, 2).mass))
    # a material with an underscore ("metal_can") is not part of the shape
    assert facts(generate_object(3, 7).name)[:2] == ("box", "cylinder")
    from shapegrasp_env.sim.objects import get_object

    assert facts("soda_can") == ("other", "soda_can", pytest.approx(get_object("soda_can").mass))
    assert facts("blob012") == ("other", "blob012", None)  # a mesh folder's: no known mass
    with pytest.raises(ValueError, match="another generator version"):
        facts("gen3_0001_box_box_wood")  # the generator builds a cardboard box there


def test_trials_are_grouped_by_class_shape_strategy_and_mass() -> None:
    result = _module().class_outcomes(_trials(), min_trials=0)
    assert result["trials"] == 5
    round_row = result["by_class"]["round"]
    assert (round_row["all"]["trials"], round_row["all"]["held_rate"]) == (2, 0.5)
    assert round_row["sphere"]["failures"] == {"dropped": 1}
    assert round_row["box"] == {"trials": 0, "held_rate": None, "failures": {}}
    assert result["by_class"]["box"]["centroid"]["failures"] == {"slipped": 1}
    assert result["by_class"]["other"]["cylinder"]["held_rate"] == 0.0
    assert set(result["by_shape"]) == {"round fruit", "box box", "blob012"}  # others by name
    # mass bins count the descriptor strategies only (the centroid trial is left out) and
    # no object without a known mass (the mesh one)
    bins = [(row["from_kg"], row["trials"], row["held_rate"]) for row in result["by_mass"]]
    assert bins == [(0.0, 0, None), (0.03, 2, 0.5), (0.1, 0, None), (0.3, 1, 1.0)]
    few = _module().class_outcomes(_trials(), min_trials=2)
    assert set(few["by_shape"]) == {"round fruit", "box box"}  # one trial only: left out


def test_a_folder_that_is_no_collection_is_a_one_line_error(tmp_path: Path, capsys) -> None:
    assert _module().main([str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and err.count("\n") == 1
