"""OpenDRIVE as real tools write it: paramPoly3/poly3, lane offsets and sections, routes."""

import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad

from mjdrive.world.opendrive import load_opendrive, route_road
from mjdrive.world.opendrive_network import OpenDriveIgnoredWarning, load_network
from mjdrive.world.road_file import RoadFileError, load_road

DATA = Path(__file__).resolve().parents[1] / "data" / "roads"
MERGE = DATA / "highway_example_with_merge_and_split.xodr"
TOWN = DATA / "fabriksgatan.xodr"


def _quiet(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OpenDriveIgnoredWarning)
        return load_network(path)


def test_every_file_loads():
    files = sorted(DATA.glob("*.xodr"))
    assert len(files) >= 13
    for f in files:
        net = _quiet(f)
        if len(net.roads) == 1:
            road = route_road(net)
            assert road.length_m > 0 and road.lanes is not None
    chain = route_road(_quiet(DATA / "consecutive_roads.xodr"), route=["0", "1", "2", "3"])
    assert chain.length_m == pytest.approx(
        sum(r.length_m for r in _quiet(DATA / "consecutive_roads.xodr").roads.values())
    )


def test_ignored_elements_named_in_one_warning():
    with pytest.warns(OpenDriveIgnoredWarning) as rec:
        load_network(TOWN)
    assert len(rec) == 1
    msg = str(rec[0].message)
    assert "fabriksgatan.xodr" in msg and "objects" in msg and "signals" in msg
    assert "height" not in msg.split(":")[-1]  # lane height is read (world/lane_height.py)


def _closed_form(g, p):
    u = sum(g[f"{c}U"] * p**i for i, c in enumerate("abcd"))
    v = sum(g[f"{c}V"] * p**i for i, c in enumerate("abcd"))
    h = g["hdg"]
    return g["x"] + math.cos(h) * u - math.sin(h) * v, g["y"] + math.sin(h) * u + math.cos(h) * v


def test_param_poly3_matches_its_closed_form():
    """jolengatan.xodr (pRange arcLength): position = closed form at p(s), s = arc length."""
    net = _quiet(DATA / "jolengatan.xodr")
    road = route_road(net)
    pv = road.plan_view
    checked = 0
    for seg, s0 in zip(pv.segments, pv.segment_starts_m, strict=True):
        c = seg.curve
        g = {f"{k}U": c.u[i] for i, k in enumerate("abcd")}
        g |= {f"{k}V": c.v[i] for i, k in enumerate("abcd")}
        g |= {"x": c.x0, "y": c.y0, "hdg": c.hdg}
        for frac in (0.0, 0.31, 0.77, 1.0):
            s = s0 + frac * seg.length_m * (1 - 1e-12)
            p = c.parameter(s - s0)
            x, y = _closed_form(g, p)
            pt = road.point(s)
            assert math.hypot(pt.x_m - x, pt.y_m - y) < 1e-9
            arc = quad(lambda q, c=c: float(c._speed(np.asarray(q))), 0.0, p, epsabs=1e-13)[0]
            assert arc / c.scale == pytest.approx(s - s0, abs=1e-9)
            du = c.u[1] + 2 * c.u[2] * p + 3 * c.u[3] * p * p
            dv = c.v[1] + 2 * c.v[2] * p + 3 * c.v[3] * p * p
            dh = (pt.heading_rad - c.hdg - math.atan2(dv, du) + math.pi) % (2 * math.pi) - math.pi
            assert abs(dh) < 1e-12
            checked += 1
        assert abs(c.scale - 1.0) < 1e-4  # the stated length is the arc length to 1e-4
    assert checked == 4 * 19


def _single_road(tmp_path, geometry: str, length: float) -> Path:
    f = tmp_path / "one.xodr"
    f.write_text(
        f"""<OpenDRIVE><header revMajor="1" revMinor="6"/>
<road id="1" length="{length}" junction="-1"><planView>
<geometry s="0" x="3" y="4" hdg="0.4" length="{length}">{geometry}</geometry></planView>
<lanes><laneSection s="0"><center><lane id="0" type="none"/></center>
<right><lane id="-1" type="driving"><width sOffset="0" a="3.5" b="0" c="0" d="0"/></lane></right>
</laneSection></lanes></road></OpenDRIVE>"""
    )
    return f


