"""The analytic road: reference line, elevation and superelevation, lanes (OpenDRIVE semantics).

A surface point is P(s, t) = r(s) + t e_t(s): r(s) = (x(s), y(s), z(s)) is the reference line
(s is the plan-view arc length, z the elevation profile) and e_t is the lateral unit vector of the
reference-line frame, i.e. the horizontal left normal rotated about the 3-D tangent by the
superelevation phi (ASAM OpenDRIVE 1.6 sec. 7.3; the same construction as libOpenDRIVE).
Signs (docs/conventions.md): grade_rad = atan(dz/ds) > 0 uphill towards increasing s;
bank_rad = phi > 0 raises the left edge (OpenDRIVE superelevation, ISO 8855 roll sign), so a
left curve with normal superelevation has bank < 0. The normal is the unit normal of that
analytic surface (dP/ds x dP/dt), which tilts off the reference-frame normal where the bank or
grade changes along s. The reference-line frame is R_z(heading) R_y(-grade) R_x(bank), i.e.
its 3-2-1 Euler angles are exactly the thesis's road angles (digest sec. 1): theta_r (ISO
pitch, eqs. 2.6 and 2.18) = -grade_rad and phi_r (eq. 2.22) = bank_rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mjdrive.world.planview import PlanView
from mjdrive.world.profiles import CubicProfile


@dataclass(frozen=True)
class RoadPoint:
    """Exact road quantities at (s, t). Heading, curvature, grade and bank are those of the
    reference line at station s; position and `normal` (shape (..., 3)) are of the surface."""

    s_m: np.ndarray | float
    t_m: np.ndarray | float
    x_m: np.ndarray | float
    y_m: np.ndarray | float
    z_m: np.ndarray | float
    heading_rad: np.ndarray | float
    curvature_1pm: np.ndarray | float
    grade_rad: np.ndarray | float
    bank_rad: np.ndarray | float
    normal: np.ndarray


@dataclass(frozen=True)
class FrenetPoint:
    """Road coordinates of a world point: station s and lateral offset t (positive left)."""

    s_m: float
    t_m: float


@dataclass(frozen=True)
class SurfaceFrame:
    """Surface point and its partial derivatives dP/ds, dP/dt (arrays (..., 3))."""

    position: np.ndarray
    d_ds: np.ndarray
    d_dt: np.ndarray
    heading_rad: np.ndarray
    curvature_1pm: np.ndarray
    grade_rad: np.ndarray
    bank_rad: np.ndarray


@dataclass(frozen=True, eq=False)
class Road:
    """An immutable analytic road. Lanes: `lane_count` lanes of `lane_width_m`, the rightmost
    lane's right edge at t = `right_edge_t_m`; a paved shoulder of `shoulder_m` on both sides.
    Lane 0 is the rightmost lane."""

    name: str
    plan_view: PlanView
    elevation: CubicProfile
    superelevation: CubicProfile
    lane_count: int
    lane_width_m: float
    right_edge_t_m: float
    shoulder_m: float = 1.0
    length_m: float = field(default=-1.0)
    source: str = ""
    lanes: object | None = None  # world.route_lanes.RouteLanes for OpenDRIVE roads and routes
    lateral: object | None = None  # world.lateral_shape.RouteLateral: crossfall and shape
    _table: tuple = field(default=(), repr=False)

    def __post_init__(self) -> None:
        if self.length_m < 0:
            object.__setattr__(self, "length_m", self.plan_view.length_m)

    def _search_table(self) -> tuple:
        """The 2 m table of the reference line for an unguided `project`, built on first use
        (it is O(length); a plant never needs it: issue 20)."""
        if not self._table:
            s = np.linspace(0.0, self.length_m, max(2, int(np.ceil(self.length_m / 2.0)) + 1))
            pv = self.plan_view.evaluate(s)
            object.__setattr__(self, "_table", (s, pv.x_m, pv.y_m))
        return self._table

    # -- lanes -------------------------------------------------------------------------------
    @property
    def left_edge_t_m(self) -> float:
        """t of the leftmost lane's left edge."""
        return self.right_edge_t_m + self.lane_count * self.lane_width_m

    def lane_center_t_m(self, lane: int) -> float:
        """t of the centre of lane `lane` (0 = rightmost)."""
        if not 0 <= lane < self.lane_count:
            raise ValueError(f"lane must be in 0..{self.lane_count - 1}, got {lane}")
        return self.right_edge_t_m + (lane + 0.5) * self.lane_width_m

    def lateral_creases_t_m(self) -> list[float]:
        """Lateral stations where the cross-section has a crease (a crossfall crown at t = 0, the
        record t's of a lateral shape)."""
        return [] if self.lateral is None else self.lateral.creases_t_m()

    @property
    def drivable_t_m(self) -> tuple[float, float]:
        """Lateral extent of the paved surface (lanes plus shoulders)."""
        return (self.right_edge_t_m - self.shoulder_m, self.left_edge_t_m + self.shoulder_m)

    # -- exact queries -----------------------------------------------------------------------
    def frame(self, s, t=0.0) -> SurfaceFrame:
        """P(s, t) and its partial derivatives (see module docstring)."""
        s = np.asarray(s, dtype=float)
        t = np.asarray(t, dtype=float)
        pv = self.plan_view.evaluate(s)
        z = self.elevation.evaluate(s)
        dz = self.elevation.evaluate(s, 1)
        ddz = self.elevation.evaluate(s, 2)
        phi = self.superelevation.evaluate(s)
        dphi = self.superelevation.evaluate(s, 1)
        g = np.arctan(dz)
        dg = ddz / (1.0 + dz * dz)
        k = pv.curvature_1pm
        ch, sh = np.cos(pv.heading_rad), np.sin(pv.heading_rad)
        tx, ty = ch, sh  # horizontal tangent
        nx, ny = -sh, ch  # horizontal left normal
        sg, cg, sp, cp = np.sin(g), np.cos(g), np.sin(phi), np.cos(phi)
        a, b, c = -sg * sp, cp, cg * sp  # e_t = a T + b N + c Z
        da = -cg * dg * sp - sg * cp * dphi
        db = -sp * dphi
        dc = -sg * dg * sp + cg * cp * dphi
        et = np.stack([a * tx + b * nx, a * ty + b * ny, c], axis=-1)
        det = np.stack(
            [(da - b * k) * tx + (a * k + db) * nx, (da - b * k) * ty + (a * k + db) * ny, dc],
            axis=-1,
        )
        r = np.stack([pv.x_m, pv.y_m, z], axis=-1)
        dr = np.stack([tx, ty, dz], axis=-1)
        tt = t[..., None]
        position, d_ds, d_dt = r + tt * et, dr + tt * det, et
        if self.lateral is not None:  # + h e_h (world/crossfall.py, world/lateral_shape.py)
            from mjdrive.world.crossfall import frame_normal_and_rate

            h, dh_ds, dh_dt = (np.asarray(v, dtype=float) for v in self.lateral.height(s, t))
            e_h, de_h = frame_normal_and_rate(pv.heading_rad, g, phi, k, dg, dphi)
            position = position + h[..., None] * e_h
            d_ds = d_ds + dh_ds[..., None] * e_h + h[..., None] * de_h
            d_dt = d_dt + dh_dt[..., None] * e_h
        return SurfaceFrame(
            position=position,
            d_ds=d_ds,
            d_dt=d_dt,
            heading_rad=pv.heading_rad,
            curvature_1pm=k,
            grade_rad=g,
            bank_rad=phi,
        )

    def point(self, s, t=0.0) -> RoadPoint:
        """Exact position, heading, curvature, grade, bank and surface normal at (s, t)."""
        s_arr = np.asarray(s, dtype=float)
        t_arr = (
            np.broadcast_to(np.asarray(t, dtype=float), s_arr.shape)
            if np.ndim(t) == 0
            else np.asarray(t, dtype=float)
        )
        s_arr, t_arr = np.broadcast_arrays(s_arr, t_arr)
        f = self.frame(s_arr, t_arr)
        n = np.cross(f.d_ds, f.d_dt)
        n = n / np.linalg.norm(n, axis=-1, keepdims=True)
        out = dict(
            s_m=s_arr,
            t_m=t_arr,
            x_m=f.position[..., 0],
            y_m=f.position[..., 1],
            z_m=f.position[..., 2],
            heading_rad=f.heading_rad,
            curvature_1pm=f.curvature_1pm,
            grade_rad=f.grade_rad,
            bank_rad=f.bank_rad,
        )
        if s_arr.ndim == 0:
            out = {k: float(v) for k, v in out.items()}
        return RoadPoint(normal=n, **out)

    def project(self, x: float, y: float, s_guess: float | None = None) -> FrenetPoint:
        """(s, t) of the surface point whose horizontal position is (x, y).

        Warm-started Newton iteration: first the foot point on the reference line
        (step (p - r).T / (1 - kappa t)), then a 2-D Newton step on P_xy(s, t) = (x, y), which
        accounts for the bank tilting the cross-section. Without `s_guess` the start is the
        nearest point of a 2 m table of the reference line; with it the search stays local
        (steps are limited to 25 m), so it cannot jump to a far station that is equally near.
        """
        if s_guess is None:
            ts, tx, ty = self._search_table()
            s = float(ts[np.argmin((tx - x) ** 2 + (ty - y) ** 2)])
        else:
            s = float(min(max(s_guess, -10.0), self.length_m + 10.0))
        pose = self.plan_view.pose
        lat = 0.0
        for _ in range(50):
            rx, ry, h, k = pose(s)
            ch, sh = math.cos(h), math.sin(h)
            dx, dy = x - rx, y - ry
            along = dx * ch + dy * sh
            lat = -dx * sh + dy * ch
            step = min(max(along / max(1.0 - k * lat, 0.1), -25.0), 25.0)
            s += step
            if abs(step) < 1e-9:
                break
        if self.superelevation.is_zero and self.lateral is None:
            return FrenetPoint(s_m=s, t_m=lat)
        t = lat
        for _ in range(8):  # 2-D Newton on P_xy(s, t) = (x, y) with the banked cross-section
            rx, ry, h, k = pose(s)
            ch, sh = math.cos(h), math.sin(h)
            _, dz = self.elevation.value_and_slope(s)
            phi, dphi = self.superelevation.value_and_slope(s)
            sg = dz / math.sqrt(1.0 + dz * dz)
            a, b = -sg * math.sin(phi), math.cos(phi)  # e_t = a T + b N + (...) Z
            ex, ey = a * ch - b * sh, a * sh + b * ch
            fx, fy = rx + t * ex - x, ry + t * ey - y
            if fx * fx + fy * fy < 1e-22:
                break
            da = -sg * math.cos(phi) * dphi  # d(a)/ds, neglecting the grade-change term
            db = -math.sin(phi) * dphi
            ta, na = 1.0 + t * (da - b * k), t * (a * k + db)  # dP_xy/ds in (T, N)
            sx, sy = ta * ch - na * sh, ta * sh + na * ch
            det = sx * ey - sy * ex
            s -= (fx * ey - fy * ex) / det
            t -= (sx * fy - sy * fx) / det
        if self.lateral is not None:  # the height along e_h moves the point sideways too
            for _ in range(3):
                f = self.frame(s, t)
                fx, fy = float(f.position[0]) - x, float(f.position[1]) - y
                if fx * fx + fy * fy < 1e-22:
                    break
                sx, sy = float(f.d_ds[0]), float(f.d_ds[1])
                ex, ey = float(f.d_dt[0]), float(f.d_dt[1])
                det = sx * ey - sy * ex
                s -= (fx * ey - fy * ex) / det
                t -= (sx * fy - sy * fx) / det
        return FrenetPoint(s_m=s, t_m=t)
