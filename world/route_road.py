"""A route through an OpenDRIVE network as one `Road`: station S along the route, lateral tau.

Each route step (`world.opendrive_route.RouteStep`) becomes one piece of the route's plan view:
the road's own geometry records forward, or reversed exactly (a clothoid run backwards is the
clothoid with negated, swapped curvatures from the end pose; a poly3/paramPoly3 runs its
parameter backwards). tau = direction * t_road - c, where c shifts a piece so that the roads'
centre lanes (reference line + laneOffset, OpenDRIVE 1.6 sec. 9.3) meet at every joint: files
written by RoadRunner place a junction road's reference line on its lane centre. A piece with
c != 0 is the offset curve of its road (`OffsetCurve`). Elevation is re-expanded about each
piece start (exact Taylor shift of the cubics; reversed records have their odd terms negated),
superelevation is multiplied by the direction (the route's left is the road's right when
driven backwards) and crossfall swaps its sides there (`world.crossfall`); lane heights are
read through each piece's own lanes (`world.lane_height`).

Joints are checked: the route's reference line must be continuous to 1 mm in position (z
included) and 1e-4 rad in heading, else a RoadFileError names both roads.
"""

from __future__ import annotations

import math

import numpy as np

from mjdrive.world.crossfall import Crossfall
from mjdrive.world.lane_height import RouteLaneHeights, has_heights
from mjdrive.world.lateral_shape import RouteLateral, ShapePiece
from mjdrive.world.opendrive_model import OdrRoad
from mjdrive.world.opendrive_route import RouteStep
from mjdrive.world.planview import PlanView, Segment
from mjdrive.world.planview_curves import OffsetCurve, ParamCubic
from mjdrive.world.profiles import CubicProfile
from mjdrive.world.road import Road
from mjdrive.world.road_errors import RoadFileError
from mjdrive.world.route_lanes import RouteLanes, RoutePiece

JOINT_POSITION_TOL_M = 1e-3
JOINT_HEADING_TOL_RAD = 1e-4


class _DirectedRoad:
    """A road's reference line in its driving direction, as an `evaluate(station)` curve."""

    def __init__(self, road: OdrRoad, direction: int) -> None:
        self.road, self.direction, self.length_m = road, direction, road.length_m

    def evaluate(self, station):
        st = np.asarray(station, dtype=float)
        s = st if self.direction > 0 else self.length_m - st
        p = self.road.plan_view.evaluate(s)
        if self.direction > 0:
            return p.x_m, p.y_m, p.heading_rad, p.curvature_1pm, p.curvature_rate_1pm2
        return p.x_m, p.y_m, p.heading_rad + np.pi, -p.curvature_1pm, p.curvature_rate_1pm2

    def pose(self, station: float):
        x, y, h, k, _ = self.evaluate(station)
        return float(x), float(y), float(h), float(k)


def _reversed_segments(road: OdrRoad) -> list[Segment]:
    out = []
    for seg in reversed(road.plan_view.segments):
        if seg.curve is not None:
            c: ParamCubic = seg.curve
            curve = ParamCubic(
                x_m=c.x0,
                y_m=c.y0,
                heading_rad=c.hdg,
                u=c.u,
                v=c.v,
                length_m=c.length_m,
                p_end=c.p_end,
                reverse=True,
            )
            x, y, h, _ = curve.pose(0.0)
            out.append(Segment(seg.kind, seg.length_m, 0.0, 0.0, x, y, h, curve=curve))
            continue
        x, y, h = PlanView([seg]).end_pose  # this record's own end, not the next's stated start
        out.append(
            Segment(
                seg.kind,
                seg.length_m,
                -seg.curvature_end_1pm,
                -seg.curvature_start_1pm,
                x,
                y,
                h + math.pi,
            )
        )
    return out


def _shift(coef, delta: float):
    a, b, c, d = coef
    return (
        a + delta * (b + delta * (c + delta * d)),
        b + delta * (2 * c + 3 * d * delta),
        c + 3 * d * delta,
        d,
    )