def test_param_poly3_normalized_and_poly3(tmp_path):
    coeffs = dict(aU=0, bU=40.0, cU=-3.0, dU=1.0, aV=0, bV=0.0, cV=6.0, dV=-2.0)
    attrs = " ".join(f'{k}="{v}"' for k, v in coeffs.items())
    # true arc length of p in [0, 1], so that the stated length is exact
    du = np.polynomial.Polynomial([40.0, -6.0, 3.0])
    dv = np.polynomial.Polynomial([0.0, 12.0, -6.0])
    length = quad(lambda p: math.hypot(du(p), dv(p)), 0, 1, epsabs=1e-14)[0]
    road = load_opendrive(
        _single_road(tmp_path, f'<paramPoly3 pRange="normalized" {attrs}/>', length)
    )
    g = coeffs | {"x": 3.0, "y": 4.0, "hdg": 0.4}
    end = road.point(length)
    x, y = _closed_form(g, 1.0)
    assert math.hypot(end.x_m - x, end.y_m - y) < 1e-9
    mid = road.plan_view.segments[0].curve.parameter(0.5 * length)
    x, y = _closed_form(g, mid)
    p = road.point(0.5 * length)
    assert math.hypot(p.x_m - x, p.y_m - y) < 1e-12
    # poly3: v = a + b u + c u^2 + d u^3 along u, ending where the arc length is the length
    road = load_opendrive(_single_road(tmp_path, '<poly3 a="0" b="0" c="0.002" d="-1e-5"/>', 80))
    c = road.plan_view.segments[0].curve
    arc = quad(lambda u: math.sqrt(1 + (0.004 * u - 3e-5 * u * u) ** 2), 0, c.p_end)[0]
    assert arc == pytest.approx(80.0, abs=1e-9)
    u = c.p_end
    x, y = _closed_form(
        {
            "aU": 0,
            "bU": 1,
            "cU": 0,
            "dU": 0,
            "aV": 0,
            "bV": 0,
            "cV": 0.002,
            "dV": -1e-5,
            "x": 3,
            "y": 4,
            "hdg": 0.4,
        },
        u,
    )
    assert math.hypot(road.point(80.0).x_m - x, road.point(80.0).y_m - y) < 1e-9


def test_lane_offset_and_width_polynomials_hand_computed():
    # lane_width_and_offset.xodr: laneOffset = s, lane -1 width = s: its centre is at t = s/2
    road = load_road(DATA / "lane_width_and_offset.xodr")
    for s in (1.0, 4.0, 7.5):
        tau, width, rid, lane = road.lanes.ego(s)
        assert (tau, width, rid, lane) == (pytest.approx(s / 2), pytest.approx(s), "4", -1)
        p = road.point(s, tau)
        x = 10 + s * math.cos(1) - 0.5 * s * math.sin(1)
        y = -10 + s * math.sin(1) + 0.5 * s * math.cos(1)
        assert math.hypot(p.x_m - x, p.y_m - y) < 1e-12
    # four_lanes_with_offset.xodr: laneOffset 5, shoulder 2, two 3 m driving lanes
    road = load_road(DATA / "four_lanes_with_offset.xodr")
    b = road.lanes.borders(50.0)
    assert b[-1] == (5.0, 3.0) and b[-2] == (3.0, 0.0) and b[-3] == (0.0, -3.0)
    assert road.lanes.ego(50.0)[:2] == (1.5, 3.0)  # lane -2: the first driving lane


def test_lane_sections_two_plus_one_follow_the_links():
    """two_plus_one.xodr: lane -1 becomes -2 where a lane opens inside it (s = 125-175 m); the
    laneOffset grows exactly as the new lane, so the ego lane's centre stays at t = -1.75."""
    road = load_road(DATA / "two_plus_one.xodr")
    ids = {road.lanes.ego(s)[3] for s in (10.0, 100.0)}
    assert ids == {-1}
    for s in (130.0, 150.0, 170.0, 250.0, 330.0, 370.0, 450.0):
        tau, width, _, _ = road.lanes.ego(s)
        assert tau == pytest.approx(-1.75, abs=1e-12) and width == pytest.approx(3.5)
    assert road.lanes.ego(150.0)[3] == -2 and road.lanes.ego(450.0)[3] == -1
    ds = 25.0  # at s = 150: laneOffset = lane -1 width = 0.0042 ds^2 - 5.6e-5 ds^3 = 1.75
    assert road.lanes.borders(150.0)[-1] == (pytest.approx(1.75), pytest.approx(0.0))
    assert 0.0042 * ds**2 - 5.6e-5 * ds**3 == pytest.approx(1.75)


