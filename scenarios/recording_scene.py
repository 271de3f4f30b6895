"""The recording's 3D scene: road, lane markings, lane centre, the controller's target, the ego
drawn from its compiled MuJoCo model, its trail and the traffic.

Entities (all under `world`, z up):
- `world/road/surface`, `world/road/markings/edges` (solid), `world/road/markings/lanes`
  (dashed, `DASH_M` on, `GAP_M` off), `world/road/lane_centre` (the ego's lane): static;
- `world/ego/<body>/<geom>`: the visible geoms of `scenarios.ego_geometry`, each body moved by
  its recorded world pose (`pose/body`, `pose/wheels`);
- `world/ego/follow`: the follow camera's rig (the car's position and heading, level);
- `world/ego_trail`: one segment per pose row; the blueprint shows the segments up to the
  time cursor (a per-entity visible time range), so the trail ends at the car;
- `world/control/target`: the path the lateral controller steers to (lane centre plus the
  target offset) over `TARGET_AHEAD_M`; `world/control/predicted_path`: the RHSC's open-loop
  path (lane frame, Fig. 3.12) where the controller records one;
- `world/traffic/<id>/car/<body>/<geom>`: every traffic vehicle as the ego's model at rest,
  centred on the vehicle's recorded pose (road-aligned), in its own paint.
"""

from __future__ import annotations

import numpy as np
import rerun as rr

from mjdrive.scenarios.ego_geometry import EgoGeometry, VisualGeom, rotation
from mjdrive.scenarios.recording_style import PALETTE, TRUTH
from mjdrive.scenarios.recording_views import FOLLOW_RIG
from mjdrive.scenarios.trace import Trace

TIMELINE = "sim_time"
TRAIL = "world/ego_trail"
DASH_M, GAP_M = 3.0, 9.0  # dashed lane lines (US interstate practice: 10 ft on, 30 ft off)
MARKING_LIFT_M = 0.01  # markings drawn just above the surface
TARGET_AHEAD_M = 60.0
TRAFFIC_PAINT = (86, 180, 233, 255)


def _xyz(points) -> np.ndarray:
    return np.stack([points.x_m, points.y_m, points.z_m], axis=-1)


def _line(road, stations: np.ndarray, t: float | np.ndarray) -> np.ndarray:
    p = _xyz(road.point(stations, np.broadcast_to(t, stations.shape).astype(float)))
    return p + MARKING_LIFT_M * _surface_normals(road, stations)


def _surface_normals(road, stations: np.ndarray) -> np.ndarray:
    """Unit normals of the road surface along the reference line, by finite differences."""
    left = _xyz(road.point(stations, np.full_like(stations, 0.5)))
    right = _xyz(road.point(stations, np.full_like(stations, -0.5)))
    ahead = _xyz(road.point(np.minimum(stations + 0.5, road.length_m), np.zeros_like(stations)))
    behind = _xyz(road.point(np.maximum(stations - 0.5, 0.0), np.zeros_like(stations)))
    n = np.cross(ahead - behind, left - right)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def _route_lane_lines(road, stations: np.ndarray) -> list[np.ndarray]:
    """Polylines along every driving-lane border; a border that appears, ends or jumps by more
    than 0.3 m between samples starts a new polyline."""
    open_lines: list[tuple[float, list[tuple[float, float]]]] = []
    done: list[list[tuple[float, float]]] = []
    for s in stations.tolist():
        taus = [tau for tau, _ in road.lanes.lane_lines(s)]
        nxt = []
        for tau in taus:
            match = next((ln for ln in open_lines if abs(ln[0] - tau) < 0.3), None)
            pts = match[1] if match is not None else []
            if match is not None:
                open_lines.remove(match)
            nxt.append((tau, [*pts, (s, tau)]))
        done += [pts for _, pts in open_lines]
        open_lines = nxt
    done += [pts for _, pts in open_lines]
    out = []
    for pts in done:
        if len(pts) > 1:
            s, tau = np.array(pts).T
            p = road.point(s, tau)
            out.append(np.stack([p.x_m, p.y_m, p.z_m], axis=-1))
    return out


def _centre(lane, stations: np.ndarray) -> np.ndarray:
    """The ego lane centre's offset from the reference line at each station (it moves on an
    OpenDRIVE route: lane offsets, width changes, merges)."""
    return np.array([lane.centre_at(float(s)) for s in np.ravel(stations)]).reshape(
        np.shape(stations)
    )


