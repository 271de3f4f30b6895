"""Consistency checks of an OpenDRIVE road that `world.opendrive` applies while reading it.

ASAM OpenDRIVE 1.6 sec. 7.3 and 8: a road's planView geometries follow one another without
gaps, each `<geometry s=...>` is the sum of the lengths before it, `<road length=...>` is the
sum of all of them, and lane ids are integers. A file that breaks these would otherwise be
driven silently on different geometry than it states. Tolerances allow the rounding of the
decimal numbers writers print (esmini's files agree to 1e-9 m).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

from mjdrive.world.planview import PlanView
from mjdrive.world.road_errors import RoadFileError
from mjdrive.world.road_limits import (
    curvature_problem,
    lane_width_problem,
    road_length_problem,
    segment_length_problem,
)

STATION_TOLERANCE_M = 1e-3  # geometry s and road length against the summed lengths
POSITION_TOLERANCE_M = 0.01  # stated start point against the previous geometry's end
HEADING_TOLERANCE_RAD = 1e-3


def check_limit(file: str, element: str, value: float, problem) -> None:
    """Raise a RoadFileError naming `element` when `problem(value)` names a broken limit."""
    reason = problem(value)
    if reason is not None:
        raise RoadFileError(f"{file}: {element}: expected {reason}, got {value:g}")


def check_geometry(g: ET.Element, *, file: str, length: float, curvatures: tuple) -> None:
    """One `<geometry>`: a drivable length and curvature."""
    where = f"<geometry s='{g.get('s')}'>"
    check_limit(file, f"{where} length", length, segment_length_problem)
    for k in curvatures:
        check_limit(file, f"{where} <{g[0].tag}> curvature", k, curvature_problem)


def check_stations(stations: list[float], lengths: list[float], *, file: str) -> None:
    """Every geometry's s is the sum of the lengths before it (so s increases)."""
    expected = 0.0
    for s, length in zip(stations, lengths, strict=True):
        if abs(s - expected) > STATION_TOLERANCE_M:
            raise RoadFileError(
                f"{file}: <geometry s='{s:g}'>: expected s = {expected:g} (the sum of the "
                "lengths before it; geometries must follow one another with increasing s)"
            )
        expected += length
    check_limit(file, "<planView> total length", expected, road_length_problem)


def check_road_length(stated: float, pv: PlanView, *, file: str) -> None:
    """`<road length>` equals the summed geometry lengths."""
    if abs(stated - pv.length_m) > STATION_TOLERANCE_M * max(1.0, pv.length_m / 1000.0):
        raise RoadFileError(
            f"{file}: <road length='{stated:g}'>: expected the sum of the <geometry> lengths, "
            f"{pv.length_m:g} m"
        )


def check_continuity(pv: PlanView, *, file: str) -> None:
    """Each geometry starts where the previous one ends (position and heading)."""
    for seg, s0 in zip(pv.segments[1:], pv.segment_starts_m[1:], strict=True):
        x, y, h, _ = pv.pose(float(s0) - 1e-12)
        jump = math.hypot(x - seg.x_m, y - seg.y_m)
        turn = abs(math.remainder(h - seg.heading_rad, 2.0 * math.pi))
        if jump > POSITION_TOLERANCE_M or turn > HEADING_TOLERANCE_RAD:
            raise RoadFileError(
                f"{file}: <geometry s='{s0:g}'>: starts {jump:.3g} m and {turn:.3g} rad away "
                f"from the end of the previous geometry (expected a continuous reference line, "
                f"within {POSITION_TOLERANCE_M:g} m and {HEADING_TOLERANCE_RAD:g} rad)"
            )


def lane_id(lane: ET.Element, *, file: str) -> int:
    """A lane's integer id."""
    raw = lane.get("id", "0")
    try:
        return int(raw)
    except ValueError:
        raise RoadFileError(
            f"{file}: <lane id='{raw}'>: expected an integer id (negative right, positive left)"
        ) from None


def check_lane_width(width_m: float, lane: int, *, file: str) -> None:
    """A driving lane's width is drivable."""
    check_limit(file, f"<lane id='{lane}'><width a>", width_m, lane_width_problem)