def _continuity(road, joints):
    for s in joints:
        a, b = road.point(s - 1e-7), road.point(s + 1e-7)
        assert math.hypot(a.x_m - b.x_m, a.y_m - b.y_m) < 1e-3
        assert abs((a.heading_rad - b.heading_rad + math.pi) % (2 * math.pi) - math.pi) < 1e-4
        ca, cb = road.lanes.ego_centre_m(s - 1e-7), road.lanes.ego_centre_m(s + 1e-7)
        assert abs(ca - cb) < 1e-3
    # and sampled densely: no step anywhere (chord ~ station step)
    s = np.linspace(0.0, road.length_m, 4001)
    p = road.point(s)
    steps = np.hypot(np.diff(p.x_m), np.diff(p.y_m))
    assert np.max(np.abs(steps - np.diff(s))) < 2e-3


def test_merge_route_is_continuous_and_follows_lanes():
    road = route_road(_quiet(MERGE), route=["8", "7", "1", "3", "0"])
    pieces = road.lanes.pieces
    assert [p.step.road.road_id for p in pieces] == ["8", "7", "1", "3", "0"]
    assert [p.step.direction for p in pieces] == [-1, -1, -1, -1, -1]  # RHT: left lanes
    _continuity(road, [p.s0_m for p in pieces[1:]])
    on_ramp = pieces[2]
    assert [(sp.lane_id, sp.merge_into) for sp in on_ramp.step.spans] == [
        (3, None),
        (3, 2),
        (2, None),
    ]
    assert road.lanes.ego(pieces[-1].s0_m + 50.0)[3] == 2
    # the shortest route from the motorway's lane -1 to road 5 goes through junctions 1 and 2
    fwd = route_road(_quiet(MERGE), start_road="0", lane=-1, goal_road="5")
    assert [p.step.road.road_id for p in fwd.lanes.pieces] == ["0", "3", "1", "6", "5"]
    _continuity(fwd, [p.s0_m for p in fwd.lanes.pieces[1:]])
    with pytest.raises(RoadFileError, match="lane -4 does not exist"):
        route_road(_quiet(MERGE), start_road="0", lane=-4, goal_road="2")  # opens at s = 50 m
    exit_ = route_road(_quiet(MERGE), start_road="0", lane=-4, goal_road="2", start_station_m=60.0)
    assert [p.step.road.road_id for p in exit_.lanes.pieces] == ["0", "4", "2"]


def test_town_junction_route_is_continuous():
    net = _quiet(TOWN)
    for goal, via in (("0", "14"), ("1", "15"), ("3", "16")):
        road = route_road(net, start_road="2", lane=-1, goal_road=goal)
        assert [p.step.road.road_id for p in road.lanes.pieces] == ["2", via, goal]
        _continuity(road, [p.s0_m for p in road.lanes.pieces[1:]])
        assert road.lanes.pieces[1].offset_m == pytest.approx(1.75)  # laneOffset 1.75


def test_missing_link_and_wrong_way_refused():
    net = _quiet(MERGE)
    with pytest.raises(RoadFileError, match="road '8'.*road '1'"):
        route_road(net, route=["8", "1"])
    with pytest.raises(RoadFileError, match="no road with id"):
        route_road(net, route=["8", "99"])
    with pytest.raises(RoadFileError, match="other way"):
        route_road(net, route=["0", "3"], lane=1)
    with pytest.raises(RoadFileError, match="needs a route"):
        load_road(MERGE)


def test_discontinuous_joint_names_both_roads(tmp_path):
    text = MERGE.read_text().replace('x="246.3758385261654"', 'x="246.3858385261654"')
    bad = tmp_path / "gap.xodr"
    bad.write_text(text)
    with pytest.raises(RoadFileError, match="road '3' -> road '1'.*10.00 mm"):
        route_road(_quiet(bad), start_road="0", lane=-1, goal_road="1")


