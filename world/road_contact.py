"""The analytic road under a wheel: the foot point of a sphere centre on the exact surface.

A rigid sphere of centre c touches the surface P(s, t) (`world.road`) where c - P is along the
surface normal, i.e. at the stationary point of |c - P(s, t)|^2:

    g(s, t) = [(c - P) . P_s, (c - P) . P_t] = 0.

`foot_points` solves it by Gauss-Newton, (s, t) += G^-1 g with G = [[P_s.P_s, P_s.P_t],
[P_t.P_s, P_t.P_t]] (the first fundamental form; the neglected term (c - P) . P_ss is the
sphere radius times the normal curvature, ~0.3 m x 0.014 1/m on a 60 deg bank at R = 125 m, so
each iteration shrinks the error ~250 times), warm-started from the last solution. The plane
tangent to the surface there (normal n = P_s x P_t / |...|) is the contact surface a wheel
feels (`vehicle.wheel_contact`): exact in height and normal at the contact point. Where lane
heights (`world.lane_height`) make a step in the surface, the wall of a step nearer to c than
the foot point takes its place (`_nearest_step`): one plane per wheel, so a wheel pressed
against a kerb meets the nearer of the kerb and the ground, not both.

`pack_road` flattens the road (plan-view knots, elevation and superelevation records, the
quadrature nodes) into float64 arrays for the compiled evaluator (`vehicle.wheel_contact_native`),
which repeats `Road.frame` and this solver operation for operation. Their size is the road's
record count (a plan-view knot per 0.1 rad of heading or 50 m), not a surface tessellation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mjdrive.world import planview
from mjdrive.world.road import Road

MAX_ITERATIONS = 20
STEP_TOLERANCE_M = 1e-10
MAX_STEP_M = 5.0  # a Newton step is clipped to this (a far start stays on its branch)
STEP_REACH_M = 1.0  # lane-height steps this close (laterally) to a foot point are checked


@dataclass(frozen=True)
class FootPoints:
    """Per sphere: road coordinates (s, t), surface point, unit normal, iterations used and
    whether the step fell below `STEP_TOLERANCE_M` within `MAX_ITERATIONS`."""

    s_m: np.ndarray
    t_m: np.ndarray
    position: np.ndarray
    normal: np.ndarray
    iterations: np.ndarray
    converged: np.ndarray


def _clip(x: np.ndarray) -> np.ndarray:
    return np.minimum(np.maximum(x, -MAX_STEP_M), MAX_STEP_M)


def foot_points(road: Road, centres: np.ndarray, s0: np.ndarray, t0: np.ndarray) -> FootPoints:
    """Closest surface points to `centres` (n, 3), from the start (s0, t0) (n,) each.

    Every sphere iterates until its own step is below `STEP_TOLERANCE_M` (the others are not
    moved), as the compiled solver does per wheel.
    """
    c = np.asarray(centres, dtype=float)
    s = np.array(s0, dtype=float)
    t = np.array(t0, dtype=float)
    n = len(s)
    active = np.ones(n, dtype=bool)
    iterations = np.zeros(n, dtype=int)
    for _ in range(MAX_ITERATIONS):
        f = road.frame(s[active], t[active])
        d = c[active] - f.position
        ps, pt = f.d_ds, f.d_dt
        a11 = np.sum(ps * ps, axis=-1)
        a12 = np.sum(ps * pt, axis=-1)
        a22 = np.sum(pt * pt, axis=-1)
        b1 = np.sum(d * ps, axis=-1)
        b2 = np.sum(d * pt, axis=-1)
        det = a11 * a22 - a12 * a12
        ds = _clip((a22 * b1 - a12 * b2) / det)
        dt = _clip((a11 * b2 - a12 * b1) / det)
        s[active] += ds
        t[active] += dt
        iterations[active] += 1
        done = np.maximum(np.abs(ds), np.abs(dt)) < STEP_TOLERANCE_M
        idx = np.flatnonzero(active)
        active[idx[done]] = False
        if not active.any():
            break
    f = road.frame(s, t)
    normal = np.cross(f.d_ds, f.d_dt)
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    position = np.array(f.position, dtype=float)
    steps = None if road.lateral is None else getattr(road.lateral, "lane_heights", None)
    if steps is not None:
        for w in range(n):
            _nearest_step(road, steps, c[w], s[w], t[w], position[w], normal[w])
    return FootPoints(
        s_m=s,
        t_m=t,
        position=position,
        normal=normal,
        iterations=iterations,
        converged=~active,
    )


def _nearest_step(road: Road, steps, c, s, t, position, normal) -> None:
    """Where a lane-height step (a kerb, `world.lane_height`) is nearer to the centre c than
    the foot point, move the contact to the nearest point Q of the step's wall (the segment
    between the surface points just either side of it, at the foot's station) with the normal
    (c - Q) / |c - Q|: a sphere touching that plane touches the kerb's edge or wall exactly
    there. `position` and `normal` are updated in place."""
    best = float(np.linalg.norm(c - position))
    for (sa, ta), (sb, tb) in steps.steps_near(float(s), float(t), STEP_REACH_M):
        pa, pb = road.frame(np.array([sa, sb]), np.array([ta, tb])).position
        u = pb - pa
        x = min(max(float(np.dot(c - pa, u) / np.dot(u, u)), 0.0), 1.0)
        q = pa + x * u
        d = float(np.linalg.norm(c - q))
        if d < best:
            best = d
            position[:] = q
            normal[:] = (c - q) / d


def plane_quaternion(normal: np.ndarray) -> np.ndarray:
    """(w, x, y, z) quaternions (n, 4) of the shortest rotation taking +z to `normal` (n, 3):
    the frame of a plane geom whose normal is `normal`."""
    nx, ny, nz = normal[..., 0], normal[..., 1], normal[..., 2]
    q = np.stack([1.0 + nz, -ny, nx, np.zeros_like(nz)], axis=-1)
    return q / np.sqrt(np.sum(q * q, axis=-1, keepdims=True))


@dataclass(frozen=True)
class PackedRoad:
    """The road as flat float64 arrays (C order): `knots` (n, 6) rows (s, x, y, heading,
    curvature, curvature rate); `elevation`, `superelevation` (m, 5) rows (s, a, b, c, d);
    `quadrature` (2, 8) the plan view's Gauss-Legendre nodes and weights on [0, 1]."""

    knots: np.ndarray
    elevation: np.ndarray
    superelevation: np.ndarray
    quadrature: np.ndarray


