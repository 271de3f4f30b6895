"""The road surface in MuJoCo: convex collision pieces plus visual lane markings (dm_control mjcf).

The plant's wheels touch the analytic road through per-wheel contact planes
(`vehicle.wheel_contact`, the default); the tiling below is the `contact = "tiles"` option,
kept for comparison, and `add_road_visual` builds the visual-only mesh for MuJoCo's viewer.

Pieces come from `world.surface_mesh.tessellate` (adaptive, skirted convex pieces whose top faces
have their corners on the exact surface). Each piece is a mesh geom positioned at its first top
corner, with vertices stored relative to it as a binary STL asset (MuJoCo keeps mesh vertices in
float32; local coordinates keep that at micrometres on a long route). Lane lines (dashed 3 m / 9 m
between lanes) and solid edge lines are visual-only meshes (contype = conaffinity = 0, group 2),
merged per 250 m so they add few geoms. `vehicle.surface_probe.measure_surface_error` ray-casts
the compiled model straight down onto the collision geoms and compares with the analytic height
and normal.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass

import numpy as np
from dm_control import mjcf

from mjdrive.world.road import Road
from mjdrive.world.surface_mesh import tessellate

SURFACE_GROUP = 0
MARKING_GROUP = 2
MARKING_WIDTH_M = 0.15
MARKING_LIFT_M = 0.004
_CHUNK_M = 250.0


@dataclass(frozen=True)
class RoadSurfaceInfo:
    """What was built: piece count, the sampled build errors and the build time."""

    piece_count: int
    max_height_error_m: float
    max_normal_error_rad: float
    build_time_s: float
    marking_geom_count: int = 0


def _stl(triangles: np.ndarray) -> bytes:
    """Binary STL of triangles (n, 3, 3), float32."""
    n = len(triangles)
    rec = np.zeros(n, dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rec["v"] = triangles
    return b"\0" * 80 + np.uint32(n).tobytes() + rec.tobytes()


def _oriented(points: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Hull triangles (faces index points) oriented outwards."""
    tris = points[faces]
    # orient outwards (normal away from the centroid)
    c = points.mean(axis=0)
    nrm = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    flip = np.sum(nrm * (tris[:, 0] - c), axis=1) < 0
    tris[flip] = tris[flip][:, ::-1]
    return tris


def _ribbons(road: Road, spans: list[tuple[float, float, float]], step: float) -> np.ndarray:
    """Triangles of flat marking strips, one per (s0, s1, t) span, in one batched query."""
    half = 0.5 * MARKING_WIDTH_M
    s_all, t_all, quads = [], [], []
    n = 0
    for s0, s1, t in spans:
        s = np.linspace(s0, s1, max(2, int(math.ceil((s1 - s0) / step)) + 1))
        for dt in (-half, half):
            s_all.append(s)
            t_all.append(np.full_like(s, t + dt))
        k = len(s)
        i = np.arange(k - 1) + n
        quads.append(np.stack([i, i + 1, i + k + 1, i + k], axis=1))  # right a, left b
        n += 2 * k
    p = road.point(np.concatenate(s_all), np.concatenate(t_all))
    xyz = np.stack([p.x_m, p.y_m, p.z_m], axis=-1) + MARKING_LIFT_M * p.normal
    q = np.concatenate(quads)
    return np.concatenate([xyz[q[:, [0, 1, 2]]], xyz[q[:, [0, 2, 3]]]])


def _route_markings(road: Road, s0: float, s1: float, step: float = 1.0) -> np.ndarray:
    """Markings along the true lane borders of an OpenDRIVE road (`Road.lanes`): solid outer
    edges of the driving lanes, dashed lines between them; each border is followed through
    width changes and lane offsets, a line that starts or ends (a lane that begins or ends)
    stops where its neighbour sample is more than 0.3 m away."""
    half = 0.5 * MARKING_WIDTH_M
    s = np.append(np.arange(s0, s1, step), s1)
    lines = [road.lanes.lane_lines(float(v)) for v in s]
    qs, qt = [], []
    for i in range(len(s) - 1):
        for t, edge in lines[i]:
            match = [u for u, _ in lines[i + 1] if abs(u - t) < 0.3]
            if not match or (not edge and s[i] % 12.0 >= 3.0):
                continue
            u = match[0]
            qs += [s[i], s[i + 1], s[i + 1], s[i]]
            qt += [t - half, u - half, u + half, t + half]
    if not qs:
        return np.zeros((0, 3, 3))
    p = road.point(np.array(qs), np.array(qt))
    xyz = (np.stack([p.x_m, p.y_m, p.z_m], axis=-1) + MARKING_LIFT_M * p.normal).reshape(-1, 4, 3)
    return np.concatenate([xyz[:, [0, 1, 2]], xyz[:, [0, 2, 3]]])


