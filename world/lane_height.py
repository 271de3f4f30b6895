"""OpenDRIVE lane `height` (1.6/1.7 sec. 9.5.7) as surface geometry along a route.

A `<height sOffset inner outer>` record raises its lane's surface from the road surface
(elevation, superelevation, crossfall and shape included) along the h axis of the reference
frame, from `sOffset` (relative to the lane section's start) until the next record or the end of
the section (a record holds piecewise constant in s, as libOpenDRIVE reads it). Across the lane
the offset is linear between the inner border (`inner`) and the outer border (`outer`):

    h = inner + u (outer - inner),   u = (t - t_in(s)) / (t_out(s) - t_in(s)),

so dh/dt = (outer - inner) / w and dh/ds = -(outer - inner) (t_in' + u w') / w with w the lane
width. Beyond the outermost lane the surface keeps that lane's outer height (u is clipped to
[0, 1]). Neighbouring lanes of different heights meet in a step (a kerb), and so do two
records, sections or roads of different heights along s: `steps_near` names every step close
to a point, the walls the contact solver (`world.road_contact`) checks a wheel against.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np

from mjdrive.world.route_lanes import RoutePiece

STEP_EPS_M = 1e-9  # the two sides of a step are evaluated this far from it
MIN_STEP_M = 1e-6  # a height jump smaller than this is not a step


def _record(heights: tuple, ds: float) -> tuple[float, float] | None:
    """(inner, outer) of the record in effect ds after the section start, or None."""
    offsets = [r[0] for r in heights]
    i = bisect.bisect_right(offsets, ds) - 1
    return None if i < 0 else (heights[i][1], heights[i][2])


def _borders_and_rates(road, s: float, k: int) -> dict[int, tuple[float, float, float, float]]:
    """{lane id: (t_in, t_out, dt_in/ds, dt_out/ds)} in section k at road station s."""
    sec = road.sections[k]
    ds = s - sec.s_m
    base, dbase = road.lane_offset.value_and_slope(s)
    out = {}
    for side in (1, -1):
        t, dt = base, dbase
        for lane_id in sorted((i for i in sec.lanes if i * side > 0), key=abs):
            w, dw = sec.lanes[lane_id].width.value_and_slope(ds)
            out[lane_id] = (t, t + side * w, dt, dt + side * dw)
            t, dt = t + side * w, dt + side * dw
    return out


def road_lane_height(road, s: float, t: float, k: int | None = None):
    """(h, dh/ds, dh/dt) of the lane heights of an `OdrRoad` at road station s, lateral t."""
    k = road.section_index(s) if k is None else k
    sec = road.sections[k]
    side = 1 if t > float(road.lane_offset.value_and_slope(s)[0]) else -1  # of the centre lane
    borders = _borders_and_rates(road, s, k)
    lanes = sorted((i for i in borders if i * side > 0), key=abs)
    for n, lane_id in enumerate(lanes):
        t_in, t_out, d_in, d_out = borders[lane_id]
        last = n == len(lanes) - 1
        if not (last or (t - t_out) * side <= 0.0):
            continue
        rec = _record(sec.lanes[lane_id].heights, s - sec.s_m)
        if rec is None:
            return 0.0, 0.0, 0.0
        inner, outer = rec
        w = t_out - t_in
        if abs(w) < 1e-12 or inner == outer:
            return (outer if abs(w) < 1e-12 else inner), 0.0, 0.0
        u = (t - t_in) / w
        if u < 0.0 or u > 1.0:  # beyond the outer border (u < 0 cannot happen inside)
            return (outer if u > 1.0 else inner), 0.0, 0.0
        dh = outer - inner
        return inner + u * dh, -dh * (d_in + u * (d_out - d_in)) / w, dh / w
    return 0.0, 0.0, 0.0


def has_heights(road) -> bool:
    return any(
        any(r[1] != 0.0 or r[2] != 0.0 for r in lane.heights)
        for sec in road.sections
        for lane in sec.lanes.values()
    )


@dataclass(frozen=True)
class RouteLaneHeights:
    """The lane heights of the route pieces whose roads have any (route frame S, tau)."""

    pieces: tuple[RoutePiece, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "_starts", [p.s0_m for p in self.pieces])
        object.__setattr__(self, "station_steps", _station_steps(self.pieces))

    def _piece(self, s: float) -> RoutePiece | None:
        i = bisect.bisect_right(self._starts, s) - 1
        if i < 0:
            return None
        p = self.pieces[i]
        return p if s < p.s0_m + p.length_m or p is self.pieces[-1] else None

    def height_at(self, s: float, tau: float) -> tuple[float, float, float]:
        """(h, dh/dS, dh/dtau) at one route point."""
        p = self._piece(s)
        if p is None:
            return 0.0, 0.0, 0.0
        road, d = p.step.road, p.step.direction
        s_road = p.road_station(s)
        h, dh_ds, dh_dt = road_lane_height(road, s_road, d * (tau + p.offset_m))
        dsr = _station_rate(p, s)
        return h, dh_ds * dsr, dh_dt * d

    def borders_at(self, s: float) -> list[tuple[float, float]]:
        """(tau, dtau/dS) of the lane borders at route station S, in the order centre, left
        lanes outwards, right lanes outwards (where a lane-height kink or step may be)."""
        p = self._piece(s)
        if p is None:
            return []
        road, d = p.step.road, p.step.direction
        s_road = p.road_station(s)
        borders = _borders_and_rates(road, s_road, road.section_index(s_road))
        lanes = sorted(i for i in borders if i > 0) + sorted(i for i in borders if i < 0)[::-1]
        base, dbase = road.lane_offset.value_and_slope(s_road)
        rows = [(float(base), float(dbase))] + [(borders[i][1], borders[i][3]) for i in lanes]
        rate = _station_rate(p, s)
        return [(d * t_b - p.offset_m, d * dt_b * rate) for t_b, dt_b in rows]

    def height(self, s, t):
        """(h, dh/dS, dh/dtau) arrays (broadcast)."""
        ss, tt = np.broadcast_arrays(np.asarray(s, dtype=float), np.asarray(t, dtype=float))
        out = np.zeros((3, *ss.shape))
        for idx in np.ndindex(ss.shape):
            out[(slice(None), *idx)] = self.height_at(float(ss[idx]), float(tt[idx]))
        return out[0], out[1], out[2]

    def steps_near(self, s: float, tau: float, reach_m: float) -> list[tuple[tuple, tuple]]:
        """Steps of the surface within `reach_m` of (S, tau): pairs of (S, tau) points just
        either side of a lane border (at station S) whose lanes' heights differ, then just
        either side of a station (`station_steps`, at tau) where the height changes."""
        out = self._lateral_steps(s, tau, reach_m)
        i = bisect.bisect_left(self.station_steps, s - reach_m)
        while i < len(self.station_steps) and self.station_steps[i] <= s + reach_m:
            s_b = self.station_steps[i]
            lo = self.height_at(s_b - STEP_EPS_M, tau)[0]
            hi = self.height_at(s_b + STEP_EPS_M, tau)[0]
            if abs(hi - lo) > MIN_STEP_M:
                out.append(((s_b - STEP_EPS_M, tau), (s_b + STEP_EPS_M, tau)))
            i += 1
        return out

    def _lateral_steps(self, s: float, tau: float, reach_m: float) -> list[tuple[tuple, tuple]]:
        p = self._piece(s)
        if p is None:
            return []
        road, d = p.step.road, p.step.direction
        s_road = p.road_station(s)
        found = {t for pair in road.lane_borders(s_road).values() for t in pair}
        out = []
        for t_b in sorted(found):
            tau_b = d * t_b - p.offset_m
            if abs(tau_b - tau) > reach_m:
                continue
            lo = road_lane_height(road, s_road, t_b - STEP_EPS_M)[0]
            hi = road_lane_height(road, s_road, t_b + STEP_EPS_M)[0]
            if abs(hi - lo) > MIN_STEP_M:
                out.append(((s, tau_b - STEP_EPS_M), (s, tau_b + STEP_EPS_M)))
        return out

    @property
    def s_m(self) -> list[float]:
        """Route stations where the lane heights may change (`station_steps`)."""
        return list(self.station_steps)


def _station_rate(p: RoutePiece, s: float) -> float:
    """d s_road / dS of route piece p at route station S (an offset curve's arc runs
    (1 - k c) times its base's)."""
    if p.curve is None:
        return float(p.step.direction)
    a = p.curve.base_station(min(max(s - p.s0_m, 0.0), p.length_m))
    k = float(p.curve.base.evaluate(a)[3])
    return p.step.direction / (1.0 - k * p.offset_m)


def _route_station(p: RoutePiece, s_road: float) -> float:
    """Exact route station of road station `s_road` on piece p (an offset piece's arc runs
    a - c (theta(a) - theta(0)) for base arc a, `world.planview_curves.OffsetCurve`)."""
    road, d = p.step.road, p.step.direction
    a = min(max(s_road if d > 0 else road.length_m - s_road, 0.0), road.length_m)
    if p.curve is None:
        return p.s0_m + a
    heading = float(p.curve.base.evaluate(a)[2])
    return p.s0_m + a - p.offset_m * (heading - p.curve._h0)


def _station_steps(pieces: tuple[RoutePiece, ...]) -> list[float]:
    """Sorted route stations where a lane height may jump along s: the ends of each piece, its
    road's section starts and every height record's start."""
    out = set()
    for p in pieces:
        out |= {p.s0_m, p.s0_m + p.length_m}
        for sec in p.step.road.sections:
            out.add(_route_station(p, sec.s_m))
            for lane in sec.lanes.values():
                out |= {_route_station(p, sec.s_m + rec[0]) for rec in lane.heights}
    return sorted(out)
