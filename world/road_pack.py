"""The road flattened for the compiled wheel-contact evaluator (`vehicle.wheel_contact_native`).

`pack_road` flattens the road (plan-view knots, elevation and superelevation records, the
quadrature nodes, crossfall, shape and lane-height tables) into float64 arrays for the compiled
evaluator (`vehicle.wheel_contact_native`), which repeats `Road.frame` and this solver (a
poly3 / paramPoly3 / offset curve as fine clothoid knots, to 1e-7 m). Their size is the road's
record count (a plan-view knot per 0.1 rad of heading or 50 m, ~1 m on a curve), not a surface
tessellation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from mjdrive.world import planview
from mjdrive.world.road import Road
from mjdrive.world.road_contact import road_creases


@dataclass(frozen=True)
class PackedRoad:
    """The road as flat float64 arrays (C order): `knots` (n, 7) rows (s, x, y, heading,
    curvature, curvature rate, arc length per station: 1 but on a paramPoly3); `elevation`,
    `superelevation` (m, 5) rows (s, a, b, c, d);
    `quadrature` (2, 8) the plan view's Gauss-Legendre nodes and weights on [0, 1]; the lateral
    surface (`lateral` True): crossfall `cross_left`, `cross_right` (m, 5) records, the shape's
    `shape_pieces` (p, 6) rows (s0, s1, entry, direction, first group, groups), `shape_groups`
    (g, 3) rows (s, first row, rows) and `shape_rows` (r, 5) rows (t, a, b, c, d)."""

    knots: np.ndarray
    elevation: np.ndarray
    superelevation: np.ndarray
    quadrature: np.ndarray
    lateral: bool = False
    cross_left: np.ndarray = field(default_factory=lambda: np.zeros((1, 5)))
    cross_right: np.ndarray = field(default_factory=lambda: np.zeros((1, 5)))
    shape_pieces: np.ndarray = field(default_factory=lambda: np.zeros((1, 6)))
    shape_groups: np.ndarray = field(default_factory=lambda: np.zeros((1, 3)))
    shape_rows: np.ndarray = field(default_factory=lambda: np.zeros((1, 5)))
    shape_count: int = 0
    lane_heights: tuple = ()  # (pieces, map, offsets, sections, lanes, widths, heights, steps)
    # (n, 2) rows (cos, sin) of each knot's heading: a line or arc knot's frame then needs
    # only the sine and cosine of its turn w (vehicle.wheel_contact_native)
    heading_trig: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    # where the surface may have a crease (`road_creases`): record stations, lateral creases
    creases_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    creases_t: np.ndarray = field(default_factory=lambda: np.zeros(0))


# The Road fields the compiled evaluator reproduces; a road with more or another `frame` is
# evaluated in Python only (`pack_road` returns None; `vehicle.wheel_contact` announces it and
# the run records `plant_path = "compiled-tire"`). Fields that say nothing about the surface
# (the lanes on it), and `lateral` (crossfall, shape and lane heights, all packed).
SURFACE_NEUTRAL_FIELDS = frozenset({"lanes", "lateral"})
PACKED_FIELDS = frozenset(
    {
        "name",
        "plan_view",
        "elevation",
        "superelevation",
        "lane_count",
        "lane_width_m",
        "right_edge_t_m",
        "shoulder_m",
        "length_m",
        "source",
        "_table",
    }
)
CURVE_KNOT_STEP_M = 1.0  # first knot spacing on a poly3 / paramPoly3 / offset-curve segment
CURVE_KNOT_TOLERANCE_M = 1e-7  # a knot interval's clothoid must meet the curve this closely


def _records(profile) -> np.ndarray:
    return np.ascontiguousarray(np.column_stack([profile.s_m, profile.coefficients]), dtype=float)


def _curve_knots(pv, i: int) -> list[tuple]:
    """Clothoid knots (s, x, y, heading, curvature, curvature rate, arc length per station)
    standing in for the curve of knot i (poly3, paramPoly3, offset curve): exact pose and
    curvature at every knot, the secant curvature rate between, spaced so that each interval's
    clothoid meets the curve's exact position at its midpoint and end within
    `CURVE_KNOT_TOLERANCE_M` (halving the spacing). A paramPoly3's station runs `scale` metres
    of arc per metre (`world.planview_curves`), so its heading turns k x scale per station."""
    s0 = pv._ks[i]
    s1 = pv._ks[i + 1] if i + 1 < len(pv._ks) else pv.length_m
    curve = pv._curves[i]  # its own end, not the next segment's start
    sc = float(getattr(curve, "scale", 1.0))
    n = max(1, int(np.ceil((s1 - s0) / CURVE_KNOT_STEP_M)))
    for _ in range(8):
        st = np.linspace(s0, s1, n + 1)
        ex_x, ex_y, ex_h, ex_k, _ = curve.evaluate(st - s0)
        mid_x, mid_y, *_ = curve.evaluate(0.5 * (st[:-1] + st[1:]) - s0)
        dk = np.diff(ex_k) / np.diff(st)
        h0, k0 = ex_h[:-1], ex_k[:-1]
        err = 0.0
        for u, ref_x, ref_y in (
            (0.5 * np.diff(st), mid_x, mid_y),
            (np.diff(st), ex_x[1:], ex_y[1:]),
        ):
            x, y = planview._advance(ex_x[:-1], ex_y[:-1], h0, k0, dk / sc, sc * u)
            err = max(err, float(np.max(np.hypot(x - ref_x, y - ref_y))))
        if err < CURVE_KNOT_TOLERANCE_M:
            break
        n *= 2
    else:
        raise ValueError(f"plan-view curve at s = {s0:.1f} m: no knot spacing meets the tolerance")
    return [(*row, sc) for row in zip(st[:-1], ex_x[:-1], ex_y[:-1], h0, k0, dk, strict=True)]


def _shape_tables(lateral) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    pieces, groups, rows = [], [], []
    for p in lateral.shapes:
        pieces.append((p.s0_m, p.s1_m, p.entry_m, p.direction, len(groups), len(p.shape.groups)))
        for s, recs in p.shape.groups:
            groups.append((s, len(rows), len(recs)))
            rows.extend(recs)
    tables = [pieces or [(0.0,) * 6], groups or [(0.0,) * 3], rows or [(0.0,) * 5]]
    return tuple(np.ascontiguousarray(np.array(t, dtype=float)) for t in tables)


STATION_MAP_STEP_M = 0.5  # an offset piece's station map is tabulated this finely


def _lane_height_tables(lh) -> tuple:
    """`world.lane_height.RouteLaneHeights` as flat tables (see `ContactArgs` in
    `vehicle.wheel_contact_native`): per piece its road's laneOffset records, sections, lanes
    (left then right, inner first) with their width and height records, and for a laterally
    shifted piece the map of its station to its road's (cubic Hermite, exact slopes)."""
    pieces, smap, offsets, sections, lanes, widths, heights = ([] for _ in range(7))
    for p in lh.pieces:
        road, d = p.step.road, p.step.direction
        m0 = len(smap)
        if p.curve is not None:
            u = np.linspace(
                0.0, p.length_m, max(2, int(np.ceil(p.length_m / STATION_MAP_STEP_M)) + 1)
            )
            a = p.curve._base_station(u)
            k = np.asarray(p.curve.base.evaluate(a)[3], dtype=float)
            smap.extend(zip(u, a, 1.0 / (1.0 - k * p.offset_m), strict=True))
        row = [p.s0_m, p.s0_m + p.length_m, d, p.offset_m, road.length_m, m0, len(smap) - m0]
        row += [len(sections), len(road.sections), len(offsets), len(road.lane_offset.s_m)]
        pieces.append(row)
        offsets.extend(_records(road.lane_offset))
        for sec in road.sections:
            ids = sorted(i for i in sec.lanes if i > 0) + sorted(
                (i for i in sec.lanes if i < 0), reverse=True
            )
            sections.append((sec.s_m, len(lanes), len(ids)))
            for i in ids:
                lane = sec.lanes[i]
                lanes.append(
                    (i, len(widths), len(lane.width.s_m), len(heights), len(lane.heights), 0)
                )
                widths.extend(_records(lane.width))
                heights.extend(lane.heights)
    shapes = (11, 3, 5, 3, 6, 5, 3)
    tables = tuple(
        np.ascontiguousarray(np.array(t if t else [(0.0,) * n], dtype=float).reshape(-1, n))
        for t, n in zip(
            (pieces, smap, offsets, sections, lanes, widths, heights), shapes, strict=True
        )
    )
    return (*tables, np.ascontiguousarray(np.array(lh.station_steps, dtype=float)))