def test_reversed_road_is_the_same_curve():
    net = _quiet(MERGE)
    fwd = route_road(net, route=["0"], lane=-1)
    back = route_road(net, route=["0"], lane=1)
    s = np.linspace(0.0, fwd.length_m, 37)
    a, b = fwd.point(s, 1.0), back.point(fwd.length_m - s, -1.0)
    assert np.max(np.hypot(a.x_m - b.x_m, a.y_m - b.y_m)) < 1e-9
    assert np.allclose(b.curvature_1pm, -a.curvature_1pm, atol=1e-12)


BANKED = DATA / "banked_network.xodr"


def test_banked_network_file_is_what_its_script_writes(tmp_path):
    import importlib.util
    import xml.etree.ElementTree as ET

    spec = importlib.util.spec_from_file_location("mk", DATA / "make_banked_network.py")
    mk = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mk)
    out = tmp_path / "n.xodr"
    mk.build().write(out, encoding="utf-8", xml_declaration=True)
    assert ET.tostring(ET.parse(out).getroot()) == ET.tostring(ET.parse(BANKED).getroot())


def test_banked_network_profiles_continuous_across_links_and_reversal():
    road = load_road_quiet_route(BANKED, ["1", "2", "3"])
    assert [p.step.direction for p in road.lanes.pieces] == [1, -1, 1]
    for s in (400.0, 800.0):  # the two links; road 2 is driven against its s
        a, b = road.point(s - 1e-6, 2.0), road.point(s + 1e-6, 2.0)
        assert abs(a.z_m - b.z_m) < 1e-5 and abs(a.bank_rad - b.bank_rad) < 1e-6
        assert abs(a.grade_rad - b.grade_rad) < 1e-6
    # the route's profile as the script states it: z(600) = 3 + 0.03 * 300, bank -0.045 on the arc
    assert road.point(600.0).z_m == pytest.approx(12.0, abs=1e-9)
    assert road.point(450.0).bank_rad == pytest.approx(-0.045, abs=1e-12)
    assert road.point(575.0).bank_rad == pytest.approx(-0.0225, abs=1e-12)  # mid exit ramp


def load_road_quiet_route(path, route):
    return route_road(_quiet(path), route=route)


def test_crossfall_is_surface_geometry():
    """Crown 0.02 rad both sides on the straight: h = -|t| tan(0.02); on the banked arc the
    crown is gone. The normal is the exact surface normal (finite differences agree)."""
    road = load_road_quiet_route(BANKED, ["1", "2", "3"])
    for t in (-3.0, 2.5):
        dz = road.point(50.0, t).z_m - road.point(50.0, 0.0).z_m
        assert dz == pytest.approx(-abs(t) * math.tan(0.02), abs=1e-12)
    assert road.point(400.0, 3.0).z_m - road.point(400.0, 0.0).z_m == pytest.approx(
        3.0 * math.cos(math.atan(0.03)) * math.sin(-0.045), abs=1e-12
    )  # no crown: e_t only
    for s, t in ((175.0, 2.0), (625.0, -3.0), (1050.0, 1.5)):  # ramps of crown and bank
        h = 1e-5
        p = road.point(s, t)
        ds = np.subtract(
            *[(q.x_m, q.y_m, q.z_m) for q in (road.point(s + h, t), road.point(s - h, t))]
        ) / (2 * h)
        dt = np.subtract(
            *[(q.x_m, q.y_m, q.z_m) for q in (road.point(s, t + h), road.point(s, t - h))]
        ) / (2 * h)
        n = np.cross(ds, dt)
        assert np.degrees(np.arccos(np.dot(n / np.linalg.norm(n), p.normal))) < 1e-5
        f = road.project(p.x_m, p.y_m, s_guess=s + 3.0)
        assert (f.s_m, f.t_m) == (pytest.approx(s, abs=1e-9), pytest.approx(t, abs=1e-9))


@pytest.mark.slow
def test_crossfall_surface_mesh_within_tolerance():
    from mjdrive.world.surface_mesh import tessellate

    road = load_road_quiet_route(BANKED, ["1", "2", "3"])
    pieces = tessellate(
        road,
        max_height_error_m=0.002,
        max_normal_error_rad=math.radians(0.05),
        s_range=(120.0, 220.0),
    )
    assert pieces  # the crown's crease is a strip edge: the mesh meets the tolerances
    assert road.lateral_creases_t_m() == [0.0]


