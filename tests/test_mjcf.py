"""The sedan MJCF: committed files match the generator; scenes compile and step cleanly."""

import math

import mujoco
import numpy as np
import pytest

from mjdrive.models.params import GRAVITY_MPS2, load_vehicle
from mjdrive.models.sedan_mjcf import (
    MODEL_DIR,
    build_sedan,
    corner_geometry,
    scene_xml,
    sedan_xml,
    slide_tilt_rad,
)


@pytest.fixture(scope="module")
def params():
    return load_vehicle("sedan")


def test_committed_model_files_equal_the_generator_output(params):
    assert (MODEL_DIR / "sedan.xml").read_text() == sedan_xml(params), (
        "models/sedan/sedan.xml is stale: run `python -m models.sedan_mjcf`"
    )
    assert (MODEL_DIR / "scene.xml").read_text() == scene_xml()


@pytest.mark.parametrize("scene", sorted(MODEL_DIR.glob("scene*.xml")), ids=lambda p: p.name)
def test_every_scene_compiles_and_steps_without_warnings(scene, params):
    model = mujoco.MjModel.from_xml_path(str(scene))
    data = mujoco.MjData(model)
    for _ in range(1000):
        mujoco.mj_step(model, data)
    assert not data.warning.number.any(), "MuJoCo warnings while stepping"
    assert np.all(np.isfinite(data.qpos))
    assert data.ncon == 4  # four wheels on the floor, nothing else touches
    assert abs(data.qpos[2]) < 1e-3  # settles at the static ride height


def test_mass_properties_and_static_loads(params):
    model = mujoco.MjModel.from_xml_string(sedan_xml(params))
    assert model.body_mass.sum() == pytest.approx(params.chassis.mass_kg)
    corners = corner_geometry(params)
    total = sum(k.static_load_n for k in corners)
    assert total == pytest.approx(params.chassis.mass_kg * GRAVITY_MPS2)
    front = corners[0].static_load_n + corners[1].static_load_n
    assert front / total == pytest.approx(
        params.chassis.cg_to_rear_axle_m / params.chassis.wheelbase_m
    )


def test_slide_axes_realise_the_roll_centre_height(params):
    """The line through the patch perpendicular to the slide meets the centre line at h_rc."""
    for corner in corner_geometry(params):
        gamma = slide_tilt_rad(params, front=corner.front)
        axis = np.array(corner.axis)
        perpendicular = np.array([0.0, -axis[2], axis[1]]) * np.sign(corner.y_m)
        lam = -corner.y_m / perpendicular[1]
        height = lam * perpendicular[2]
        assert height == pytest.approx(params.chassis.roll_centre_height_m)
        assert math.isclose(np.linalg.norm(axis), 1.0) and gamma > 0.0


def test_tire_contacts_are_frictionless(params):
    root = build_sedan(params)
    root.worldbody.add("geom", type="plane", size=(0, 0, 1), contype=1, conaffinity=1, condim=3)
    model = mujoco.MjModel.from_xml_string(root.to_xml_string())
    data = mujoco.MjData(model)
    for _ in range(50):
        mujoco.mj_step(model, data)
    assert data.ncon == 4 and np.all(data.contact.dim[: data.ncon] == 1)


def test_model_wheel_order_is_the_bus_wheel_order() -> None:
    from mjdrive.models import sedan_mjcf
    from mjdrive.vehicle import bus

    assert sedan_mjcf.WHEEL_ORDER == bus.WHEEL_ORDER
