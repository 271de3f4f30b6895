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

The surface is only piecewise smooth: at a record station of a piecewise-linear bank (dphi/ds
jumps, so P_s jumps by t dphi/ds along the normal), of the grade, crossfall or shape, and
along the crossfall crown or a shape's record t, it has a crease. Over a ridge the centres in
a wedge of width (height x kink angle) have their closest point on the crease and no
stationary point either side: Gauss-Newton swings across it for `MAX_ITERATIONS` (the rare
"did not converge" warning of public-road runs: docs/roads.md, "Creases"). A step reversing
the one before without shrinking to half (`_swings`) across a station of `road_creases`
hands the solve to `_crease_foot`, which solves along the crease and checks that it is the
closest point there.

The compiled evaluator (`vehicle.wheel_contact_native`) repeats this solver on the road as
`world.road_pack.pack_road` flattens it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mjdrive.world.lane_height import MIN_STEP_M
from mjdrive.world.road import Road

MAX_ITERATIONS = 20
STEP_TOLERANCE_M = 1e-10
MAX_STEP_M = 5.0  # a Newton step is clipped to this (a far start stays on its branch)
CREASE_SIDE_M = 1e-9  # a crease's sides are read this far off it
STEP_REACH_M = 1.0  # lane-height steps this close (laterally) to a foot point are checked


@dataclass(frozen=True)
class FootPoints:
    """Per sphere: road coordinates (s, t), surface point, unit normal, iterations used,
    whether the step fell below `STEP_TOLERANCE_M` within `MAX_ITERATIONS` (or the foot was
    found on a crease) and whether it is on a crease."""

    s_m: np.ndarray
    t_m: np.ndarray
    position: np.ndarray
    normal: np.ndarray
    iterations: np.ndarray
    converged: np.ndarray
    on_crease: np.ndarray  # True where the foot point is a ridge's crease point (`_crease_foot`)


def _clip(x: np.ndarray) -> np.ndarray:
    return np.minimum(np.maximum(x, -MAX_STEP_M), MAX_STEP_M)


def foot_points(road: Road, centres: np.ndarray, s0: np.ndarray, t0: np.ndarray) -> FootPoints:
    """Closest surface points to `centres` (n, 3), from the start (s0, t0) (n,) each.

    Every sphere iterates until its own step is below `STEP_TOLERANCE_M`, or until the steps
    still to come are: the iteration converges linearly, at the ratio r of a step to the one
    before (the distance to the surface times its curvature, about 1e-4 on a highway), so
    after a step the rest sum to about step r / (1 - r); it stops when that is below the
    tolerance and r < 1/2 (saving the confirming iteration). The others are not moved; the
    compiled solver (`vehicle.wheel_contact_native`) does the same per wheel.
    """
    c = np.asarray(centres, dtype=float)
    s = np.array(s0, dtype=float)
    t = np.array(t0, dtype=float)
    n = len(s)
    active = np.ones(n, dtype=bool)
    iterations = np.zeros(n, dtype=int)
    last = np.zeros(n)  # each sphere's previous step
    last_ds, last_dt = np.zeros(n), np.zeros(n)  # and its components
    creases = None  # road_creases(road), read at the first swing
    on_crease: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # sphere -> (position, normal)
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
        idx = np.flatnonzero(active)
        step, before = np.maximum(np.abs(ds), np.abs(dt)), last[idx]
        with np.errstate(divide="ignore", invalid="ignore"):
            rest = step * step / (before - step)  # the steps to come (linear convergence)
        done = (step < STEP_TOLERANCE_M) | (
            (iterations[idx] > 1) & (step < 0.5 * before) & (rest < STEP_TOLERANCE_M)
        )
        swing = _swings(ds, last_ds[idx]) | _swings(dt, last_dt[idx])
        swing &= ~done & (iterations[idx] > 1)
        for j in np.flatnonzero(swing):  # rare: a wheel over a ridge (module docstring)
            w = int(idx[j])
            creases = road_creases(road) if creases is None else creases
            hit = _crease_foot(road, creases, c[w], (s[w] - ds[j], s[w]), (t[w] - dt[j], t[w]))
            if hit is not None:
                s[w], t[w], extra, position_w, normal_w = hit
                iterations[w] += extra
                on_crease[w] = (position_w, normal_w)
                done[j] = True
        last[idx] = step
        last_ds[idx], last_dt[idx] = ds, dt
        active[idx[done]] = False
        if not active.any():
            break
    f = road.frame(s, t)
    normal = np.cross(f.d_ds, f.d_dt)
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    position = np.array(f.position, dtype=float)
    for w, (position_w, normal_w) in on_crease.items():
        position[w], normal[w] = position_w, normal_w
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
        on_crease=np.isin(np.arange(n), list(on_crease)),
    )