def test_speed_records_and_lane_ids():
    from mjdrive.scenarios.scenario_setup import road_speed_profile

    road = load_road_quiet_route(BANKED, ["1", "2", "3"])
    assert road.lanes.speed_records() == [
        (0.0, pytest.approx(100 / 3.6)),
        (400.0, pytest.approx(80 / 3.6)),
        (800.0, pytest.approx(90 / 3.6)),
    ]
    prof = road_speed_profile(road)
    assert prof[0] == [0.0, pytest.approx(100.0)] and prof[1] == [350.0, pytest.approx(100.0)]
    assert prof[-1] == [850.0, pytest.approx(90.0)]  # higher limits are taken after the record
    # OpenDRIVE ids: -1 is the first lane right of the reference line; road 2 is driven in 1
    assert [road.lanes.ego(s)[3] for s in (100.0, 600.0, 1000.0)] == [-1, 1, -1]
    assert road.lanes.ego(100.0)[0] == pytest.approx(-1.75)
    second = route_road(_quiet(BANKED), route=["1", "2", "3"], lane=-2)
    assert [second.lanes.ego(s)[3] for s in (100.0, 600.0, 1000.0)] == [-2, 2, -2]
    assert second.lanes.ego(600.0)[0] == pytest.approx(-5.25)


def test_camera_follows_the_true_lane_centre():
    """On lane_width_and_offset.xodr the lane centre moves by 0.5 m per metre: a car on that
    centre, aligned with it, sees zero offset and zero heading error."""
    from types import SimpleNamespace

    from mjdrive.scenarios.scenario_setup import ego_lane
    from mjdrive.vehicle.camera import CameraConfig, LaneCamera

    road = load_road(DATA / "two_plus_one.xodr")  # the ego lane -1 -> -2 -> -1, centre -1.75
    lane = ego_lane(road, -1, 100.0)
    cam = LaneCamera(
        road=road, lane=lane, config=CameraConfig().scaled(0.0), rng=np.random.default_rng(0)
    )
    for s in (140.0, 160.0, 340.0):
        truth = SimpleNamespace(
            lateral_offset_m=-1.75, station_m=s, speed_mps=20.0, heading_error_rad=0.0
        )
        out = cam.observe(time_s=s, truth=truth)
        assert abs(out.lateral_offset_m) < 1e-9 and abs(out.heading_error_rad) < 1e-6
        assert out.lane_width_m == pytest.approx(3.5)
    road = load_road(DATA / "lane_width_and_offset.xodr")
    lane = ego_lane(road, 0, 2.0)
    cam = LaneCamera(
        road=road, lane=lane, config=CameraConfig().scaled(0.0), rng=np.random.default_rng(0)
    )
    truth = SimpleNamespace(
        lateral_offset_m=2.5, station_m=5.0, speed_mps=1.0, heading_error_rad=math.atan(0.5)
    )
    out = cam.observe(time_s=0.0, truth=truth)
    assert abs(out.lateral_offset_m) < 1e-9 and abs(out.heading_error_rad) < 1e-6


def test_road_command_lists_networks_and_samples_routes(capsys, tmp_path):
    import json

    from mjdrive.scenarios.cli import main

    with warnings.catch_warnings():
        warnings.simplefilter("always", OpenDriveIgnoredWarning)
        assert main(["road", str(MERGE)]) == 0
    out = capsys.readouterr()
    assert "9 roads, 2 junctions" in out.out and "from road 8 via road 7" in out.out
    assert "not read (ignored): roadMark" in out.out
    assert "mjdrive: warning:" in out.err and "roadMark" in out.err
    target = tmp_path / "route.json"
    assert (
        main(["road", str(MERGE), "--route", "8,7,1,3,0", "--step", "25", "--json", str(target)])
        == 0
    )
    data = json.loads(target.read_text())
    assert data["length_m"] == pytest.approx(
        route_road(_quiet(MERGE), route=["8", "7", "1", "3", "0"]).length_m
    )
    first, last = data["samples"][0], data["samples"][-1]
    assert (first["road_id"], first["lane_id"]) == ("8", 1)
    assert (last["road_id"], last["lane_id"]) == ("0", 2)
    assert main(["road", str(MERGE), "--route", "8,1"]) == 2
    assert "road '8' has no link to road '1'" in capsys.readouterr().err


