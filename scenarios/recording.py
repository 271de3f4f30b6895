"""Writes a run's trace to a rerun recording (`recording.rrd`) with a default blueprint.

Everything is sent in columns (`send_columns`) after or during the run, which keeps recording
cheap compared with per-step `log` calls. The 3D scene holds the road surface and lane lines
(static), the car body and wheels (poses decimated to `recording.decimate_3d` record rows), its
trail and other vehicles. Time series: every estimate beside its truth (`pairs/<name>`), lane
errors, sensors, commands and innovations with their 3-sigma bands.

The file is finalised (footer written) even when the run was interrupted: `write_recording`
is called from the runner's `finally`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from mjdrive.scenarios.trace import Trace

TIMELINE = "sim_time"
BODY_SIZE_M = (4.9, 1.85, 1.2)
WHEEL_RADIUS_M = 0.34


def _blueprint(trace: Trace) -> rrb.Blueprint:
    pair_names = sorted({n.split("/")[1] for n in trace.names() if n.startswith("pairs/")})
    pair_views = [rrb.TimeSeriesView(origin=f"pairs/{name}", name=name) for name in pair_names]
    innovation_names = sorted(
        {n.split("/")[1] for n in trace.names() if n.startswith("innovations/")}
    )
    innovation_views = [
        rrb.TimeSeriesView(origin=f"innovations/{name}", name=f"innovation {name}")
        for name in innovation_names
    ]
    lane_view = rrb.TimeSeriesView(
        name="lane errors",
        origin="truth",
        contents=["truth/lateral_offset_m", "truth/heading_error_deg", "control/**"],
    )
    tabs = [
        rrb.Vertical(
            lane_view, rrb.TimeSeriesView(origin="commands", name="commands"), name="lane"
        ),
        rrb.Grid(*pair_views, name="estimates") if pair_views else None,
        rrb.Grid(*innovation_views, name="innovations") if innovation_views else None,
        rrb.TimeSeriesView(origin="sensors", name="sensors"),
        rrb.TimeSeriesView(
            name="sensor faults", origin="/", contents=["faults/**", "detect/**"]
        )  # injected (truth) beside what the stack detected (docs/faults.md)
        if "faults/active" in trace
        else None,
        rrb.TimeSeriesView(
            name="front-vehicle prediction",
            origin="lead",
            contents=["lead/fan/**", "traffic/front_speed_mps"],
        )
        if any(n.startswith("lead/prediction/") for n in trace.vector_names())
        else None,
        rrb.TimeSeriesView(origin="truth", name="truth"),
    ]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="world", name="3D"),
            rrb.Tabs(*[t for t in tabs if t is not None]),
            column_shares=[1, 1],
        ),
        collapse_panels=True,
    )


def _road_geometry(road, rec: rr.RecordingStream) -> None:
    stations = np.linspace(0.0, road.length_m, max(2, int(road.length_m / 5.0) + 1))
    low, high = road.drivable_t_m
    left = road.point(stations, np.full_like(stations, high))
    right = road.point(stations, np.full_like(stations, low))
    left_xyz = np.stack([left.x_m, left.y_m, left.z_m], axis=-1)
    right_xyz = np.stack([right.x_m, right.y_m, right.z_m], axis=-1)
    vertices = np.concatenate([left_xyz, right_xyz])
    n = stations.size
    idx = np.arange(n - 1)
    triangles = np.concatenate(
        [np.stack([idx, idx + n, idx + 1], -1), np.stack([idx + 1, idx + n, idx + n + 1], -1)]
    )
    rec.log(
        "world/road/surface",
        rr.Mesh3D(
            vertex_positions=vertices - [0, 0, 0.02],
            triangle_indices=triangles,
            albedo_factor=[90, 90, 95, 255],
        ),
        static=True,
    )
    lines = []
    for k in range(road.lane_count + 1):
        t = road.right_edge_t_m + k * road.lane_width_m
        p = road.point(stations, np.full_like(stations, t))
        lines.append(np.stack([p.x_m, p.y_m, p.z_m], axis=-1))
    rec.log(
        "world/road/lane_lines",
        rr.LineStrips3D(lines, radii=0.06, colors=[235, 235, 235]),
        static=True,
    )


def _send_series(rec: rr.RecordingStream, trace: Trace) -> None:
    times = rr.TimeColumn(TIMELINE, duration=trace.time_s)
    for name in trace.names():
        values = trace.column(name)
        mask = np.isfinite(values)
        if not np.any(mask):
            continue
        rec.send_columns(
            name,
            indexes=[rr.TimeColumn(TIMELINE, duration=trace.time_s[mask])]
            if not mask.all()
            else [times],
            columns=rr.Scalars.columns(scalars=values[mask]),
        )
    for name in trace.names():
        if name.endswith("/truth"):
            rec.log(name, rr.SeriesLines(colors=[40, 160, 40], names="truth"), static=True)
        elif name.endswith("/estimate"):
            rec.log(name, rr.SeriesLines(colors=[220, 80, 30], names="estimate"), static=True)
        elif "sigma" in name:
            rec.log(name, rr.SeriesLines(colors=[150, 150, 150], widths=0.5), static=True)


def _send_poses(rec: rr.RecordingStream, trace: Trace) -> None:
    times, body = trace.vectors("pose/body")
    if body.size == 0:
        return
    index = [rr.TimeColumn(TIMELINE, duration=times)]
    wxyz = body[:, 3:7]
    rec.send_columns(
        "world/ego",
        indexes=index,
        columns=rr.Transform3D.columns(translation=body[:, :3], quaternion=wxyz[:, [1, 2, 3, 0]]),
    )
    rec.log(
        "world/ego/body",
        rr.Boxes3D(half_sizes=[np.array(BODY_SIZE_M) / 2], colors=[30, 90, 200]),
        static=True,
    )
    rec.log(
        "world/ego_trail",
        rr.LineStrips3D([body[:, :3]], radii=0.08, colors=[255, 170, 0]),
        static=True,
    )
    wheel_times, wheels = trace.vectors("pose/wheels")
    if wheels.size:
        positions = wheels[:, :12].reshape(-1, 4, 3)
        quats = wheels[:, 12:28].reshape(-1, 4, 4)
        for i in range(4):
            rec.send_columns(
                f"world/wheels/{i}",
                indexes=[rr.TimeColumn(TIMELINE, duration=wheel_times)],
                columns=rr.Transform3D.columns(
                    translation=positions[:, i], quaternion=quats[:, i][:, [1, 2, 3, 0]]
                ),
            )
            rec.log(
                f"world/wheels/{i}/tire",
                rr.Ellipsoids3D(
                    half_sizes=[[WHEEL_RADIUS_M, 0.12, WHEEL_RADIUS_M]],
                    colors=[20, 20, 20],
                    fill_mode="solid",
                ),
                static=True,
            )


def _send_traffic(rec: rr.RecordingStream, trace: Trace) -> None:
    """Other vehicles: `pose/traffic/<id>` vectors (x, y, z, qw, qx, qy, qz) as moving boxes."""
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
        rec.log(
            f"{entity}/body",
            rr.Boxes3D(
                half_sizes=[np.array(BODY_SIZE_M) / 2], centers=[[0, 0, 0.6]], colors=[200, 60, 60]
            ),
            static=True,
        )


FAN_STEP_S = 0.2  # estimation.lead_prediction.PredictionConfig.dt_s


def _send_prediction_fans(rec: rr.RecordingStream, trace: Trace) -> None:
    """Front-vehicle speed predictions (`lead/prediction/<method>/speed_mps` vectors: the
    prediction time, then the speed at each 0.2 s step) drawn at the times they predict, one
    series per horizon step, so the fan lies over the measured speed (`traffic/front_speed_mps`)."""
    for name in trace.vector_names():
        if not (name.startswith("lead/prediction/") and name.endswith("/speed_mps")):
            continue
        _, fans = trace.vectors(name)
        made, speeds = fans[:, 0], fans[:, 1:]
        method = name.split("/")[2]
        for k in range(1, speeds.shape[1]):
            rec.send_columns(
                f"lead/fan/{method}/{k * FAN_STEP_S:.1f}s",
                indexes=[rr.TimeColumn(TIMELINE, duration=made + k * FAN_STEP_S)],
                columns=rr.Scalars.columns(scalars=speeds[:, k]),
            )


def _send_events(rec: rr.RecordingStream, trace: Trace) -> None:
    if not trace.events:
        return
    times = np.array([t for t, _ in trace.events])
    rec.send_columns(
        "events",
        indexes=[rr.TimeColumn(TIMELINE, duration=times)],
        columns=rr.TextLog.columns(text=[text for _, text in trace.events]),
    )


def write_recording(path: Path, *, trace: Trace, road, lane, name: str) -> None:
    """Write `path` (.rrd) with its default blueprint; the footer is written on disconnect."""
    rec = rr.RecordingStream("mjdrive", recording_id=None)
    rec.save(path, default_blueprint=_blueprint(trace))
    try:
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        if road is not None and lane is not None:
            _road_geometry(road, rec)
        _send_poses(rec, trace)
        _send_traffic(rec, trace)
        _send_prediction_fans(rec, trace)
        _send_series(rec, trace)
        _send_events(rec, trace)
    finally:
        rec.disconnect()


def open_viewer(path: Path) -> None:
    """Open the rerun viewer on a written recording (`--spawn`), without blocking."""
    import shutil
    import subprocess
    import sys

    viewer = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    subprocess.Popen([viewer, str(path)])
