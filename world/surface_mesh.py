"""Tessellation of the analytic road surface into thin convex pieces (pure numpy).

MuJoCo collides a mesh as its convex hull, so the surface is tiled by many convex pieces. Each
piece's top face is the quad of four exact surface points P(s_a|s_b, t_j|t_j+1); neighbours share
these corners, so the tiling is continuous (C0) with no gaps or steps, and because the road's
cross-section is a straight line in t (a ruled surface) lateral T-junctions are exact too. The
hull's top is the upper of the quad's two triangulations. Piece length and the number of
lateral strips are sized per interval from the local rates of the analytic surface (normal
change along s, sqrt(z''^2 + phi'^2 + kappa^2 (sin^2 phi + sin^2 g)); across t, the twist
|phi' + kappa z'|; height
curvature of the s-lines, |z''| + |kappa tan phi| + |phi''| w/2), then verified by sampling
the quad's upper triangulation against the surface; they shrink until the sampled errors stay
below 75 % of the requested tolerances (the rest is sampling margin).

Seams: a sphere rolling onto a piece would hit the piece's leading edge (contact normal tilted
by sqrt(2 depth / radius)), a vertical-acceleration spike of several g at 30 m/s. So every piece
has a skirt: its top continues past each edge, under the neighbour, falling to `skirt_depth`
below the exact surface over the skirt length (the piece length along s, 0.2 m across). A wheel
then meets the next piece on a slope of depth/length (5e-5 on a flat straight), not on an edge.
The slope must stay small everywhere (a wheel at speed v meets it with a normal velocity
v x slope): the rear and front skirts are sized separately, deepened at creases, and only they
are checked against the surface (issue 3). See docs/roads.md for the error analysis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mjdrive.world.road import Road

MAX_PIECE_M = 20.0
MIN_PIECE_M = 0.2
_NS, _NT = 7, 5  # samples per piece along s (incl. ends) and across each strip
SKIRT_BASE_DEPTH_M = 0.001
SKIRT_MIN_M = 2.0  # an s-skirt at a crease is deepened (to SKIRT_MAX_DEPTH_M) to keep this length
SKIRT_MAX_DEPTH_M = 0.01
LATERAL_SKIRT_M = 0.2
THICKNESS_M = 0.5
EDGE_MARGIN_M = 0.3  # paved beyond the drivable width, covers chord bulges on curves


@dataclass(frozen=True)
class Piece:
    """One convex piece: `vertices` (n, 3) in world coordinates, station interval and strip."""

    s_start_m: float
    s_end_m: float
    t_start_m: float
    t_end_m: float
    vertices: np.ndarray
    faces: np.ndarray
    height_error_m: float
    normal_error_rad: float


def _quad_top(c00, c01, c10, c11, q):
    """Height and normal of the upper triangulation of a quad at points q (..., 3)."""
    best_z, best_n = None, None
    for tris, (a, b, ref) in (
        (((c00, c10, c11), (c00, c11, c01)), (c00, c11, c10)),
        (((c10, c00, c01), (c10, c11, c01)), (c10, c01, c00)),
    ):

        def side(pt, a=a, b=b):
            return (b[..., 0] - a[..., 0]) * (pt[..., 1] - a[..., 1]) - (b[..., 1] - a[..., 1]) * (
                pt[..., 0] - a[..., 0]
            )

        zs, ns = [], []
        for p0, p1, p2 in tris:
            n = np.cross(p1 - p0, p2 - p0)
            n = n * np.sign(n[..., 2:3]) / np.linalg.norm(n, axis=-1, keepdims=True)
            z = (
                p0[..., 2]
                - (n[..., 0] * (q[..., 0] - p0[..., 0]) + n[..., 1] * (q[..., 1] - p0[..., 1]))
                / n[..., 2]
            )
            zs.append(z)
            ns.append(np.broadcast_to(n, q.shape))
        pick = side(q) * side(ref) > 0  # same side of the diagonal as the first triangle
        z = np.where(pick, zs[0], zs[1])
        n = np.where(pick[..., None], ns[0], ns[1])
        if best_z is None:
            best_z, best_n = z, n
        else:
            up = z > best_z
            best_z = np.where(up, z, best_z)
            best_n = np.where(up[..., None], n, best_n)
    return best_z, best_n


def _interval_errors(road: Road, s_a: float, s_b: float, t_lo: float, t_hi: float, m: int):
    """Max height and normal error of m equal strips over [s_a, s_b] x [t_lo, t_hi] (strips
    also end on the road's lateral creases: a crossfall crown, shape record t's)."""
    tb = np.linspace(t_lo, t_hi, m + 1)
    creases = [c for c in road.lateral_creases_t_m() if t_lo < c < t_hi]
    for c in creases:  # move the nearest inner strip edge onto the crease, or add one
        j = int(np.argmin(np.abs(tb - c)))
        if 0 < j < len(tb) - 1 and abs(tb[j] - c) < 0.25 * (t_hi - t_lo) / m:
            tb[j] = c
        else:
            tb = np.sort(np.append(tb, c))
    m = len(tb) - 1
    inset = 1e-7 * max(1.0, abs(s_b))
    ss = np.linspace(s_a + inset, s_b - inset, _NS)  # one-sided at profile breaks
    frac = np.linspace(1e-9, 1.0 - 1e-9, _NT)  # one-sided at lateral creases
    tt = tb[:-1, None] + np.outer(np.diff(tb), frac)  # (m, NT)
    S, T = np.meshgrid(ss, np.arange(m * _NT), indexing="ij")
    p = road.point(S, tt.ravel()[T])
    q = np.stack([p.x_m, p.y_m, p.z_m], axis=-1).reshape(_NS, m, _NT, 3)
    nq = p.normal.reshape(_NS, m, _NT, 3)
    c00, c01 = q[0, :, 0], q[0, :, -1]
    c10, c11 = q[-1, :, 0], q[-1, :, -1]
    qq = np.moveaxis(q, 1, 0)  # (m, NS, NT, 3)
    z, n = _quad_top(*(c[:, None, None, :] for c in (c00, c01, c10, c11)), qq)
    dz = np.abs(z - qq[..., 2])
    ang = np.arccos(np.clip(np.sum(n * np.moveaxis(nq, 1, 0), axis=-1), -1.0, 1.0))
    return dz.max(axis=(1, 2)), ang.max(axis=(1, 2)), tb


def _rates(road: Road, s_a: float, s_b: float, half_width: float) -> tuple[float, float, float]:
    """(normal rate along s, normal rate across t, height curvature along s) over [s_a, s_b].

    At offset t the slope along s is about z' + t (phi' + kappa z') (bank ramp twist plus the
    helicoid of a graded curve), so the normal turns across t at |phi' + kappa z'|.
    """
    inset = 1e-7 * max(1.0, abs(s_b))
    s = np.linspace(s_a + inset, s_b - inset, 6)
    phi = road.superelevation.evaluate(s)
    dphi = road.superelevation.evaluate(s, 1)
    ddphi = road.superelevation.evaluate(s, 2)
    dz = road.elevation.evaluate(s, 1)
    ddz = road.elevation.evaluate(s, 2)
    k = road.plan_view.evaluate(s).curvature_1pm
    sin_g = dz / np.sqrt(1.0 + dz * dz)
    g_s = np.sqrt(ddz**2 + dphi**2 + k**2 * (np.sin(phi) ** 2 + sin_g**2))
    g_t = np.abs(dphi + k * dz)
    if road.lateral is not None:  # crossfall/shape rates twist the section like a bank ramp
        g_s, g_t = g_s + road.lateral.rate(s), g_t + road.lateral.rate(s)
    c_s = np.abs(ddz) + np.abs(k * np.tan(phi)) + np.abs(ddphi) * half_width
    return float(g_s.max()), float(g_t.max()), float(c_s.max())


def _size(g_s, g_t, c_s, width, n_b, h_b) -> tuple[float, int]:
    """Piece length and strip count from the error models (corner-exact triangles):
    normal error ~ sqrt((g_s ds)^2 + (g_t w)^2), height error ~ c_s ds^2/8 + g_t ds w/4."""
    m = max(1, int(np.ceil(width * g_t * np.sqrt(2.0) / n_b)))
    w = width / m
    rest = max(n_b**2 - (g_t * w) ** 2, 0.25 * n_b**2)
    ds = np.sqrt(rest) / g_s if g_s > 0 else MAX_PIECE_M
    # c ds^2 / 8 + b ds - h_b = 0
    b = g_t * w / 4.0
    if c_s > 0:
        ds_h = (-b + np.sqrt(b * b + c_s * h_b / 2.0)) / (c_s / 4.0)
    else:
        ds_h = h_b / b if b > 0 else MAX_PIECE_M
    return float(min(ds, ds_h, MAX_PIECE_M)), m


def tessellate(
    road: Road,
    *,
    max_height_error_m: float,
    max_normal_error_rad: float,
    s_range: tuple[float, float] | None = None,
    max_pieces: int = 60_000,
) -> list[Piece]:
    """Adaptive pieces covering the drivable width plus `EDGE_MARGIN_M` on each side.

    Raises ValueError once more than `max_pieces` would be needed (a steep bank ramp at a tight
    normal tolerance: the count grows with (phi' / tolerance)^2), and for a road with lane
    heights (`world.lane_height`: steps, which a C0 tiling cannot carry).
    """
    if road.lateral is not None and getattr(road.lateral, "lane_heights", None) is not None:
        raise ValueError(
            f"road '{road.name}' has lane heights (kerbs: steps in the surface), which the "
            'tiling cannot carry; use road.contact = "planes" (the default)'
        )
    t_lo, t_hi = road.drivable_t_m
    t_lo, t_hi = t_lo - EDGE_MARGIN_M, t_hi + EDGE_MARGIN_M
    width = t_hi - t_lo
    s0, s_end = s_range if s_range is not None else (0.0, road.length_m)
    h_b, n_b = 0.75 * max_height_error_m, 0.75 * max_normal_error_rad
    breaks = np.unique(
        np.concatenate(
            [
                road.plan_view.curvature_breaks_m(),
                road.elevation.s_m,
                road.superelevation.s_m,
                road.lateral.s_m if road.lateral is not None else [],
                [s_end],
            ]
        )
    )
    breaks = breaks[(breaks > s0 + 1e-6) & (breaks <= s_end)]
    intervals = []
    s = s0
    count = 0
    while s < s_end - 1e-9:
        nxt = float(breaks[np.searchsorted(breaks, s + 1e-6)])  # pieces end on profile breaks
        g_s, g_t, c_s = _rates(road, s, min(s + MAX_PIECE_M, nxt), 0.5 * width)
        ds, m = _size(g_s, g_t, c_s, width, n_b, h_b)
        for _ in range(40):
            s_b = min(s + ds, nxt)
            if nxt - s_b < 0.3 * ds:  # no sliver before the break
                s_b = nxt
            dz, ang, tb = _interval_errors(road, s, s_b, t_lo, t_hi, m)
            if dz.max() <= h_b and ang.max() <= n_b:
                break
            if s_b - s > MIN_PIECE_M:
                ds = 0.7 * (s_b - s)
            elif m < 64:
                m *= 2
            else:
                raise ValueError(
                    f"road '{road.name}': surface near s = {s:.1f} m cannot meet "
                    f"{max_height_error_m} m / {max_normal_error_rad} rad"
                )
        # the models are conservative: rescale them by the measured errors and try once more
        model_n = np.hypot(g_s * (s_b - s), g_t * width / m)
        r_n = ang.max() / model_n if model_n > 0 else 1.0
        if 0.0 < r_n < 0.8 and s_b < nxt:
            ds2, m2 = _size(g_s * r_n, g_t * r_n, c_s * r_n, width, n_b, h_b)
            if ds2 / m2 > 1.15 * (s_b - s) / m:
                s_b2 = min(s + ds2, nxt)
                if nxt - s_b2 < 0.3 * ds2:
                    s_b2 = nxt
                dz2, ang2, tb2 = _interval_errors(road, s, s_b2, t_lo, t_hi, m2)
                if dz2.max() <= h_b and ang2.max() <= n_b:
                    s_b, dz, ang, tb = s_b2, dz2, ang2, tb2
        intervals.append((s, s_b, dz, ang, tb, g_t, c_s, g_s))
        count += len(tb) - 1
        if count > max_pieces:
            raise ValueError(
                f"road '{road.name}': more than {max_pieces} surface pieces needed by "
                f"s = {s_b:.1f} m for {max_normal_error_rad:.2e} rad / {max_height_error_m} m "
                f"(bank rate {g_t:.1e} rad/m here); use a larger max_normal_error_rad, a "
                "shorter s_range or a larger max_pieces"
            )
        s = s_b
    return _build_pieces(road, intervals, poke_tol=0.0)


def _build_pieces(road: Road, intervals: list, *, poke_tol: float) -> list[Piece]:
    """Vertices and hulls of all pieces; skirts are halved where their hull pokes up."""
    rows = [
        (s_a, s_b, tb[j], tb[j + 1], float(dz[j]), float(ang[j]), g_t, c_s, g_s)
        for s_a, s_b, dz, ang, tb, g_t, c_s, g_s in intervals
        for j in range(len(tb) - 1)
    ]
    geo = np.array([r[:4] for r in rows])
    dz = np.array([r[4] for r in rows])
    twist = np.array([r[6] for r in rows])
    curv = np.array([r[7] for r in rows])
    base = SKIRT_BASE_DEPTH_M + 2.0 * dz
    # a skirt must fall faster than the neighbour's face bends away (the kink at the seam),
    # else it shows above it: slope depth / o_s >= kink (creases at bank-rate steps included).
    # Each s-edge has its own kink, length and depth: at a crease the skirt is deepened so it
    # keeps SKIRT_MIN_M of length (its slope stays ~1.25 kink; a short steep skirt is an edge
    # that a wheel at speed hits with a normal velocity v x slope).
    kink = _edge_kinks(road, geo, np.array([r[8] for r in rows]))  # (n, 2): at s_a, s_b
    depth = np.maximum(base[:, None], np.minimum(kink * SKIRT_MIN_M / 0.8, SKIRT_MAX_DEPTH_M))
    # skirt length: twist (phi' o w / 4) and curvature (c o^2 / 8) pokes within depth / 4
    w = (geo[:, 3] - geo[:, 2])[:, None]
    o_twist = np.where(twist[:, None] > 0, depth / np.maximum(twist[:, None] * w, 1e-300), np.inf)
    o_curv = np.where(
        curv[:, None] > 0, np.sqrt(2.0 * depth / np.maximum(curv[:, None], 1e-300)), np.inf
    )
    o_kink = np.where(kink > 0, 0.8 * depth / np.maximum(kink, 1e-300), np.inf)
    length = np.broadcast_to((geo[:, 1] - geo[:, 0])[:, None], kink.shape)
    o_s = np.maximum(
        np.minimum.reduce([length, np.full(kink.shape, MAX_PIECE_M), o_twist, o_curv, o_kink]),
        MIN_PIECE_M,
    )
    todo = np.arange(len(rows))
    verts = np.zeros((len(rows), 20, 3))
    hulls: list = [None] * len(rows)
    while len(todo):
        verts[todo] = _vertices(road, geo[todo], o_s[todo], depth[todo], base[todo])
        poke = _skirt_poke(road, geo[todo], o_s[todo], verts[todo], hulls, todo)
        bad = (poke > poke_tol) & (o_s[todo] > MIN_PIECE_M)  # (k, 2): per s-skirt
        rows_bad, side = np.nonzero(bad)
        o_s[todo[rows_bad], side] = np.maximum(0.5 * o_s[todo[rows_bad], side], MIN_PIECE_M)
        todo = todo[bad.any(axis=1)]
    return [
        Piece(
            s_start_m=r[0],
            s_end_m=r[1],
            t_start_m=float(r[2]),
            t_end_m=float(r[3]),
            vertices=verts[i],
            faces=hulls[i].simplices,
            height_error_m=r[4],
            normal_error_rad=r[5],
        )
        for i, r in enumerate(rows)
    ]


def _edge_kinks(road: Road, geo: np.ndarray, g_s: np.ndarray) -> np.ndarray:
    """Fold angle (n, 2) at each piece's s-edges (s_a, s_b): the analytic crease there (normal
    jump across the station) plus the facet-to-facet kink of a smooth surface (~ g_s * length)."""
    eps = 1e-6
    s_e = np.concatenate([geo[:, 0], geo[:, 1]])
    worst = np.zeros((2, len(geo)))
    for t_col in (np.concatenate([geo[:, 2], geo[:, 2]]), np.concatenate([geo[:, 3], geo[:, 3]])):
        n0 = road.point(s_e - eps, t_col).normal
        n1 = road.point(s_e + eps, t_col).normal
        ang = np.arccos(np.clip(np.sum(n0 * n1, axis=-1), -1.0, 1.0)).reshape(2, -1)
        worst = np.maximum(worst, ang)
    return worst.T + (g_s * (geo[:, 1] - geo[:, 0]))[:, None]


def _vertices(
    road: Road, geo: np.ndarray, o_s: np.ndarray, depth: np.ndarray, lateral_depth: np.ndarray
) -> np.ndarray:
    """(n, 20, 3): 4 top corners on the surface, 8 skirt points below them (rear and front
    skirts: length `o_s` (n, 2) and `depth` (n, 2); lateral: `lateral_depth`), 8 bottom."""
    s_a, s_b, t0, t1 = geo.T
    o_t = LATERAL_SKIRT_M
    o_r, o_f = o_s.T
    ss = np.stack(
        [s_a, s_a, s_b, s_b, s_a - o_r, s_a - o_r, s_b + o_f, s_b + o_f, s_a, s_b, s_a, s_b], axis=1
    )
    tt = np.stack([t0, t1, t0, t1, t0, t1, t0, t1, t0 - o_t, t0 - o_t, t1 + o_t, t1 + o_t], axis=1)
    p = road.point(ss, tt)
    xyz = np.stack([p.x_m, p.y_m, p.z_m], axis=-1)
    xyz[:, 4:6, 2] -= depth[:, :1]
    xyz[:, 6:8, 2] -= depth[:, 1:]
    xyz[:, 8:12, 2] -= lateral_depth[:, None]
    bottom = xyz[:, 4:] - np.array([0.0, 0.0, THICKNESS_M])
    return np.concatenate([xyz, bottom], axis=1)


def _skirt_poke(road, geo, o_s, verts, hulls, index) -> np.ndarray:
    """Max height (n, 2) of each piece's hull top above the exact surface over its rear and
    front skirts (the ones `o_s` shapes).

    The lateral skirts are left out: on a banked curve the piece's long edges are plan chords,
    so next to them the hull top (shared exactly with the neighbouring strip, or the paved
    margin at the road edge) sits up to the piece's own height error above the exact surface
    whatever `o_s` is. Counting them halved `o_s` to nothing on every banked arc (skirt slopes
    of 2-4 %, i.e. edges a wheel hits at speed: the normal-load and lateral spikes of issue 3).
    """
    lam = np.array([0.15, 0.4, 0.7, 0.95])
    s_a, s_b, t0, t1 = (c[:, None] for c in geo.T)
    f5 = np.linspace(0.0, 1.0, 5)
    tt = t0 + (t1 - t0) * f5  # (n, 5)
    sl = s_a + (s_b - s_a) * f5
    lam5 = np.repeat(lam, 5)
    ss = np.concatenate(
        [
            np.repeat(s_a - lam * o_s[:, :1], 5, axis=1),
            np.repeat(s_b + lam * o_s[:, 1:], 5, axis=1),
            np.tile(sl, 8),
        ],
        axis=1,
    )
    ts = np.concatenate(
        [
            np.tile(tt, 8),
            np.repeat(t0 - lam * LATERAL_SKIRT_M, 5, axis=1),
            np.repeat(t1 + lam * LATERAL_SKIRT_M, 5, axis=1),
        ],
        axis=1,
    )
    p = road.point(ss, ts)
    margin = 0.5 * np.tile(lam5, 4) * SKIRT_BASE_DEPTH_M
    eqs = np.zeros((len(geo), 48, 4))
    eqs[:, :, 2] = 1.0
    eqs[:, :, 3] = -1e9  # padding rows: z <= 1e9, never the minimum
    from scipy.spatial import ConvexHull  # here: the plane contact never needs scipy.spatial

    for k, i in enumerate(index):
        hull = ConvexHull(verts[k])
        hulls[i] = hull
        eq = hull.equations[hull.equations[:, 2] > 1e-9]
        eqs[k, : len(eq)] = eq
    a, b, c, d = (eqs[:, :, j, None] for j in range(4))
    ztop = np.min(-(a * p.x_m[:, None, :] + b * p.y_m[:, None, :] + d) / c, axis=1)
    poke = ztop - p.z_m + margin  # rear (20 samples), front (20), then the lateral ones
    return np.stack([poke[:, :20].max(axis=1), poke[:, 20:40].max(axis=1)], axis=1)