def test_route_keys_need_an_opendrive_file():
    from mjdrive.scenarios.config import ScenarioError, resolve_scenario
    from mjdrive.scenarios.scenario_setup import load_scenario_road

    sc = resolve_scenario("lk-curve", ['road.route=["1"]'])
    with pytest.raises(ScenarioError, match="road.route.*OpenDRIVE"):
        load_scenario_road(sc)
    sc = resolve_scenario("xodr-merge", ['road.route=["8", "1"]'])
    with pytest.raises(RoadFileError, match="road '8'.*road '1'"):
        load_scenario_road(sc)


@pytest.mark.slow
def test_banked_network_mujoco_surface_across_links_and_crown():
    """The compiled MuJoCo surface of the banked network over the crown removal (s = 150-200 m)
    and the reversed link at s = 400 m stays within 2 mm / 0.05 deg of the analytic surface."""
    import mujoco
    from dm_control import mjcf

    from mjdrive.vehicle.surface_probe import measure_surface_error
    from mjdrive.world.surface import add_road_surface

    road = load_road_quiet_route(BANKED, ["1", "2", "3"])
    lo, hi = road.drivable_t_m
    for s_range in ((140.0, 210.0), (380.0, 420.0)):
        root = mjcf.RootElement()
        info = add_road_surface(root, road, s_range=s_range)
        assert info.max_height_error_m <= 0.002
        assert info.max_normal_error_rad <= math.radians(0.05)
        model = mjcf.Physics.from_mjcf_model(root).model.ptr
        err = measure_surface_error(
            model,
            mujoco.MjData(model),
            road,
            s_m=np.arange(s_range[0] + 1.37, s_range[1] - 1.0, 0.7),
            t_m=np.linspace(lo + 0.013, hi - 0.013, 13) + 0.0371,
        )
        assert err.missed_count == 0
        assert err.max_height_error_m < 0.002
        assert err.max_normal_error_rad < math.radians(0.05)


def test_left_hand_traffic_drives_the_left_lanes(tmp_path):
    lht = tmp_path / "lht.xodr"
    lht.write_text(BANKED.read_text().replace('rule="RHT"', 'rule="LHT"'))
    road = route_road(_quiet(lht), route=["1", "2", "3"])
    assert [road.lanes.ego(s)[3] for s in (100.0, 600.0, 1000.0)] == [1, -1, 1]
    assert road.lanes.ego(100.0)[0] == pytest.approx(1.75)  # left of the reference line
    with pytest.raises(RoadFileError, match="other way"):
        route_road(_quiet(lht), route=["1", "2", "3"], lane=-1)


def test_lateral_shape_is_surface_geometry(tmp_path):
    """A crown written as `shape` records (slope 0.02 at s = 0, 0.01 at s = 100, linear in s
    between): h at (50, 5) = -0.075 m by hand; the normal is the surface's."""
    f = _single_road(tmp_path, "<line/>", 100.0)
    shapes = (
        '<lateralProfile><shape s="0" t="-10" a="-0.2" b="0.02"/><shape s="0" t="0" a="0" '
        'b="-0.02"/><shape s="100" t="-10" a="-0.1" b="0.01"/><shape s="100" t="0" a="0" '
        'b="-0.01"/></lateralProfile>'
    )
    f.write_text(f.read_text().replace("</planView>", "</planView>" + shapes))
    road = load_opendrive(f)
    assert road.lateral_creases_t_m() == [-10.0, 0.0]
    assert road.point(50.0, 5.0).z_m == pytest.approx(-0.075, abs=1e-12)
    assert road.point(50.0, -5.0).z_m == pytest.approx(-0.075, abs=1e-12)
    assert road.point(0.0, 3.0).z_m == pytest.approx(-0.06, abs=1e-12)
    h = 1e-5
    for s, t in ((30.0, 2.0), (70.0, -4.0)):
        ds = (road.frame(s + h, t).position - road.frame(s - h, t).position) / (2 * h)
        dt = (road.frame(s, t + h).position - road.frame(s, t - h).position) / (2 * h)
        n = np.cross(ds, dt)
        assert np.degrees(np.arccos(np.dot(n / np.linalg.norm(n), road.point(s, t).normal))) < 1e-5
