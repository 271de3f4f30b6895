"""Lanes along a route: every lane border and the ego lane's true centre at route station S.

Lane borders are OpenDRIVE's (1.6 sec. 9.3-9.5): from the centre lane at t = laneOffset(s)
outwards, each lane as wide as its width polynomial at ds = s - sOffset from its section start.
In the route frame tau = direction * t - c (`world.route_road`). The ego lane's centre is the
mid-line of its two borders; where the lane ends and merges into its neighbour, the centre
blends into the neighbour's over the tapering section with the quintic smoothstep
b = 10 x^3 - 15 x^4 + 6 x^5 (x the fraction of the section driven; C2, so the reference
curvature stays finite).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from mjdrive.world.opendrive_route import LaneSpan, RouteStep
from mjdrive.world.planview_curves import OffsetCurve

TABLE_STEP_M = 0.25


@dataclass(frozen=True, eq=False)
class RoutePiece:
    """One road of the route: route stations [s0_m, s0_m + length_m), lateral shift c."""

    step: RouteStep
    s0_m: float
    length_m: float
    offset_m: float
    curve: OffsetCurve | None

    def road_station(self, station_m: float) -> float:
        u = min(max(station_m - self.s0_m, 0.0), self.length_m)
        if self.curve is not None:
            u = self.curve.base_station(u)
        return u if self.step.direction > 0 else self.step.road.length_m - u

    def route_station(self, road_s_m: float) -> float:
        """Inverse of `road_station` for a piece without a lateral shift (else approximate)."""
        u = road_s_m if self.step.direction > 0 else self.step.road.length_m - road_s_m
        return self.s0_m + u * self.length_m / self.step.road.length_m

    def tau(self, t_m: float) -> float:
        return self.step.direction * t_m - self.offset_m


def _smoothstep(x: float) -> float:
    x = min(max(x, 0.0), 1.0)
    return x * x * x * (10.0 + x * (-15.0 + 6.0 * x))


class RouteLanes:
    """Queries of the lanes along a route (scalar stations)."""

    def __init__(self, pieces: tuple[RoutePiece, ...]) -> None:
        self.pieces = pieces
        self._starts = [p.s0_m for p in pieces]
        self.length_m = pieces[-1].s0_m + pieces[-1].length_m
        spans = []  # (route S at span start in driving order, piece index, span)
        for i, p in enumerate(pieces):
            for sp in p.step.spans:
                s_first = sp.s0_m if p.step.direction > 0 else sp.s1_m
                spans.append((p.route_station(s_first), i, sp))
        self._spans = spans
        self._span_starts = [s for s, _, _ in spans]
        self._table: tuple | None = None

    @property
    def road_ids(self) -> tuple[str, ...]:
        return tuple(p.step.road.road_id for p in self.pieces)

    def piece_at(self, station_m: float) -> RoutePiece:
        i = min(max(bisect.bisect_right(self._starts, station_m) - 1, 0), len(self.pieces) - 1)
        return self.pieces[i]

    def _span_at(self, station_m: float) -> tuple[RoutePiece, LaneSpan]:
        j = bisect.bisect_right(self._span_starts, station_m) - 1
        j = min(max(j, 0), len(self._spans) - 1)
        _, i, span = self._spans[j]
        return self.pieces[i], span

    def borders(self, station_m: float) -> dict[int, tuple[float, float]]:
        """{lane id: (tau inner, tau outer)} of the road under route station S."""
        piece = self.piece_at(station_m)
        s = piece.road_station(station_m)
        road = piece.step.road
        return {i: (piece.tau(a), piece.tau(b)) for i, (a, b) in road.lane_borders(s).items()}

    def ego(self, station_m: float) -> tuple[float, float, str, int]:
        """(centre tau, width, road id, OpenDRIVE lane id) of the ego lane at S."""
        piece, span = self._span_at(station_m)
        road, d = piece.step.road, piece.step.direction
        s = min(max(piece.road_station(station_m), span.s0_m), span.s1_m)
        b = road.lane_borders(s, span.section)
        lo, hi = b[span.lane_id]
        centre, width = piece.tau(0.5 * (lo + hi)), abs(hi - lo)
        lane = span.lane_id
        if span.merge_into is not None:
            x = (s - span.s0_m) / (span.s1_m - span.s0_m)
            w = _smoothstep(x if d > 0 else 1.0 - x)
            lo2, hi2 = b[span.merge_into]
            centre = (1.0 - w) * centre + w * piece.tau(0.5 * (lo2 + hi2))
            width = (1.0 - w) * width + w * abs(hi2 - lo2)
            lane = span.merge_into if w >= 0.5 else lane
        return centre, width, road.road_id, lane

    def ego_centre_m(self, station_m: float) -> float:
        return self.ego(station_m)[0]

    def ego_centre_derivatives(self, station_m):
        """(tau_c, dtau_c/dS, d2tau_c/dS2) at stations (float or array), from a table of the
        exact centre every `TABLE_STEP_M` (built once) by central differences and linear
        interpolation: about 2e-5 m from the exact centre on the tapers of real files
        (error ~ h^2 tau'' / 8), the derivatives within the camera's noise."""
        if self._table is None:
            s = np.append(np.arange(0.0, self.length_m, TABLE_STEP_M), self.length_m)
            tau = np.array([self.ego_centre_m(float(v)) for v in s])
            d1 = np.gradient(tau, s)
            self._table = (s, tau, d1, np.gradient(d1, s))
        s, tau, d1, d2 = self._table
        return tuple(np.interp(station_m, s, col) for col in (tau, d1, d2))

    def driving_envelope(self, step_m: float = 2.0) -> tuple[float, float, int]:
        """(lowest tau, highest tau, most driving lanes at once) over the route."""
        lo, hi, count = math.inf, -math.inf, 1
        for s in np.append(np.arange(0.0, self.length_m, step_m), self.length_m):
            piece = self.piece_at(float(s))
            road = piece.step.road
            sec = road.sections[road.section_index(piece.road_station(float(s)))]
            driving = [i for i, ln in sec.lanes.items() if ln.kind == "driving"]
            b = self.borders(float(s))
            taus = [t for i in driving for t in b[i] if abs(b[i][1] - b[i][0]) > 1e-3]
            if taus:
                lo, hi = min(lo, *taus), max(hi, *taus)
                count = max(count, len(driving))
        return lo, hi, count

    def lane_lines(self, station_m: float) -> list[tuple[float, bool]]:
        """(tau, is_edge) of every border of the driving lanes at S (edges: outermost ones)."""
        piece = self.piece_at(station_m)
        road = piece.step.road
        sec = road.sections[road.section_index(piece.road_station(station_m))]
        b = self.borders(station_m)
        driving = [i for i, ln in sec.lanes.items() if ln.kind == "driving" and i in b]
        taus = sorted({round(t, 6) for i in driving for t in b[i]})
        return [(t, t in (taus[0], taus[-1])) for t in taus]

    def speed_records(self) -> list[tuple[float, float]]:
        """(route station, max speed m/s) where the road type speed changes along the route
        (a record holds from its s to the next record, OpenDRIVE 1.6 sec. 8.3)."""
        out: list[tuple[float, float]] = []
        for p in self.pieces:
            road, d = p.step.road, p.step.direction
            recs = sorted(road.speeds)
            if not recs:
                continue

            def speed_at(s: float, recs=recs) -> float:
                v = recs[0][1]
                for s_i, v_i in recs:
                    if s_i <= s + 1e-9:
                        v = v_i
                return v

            entry = 0.0 if d > 0 else road.length_m
            events = [(p.s0_m, speed_at(entry if d > 0 else entry - 1e-6))]
            for s_i, _ in recs:
                if 0.0 < s_i < road.length_m:
                    events.append((p.route_station(s_i), speed_at(s_i if d > 0 else s_i - 1e-6)))
            for station, v in sorted(events):
                if not out or abs(out[-1][1] - v) > 1e-9:
                    out.append((station, v))
        return out