def send_road(rec: rr.RecordingStream, road, lane) -> None:
    """Surface mesh, lane markings and the ego lane's centre line (static)."""
    stations = np.linspace(0.0, road.length_m, max(2, int(road.length_m / 2.0) + 1))
    low, high = road.drivable_t_m
    left, right = (
        _xyz(road.point(stations, np.full_like(stations, high))),
        _xyz(road.point(stations, np.full_like(stations, low))),
    )
    n = stations.size
    idx = np.arange(n - 1)
    triangles = np.concatenate(
        [np.stack([idx, idx + n, idx + 1], -1), np.stack([idx + 1, idx + n, idx + n + 1], -1)]
    )
    rec.log(
        "world/road/surface",
        rr.Mesh3D(
            vertex_positions=np.concatenate([left, right]),
            triangle_indices=triangles,
            albedo_factor=[80, 80, 86, 255],
        ),
        static=True,
    )
    if road.lanes is not None:  # OpenDRIVE: the true lane borders (world.route_lanes)
        lines, edges = [], _route_lane_lines(road, stations)
    else:
        lines = [road.right_edge_t_m + k * road.lane_width_m for k in range(road.lane_count + 1)]
        edges = [_line(road, stations, t) for t in (lines[0], lines[-1])]
    rec.log(
        "world/road/markings/edges",
        rr.LineStrips3D(edges, radii=0.07, colors=[235, 235, 235]),
        static=True,
    )
    dashes = []
    for t in lines[1:-1]:
        for start in np.arange(0.0, road.length_m - DASH_M, DASH_M + GAP_M):
            dashes.append(_line(road, np.array([start, start + DASH_M]), t))
    if dashes:
        rec.log(
            "world/road/markings/lanes",
            rr.LineStrips3D(dashes, radii=0.07, colors=[235, 235, 235]),
            static=True,
        )
    rec.log(
        "world/road/lane_centre",
        rr.LineStrips3D(
            [_line(road, stations, _centre(lane, stations))], radii=0.03, colors=[PALETTE[2]]
        ),
        static=True,
    )


def _quat_xyzw(wxyz: np.ndarray) -> np.ndarray:
    return np.asarray(wxyz)[..., [1, 2, 3, 0]]


def _log_geom(rec: rr.RecordingStream, path: str, g: VisualGeom, rgba=None) -> None:
    colour = [rgba or g.rgba]
    q = [_quat_xyzw(np.array(g.quat_wxyz))]
    pos = np.array(g.position_m)
    sx, sy, sz = g.size
    if g.kind == "box":
        shape = rr.Boxes3D(
            half_sizes=[[sx, sy, sz]],
            centers=[pos],
            quaternions=q,
            colors=colour,
            fill_mode="solid",
        )
    elif g.kind == "cylinder":
        shape = rr.Cylinders3D(
            lengths=[2 * sy],
            radii=[sx],
            centers=[pos],
            quaternions=q,
            colors=colour,
            fill_mode="solid",
        )
    elif g.kind == "capsule":  # rerun's capsule starts at its origin and runs along +z
        start = pos - rotation(g.quat_wxyz) @ np.array([0.0, 0.0, sy])
        shape = rr.Capsules3D(
            lengths=[2 * sy], radii=[sx], translations=[start], quaternions=q, colors=colour
        )
    else:
        half = [sx, sx, sx] if g.kind == "sphere" else [sx, sy, sz]
        shape = rr.Ellipsoids3D(
            half_sizes=[half], centers=[pos], quaternions=q, colors=colour, fill_mode="solid"
        )
    rec.log(f"{path}/{g.name}", shape, static=True)


def send_ego(rec: rr.RecordingStream, trace: Trace, geometry: EgoGeometry) -> None:
    """The ego's geoms on their bodies, the bodies moved by the recorded poses, and the trail."""
    times, body = trace.vectors("pose/body")
    if body.size == 0:
        return
    _, wheels = trace.vectors("pose/wheels")
    poses = {geometry.bodies[0]: (body[:, :3], body[:, 3:7])}
    if wheels.size:
        positions, quats = wheels[:, :12].reshape(-1, 4, 3), wheels[:, 12:28].reshape(-1, 4, 4)
        for i, name in enumerate(geometry.bodies[1:5]):
            poses[name] = (positions[:, i], quats[:, i])
    index = [rr.TimeColumn(TIMELINE, duration=times)]
    for name, (position, quat) in poses.items():
        rec.send_columns(
            f"world/ego/{name}",
            indexes=index,
            columns=rr.Transform3D.columns(translation=position, quaternion=_quat_xyzw(quat)),
        )
    for g in geometry.geoms:
        _log_geom(rec, f"world/ego/{g.body}", g)
    _send_follow_rig(rec, times, body)
    if geometry.unposed:
        rec.log(
            "events",
            rr.TextLog(
                f"not drawn (no recorded pose or unsupported type): {', '.join(geometry.unposed)}",
                level=rr.TextLogLevel.WARN,
            ),
            static=True,
        )
    # The trail: segment k joins the poses k-1 and k; shown up to the cursor (blueprint).
    points = body[:, :3] + [0.0, 0.0, 0.05]
    if len(points) > 1:
        segments = np.stack([points[:-1], points[1:]], axis=1)
        rec.send_columns(
            TRAIL,
            indexes=[rr.TimeColumn(TIMELINE, duration=times[1:])],
            columns=rr.LineStrips3D.columns(strips=list(segments)).partition([1] * len(segments)),
        )
        rec.log(TRAIL, rr.LineStrips3D.from_fields(radii=[0.08], colors=[TRUTH]), static=True)


