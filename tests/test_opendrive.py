"""The esmini OpenDRIVE files with a vertical and lateral profile: geometry, elevation and the
superelevation sign (networks, paramPoly3 and lanes: tests/test_opendrive_network.py)."""

import math
from pathlib import Path

import numpy as np
import pytest

from mjdrive.world.road_file import RoadFileError, load_road

DATA = Path(__file__).resolve().parents[1] / "data" / "roads"
FILES = sorted(DATA.glob("*.xodr"))


PROFILE_FILES = [
    DATA / f"{n}.xodr"
    for n in (
        "crest-curve",
        "curves_elevation",
        "slope_up_leaning_right",
        "straight_500_superelevation_elevation",
        "straight_500_superelevation_elevation_curve",
    )
]


def test_all_five_profile_files_load():
    assert set(PROFILE_FILES) <= set(FILES)
    for f in PROFILE_FILES:
        r = load_road(f)
        assert r.length_m > 0 and r.lane_count >= 1


def test_superelevation_sign_left_edge_higher():
    # slope_up_leaning_right: superelevation 0.4 rad, "leaning right" = falls to the right
    r = load_road(DATA / "slope_up_leaning_right.xodr")
    p = r.point(25.0)
    assert p.bank_rad == pytest.approx(0.4)
    left, right = r.point(25.0, 3.0), r.point(25.0, -3.0)
    # e_t = cross-section axis rotated by the bank about the (graded) tangent
    expected = 6.0 * math.cos(math.atan(0.1)) * math.sin(0.4)
    assert left.z_m - right.z_m == pytest.approx(expected, rel=1e-12)
    assert p.grade_rad == pytest.approx(math.atan(0.1))
    assert r.point(25.0).z_m == pytest.approx(2.5)


def test_superelevation_and_elevation_profiles_reproduced():
    r = load_road(DATA / "straight_500_superelevation_elevation_curve.xodr")
    assert r.point(150.0).bank_rad == pytest.approx(0.5)
    assert r.point(100.0).bank_rad == pytest.approx(0.5 * 0.5)  # cubic midpoint of the ramp
    assert r.point(350.0).z_m == pytest.approx(20.0)
    assert r.point(350.0).grade_rad == pytest.approx(0.0, abs=1e-12)
    assert r.point(250.0, 0).curvature_1pm == pytest.approx(0.01)


def test_geometry_start_poses_agree_with_integrated_ends():
    """Each record's stated start pose matches where our integration of the previous ends."""
    r = load_road(DATA / "curves_elevation.xodr")
    pv = r.plan_view
    for seg, s0 in zip(pv.segments[1:], pv.segment_starts_m[1:], strict=True):
        before = pv.evaluate(s0 - 1e-9)
        assert math.hypot(before.x_m - seg.x_m, before.y_m - seg.y_m) < 1e-4
        assert abs(float(before.heading_rad) - seg.heading_rad) < 1e-9
    r2 = load_road(DATA / "crest-curve.xodr")
    assert r2.point(400.0).curvature_1pm == pytest.approx(-0.02)
    assert r2.point(270.0).z_m == pytest.approx(6.0)
    assert np.isclose(r2.lane_width_m, 3.2)


def test_unsupported_geometry_rejected(tmp_path):
    text = (DATA / "slope_up_leaning_right.xodr").read_text()
    bad = tmp_path / "bad.xodr"
    bad.write_text(text.replace('<arc curvature="0.0"/>', '<clothoid2 a="0"/>'))
    with pytest.raises(RoadFileError, match="bad.xodr.*unsupported <clothoid2>"):
        load_road(bad)
    bad.write_text(text.replace('<arc curvature="0.0"/>', '<paramPoly3 aU="0"/>'))
    with pytest.raises(RoadFileError, match="bad.xodr.*paramPoly3.*missing attribute 'bU'"):
        load_road(bad)
