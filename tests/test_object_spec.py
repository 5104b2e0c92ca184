"""ObjectSpec attaches to an MjSpec as a free body with the stated mass and friction."""

import mujoco
import numpy as np
import pytest

from shapegrasp_env.sim.object_spec import GeomSpec, ObjectSpec, add_object


def test_mass_is_shared_by_volume_and_friction_applied() -> None:
    obj = ObjectSpec(
        "dumbbell",
        (GeomSpec("sphere", (0.02,)), GeomSpec("sphere", (0.04,), pos=(0.0, 0.0, 0.1))),
        mass=0.9,
        friction=0.3,
    )
    spec = mujoco.MjSpec()
    name = add_object(spec, obj, (0.0, 0.0, 0.5))
    model = spec.compile()
    body = model.body(name).id
    assert model.body_mass[body] == pytest.approx(0.9)
    assert model.jnt_type[model.body_jntadr[body]] == mujoco.mjtJoint.mjJNT_FREE
    g0, g1 = model.geom(f"{name}/g0").id, model.geom(f"{name}/g1").id
    # The bigger sphere (8x the volume) pulls the centre of mass toward itself.
    assert model.body_ipos[body][2] == pytest.approx(0.1 * 8 / 9, rel=1e-6)
    np.testing.assert_allclose(model.geom_friction[[g0, g1], 0], 0.3)
    assert (model.geom_condim[[g0, g1]] == 6).all()  # rolling resistance against the table


def test_convex_mesh_geom_compiles() -> None:
    rng = np.random.default_rng(1)
    obj = ObjectSpec(
        "rock", (GeomSpec("mesh", vertices=rng.uniform(-0.03, 0.03, (40, 3))),), mass=0.2
    )
    spec = mujoco.MjSpec()
    add_object(spec, obj, (0.0, 0.0, 0.0))
    assert spec.compile().nmesh == 1


@pytest.mark.parametrize(
    "make",
    [
        lambda: GeomSpec("cone", (0.1,)),
        lambda: GeomSpec("sphere", (-0.1,)),
        lambda: GeomSpec("mesh"),
        lambda: ObjectSpec("x", (), 1.0),
        lambda: ObjectSpec("x", (GeomSpec("box", (0.1, 0.1, 0.1)),), 0.0),
    ],
)
def test_invalid_specs_are_rejected(make) -> None:
    with pytest.raises(ValueError):
        make()
