"""The compiled contact evaluator on crossfall, lateral shape, lane height and curve (poly3,
paramPoly3, offset-curve) roads: it agrees with `Road.frame` (height within 0.1 mm, normal
within 0.005 deg) at random points, and with the Python foot points next to kerbs."""

from __future__ import annotations

import ctypes
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from mjdrive.vehicle.plant_native import load_plant_library_or_none
from mjdrive.vehicle.wheel_contact import road_args
from mjdrive.world.opendrive import load_opendrive
from mjdrive.world.opendrive_network import OpenDriveIgnoredWarning
from mjdrive.world.road_pack import pack_road

DATA = Path(__file__).resolve().parents[1] / "data" / "roads"
SHAPE = (
    '<lateralProfile><shape s="0" t="-10" a="-0.2" b="0.02"/><shape s="0" t="0" a="0" '
    'b="-0.02"/><shape s="60" t="-10" a="-0.1" b="0.01"/><shape s="60" t="0" a="0" '
    'b="-0.01" c="0.001"/></lateralProfile>'
)


def _load(path, **route):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OpenDriveIgnoredWarning)
        return load_opendrive(path, **route)


def _shape_road(tmp_path):
    f = tmp_path / "shape.xodr"
    f.write_text(
        """<OpenDRIVE><header revMajor="1" revMinor="6"/>
<road id="1" length="120" junction="-1"><planView>
<geometry s="0" x="3" y="4" hdg="0.4" length="120"><paramPoly3 aU="0" bU="1" cU="0" dU="0"
 aV="0" bV="0" cV="0.004" dV="-0.00002" pRange="arcLength"/></geometry></planView>
<elevationProfile><elevation s="0" a="1" b="0.03" c="0.0001"/></elevationProfile>"""
        + SHAPE
        + """<lanes><laneSection s="0"><center><lane id="0" type="none"/></center>
<right><lane id="-1" type="driving"><width sOffset="0" a="3.5"/></lane></right>
</laneSection></lanes></road></OpenDRIVE>"""
    )
    return _load(f)


def test_compiled_frame_agrees_with_python_on_lateral_and_curve_roads(tmp_path):
    lib = load_plant_library_or_none()
    if lib is None:
        pytest.skip("no C compiler here: the Python placement is the only one")
    roads = [
        _load(DATA / "banked_network.xodr", route=["1", "2", "3"]),  # crossfall, reversal
        _load(DATA / "jolengatan.xodr"),  # paramPoly3
        _load(MERGE := DATA / "highway_example_with_merge_and_split.xodr", route=["8", "7", "1"]),
        _shape_road(tmp_path),  # shape records on a graded paramPoly3
        _town(),  # lane heights (0.12 m sidewalks), paramPoly3, an offset junction road
        _kerb_road(),  # lane heights: two records, a sloped widening lane, sections
    ]
    assert MERGE.exists()
    rng = np.random.default_rng(3)
    P, Ps, Pt = np.zeros(3), np.zeros(3), np.zeros(3)
    for road in roads:
        pk = pack_road(road)
        assert pk is not None, road.name
        args = road_args(pk)
        s = rng.uniform(0.0, road.length_m, 150)
        t = rng.uniform(-7.0, 7.0, 150)
        f = road.frame(s, t)
        n_py = np.cross(f.d_ds, f.d_dt)
        n_py /= np.linalg.norm(n_py, axis=-1, keepdims=True)
        for i in range(len(s)):
            lib.contact_frame(ctypes.byref(args), s[i], t[i], *(v.ctypes.data for v in (P, Ps, Pt)))
            n = np.cross(Ps, Pt)
            n /= np.linalg.norm(n)
            assert abs(P[2] - f.position[i, 2]) < 1e-4, (road.name, s[i], t[i])
            assert np.linalg.norm(P - f.position[i]) < 1e-4, (road.name, s[i], t[i])
            angle = math.degrees(math.acos(min(1.0, float(np.dot(n, n_py[i])))))
            assert angle < 0.005, (road.name, s[i], t[i], angle)


def _town():
    return _load(DATA / "fabriksgatan.xodr", start_road="2", lane=-1, goal_road="0")


def _kerb_road():
    """The synthetic road of `test_lane_height.py` (data/roads/README: kerb_road.xodr)."""
    return _load(DATA / "kerb_road.xodr")


def test_compiled_foot_points_meet_the_kerbs_as_python_does(tmp_path):
    """Wheel centres 0.3 m above the road in a band around the kerbs (lane -2 of the synthetic
    road, fabriksgatan's sidewalks): the C solver's contact point and normal (edge, wall or
    ground) are Python's."""
    from mjdrive.world.road_contact import foot_points

    lib = load_plant_library_or_none()
    if lib is None:
        pytest.skip("no C compiler here: the Python placement is the only one")
    rng = np.random.default_rng(5)
    for road, kerbs in ((_kerb_road(), (-3.5,)), (_town(), (-3.8, 3.8))):
        pk = pack_road(road)
        args = road_args(pk)
        s = rng.uniform(5.0, 75.0, 120)
        t = rng.choice(kerbs, 120) + rng.uniform(-0.6, 0.6, 120)
        if len(kerbs) == 1:  # and the station steps of the synthetic road (s = 50, 80 m)
            s[:40] = rng.choice([50.0, 80.0], 40) + rng.uniform(-0.5, 0.5, 40)
            t[:40] = rng.uniform(-5.5, -3.5, 40)
        p = road.point(s, t)
        c = np.stack([p.x_m, p.y_m, p.z_m + 0.3], axis=-1)
        fp = foot_points(road, c, s, t)
        on_edge = 0
        for i in range(len(s)):
            si, ti = ctypes.c_double(s[i]), ctypes.c_double(t[i])
            P, n = np.zeros(3), np.zeros(3)
            ci = np.ascontiguousarray(c[i])
            it = lib.contact_foot(
                ctypes.byref(args),
                ci.ctypes.data,
                ctypes.addressof(si),
                ctypes.addressof(ti),
                P.ctypes.data,
                n.ctypes.data,
            )
            assert it > 0
            np.testing.assert_allclose(P, fp.position[i], atol=1e-7)
            np.testing.assert_allclose(n, fp.normal[i], atol=1e-7)
            on_edge += abs(fp.normal[i][2]) < 0.999
        assert on_edge > 10  # the band does reach the kerbs' edges


def test_lane_height_roads_run_compiled():
    """fabriksgatan's route (lane heights) is packed for the compiled placement."""
    road = _town()
    assert road.lateral is not None and road.lateral.lane_heights is not None
    pk = pack_road(road)
    assert pk is not None and len(pk.lane_heights[0]) == 2  # roads 2 and 0 have sidewalks
