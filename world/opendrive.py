"""OpenDRIVE import: a single-road subset of ASAM OpenDRIVE 1.4-1.6 `.xodr` files.

Read: planView geometries (line, arc, spiral) with their start poses, elevationProfile and
lateralProfile/superelevation records (cubic in s, radians; positive superelevation lets the road
fall to the right, which is our bank sign), and the first laneSection's driving lanes (constant
widths). Junctions, several roads, paramPoly3/poly3 geometry, laneOffset and variable lane widths
are rejected with a RoadFileError naming the element.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from mjdrive.world import xodr_checks
from mjdrive.world.planview import PlanView, Segment
from mjdrive.world.profiles import CubicProfile
from mjdrive.world.road import Road
from mjdrive.world.road_file import RoadFileError


def _num(el: ET.Element, key: str, *, file: str, default: float | None = None) -> float:
    raw = el.get(key)
    if raw is None:
        if default is None:
            raise RoadFileError(f"{file}: <{el.tag}> is missing attribute '{key}' (a number)")
        return default
    try:
        v = float(raw)
    except ValueError as exc:
        raise RoadFileError(f"{file}: <{el.tag} {key}='{raw}'>: expected a number") from exc
    if not math.isfinite(v):
        raise RoadFileError(f"{file}: <{el.tag} {key}='{raw}'>: expected a finite number")
    return v


def _profile(parent: ET.Element | None, tag: str, *, file: str) -> CubicProfile:
    rows = [] if parent is None else parent.findall(tag)
    if not rows:
        return CubicProfile.zero()
    s = [_num(r, "s", file=file) for r in rows]
    if any(b <= a for a, b in zip(s, s[1:], strict=False)):
        raise RoadFileError(f"{file}: <{tag}> records: expected strictly increasing s, got {s}")
    coef = [[_num(r, k, file=file, default=0.0) for k in "abcd"] for r in rows]
    return CubicProfile(s_m=np.array(s), coefficients=np.array(coef))


def _segments(road: ET.Element, *, file: str) -> list[Segment]:
    plan = road.find("planView")
    if plan is None or not plan.findall("geometry"):
        raise RoadFileError(f"{file}: <road> has no <planView><geometry> records")
    out = []
    for g in plan.findall("geometry"):
        length = _num(g, "length", file=file)
        if length <= 0:
            raise RoadFileError(f"{file}: <geometry s='{g.get('s')}'>: expected length > 0")
        kind = g[0].tag if len(g) else "?"
        if kind == "line":
            k0 = k1 = 0.0
        elif kind == "arc":
            k0 = k1 = _num(g[0], "curvature", file=file)
        elif kind == "spiral":
            k0, k1 = _num(g[0], "curvStart", file=file), _num(g[0], "curvEnd", file=file)
        else:
            raise RoadFileError(
                f"{file}: <geometry s='{g.get('s')}'>: unsupported <{kind}> "
                "(expected <line>, <arc> or <spiral>)"
            )
        xodr_checks.check_geometry(g, file=file, length=length, curvatures=(k0, k1))
        out.append(
            Segment(
                kind=kind if kind != "arc" or k0 else "line",
                length_m=length,
                curvature_start_1pm=k0,
                curvature_end_1pm=k1,
                x_m=_num(g, "x", file=file),
                y_m=_num(g, "y", file=file),
                heading_rad=_num(g, "hdg", file=file),
            )
        )
    stations = [_num(g, "s", file=file) for g in plan.findall("geometry")]
    xodr_checks.check_stations(stations, [seg.length_m for seg in out], file=file)
    return out


def _lanes(road: ET.Element, *, file: str) -> tuple[int, float, float]:
    """(driving lane count, lane width, t of the right edge of the rightmost driving lane)."""
    lanes = road.find("lanes")
    if lanes is not None and lanes.find("laneOffset") is not None:
        raise RoadFileError(f"{file}: <laneOffset> is not supported (expected none)")
    section = None if lanes is None else lanes.find("laneSection")
    if section is None:
        raise RoadFileError(f"{file}: <road> has no <lanes><laneSection>")
    widths = {}
    for lane in section.iter("lane"):
        lane_id = xodr_checks.lane_id(lane, file=file)
        if lane_id == 0 or lane.get("type") != "driving":
            continue
        w = lane.find("width")
        if w is None:
            raise RoadFileError(f"{file}: <lane id='{lane_id}'> has no <width>")
        if any(_num(w, k, file=file, default=0.0) != 0.0 for k in "bcd"):
            raise RoadFileError(
                f"{file}: <lane id='{lane_id}'><width>: expected a constant width (b=c=d=0)"
            )
        widths[lane_id] = _num(w, "a", file=file)
        xodr_checks.check_lane_width(widths[lane_id], lane_id, file=file)
    if not widths:
        raise RoadFileError(f"{file}: the first <laneSection> has no driving lanes")
    values = sorted(set(widths.values()))
    if values[-1] - values[0] > 1e-9:
        raise RoadFileError(f"{file}: driving lanes of different widths {values} (expected one)")
    ids = sorted(widths)
    if ids != list(range(ids[0], ids[0] + len(ids))) and not (
        set(ids) == set(range(ids[0], 0)) | set(range(1, ids[-1] + 1))
    ):
        raise RoadFileError(f"{file}: driving lanes {ids} are not contiguous")
    n_right = sum(1 for i in ids if i < 0)
    return len(ids), values[0], -n_right * values[0]


def load_opendrive(path: str | Path, *, shoulder_m: float = 1.0) -> Road:
    """Load the single road of an `.xodr` file."""
    file = str(path)
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise RoadFileError(f"{file}: not valid XML ({exc})") from exc
    roads = root.findall("road")
    if len(roads) != 1:
        raise RoadFileError(f"{file}: expected exactly one <road>, found {len(roads)}")
    road = roads[0]
    segments = _segments(road, file=file)
    count, width, right_edge = _lanes(road, file=file)
    pv = PlanView(segments)
    xodr_checks.check_continuity(pv, file=file)
    xodr_checks.check_road_length(
        _num(road, "length", file=file, default=pv.length_m), pv, file=file
    )
    return Road(
        name=road.get("name") or Path(path).stem,
        plan_view=pv,
        elevation=_profile(road.find("elevationProfile"), "elevation", file=file),
        superelevation=_profile(road.find("lateralProfile"), "superelevation", file=file),
        lane_count=count,
        lane_width_m=width,
        right_edge_t_m=right_edge,
        shoulder_m=shoulder_m,
        length_m=_num(road, "length", file=file, default=pv.length_m),
        source=file,
    )