def _piece_records(profile: CubicProfile, length: float, direction: int, s0: float, sign: float):
    """Records (S, a, b, c, d) of `profile` over [0, length] driven in `direction` from S = s0."""
    knots = profile.s_m.tolist()
    rows = [tuple(map(float, r)) for r in profile.coefficients]
    bounds = [0.0, *[k for k in knots if 0.0 < k < length], length]
    out = []
    for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
        i = max(0, int(np.searchsorted(knots, lo, side="right")) - 1)
        if direction > 0:
            a, b, c, d = _shift(rows[i], lo - knots[i])
            out.append((s0 + lo, a, b, c, d))
        else:
            a, b, c, d = _shift(rows[i], hi - knots[i])
            out.append((s0 + length - hi, a, -b, c, -d))
    if direction < 0:
        out.reverse()
    return [(s, sign * a, sign * b, sign * c, sign * d) for s, a, b, c, d in out]


def _is_constant(profile: CubicProfile) -> bool:
    return not np.any(profile.coefficients[:, 1:])


def build_route_road(
    steps: list[RouteStep], *, file: str, name: str, shoulder_m: float = 1.0
) -> Road:
    """One `Road` along the route (see the module docstring)."""
    segments: list[Segment] = []
    pieces: list[RoutePiece] = []
    elevation, superelevation = [], []
    cross_left, cross_right, shapes = [], [], []
    s_route = 0.0
    shifts = _lane_shifts(steps)
    for step, c in zip(steps, shifts, strict=True):
        road, d = step.road, step.direction
        curve = None
        if abs(c) < 1e-9:
            c = 0.0
            segs = list(road.plan_view.segments) if d > 0 else _reversed_segments(road)
            length = sum(sg.length_m for sg in segs)  # the geometry's, not the road's attribute
        else:
            curve = OffsetCurve(_DirectedRoad(road, d), c)
            length = curve.length_m
            curved = np.any(
                np.abs(road.plan_view.evaluate(np.linspace(0, road.length_m, 50)).curvature_1pm)
                > 1e-12
            )
            if curved and not (_is_constant(road.elevation) and _is_constant(road.superelevation)):
                raise RoadFileError(
                    f"{file}: route: road '{road.road_id}' is driven {c:+.2f} m off its reference "
                    "line (its centre lane is offset) on a curve with a varying elevation or "
                    "superelevation; mjdrive needs that profile constant there"
                )
            x, y, h, _ = curve.pose(0.0)
            segs = [Segment("offset", length, 0.0, 0.0, x, y, h, curve=curve)]
        segments.extend(segs)
        elevation += _piece_records(road.elevation, road.length_m, d, s_route, 1.0)
        superelevation += _piece_records(road.superelevation, road.length_m, d, s_route, float(d))
        left, right = road.crossfall_left, road.crossfall_right
        if d < 0:  # driven backwards the road's left side is the route's right
            left, right = right, left
        if c != 0.0 and not (left.is_zero and right.is_zero):
            raise RoadFileError(
                f"{file}: route: road '{road.road_id}' has a crossfall but is driven {c:+.2f} m "
                "off its reference line (its crown); mjdrive needs the crown on the route's "
                "reference line there"
            )
        if road.shape is not None:
            if c != 0.0:
                raise RoadFileError(
                    f"{file}: route: road '{road.road_id}' has a lateral shape but is driven "
                    f"{c:+.2f} m off its reference line; mjdrive needs it on the route's line"
                )
            entry = 0.0 if d > 0 else road.length_m
            shapes.append(ShapePiece(road.shape, s_route, s_route + length, entry, d))
        cross_left += _piece_records(left, road.length_m, d, s_route, 1.0)
        cross_right += _piece_records(right, road.length_m, d, s_route, 1.0)
        pieces.append(RoutePiece(step=step, s0_m=s_route, length_m=length, offset_m=c, curve=curve))
        s_route += length
    pv = PlanView(segments)
    route = Road(
        name=name,
        plan_view=pv,
        elevation=_profile(elevation),
        superelevation=_profile(superelevation),
        lane_count=1,
        lane_width_m=1.0,
        right_edge_t_m=0.0,
        shoulder_m=shoulder_m,
        source=file,
    )
    _check_joints(route, pieces, file=file)
    lanes = RouteLanes(tuple(pieces))
    lo, hi, count = lanes.driving_envelope()
    raised = tuple(p for p in pieces if has_heights(p.step.road))
    lateral = RouteLateral(
        crossfall=Crossfall(left=_profile(cross_left), right=_profile(cross_right)),
        shapes=tuple(shapes),
        lane_heights=RouteLaneHeights(raised) if raised else None,
    )
    return Road(
        name=name,
        plan_view=pv,
        elevation=route.elevation,
        superelevation=route.superelevation,
        lane_count=count,
        lane_width_m=(hi - lo) / count,
        right_edge_t_m=lo,
        shoulder_m=shoulder_m,
        source=file,
        lanes=lanes,
        lateral=None if lateral.is_zero else lateral,
    )


