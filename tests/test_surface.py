"""The MuJoCo road surface against the analytic road: height/normal bounds and seam smoothness."""

import math

import mujoco
import numpy as np
import pytest
from dm_control import mjcf

from mjdrive.vehicle.surface_probe import measure_surface_error
from mjdrive.world.planview import PlanView, Segment
from mjdrive.world.profiles import CubicProfile
from mjdrive.world.road import Road
from mjdrive.world.road_file import load_road
from mjdrive.world.surface import add_road_surface


def _compile(root):
    return mjcf.Physics.from_mjcf_model(root).model.ptr


@pytest.mark.slow
def test_banked_transition_and_arc_within_bounds():
    road = load_road("banked-curve")
    root = mjcf.RootElement()
    info = add_road_surface(root, road, s_range=(280.0, 520.0))
    assert info.max_height_error_m <= 0.002
    assert info.max_normal_error_rad <= math.radians(0.05)
    model = _compile(root)
    lo, hi = road.drivable_t_m
    # samples off the piece edges (on an edge the ray may report a neighbouring skirt's normal)
    err = measure_surface_error(
        model,
        mujoco.MjData(model),
        road,
        s_m=np.arange(281.37, 519.0, 0.7),
        t_m=np.linspace(lo + 0.013, hi - 0.013, 13) + 0.0371,
    )
    assert err.missed_count == 0
    assert err.max_height_error_m < 0.002
    assert err.max_normal_error_rad < math.radians(0.05)


@pytest.mark.slow
def test_sphere_sees_no_seam_spike_on_flat_straight():
    road = Road(
        name="flat-1km",
        plan_view=PlanView([Segment("line", 1000.0, 0.0, 0.0)]),
        elevation=CubicProfile.zero(),
        superelevation=CubicProfile.zero(),
        lane_count=2,
        lane_width_m=3.6,
        right_edge_t_m=-3.6,
    )
    root = mjcf.RootElement()
    root.option.timestep = 0.001
    info = add_road_surface(root, road, markings=False)
    assert info.piece_count >= 40  # there are seams to cross
    radius = 0.3
    ball = root.worldbody.add("body", pos=[5.0, 1.8, radius])
    ball.add("freejoint")
    ball.add("geom", type="sphere", size=[radius], mass=20.0)
    model = _compile(root)
    data = mujoco.MjData(model)
    for _ in range(500):  # settle on the surface
        mujoco.mj_step(model, data)
    data.qvel[0], data.qvel[4] = 30.0, 30.0 / radius  # rolling without slip at 30 m/s
    az = []
    while data.qpos[0] < 980.0:
        mujoco.mj_step(model, data)
        az.append(data.qacc[2])
    az = np.array(az[20:])
    assert abs(data.qpos[2] - radius) < 0.002  # still on the road
    assert np.max(np.abs(az)) < 0.05 * 9.81


def test_markings_are_visual_only_and_flat_arcs_are_exact():
    road = load_road("lk-curve")  # flat and unbanked: every piece is exact
    root = mjcf.RootElement()
    info = add_road_surface(root, road)
    assert info.max_height_error_m < 1e-9 and info.max_normal_error_rad < 1e-6
    model = _compile(root)
    marks = [i for i in range(model.ngeom) if "marks" in model.geom(i).name]
    pieces = [i for i in range(model.ngeom) if "piece" in model.geom(i).name]
    assert len(marks) == info.marking_geom_count > 0 and len(pieces) == info.piece_count
    assert all(model.geom_contype[i] == 0 and model.geom_conaffinity[i] == 0 for i in marks)
    assert all(model.geom_group[i] == 2 for i in marks)
    assert all(model.geom_contype[i] == 1 for i in pieces)
    lo, hi = road.drivable_t_m
    err = measure_surface_error(
        model,
        mujoco.MjData(model),
        road,
        s_m=np.arange(3.1, 1430.0, 9.7),
        t_m=np.linspace(lo, hi, 7),
    )
    assert err.missed_count == 0 and err.max_height_error_m < 1e-5


def test_piece_budget_guard_names_the_remedy():
    from pathlib import Path

    import pytest

    from mjdrive.world.surface_mesh import tessellate

    xodr = Path(__file__).resolve().parents[1] / "data" / "roads"
    road = load_road(xodr / "straight_500_superelevation_elevation.xodr")  # 0.5 rad in 100 m
    with pytest.raises(ValueError, match="max_normal_error_rad"):
        tessellate(
            road,
            max_height_error_m=0.002,
            max_normal_error_rad=math.radians(0.05),
            s_range=(50.0, 150.0),
            max_pieces=2000,
        )