def _markings(road: Road, s0: float, s1: float) -> np.ndarray:
    """All marking triangles in [s0, s1]: solid edges, dashed lane lines (3 m dash, 12 m cycle)."""
    if road.lanes is not None:
        return _route_markings(road, s0, s1)
    edges = [(s0, s1, road.right_edge_t_m), (s0, s1, road.left_edge_t_m)]
    dashes = []
    for lane in range(1, road.lane_count):
        t = road.right_edge_t_m + lane * road.lane_width_m
        for d0 in np.arange(math.ceil(s0 / 12.0) * 12.0, s1, 12.0):
            dashes.append((float(d0), float(min(d0 + 3.0, s1)), t))
    out = [_ribbons(road, edges, 5.0)]
    if dashes:
        out.append(_ribbons(road, dashes, 3.0))
    return np.concatenate(out)


@functools.lru_cache(maxsize=8)
def _cached_pieces(
    road: Road,
    max_height_error_m: float,
    max_normal_error_rad: float,
    s_range: tuple[float, float] | None,
    max_pieces: int,
) -> tuple[list, list[bytes]]:
    """Tessellation and STL bytes, cached per road object (roads are immutable)."""
    pieces = tessellate(
        road,
        max_height_error_m=max_height_error_m,
        max_normal_error_rad=max_normal_error_rad,
        s_range=s_range,
        max_pieces=max_pieces,
    )
    stls = [_stl(_oriented(p.vertices - p.vertices[0], p.faces)) for p in pieces]
    return pieces, stls


def add_road_surface(
    root: mjcf.RootElement,
    road: Road,
    *,
    max_height_error_m: float = 0.002,
    max_normal_error_rad: float = math.radians(0.05),
    friction: float = 1.0,
    s_range: tuple[float, float] | None = None,
    markings: bool = True,
    name_prefix: str = "road",
    enable_sleep: bool = True,
    max_pieces: int = 60_000,
) -> RoadSurfaceInfo:
    """Add the collision surface of `road` (and visual markings) to the worldbody of `root`.

    `enable_sleep` turns on MuJoCo's sleep flag, under which static world geoms are skipped by
    the per-step kinematics (measured: 3000 pieces cost ~40 us/step in mj_kinematics without
    it, < 1 us with it). Unless the caller already set one, the sleep tolerance is set to
    1e-12 so that moving bodies (a car at rest included) never actually fall asleep.
    """
    t0 = time.perf_counter()
    if enable_sleep:
        root.option.flag.sleep = "enable"
        if root.option.sleep_tolerance is None:
            root.option.sleep_tolerance = 1e-12
    if s_range is not None:
        s_range = (float(s_range[0]), float(s_range[1]))
        if not 0.0 <= s_range[0] < s_range[1] <= road.length_m + 1e-9:
            raise ValueError(
                f"s_range must satisfy 0 <= s0 < s1 <= {road.length_m} m, got {s_range}"
            )
    pieces, stls = _cached_pieces(
        road, float(max_height_error_m), float(max_normal_error_rad), s_range, int(max_pieces)
    )
    for i, (piece, stl) in enumerate(zip(pieces, stls, strict=True)):
        origin = piece.vertices[0]
        asset = mjcf.Asset(contents=stl, extension=".stl")
        mesh = root.asset.add("mesh", name=f"{name_prefix}_piece{i}", file=asset, inertia="legacy")
        root.worldbody.add(
            "geom",
            name=f"{name_prefix}_piece{i}",
            type="mesh",
            mesh=mesh,
            pos=origin,
            group=SURFACE_GROUP,
            friction=[friction, 0.005, 0.0001],
            rgba=[0.32, 0.32, 0.34, 1.0],
        )
    n_mark = 0
    if markings:
        s_lo, s_hi = s_range if s_range is not None else (0.0, road.length_m)
        for k, c0 in enumerate(np.arange(s_lo, s_hi, _CHUNK_M)):
            tris = _markings(road, c0, min(c0 + _CHUNK_M, s_hi))
            if len(tris) == 0:
                continue
            origin = tris[0, 0].copy()
            _add_visual_mesh(
                root, f"{name_prefix}_marks{k}", _stl(tris - origin), origin, [0.95, 0.95, 0.9, 1]
            )
            n_mark += 1
    return RoadSurfaceInfo(
        piece_count=len(pieces),
        max_height_error_m=max(p.height_error_m for p in pieces),
        max_normal_error_rad=max(p.normal_error_rad for p in pieces),
        build_time_s=time.perf_counter() - t0,
        marking_geom_count=n_mark,
    )