def pack_road(road: Road) -> PackedRoad | None:
    """Flatten `road` for the compiled evaluator (the same numbers `Road.frame` uses; a curve
    segment as fine clothoid knots), or None if the road is of another kind than `Road` (its
    own fields or `frame`), which the compiled evaluator does not reproduce."""
    fields = set(getattr(type(road), "__dataclass_fields__", {}))
    if type(road).frame is not Road.frame or fields - SURFACE_NEUTRAL_FIELDS != PACKED_FIELDS:
        return None
    lateral = road.lateral
    pv = road.plan_view
    ones = np.ones(len(pv._ks))
    rows = list(zip(pv._ks, pv._kx, pv._ky, pv._kh, pv._kk, pv._kd, ones, strict=True))
    for i in reversed(pv._curve_knots):
        rows[i : i + 1] = _curve_knots(pv, i)
    knots = np.ascontiguousarray(np.array(rows, dtype=float))
    trig = [(math.cos(h), math.sin(h)) for h in knots[:, 3].tolist()]
    creases_s, creases_t = (np.ascontiguousarray(x, dtype=float) for x in road_creases(road))
    packed = PackedRoad(
        creases_s=creases_s,
        creases_t=creases_t,
        knots=knots,
        heading_trig=np.ascontiguousarray(np.array(trig, dtype=float).reshape(-1, 2)),
        elevation=_records(road.elevation),
        superelevation=_records(road.superelevation),
        quadrature=np.ascontiguousarray(np.stack([planview._GL_X, planview._GL_W]), dtype=float),
    )
    if lateral is None:
        return packed
    pieces, groups, shape_rows = _shape_tables(lateral)
    return replace(
        packed,
        lateral=True,
        cross_left=_records(lateral.crossfall.left),
        cross_right=_records(lateral.crossfall.right),
        shape_pieces=pieces,
        shape_count=len(lateral.shapes),
        lane_heights=()
        if lateral.lane_heights is None
        else _lane_height_tables(lateral.lane_heights),
        shape_groups=groups,
        shape_rows=shape_rows,
    )
