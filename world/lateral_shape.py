"""OpenDRIVE lateral `shape` (1.6 sec. 8.4.3) and the route's lateral surface (crossfall + shape).

A road's shape is a set of cross-section polynomials: at station s_i, records (t_j, a, b, c, d)
give h = a + b dt + c dt^2 + d dt^3 with dt = t - t_j for t_j <= t < t_{j+1} (the first record
also below its t, the last beyond); between two stations the heights are interpolated linearly
in s. Like crossfall, h is added along the reference frame's normal. `RouteLateral` is what a
route `Road` holds: the route's crossfall profiles plus each piece's road shape, mapped into
route coordinates (S, tau), and the lanes' heights (`world.lane_height`); its creases (shape
record t's, the crossfall crown) become strip edges of the MuJoCo surface.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from mjdrive.world.crossfall import Crossfall


@dataclass(frozen=True)
class RoadShape:
    """groups: ((s_i, ((t_j, a, b, c, d), ...)), ...), s_i increasing, t_j increasing."""

    groups: tuple

    def _section(self, k: int, t: float) -> tuple[float, float]:
        rows = self.groups[k][1]
        j = min(max(bisect.bisect_right([r[0] for r in rows], t) - 1, 0), len(rows) - 1)
        t0, a, b, c, d = rows[j]
        u = t - t0
        return a + u * (b + u * (c + u * d)), b + u * (2 * c + 3 * d * u)

    def height(self, s: float, t: float) -> tuple[float, float, float]:
        """(h, dh/ds, dh/dt) at one point (road frame)."""
        starts = [g[0] for g in self.groups]
        k = min(max(bisect.bisect_right(starts, s) - 1, 0), len(starts) - 1)
        h0, g0 = self._section(k, t)
        if k + 1 >= len(starts) or s < starts[0]:
            return h0, 0.0, g0
        h1, g1 = self._section(k + 1, t)
        w = (s - starts[k]) / (starts[k + 1] - starts[k])
        return (1 - w) * h0 + w * h1, (h1 - h0) / (starts[k + 1] - starts[k]), (1 - w) * g0 + w * g1

    @property
    def t_breaks(self) -> list[float]:
        return sorted({r[0] for _, rows in self.groups for r in rows})


@dataclass(frozen=True)
class ShapePiece:
    """A road's shape on route stations [s0, s1): s_road = entry + direction (S - s0),
    t_road = direction tau (pieces with a shape are never laterally shifted)."""

    shape: RoadShape
    s0_m: float
    s1_m: float
    entry_m: float
    direction: int


@dataclass(frozen=True)
class RouteLateral:
    """The route's lateral surface h(S, tau): crossfall (`world.crossfall`) plus shapes."""

    crossfall: Crossfall
    shapes: tuple[ShapePiece, ...] = ()
    lane_heights: object | None = None  # world.lane_height.RouteLaneHeights

    @property
    def is_zero(self) -> bool:
        return self.crossfall.is_zero and not self.shapes and self.lane_heights is None

    def height(self, s, t):
        h, dh_ds, dh_dt = self.crossfall.height(s, t)
        if self.lane_heights is not None:
            lh = self.lane_heights.height(s, t)
            h, dh_ds, dh_dt = h + lh[0], dh_ds + lh[1], dh_dt + lh[2]
        if not self.shapes:
            return h, dh_ds, dh_dt
        h, dh_ds, dh_dt = (np.array(v, dtype=float) for v in (h, dh_ds, dh_dt))
        ss, tt = np.broadcast_arrays(np.asarray(s, dtype=float), np.asarray(t, dtype=float))
        for p in self.shapes:
            mask = (ss >= p.s0_m) & (ss < p.s1_m)
            for idx in zip(*np.nonzero(mask), strict=True) if mask.ndim else ([()] if mask else []):
                a, b, c = p.shape.height(
                    p.entry_m + p.direction * (float(ss[idx]) - p.s0_m),
                    p.direction * float(tt[idx]),
                )
                h[idx] += a
                dh_ds[idx] += p.direction * b
                dh_dt[idx] += p.direction * c
        return h, dh_ds, dh_dt

    def bank_offset(self, s: float, t: float) -> float:
        """Local bank added by the cross-section's slope: atan(dh/dt) (scalar)."""
        _, _, slope = self.height(s, t)
        return math.atan(float(slope))

    def rate(self, s: np.ndarray) -> float:
        """Largest twist d2h/ds dt (crossfall rate; a shape's slope change between stations)."""
        r = self.crossfall.rate(s)
        for p in self.shapes:
            groups = p.shape.groups
            for k in range(len(groups) - 1):
                ds = groups[k + 1][0] - groups[k][0]
                for t in np.linspace(-15.0, 15.0, 61):
                    r = max(r, abs(p.shape._section(k + 1, t)[1] - p.shape._section(k, t)[1]) / ds)
        return r

    @property
    def s_m(self) -> np.ndarray:
        extra = [p.s0_m + abs(g[0] - p.entry_m) for p in self.shapes for g in p.shape.groups]
        if self.lane_heights is not None:
            extra += self.lane_heights.s_m
        return np.union1d(self.crossfall.s_m, extra)

    def creases_t_m(self) -> list[float]:
        out = set() if self.crossfall.is_zero else {0.0}
        for p in self.shapes:
            out |= {p.direction * t for t in p.shape.t_breaks}
        return sorted(out)