# The Road fields the compiled evaluator reproduces; a road with more (a lateral shape, lane
# heights) or another `frame` is evaluated in Python only (`pack_road` returns None).
# Fields that say nothing about the surface (the lanes on it), and fields the compiled evaluator
# packs only when they are empty (`lateral`: crossfall and shape).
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


def pack_road(road: Road) -> PackedRoad | None:
    """Flatten `road` for the compiled evaluator (the same numbers `Road.frame` uses), or None
    if the road's surface has features the compiled `Road.frame` does not reproduce."""
    fields = set(getattr(type(road), "__dataclass_fields__", {}))
    if type(road).frame is not Road.frame or fields - SURFACE_NEUTRAL_FIELDS != PACKED_FIELDS:
        return None
    if road.lateral is not None or road.plan_view._curve_knots:
        return None  # crossfall or a lateral shape; a poly3 / paramPoly3 / offset-curve segment
    pv = road.plan_view
    knots = np.ascontiguousarray(
        np.stack([pv._ks, pv._kx, pv._ky, pv._kh, pv._kk, pv._kd], axis=1), dtype=float
    )

    def records(profile) -> np.ndarray:
        return np.ascontiguousarray(
            np.column_stack([profile.s_m, profile.coefficients]), dtype=float
        )

    return PackedRoad(
        knots=knots,
        elevation=records(road.elevation),
        superelevation=records(road.superelevation),
        quadrature=np.ascontiguousarray(np.stack([planview._GL_X, planview._GL_W]), dtype=float),
    )