def _send_follow_rig(rec: rr.RecordingStream, times: np.ndarray, body: np.ndarray) -> None:
    """`FOLLOW_RIG`: the car's position with its heading only (yaw about world z)."""
    forward = np.einsum("nij,j->ni", np.stack([rotation(q) for q in body[:, 3:7]]), [1, 0, 0])
    yaw = np.arctan2(forward[:, 1], forward[:, 0])
    quat = np.stack([np.zeros_like(yaw), np.zeros_like(yaw), np.sin(yaw / 2), np.cos(yaw / 2)], -1)
    rec.send_columns(
        FOLLOW_RIG,
        indexes=[rr.TimeColumn(TIMELINE, duration=times)],
        columns=rr.Transform3D.columns(translation=body[:, :3], quaternion=quat),
    )


def send_targets(rec: rr.RecordingStream, trace: Trace, road, lane) -> None:
    """The lateral controller's target path ahead and, for the RHSC, its predicted path."""
    times, body = trace.vectors("pose/body")
    if body.size == 0 or "truth/station_m" not in trace:
        return
    station = np.interp(times, trace.time_s, trace.column("truth/station_m"))
    target = np.zeros_like(times)
    if "control/target_offset_m" in trace:
        column = trace.column("control/target_offset_m")
        ok = np.isfinite(column)
        if ok.any():
            target = np.interp(times, trace.time_s[ok], column[ok])
    ahead = np.linspace(0.0, TARGET_AHEAD_M, 21)
    strips = []
    for s0, offset in zip(station, target, strict=True):
        s = np.clip(s0 + ahead, 0.0, road.length_m)
        strips.append(_line(road, s, _centre(lane, s) + offset) + [0.0, 0.0, 0.02])
    index = [rr.TimeColumn(TIMELINE, duration=times)]
    rec.send_columns(
        "world/control/target",
        indexes=index,
        columns=rr.LineStrips3D.columns(strips=strips).partition([1] * len(strips)),
    )
    rec.log(
        "world/control/target",
        rr.LineStrips3D.from_fields(radii=[0.05], colors=[PALETTE[0]]),
        static=True,
    )
    path_times, paths = trace.vectors("control/predicted_path_lane_frame")
    if paths.size == 0:
        return
    keep = np.unique(np.searchsorted(path_times, times).clip(0, len(path_times) - 1))
    strips = []
    for k in keep:
        xy = paths[k].reshape(-1, 2)
        xy = xy[np.isfinite(xy).all(axis=1)]  # a shorter horizon is NaN-padded (Trace)
        s0 = np.interp(path_times[k], trace.time_s, trace.column("truth/station_m"))
        s = np.clip(s0 + xy[:, 0], 0.0, road.length_m)
        strips.append(_line(road, s, _centre(lane, s) + xy[:, 1]) + [0.0, 0.0, 0.04])
    rec.send_columns(
        "world/control/predicted_path",
        indexes=[rr.TimeColumn(TIMELINE, duration=path_times[keep])],
        columns=rr.LineStrips3D.columns(strips=strips).partition([1] * len(strips)),
    )
    rec.log(
        "world/control/predicted_path",
        rr.LineStrips3D.from_fields(radii=[0.04], colors=[PALETTE[1]]),
        static=True,
    )


def _shell_centre_x(geometry: EgoGeometry) -> float:
    """x of the chassis' largest box (the body shell) in the chassis frame."""
    boxes = [g for g in geometry.geoms if g.body == geometry.bodies[0] and g.kind == "box"]
    if not boxes:
        return 0.0
    return max(boxes, key=lambda g: g.size[0] * g.size[1] * g.size[2]).position_m[0]


def send_traffic(rec: rr.RecordingStream, trace: Trace, geometry: EgoGeometry | None) -> None:
    """Traffic vehicles (`pose/traffic/<id>`: x, y, z, qw, qx, qy, qz, road-aligned) drawn as
    the ego's model at rest, centred on their pose."""
    for name in trace.vector_names():
        if not name.startswith("pose/traffic/"):
            continue
        times, poses = trace.vectors(name)
        entity = "world/traffic/" + name.rsplit("/", 1)[1]
        rec.send_columns(
            entity,
            indexes=[rr.TimeColumn(TIMELINE, duration=times)],
            columns=rr.Transform3D.columns(
                translation=poses[:, :3], quaternion=poses[:, [4, 5, 6, 3]]
            ),
        )
        if geometry is None:
            continue
        rec.log(
            f"{entity}/car",
            rr.Transform3D(translation=[-_shell_centre_x(geometry), 0, 0]),
            static=True,
        )
        for body, (position, quat) in geometry.rest_poses.items():
            path = f"{entity}/car/{body}"
            rec.log(
                path, rr.Transform3D(translation=position, quaternion=_quat_xyzw(quat)), static=True
            )
            for g in geometry.geoms:
                if g.body == body:
                    paint = TRAFFIC_PAINT if g.body == geometry.bodies[0] else None
                    _log_geom(rec, path, g, paint)