def _ego_centre_t(step: RouteStep, *, exit_end: bool) -> float:
    """t (road frame) of the ego lane's centre where the step enters or leaves its road."""
    road, d = step.road, step.direction
    at_end = (d > 0) == exit_end
    s = road.length_m if at_end else 0.0
    span = step.spans[-1] if exit_end else step.spans[0]
    lane = step.exit_lane if exit_end else step.entry_lane
    lo, hi = road.lane_borders(s, span.section)[lane]
    return 0.5 * (lo + hi)


def _lane_shifts(steps: list[RouteStep]) -> list[float]:
    """c per step so that the ego lane's centre is continuous in tau at every joint; the
    longest road keeps c = 0 (files place connecting roads' reference lines on lane borders
    or lane centres, so the lanes, not the reference lines, are what meet)."""
    c = [0.0]
    for a, b in zip(steps[:-1], steps[1:], strict=True):
        tau_exit = a.direction * _ego_centre_t(a, exit_end=True) - c[-1]
        c.append(b.direction * _ego_centre_t(b, exit_end=False) - tau_exit)
    ref = c[max(range(len(steps)), key=lambda i: steps[i].road.length_m)]
    return [v - ref for v in c]


def _profile(rows) -> CubicProfile:
    s = np.array([r[0] for r in rows])
    keep = np.concatenate([np.diff(s) > 1e-12, [True]])  # drop zero-length records
    return CubicProfile(s_m=s[keep], coefficients=np.array([r[1:] for r in rows])[keep])


def _check_joints(route: Road, pieces: list[RoutePiece], *, file: str) -> None:
    for a, b in zip(pieces[:-1], pieces[1:], strict=True):
        s = b.s0_m
        end_a = a.curve.pose(a.length_m) if a.curve is not None else _segment_end(route, a)
        start_b = route.plan_view.pose(s)
        za = float(_value_left(route.elevation, s))
        zb = float(route.elevation.evaluate(s))
        gap = math.dist((end_a[0], end_a[1], za), (start_b[0], start_b[1], zb))
        turn = abs((end_a[2] - start_b[2] + math.pi) % (2 * math.pi) - math.pi)
        if gap > JOINT_POSITION_TOL_M or turn > JOINT_HEADING_TOL_RAD:
            ra, rb = a.step.road.road_id, b.step.road.road_id
            raise RoadFileError(
                f"{file}: route joint road '{ra}' -> road '{rb}' (station {s:.3f} m) is not "
                f"continuous: position gap {gap * 1000:.2f} mm (<= {JOINT_POSITION_TOL_M * 1e3:g}"
                f" mm), heading jump {turn:.2e} rad (<= {JOINT_HEADING_TOL_RAD:g} rad)"
            )


def _segment_end(route: Road, piece: RoutePiece):
    """Pose at the end of a piece, from the piece's own last segment (not the next's start)."""
    pv = route.plan_view
    i = int(np.searchsorted(pv.segment_starts_m, piece.s0_m + piece.length_m, side="left")) - 1
    seg, s0 = pv.segments[i], pv.segment_starts_m[i]
    if seg.curve is not None:
        return seg.curve.pose(seg.length_m)
    one = PlanView([seg])
    return one.pose(piece.s0_m + piece.length_m - s0)


def _value_left(profile: CubicProfile, s: float) -> float:
    """Limit of the profile from the left of s (the previous record's end)."""
    i = int(np.searchsorted(profile.s_m, s, side="left")) - 1
    if i < 0:
        return float(profile.evaluate(s))
    a, b, c, d = profile.coefficients[i]
    u = s - profile.s_m[i]
    return float(a + u * (b + u * (c + u * d)))
