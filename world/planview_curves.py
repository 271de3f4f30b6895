"""Plan-view curves that are not clothoids: OpenDRIVE `poly3` / `paramPoly3` and offset curves.

A `ParamCubic` is the closed form of ASAM OpenDRIVE 1.6 sec. 7.6.6 and 7.6.7:
u(p) = aU + bU p + cU p^2 + dU p^3, v(p) = aV + ... in the record's local frame (origin x, y,
rotated by hdg). `poly3` is the special case u = p, v = a + b u + c u^2 + d u^3, ending where
its arc length equals the record's length; `paramPoly3` ends at p = length (pRange arcLength)
or p = 1 (pRange normalized). Positions, heading and curvature are evaluated from the closed form
at the parameter p(s) of station s; p(s) inverts the arc length
a(p) = int_0^p sqrt(u'^2 + v'^2) dq, integrated by 16-point Gauss-Legendre on a knot table (the
integrand is smooth, so the quadrature is exact to machine precision) and inverted by Newton
steps from a cubic-Hermite first guess. A paramPoly3's stated length and the true arc length of
p in [0, p_end] differ slightly in real files (1e-6 relative): the station is scaled by
true/stated so that the curve ends exactly at p_end when s reaches the record's length.

An `OffsetCurve` is a base curve shifted by a constant lateral offset c (left positive): the
reference line of a route piece whose road's centre lane sits at c (OpenDRIVE junction roads
written with a `laneOffset`). Its arc length is exactly a - c (theta(a) - theta(0)) with a the
base arc length and theta the heading, its curvature k / (1 - k c).
"""

from __future__ import annotations

import bisect
import math

import numpy as np

_GL16_X, _GL16_W = np.polynomial.legendre.leggauss(16)
_GL16_X = 0.5 * (_GL16_X + 1.0)
_GL16_W = 0.5 * _GL16_W

Pose = tuple[float, float, float, float]  # x, y, heading, curvature


def _wrap(a):
    return (a + np.pi) % (2.0 * np.pi) - np.pi


class ParamCubic:
    """One poly3/paramPoly3 record; `reverse=True` runs it from its end to its start."""

    def __init__(
        self,
        *,
        x_m: float,
        y_m: float,
        heading_rad: float,
        u: tuple[float, float, float, float],
        v: tuple[float, float, float, float],
        length_m: float,
        p_end: float | None,
        reverse: bool = False,
    ) -> None:
        self.x0, self.y0, self.hdg = x_m, y_m, heading_rad
        self.u, self.v = tuple(map(float, u)), tuple(map(float, v))
        self.length_m = length_m
        self.reverse = reverse
        self._du = np.array([self.u[1], 2 * self.u[2], 3 * self.u[3]])
        self._dv = np.array([self.v[1], 2 * self.v[2], 3 * self.v[3]])
        if p_end is None:  # poly3: p runs until the arc length reaches the stated length
            p_end = length_m
            for _ in range(50):
                step = (self._arc(0.0, p_end) - length_m) / self._speed(np.asarray(p_end))
                p_end -= float(step)
                if abs(step) < 1e-13 * max(1.0, length_m):
                    break
        self.p_end = float(p_end)
        n = max(8, int(math.ceil(self.length_m / 2.0)))
        self._p = np.linspace(0.0, self.p_end, n + 1)
        seg = np.array([self._arc(a, b) for a, b in zip(self._p[:-1], self._p[1:], strict=True)])
        self._a = np.concatenate([[0.0], np.cumsum(seg)])
        self.true_length_m = float(self._a[-1])
        self.scale = self.true_length_m / self.length_m  # true arc length per station metre
        self._dpda = 1.0 / self._speed(self._p)
        self._a_list = self._a.tolist()
        h = self._local_heading(self._p)
        self._h_table = np.unwrap(h)

    # -- closed form ---------------------------------------------------------------------------
    def _speed(self, p):
        du = self._du[0] + p * (self._du[1] + p * self._du[2])
        dv = self._dv[0] + p * (self._dv[1] + p * self._dv[2])
        return np.sqrt(du * du + dv * dv)

    def _arc(self, p0: float, p1: float) -> float:
        """Arc length between parameters p0 and p1 (16-point Gauss-Legendre, 8 sub-intervals)."""
        edges = np.linspace(p0, p1, 9)
        q = edges[:-1, None] + (edges[1:, None] - edges[:-1, None]) * _GL16_X
        return float(np.sum(self._speed(q) * _GL16_W * (edges[1:, None] - edges[:-1, None])))

    def _local_heading(self, p):
        du = self._du[0] + p * (self._du[1] + p * self._du[2])
        dv = self._dv[0] + p * (self._dv[1] + p * self._dv[2])
        return np.arctan2(dv, du)

    def point_at_parameter(self, p):
        """Closed-form (x, y) at parameter p (world frame)."""
        p = np.asarray(p, dtype=float)
        uu = self.u[0] + p * (self.u[1] + p * (self.u[2] + p * self.u[3]))
        vv = self.v[0] + p * (self.v[1] + p * (self.v[2] + p * self.v[3]))
        c, s = math.cos(self.hdg), math.sin(self.hdg)
        return self.x0 + c * uu - s * vv, self.y0 + s * uu + c * vv

    def parameter(self, station):
        """p at a station (m from the record's start in its own direction; array or float)."""
        st = np.asarray(station, dtype=float)
        a = np.clip(st * self.scale, 0.0, self.true_length_m)
        if self.reverse:
            a = self.true_length_m - a
        i = np.clip(np.searchsorted(self._a, a, side="right") - 1, 0, len(self._a) - 2)
        a0, a1 = self._a[i], self._a[i + 1]
        p0, p1 = self._p[i], self._p[i + 1]
        h = a1 - a0
        x = (a - a0) / h
        m0, m1 = self._dpda[i] * h, self._dpda[i + 1] * h
        h00, h10 = 2 * x**3 - 3 * x**2 + 1, x**3 - 2 * x**2 + x
        h01, h11 = -2 * x**3 + 3 * x**2, x**3 - x**2
        p = h00 * p0 + h10 * m0 + h01 * p1 + h11 * m1  # cubic Hermite first guess
        for _ in range(3):  # Newton on a(p) = a, the arc from the knot by Gauss-Legendre
            q = p0[..., None] + (p - p0)[..., None] * _GL16_X
            arc = a0 + np.sum(self._speed(q) * _GL16_W, axis=-1) * (p - p0)
            p = p - (arc - a) / self._speed(p)
        return p

    def evaluate(self, station):
        """(x, y, heading, curvature, curvature rate) at stations (arrays); beyond the ends the
        curve continues along its end tangent (as a line extrapolates)."""
        st = np.asarray(station, dtype=float)
        inside = np.clip(st, 0.0, self.length_m)
        p = self.parameter(inside)
        x, y = self.point_at_parameter(p)
        du = self._du[0] + p * (self._du[1] + p * self._du[2])
        dv = self._dv[0] + p * (self._dv[1] + p * self._dv[2])
        ddu, ddv = self._du[1] + 2 * p * self._du[2], self._dv[1] + 2 * p * self._dv[2]
        dddu, dddv = 2 * self._du[2], 2 * self._dv[2]
        sp2 = du * du + dv * dv
        cross = du * ddv - dv * ddu
        k = cross / sp2**1.5
        dk_dp = ((du * dddv - dv * dddu) * sp2 - 3.0 * cross * (du * ddu + dv * ddv)) / sp2**2.5
        dk = dk_dp / np.sqrt(sp2)
        # continuous heading: the branch of atan2 nearest the knot table's unwrapped value
        i = np.clip(np.searchsorted(self._p, p, side="right") - 1, 0, len(self._p) - 1)
        h_ref = self._h_table[i]
        h = h_ref + _wrap(np.arctan2(dv, du) - h_ref) + self.hdg
        if self.reverse:
            h, k = h + np.pi, -k
        beyond = (st - inside) * self.scale
        return x + beyond * np.cos(h), y + beyond * np.sin(h), h, k, dk

    def pose(self, station: float) -> Pose:
        x, y, h, k, _ = self.evaluate(station)
        return float(x), float(y), float(h), float(k)

    @property
    def start_pose(self) -> Pose:
        return self.pose(0.0)

    @property
    def end_pose(self) -> Pose:
        return self.pose(self.length_m)


