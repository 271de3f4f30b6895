"""Closed-form checks of the analytic road: arcs, clothoids (Fresnel), grade, bank, (s, t)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from road_builders import two_lane_road
from scipy.special import fresnel

from mjdrive.world.planview import Segment
from mjdrive.world.profiles import elevation_from_grades, piecewise_linear
from mjdrive.world.road import Road
from mjdrive.world.road_file import load_road


def _road(segments, **kw) -> Road:
    return two_lane_road(segments, **kw)


def _flat(segments) -> Road:
    from mjdrive.world.profiles import CubicProfile

    return _road(segments, elevation=CubicProfile.zero(), superelevation=CubicProfile.zero())


def test_arc_positions_and_headings_match_circle():
    r = _flat([Segment("arc", 800.0, 1 / 400, 1 / 400)])
    s = np.array([0.0, 100.0, 400.0 * math.pi / 2, 700.0])
    p = r.point(s)
    phi = s / 400.0
    np.testing.assert_allclose(p.x_m, 400.0 * np.sin(phi), atol=1e-9)
    np.testing.assert_allclose(p.y_m, 400.0 * (1 - np.cos(phi)), atol=1e-9)
    np.testing.assert_allclose(p.heading_rad, phi, atol=1e-12)


def test_clothoid_matches_fresnel_closed_form():
    length, k1 = 250.0, 1 / 300
    r = _flat([Segment("spiral", length, 0.0, k1)])
    a = math.sqrt(math.pi * length / k1)  # x = a C(s/a), y = a S(s/a) for theta = s^2 k1/(2L)
    s = np.linspace(0.0, length, 11)
    S, C = fresnel(s / a)
    p = r.point(s)
    np.testing.assert_allclose(p.x_m, a * C, atol=1e-9)
    np.testing.assert_allclose(p.y_m, a * S, atol=1e-9)
    np.testing.assert_allclose(p.heading_rad, s**2 * k1 / (2 * length), atol=1e-12)


def test_curvature_is_continuous_across_clothoids():
    r = load_road("lk-curve")
    for s_break in r.plan_view.curvature_breaks_m()[1:-1]:
        k = r.point(np.array([s_break - 1e-6, s_break + 1e-6])).curvature_1pm
        assert abs(k[1] - k[0]) < 1e-8
        h = r.point(np.array([s_break - 1e-6, s_break + 1e-6])).heading_rad
        assert abs(h[1] - h[0]) < 1e-8
    assert r.point(900.0).curvature_1pm == np.float64(0.002)


def test_grade_and_bank_at_stations():
    r = load_road("banked-curve")
    assert r.point(100.0).bank_rad == 0.0
    assert math.isclose(r.point(425.0).bank_rad, math.radians(-3.0), rel_tol=1e-12)
    assert math.isclose(r.point(1000.0).bank_rad, math.radians(-6.0), rel_tol=1e-12)
    # left curve, bank < 0: the left edge is lower than the right edge
    assert r.point(1000.0, 3.6).z_m < r.point(1000.0, -3.6).z_m
    g = _road(
        [Segment("line", 1000.0, 0.0, 0.0)],
        elevation=elevation_from_grades(
            stations_m=np.array([0.0, 200.0, 600.0]), grades=np.array([0.0, 0.04, 0.04])
        ),
        superelevation=piecewise_linear(
            stations_m=np.array([0.0, 1.0]), values=np.array([0.0, 0.0])
        ),
    )
    assert math.isclose(g.point(400.0).grade_rad, math.atan(0.04), rel_tol=1e-12)
    assert math.isclose(g.point(100.0).grade_rad, math.atan(0.02), rel_tol=1e-12)
    assert math.isclose(g.point(200.0).z_m, 0.5 * 0.04 * 200.0, rel_tol=1e-12)
    assert g.point(400.0).normal[0] < 0  # uphill: the normal leans back


def test_normal_is_perpendicular_to_the_surface():
    r = load_road("public-road")
    s = 555.5 + 9.73 * np.arange(26)  # inside profile pieces (no kink within +-h)
    t = np.full_like(s, 5.0)
    p = r.point(s, t)
    f = r.frame(s, t)
    assert np.max(np.abs(np.sum(p.normal * f.d_ds, axis=-1))) < 1e-12
    assert np.max(np.abs(np.sum(p.normal * f.d_dt, axis=-1))) < 1e-12
    # finite-difference tangent agrees with the analytic derivative
    h = 1e-4
    fd = (r.frame(s + h, t).position - r.frame(s - h, t).position) / (2 * h)
    np.testing.assert_allclose(fd, f.d_ds, atol=1e-6)


@pytest.mark.slow
@settings(max_examples=60, deadline=None)
@given(s=st.floats(0.0, 11000.0), t=st.floats(-6.0, 6.0), guess=st.floats(-8.0, 8.0))
def test_project_round_trip_on_banked_curved_road(s, t, guess):
    r = load_road("public-road")
    p = r.point(s, t)
    f = r.project(p.x_m, p.y_m, s_guess=max(0.0, s + guess))
    assert abs(f.s_m - s) < 1e-6 and abs(f.t_m - t) < 1e-6


def test_project_without_guess_and_stays_local_with_guess():
    r = load_road("banked-curve")
    p = r.point(1200.0, -2.0)
    f = r.project(p.x_m, p.y_m)
    assert abs(f.s_m - 1200.0) < 1e-6 and abs(f.t_m + 2.0) < 1e-6
    f = r.project(p.x_m, p.y_m, s_guess=1190.0)
    assert abs(f.s_m - 1200.0) < 1e-6


def test_project_with_guess_does_not_jump_to_a_nearer_far_branch():
    """A hairpin: two straights 30 m apart. A point 16 m left of the first straight is nearer
    to the second one; warm-started near the first, the search must stay there."""
    r = _flat(
        [
            Segment("line", 50.0, 0.0, 0.0),
            Segment("arc", 15.0 * math.pi, 1 / 15, 1 / 15),
            Segment("line", 50.0, 0.0, 0.0),
        ]
    )
    p = r.point(20.0, 16.0)
    local = r.project(p.x_m, p.y_m, s_guess=22.0)
    assert abs(local.s_m - 20.0) < 1e-9 and abs(local.t_m - 16.0) < 1e-9
    nearest = r.project(p.x_m, p.y_m)  # no guess: the globally nearest branch
    assert nearest.s_m > 50.0 + 15.0 * math.pi and abs(nearest.t_m - 14.0) < 1e-9


def test_reference_frame_is_321_euler_of_heading_grade_bank():
    """R_z(psi) R_y(-grade) R_x(bank): the thesis's theta_r = -grade, phi_r = bank (eq. 2.22)."""
    r = load_road("public-road")
    s = 4600.0  # bank ramp on a graded curve
    p = r.point(s)
    f = r.frame(s, 0.0)
    psi, th, ph = p.heading_rad, -p.grade_rad, p.bank_rad
    rz = np.array([[np.cos(psi), -np.sin(psi), 0], [np.sin(psi), np.cos(psi), 0], [0, 0, 1]])
    ry = np.array([[np.cos(th), 0, np.sin(th)], [0, 1, 0], [-np.sin(th), 0, np.cos(th)]])
    rx = np.array([[1, 0, 0], [0, np.cos(ph), -np.sin(ph)], [0, np.sin(ph), np.cos(ph)]])
    rot = rz @ ry @ rx
    assert abs(p.grade_rad) > 0.005 and abs(p.bank_rad) > 0.01
    np.testing.assert_allclose(f.d_ds / np.linalg.norm(f.d_ds), rot[:, 0], atol=1e-12)
    np.testing.assert_allclose(f.d_dt, rot[:, 1], atol=1e-12)
    np.testing.assert_allclose(p.normal, rot[:, 2], atol=1e-12)


@pytest.mark.parametrize(
    "road",
    [
        pytest.param(lambda: load_road("public-road"), id="public-road"),
        pytest.param(lambda: _xodr("jolengatan.xodr"), id="jolengatan-paramPoly3"),
        pytest.param(lambda: _xodr("speedway.xodr"), id="speedway"),
    ],
)
def test_curvature_alone_equals_evaluate(road):
    """`PlanView.curvature` (the camera's preview) is `evaluate`'s curvature, bit for bit, on
    lines, clothoids and the curve objects of paramPoly3/poly3 records, and beyond the ends."""
    pv = road().plan_view
    s = np.concatenate(
        [[-5.0], np.random.default_rng(3).uniform(0, pv.length_m, 400), [pv.length_m + 5]]
    )
    assert np.array_equal(pv.curvature(s), np.asarray(pv.evaluate(s).curvature_1pm, dtype=float))


def _xodr(name: str):
    from pathlib import Path

    from mjdrive.world.opendrive import load_opendrive

    return load_opendrive(Path(__file__).resolve().parents[1] / "data" / "roads" / name)