def _add_visual_mesh(
    root: mjcf.RootElement, name: str, stl: bytes, origin: np.ndarray, rgba: list[float]
) -> None:
    """A visual-only mesh geom (contype = conaffinity = 0, group 2) at `origin`."""
    mesh = root.asset.add(
        "mesh", name=name, file=mjcf.Asset(contents=stl, extension=".stl"), inertia="shell"
    )
    root.worldbody.add(
        "geom",
        name=name,
        type="mesh",
        mesh=mesh,
        pos=origin,
        contype=0,
        conaffinity=0,
        group=MARKING_GROUP,
        rgba=rgba,
        mass=0,
    )


def _grid_triangles(road: Road, s0: float, s1: float, step_m: float, lateral: int) -> np.ndarray:
    """Triangles (n, 3, 3) of the paved surface over [s0, s1]: a grid of exact surface points
    every `step_m` along s and `lateral` columns across (visual only)."""
    s = np.linspace(s0, s1, max(2, int(math.ceil((s1 - s0) / step_m)) + 1))
    t = np.linspace(*road.drivable_t_m, lateral)
    S, T = np.meshgrid(s, t, indexing="ij")
    p = road.point(S, T)
    xyz = np.stack([p.x_m, p.y_m, p.z_m], axis=-1)
    a, b = xyz[:-1, :-1], xyz[1:, :-1]
    c, d = xyz[1:, 1:], xyz[:-1, 1:]
    return np.concatenate([np.stack([a, b, c], -2), np.stack([a, c, d], -2)]).reshape(-1, 3, 3)


@functools.lru_cache(maxsize=16)
def _visual_chunks(road: Road, s_lo: float, s_hi: float) -> tuple[tuple[bytes, np.ndarray], ...]:
    """STL bytes and origin of each 250 m chunk of surface + markings (cached per road)."""
    out = []
    for c0 in np.arange(s_lo, s_hi, _CHUNK_M):
        c1 = min(c0 + _CHUNK_M, s_hi)
        tris = np.concatenate([_grid_triangles(road, c0, c1, 2.0, 5), _markings(road, c0, c1)])
        origin = tris[0, 0].copy()
        out.append((_stl(tris - origin), origin))
    return tuple(out)


def add_road_visual(
    root: mjcf.RootElement,
    road: Road,
    *,
    visual: bool = False,
    s_range: tuple[float, float] | None = None,
    name_prefix: str = "road",
) -> RoadSurfaceInfo:
    """With the wheel contact planes (`vehicle.wheel_contact`) physics needs no road geoms;
    `visual=True` adds the road surface and its markings as visual-only meshes (contype =
    conaffinity = 0, group 2) for MuJoCo's viewer, over `s_range` (default: all), built once
    per road and cached. Without it nothing is built: the cost does not depend on the road."""
    t0 = time.perf_counter()
    n = 0
    if visual:
        s_lo, s_hi = s_range if s_range is not None else (0.0, road.length_m)
        for k, (stl, origin) in enumerate(_visual_chunks(road, float(s_lo), float(s_hi))):
            _add_visual_mesh(root, f"{name_prefix}_visual{k}", stl, origin, [0.5, 0.5, 0.52, 1])
            n += 1
    return RoadSurfaceInfo(
        piece_count=0,
        max_height_error_m=0.0,
        max_normal_error_rad=0.0,
        build_time_s=time.perf_counter() - t0,
        marking_geom_count=n,
    )
