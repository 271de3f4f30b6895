"""The plan view of a road's reference line: lines, arcs and clothoids (ASAM OpenDRIVE planView).

Every segment has curvature linear in station s (line: 0, arc: constant, spiral: linear), so the
heading is a quadratic in s and exact. Positions are the integrals of (cos, sin) of that heading;
they are evaluated by 8-point Gauss-Legendre quadrature from knots placed so that the heading
changes by at most 0.1 rad between knots, which makes the quadrature exact to machine precision
(the truncation term is below 1e-20 m for a quadratic phase of 0.1 rad). Tests check it against
the Fresnel-integral closed form.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

_GL_X, _GL_W = np.polynomial.legendre.leggauss(8)
_GL_X = 0.5 * (_GL_X + 1.0)  # nodes on [0, 1]
_GL_W = 0.5 * _GL_W
_GL_NODES = tuple(zip(_GL_X.tolist(), _GL_W.tolist(), strict=True))
_MAX_KNOT_HEADING_RAD = 0.1
_MAX_KNOT_SPACING_M = 50.0

SEGMENT_TYPES = ("line", "arc", "spiral")  # the TOML types; OpenDRIVE adds poly3, paramPoly3


@dataclass(frozen=True)
class Segment:
    """One planView geometry record. `x_m`, `y_m`, `heading_rad` are the start pose; None means
    "continue from the end of the previous segment" (TOML roads chain; OpenDRIVE gives poses).
    A segment with a `curve` (`world.planview_curves`: poly3, paramPoly3, an offset curve) is
    evaluated by that object; its curvature fields are then informational."""

    kind: str
    length_m: float
    curvature_start_1pm: float
    curvature_end_1pm: float
    x_m: float | None = None
    y_m: float | None = None
    heading_rad: float | None = None
    curve: object | None = None


@dataclass(frozen=True)
class PlanSample:
    """Reference-line pose at stations s (arrays)."""

    x_m: np.ndarray
    y_m: np.ndarray
    heading_rad: np.ndarray
    curvature_1pm: np.ndarray
    curvature_rate_1pm2: np.ndarray


def _advance(x, y, hdg, k, dk, u):
    """Exact pose after arc length u on a path with heading hdg + k u + dk u^2 / 2."""
    uu = np.multiply.outer(u, _GL_X)
    th = hdg[..., None] + k[..., None] * uu + 0.5 * dk[..., None] * uu * uu
    x_new = x + u * np.sum(_GL_W * np.cos(th), axis=-1)
    y_new = y + u * np.sum(_GL_W * np.sin(th), axis=-1)
    return x_new, y_new


class PlanView:
    """A chain of segments with knots for fast exact evaluation. Immutable after construction."""

    def __init__(
        self,
        segments: list[Segment],
        *,
        x0_m: float = 0.0,
        y0_m: float = 0.0,
        heading0_rad: float = 0.0,
    ) -> None:
        if not segments:
            raise ValueError("a plan view needs at least one segment")
        ks, kx, ky, kh, kk, kd = [], [], [], [], [], []
        xk = yk = hk = kprev = 0.0  # pose and curvature of the current knot
        starts = []
        s = 0.0
        x, y, h = x0_m, y0_m, heading0_rad
        curves: list = []  # per knot: the curve object evaluating it, or None
        for seg in segments:
            if seg.x_m is not None:
                x, y, h = seg.x_m, seg.y_m, seg.heading_rad
            starts.append(s)
            if seg.curve is not None:
                ks.append(s)
                kx.append(x)
                ky.append(y)
                kh.append(h)
                kk.append(0.0)
                kd.append(0.0)
                curves.append(seg.curve)
                x, y, h, kprev = seg.curve.pose(seg.length_m)
                s += seg.length_m
                continue
            dk = (seg.curvature_end_1pm - seg.curvature_start_1pm) / seg.length_m
            kmax = max(abs(seg.curvature_start_1pm), abs(seg.curvature_end_1pm))
            n = max(
                1,
                int(np.ceil(seg.length_m * kmax / _MAX_KNOT_HEADING_RAD)),
                int(np.ceil(seg.length_m / _MAX_KNOT_SPACING_M)),
            )
            h_step = seg.length_m / n
            for i in range(n):
                u0 = i * h_step
                k_here = seg.curvature_start_1pm + dk * u0
                if i == 0:
                    xk, yk, hk = x, y, h
                else:
                    xk, yk = _advance(
                        np.asarray(xk),
                        np.asarray(yk),
                        np.asarray(hk),
                        np.asarray(kprev),
                        np.asarray(dk),
                        np.asarray(h_step),
                    )
                    xk, yk = float(xk), float(yk)
                    hk = hk + kprev * h_step + 0.5 * dk * h_step**2
                ks.append(s + u0)
                curves.append(None)
                kx.append(xk)
                ky.append(yk)
                kh.append(hk)
                kk.append(k_here)
                kd.append(dk)
                kprev = k_here
            x, y = (
                float(v)
                for v in _advance(
                    np.asarray(xk),
                    np.asarray(yk),
                    np.asarray(hk),
                    np.asarray(kprev),
                    np.asarray(dk),
                    np.asarray(h_step),
                )
            )
            h = hk + kprev * h_step + 0.5 * dk * h_step**2
            s += seg.length_m
        self.segments = tuple(segments)
        self.segment_starts_m = np.array(starts)
        self.length_m = s
        self._ks = np.array(ks)
        self._ks_tail = self._ks[1:].copy()
        self._kx = np.array(kx)
        self._ky = np.array(ky)
        self._kh = np.array(kh)
        self._kk = np.array(kk)
        self._kd = np.array(kd)
        self.end_pose = (x, y, h)
        self._knots_list = ks
        self._kx_list, self._ky_list, self._kh_list = kx, ky, kh
        self._kk_list, self._kd_list = kk, kd
        self._curves = curves
        self._curve_knots = [i for i, c in enumerate(curves) if c is not None]

    def _knot(self, s_m: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """(knot index, distance past that knot) of each station; beyond the ends the first
        or last knot."""
        s = np.asarray(s_m, dtype=float)
        # max(searchsorted(knots, s) - 1, 0) in one call: the count of the knots after the
        # first at or before s
        i = np.searchsorted(self._ks_tail, s, side="right")
        return i, s - self._ks[i]

    def evaluate(self, s_m: np.ndarray | float) -> PlanSample:
        """Pose at stations s; beyond the ends the first/last segment is extrapolated."""
        i, u = self._knot(s_m)
        k0, dk, h0 = self._kk[i], self._kd[i], self._kh[i]
        x, y = _advance(self._kx[i], self._ky[i], h0, k0, dk, u)
        heading, kappa, rate = h0 + k0 * u + 0.5 * dk * u * u, k0 + dk * u, dk + 0.0 * u
        for j in self._curve_knots:
            mask = i == j
            if np.any(mask):
                cx, cy, ch, ck, cd = self._curves[j].evaluate(u[mask])
                x, y, heading, kappa, rate = (
                    np.array(a, dtype=float) for a in (x, y, heading, kappa, rate)
                )
                x[mask], y[mask], heading[mask], kappa[mask], rate[mask] = cx, cy, ch, ck, cd
        return PlanSample(
            x_m=x,
            y_m=y,
            heading_rad=heading,
            curvature_1pm=kappa,
            curvature_rate_1pm2=rate,
        )

    def curvature(self, s_m: np.ndarray | float) -> np.ndarray:
        """`evaluate(s).curvature_1pm` alone (a camera's preview): the same arithmetic
        without the positions, which are most of `evaluate`'s cost."""
        i, u = self._knot(s_m)
        kappa = self._kk[i] + self._kd[i] * u
        for j in self._curve_knots:
            mask = i == j
            if np.any(mask):
                kappa = np.array(kappa, dtype=float)
                kappa[mask] = self._curves[j].evaluate(u[mask])[3]
        return kappa

    def pose(self, s_m: float) -> tuple[float, float, float, float]:
        """Scalar fast path of `evaluate`: (x, y, heading, curvature) at one station."""
        i = min(max(bisect.bisect_right(self._knots_list, s_m) - 1, 0), len(self._knots_list) - 1)
        u = s_m - self._knots_list[i]
        curve = self._curves[i]
        if curve is not None:
            return curve.pose(u)
        h0, k0, dk = self._kh_list[i], self._kk_list[i], self._kd_list[i]
        cx = cy = 0.0
        for xi, wi in _GL_NODES:
            v = u * xi
            th = h0 + v * (k0 + 0.5 * dk * v)
            cx += wi * math.cos(th)
            cy += wi * math.sin(th)
        return (
            self._kx_list[i] + u * cx,
            self._ky_list[i] + u * cy,
            h0 + u * (k0 + 0.5 * dk * u),
            k0 + dk * u,
        )

    def curvature_breaks_m(self) -> np.ndarray:
        """Segment boundaries (stations where the curvature rate changes)."""
        return np.append(self.segment_starts_m, self.length_m)