def road_creases(road: Road) -> tuple[np.ndarray, np.ndarray]:
    """Where the surface may have a crease: the stations (sorted) of the elevation,
    superelevation and lateral records (a piecewise-linear bank has a jump in dphi/ds there,
    so dP/ds jumps by t dphi/ds along the normal), and the lateral stations of
    `Road.lateral_creases_t_m` (the crossfall crown, a shape's record t's)."""
    stations = [road.elevation.s_m, road.superelevation.s_m]
    if road.lateral is not None:
        stations.append(road.lateral.s_m)
    s_b = np.unique(np.concatenate([np.asarray(x, dtype=float) for x in stations]))
    return s_b, np.asarray(road.lateral_creases_t_m(), dtype=float)


def _swings(step: np.ndarray, before: np.ndarray) -> np.ndarray:
    """Steps that reverse the one before without shrinking to half: Gauss-Newton swinging
    across a crease (it contracts ~1e4 times an iteration on a smooth surface)."""
    return (step * before < 0.0) & (np.abs(step) >= 0.5 * np.abs(before))


def _breakpoint_between(points: np.ndarray, a: float, b: float) -> float | None:
    """The first of the sorted `points` in [min(a, b), max(a, b)], or None."""
    lo, hi = min(a, b), max(a, b)
    i = int(np.searchsorted(points, lo, side="left"))
    return float(points[i]) if i < len(points) and points[i] <= hi else None


def _crease_lines(road: Road, creases, s_pair, t_pair):
    """The creases between the last two iterates: (axis, line) with line(u) -> (x, dx/du)
    the crease's coordinate `axis` (0: s, 1: t) at the other coordinate u, or None. First a
    record station, then a lateral crease, then a lane-height kink (a border at S)."""
    x_b = _breakpoint_between(creases[0], *s_pair)
    if x_b is not None:
        yield 0, lambda u, x=x_b: (x, 0.0)
    x_b = _breakpoint_between(creases[1], *t_pair)
    if x_b is not None:
        yield 1, lambda u, x=x_b: (x, 0.0)
    steps = None if road.lateral is None else road.lateral.lane_heights
    if steps is None:
        return
    borders = steps.borders_at(float(s_pair[1]))
    lo, hi, count = min(t_pair), max(t_pair), len(borders)
    for k, (tau, _) in enumerate(borders):
        if not lo <= tau <= hi:
            continue
        sides = [steps.height_at(s_pair[1], tau + e)[0] for e in (-CREASE_SIDE_M, CREASE_SIDE_M)]
        if abs(sides[1] - sides[0]) <= MIN_STEP_M:  # a kink (a step is `_nearest_step`'s)

            def border(u, k=k):  # the same border at another station (None: a new section)
                now = steps.borders_at(float(u))
                return now[k] if len(now) == count else None

            yield 1, border
            return


def _crease_foot(road: Road, creases, c, s_pair, t_pair):
    """The foot point on a crease that the iteration swung across (`_crease_lines`): on the
    crease line, the other coordinate solved by 1-D Gauss-Newton along it, and kept if it is
    a ridge's closest point: the distance grows both ways off the crease, to the step
    tolerance, with the one-sided derivatives read `CREASE_SIDE_M` either side (the kink's
    optimality condition).

    Returns (s, t, iterations, Q, normal), or None. The normal is (c - Q) / |c - Q|: a sphere
    on a ridge touches the crease line; the plane through Q normal to c - Q is tangent to the
    sphere and supports the ridge, so MuJoCo's sphere-plane depth is the exact one (a side's
    normal would deepen it by |c - Q| (1 - cos a), a the angle off c - Q)."""
    for axis, line in _crease_lines(road, creases, s_pair, t_pair):
        hit = _on_crease(road, c, axis, line, np.array([s_pair[1], t_pair[1]]))
        if hit is not None:
            return hit
    return None


def _on_crease(road: Road, c, axis: int, line, st: np.ndarray):
    """`_crease_foot` on one crease line, from st = (s, t)."""
    free = 1 - axis
    its = 0
    while its < MAX_ITERATIONS:
        its += 1
        at = line(st[free])
        if at is None:
            return None
        st[axis], rate = at
        f = road.frame(st[0], st[1])
        tangent = (f.d_dt, f.d_ds)[axis] + rate * (f.d_ds, f.d_dt)[axis]  # along the crease
        du = float(np.dot(c - f.position, tangent) / np.dot(tangent, tangent))
        st[free] += min(max(du, -MAX_STEP_M), MAX_STEP_M)
        if abs(du) < STEP_TOLERANCE_M:
            break
    else:
        return None
    at = line(st[free])
    if at is None:
        return None
    st[axis] = at[0]
    q = np.array(road.frame(st[0], st[1]).position, dtype=float)
    side = np.zeros(2)
    side[axis] = CREASE_SIDE_M
    lean = []  # the 1-D step each side would take off the crease (<= 0 below, >= 0 above)
    for f in (road.frame(*(st - side)), road.frame(*(st + side))):
        pu = (f.d_ds, f.d_dt)[axis]
        lean.append(float(np.dot(c - q, pu) / np.dot(pu, pu)))
    if lean[0] >= -STEP_TOLERANCE_M and lean[1] <= STEP_TOLERANCE_M:
        return float(st[0]), float(st[1]), its, q, (c - q) / np.linalg.norm(c - q)
    return None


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