class OffsetCurve:
    """`base` (an object with `evaluate(station)` and `length_m`, stations = arc length)
    shifted left by a constant `offset_m`. Station = the offset curve's own arc length."""

    def __init__(self, base, offset_m: float) -> None:
        self.base, self.c = base, float(offset_m)
        _, _, h0, k0, _ = base.evaluate(0.0)
        self._h0 = float(h0)
        n = max(8, int(math.ceil(base.length_m / 0.5)))
        self._a = np.linspace(0.0, base.length_m, n + 1)
        _, _, h, k, _ = base.evaluate(self._a)
        if np.any(1.0 - np.asarray(k) * self.c <= 0.05):
            raise ValueError(
                f"offset {self.c} m reaches the centre of curvature (radius "
                f"{1.0 / np.max(np.abs(k)):.2f} m)"
            )
        self._s = self._a - self.c * (np.asarray(h) - self._h0)
        self.length_m = float(self._s[-1])
        self._s_list = self._s.tolist()

    def _base_station(self, s):
        s = np.asarray(s, dtype=float)
        a = np.interp(s, self._s, self._a)
        for _ in range(4):  # Newton on a - c (theta(a) - theta0) = s
            _, _, h, k, _ = self.base.evaluate(a)
            a = a - (a - self.c * (h - self._h0) - s) / (1.0 - k * self.c)
        return a

    def evaluate(self, station):
        a = self._base_station(station)
        x, y, h, k, dk = self.base.evaluate(a)
        f = 1.0 - k * self.c
        return (x - self.c * np.sin(h), y + self.c * np.cos(h), h, k / f, dk / f**3)

    def base_station(self, station: float) -> float:
        """Arc length on the base curve for a station on the offset curve."""
        return float(self._base_station(station))

    def pose(self, station: float) -> Pose:
        x, y, h, k, _ = self.evaluate(station)
        return float(x), float(y), float(h), float(k)


def find_interval(stations: list[float], s: float) -> int:
    """Index i with stations[i] <= s < stations[i + 1] (clamped)."""
    return min(max(bisect.bisect_right(stations, s) - 1, 0), len(stations) - 1)
