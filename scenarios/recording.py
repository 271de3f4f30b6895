"""Writes a run's trace to a rerun recording (`recording.rrd`) with its default blueprint.

Everything is sent in columns (`send_columns`) after the run. The recording is named after
the run (`send_recording_name`) and belongs to the application `mjdrive <kind>`, so runs of one
kind share their blueprint in the viewer. What it holds:
- the 3D scene of `scenarios.recording_scene` (road, markings, lane centre, target, the ego from
  its compiled MuJoCo model, its trail, traffic);
- every scalar channel of the trace at its own entity path (`truth/...`, `sensors/...`);
- every estimate as `estimates/<q>/{estimate, truth, two_sigma_high, two_sigma_low}` (the
  band from the filter's 1-sigma, `pairs/<q>/std`) and its error as `errors/<q>/{error,
  two_sigma_high, two_sigma_low}`; predictions (no covariance) have estimate, truth and error;
- the front-vehicle prediction fans (`lead/fan/<method>/<horizon>`) beside the measured speed
  (`lead/measured_speed_mps`), the ACC's braking onsets (`acc/braking_onset_gap_m` and events).
The blueprint is planned by `scenarios.recording_views`. The file is finalised (footer
written) even when the run was interrupted: `write_recording` is called from the runner's
`finally`.
"""

from __future__ import annotations

import uuid
from pathlib import Path

import numpy as np
import rerun as rr

from mjdrive.scenarios import recording_scene as scene
from mjdrive.scenarios.recording_views import (
    TIMELINE,
    blueprint,
    layout_for,
    scenario_kind,
)
from mjdrive.scenarios.trace import Trace

FAN_STEP_S = 0.2  # estimation.lead_prediction.PredictionConfig.dt_s
Series = dict[str, tuple[np.ndarray, np.ndarray]]  # entity -> (times, values)


def pairs_without_truth(trace: Trace) -> list[str]:
    """Estimates whose truth is never defined (a trace-driven front vehicle has no thesis
    driver law, so no true aggressivity): drawn without truth and error, and announced."""
    names = sorted({n.split("/")[1] for n in trace.names() if n.startswith("pairs/")})
    return [n for n in names if not np.isfinite(trace.column(f"pairs/{n}/truth")).any()]


def _pair_series(trace: Trace, out: Series) -> None:
    t = trace.time_s
    no_truth = pairs_without_truth(trace)
    for name in sorted({n.split("/")[1] for n in trace.names() if n.startswith("pairs/")}):
        est, truth = trace.column(f"pairs/{name}/estimate"), trace.column(f"pairs/{name}/truth")
        out[f"estimates/{name}/estimate"] = (t, est)
        if name not in no_truth:
            out[f"estimates/{name}/truth"] = (t, truth)
            out[f"errors/{name}/error"] = (t, est - truth)
        if f"pairs/{name}/std" in trace:
            two_sigma = 2.0 * trace.column(f"pairs/{name}/std")
            out[f"estimates/{name}/two_sigma_high"] = (t, est + two_sigma)
            out[f"estimates/{name}/two_sigma_low"] = (t, est - two_sigma)
            if name not in no_truth:
                out[f"errors/{name}/two_sigma_high"] = (t, two_sigma)
                out[f"errors/{name}/two_sigma_low"] = (t, -two_sigma)


def _fan_series(trace: Trace, out: Series) -> None:
    """Each method's prediction k steps ahead, drawn at the time it predicts."""
    for name in trace.vector_names():
        if not (name.startswith("lead/prediction/") and name.endswith("/speed_mps")):
            continue
        _, fans = trace.vectors(name)
        made, speeds = fans[:, 0], fans[:, 1:]
        method = name.split("/")[2]
        for k in range(1, speeds.shape[1]):
            out[f"lead/fan/{method}/{k * FAN_STEP_S:.1f}s"] = (made + k * FAN_STEP_S, speeds[:, k])
    if any(e.startswith("lead/fan/") for e in out) and "traffic/front_speed_mps" in trace:
        out["lead/measured_speed_mps"] = (trace.time_s, trace.column("traffic/front_speed_mps"))


def braking_onsets(trace: Trace) -> tuple[float, ...]:
    """The ACC's braking onsets (sec. 5.4.3), or () without an acceleration command."""
    from mjdrive.scenarios.traffic_metrics import brake_onsets_s

    if "commands/acceleration_mps2" not in trace or "traffic/front_gap_m" not in trace:
        return ()
    return tuple(brake_onsets_s(trace))


def recording_series(trace: Trace) -> Series:
    """Every time series the recording holds, by entity path."""
    out: Series = {
        n: (trace.time_s, trace.column(n)) for n in trace.names() if not n.startswith("pairs/")
    }
    _pair_series(trace, out)
    _fan_series(trace, out)
    onsets = np.array(braking_onsets(trace))
    if onsets.size:
        gap = trace.column("traffic/front_gap_m")
        out["acc/braking_onset_gap_m"] = (onsets, np.interp(onsets, trace.time_s, gap))
    return out


def _send_series(rec: rr.RecordingStream, series: Series) -> None:
    for name, (times, values) in series.items():
        mask = np.isfinite(values)
        if not np.any(mask):
            continue
        rec.send_columns(
            name,
            indexes=[rr.TimeColumn(TIMELINE, duration=times[mask])],
            columns=rr.Scalars.columns(scalars=values[mask]),
        )


def _send_events(rec: rr.RecordingStream, trace: Trace) -> None:
    events = [(t, text, "INFO") for t, text in trace.events]
    start = float(trace.time_s[0]) if len(trace) else 0.0
    events += [
        (start, f"{name}: no truth in this run, drawn without truth and error", "WARN")
        for name in pairs_without_truth(trace)
    ]
    events += [(t, "ACC braking onset", "WARN") for t in braking_onsets(trace)]
    if not events:
        return
    events.sort(key=lambda e: e[0])
    rec.send_columns(
        "events",
        indexes=[rr.TimeColumn(TIMELINE, duration=[t for t, _, _ in events])],
        columns=rr.TextLog.columns(text=[e[1] for e in events], level=[e[2] for e in events]),
    )


def write_recording(path: Path, *, trace: Trace, road, lane, name: str, scenario=None) -> None:
    """Write `path` (.rrd) with its default blueprint; the footer is written on disconnect."""
    kind = scenario_kind(scenario or {})
    series = recording_series(trace)
    duration = float(trace.time_s[-1]) if len(trace) else 0.0
    plan = layout_for(kind, {*series, *(["events"] if trace.events else [])})
    rec = rr.RecordingStream(f"mjdrive {kind}", recording_id=str(uuid.uuid4()))
    bp = blueprint(plan, duration_s=duration, trail=scene.TRAIL)
    rec.save(path, default_blueprint=bp)
    try:
        rec.send_recording_name(name)
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        if road is not None and lane is not None:
            scene.send_road(rec, road, lane)
            scene.send_targets(rec, trace, road, lane)
        geometry = trace.static.get("ego_geometry")
        if geometry is not None:
            scene.send_ego(rec, trace, geometry)
        scene.send_traffic(rec, trace, geometry)
        _send_series(rec, series)
        _send_events(rec, trace)
    finally:
        rec.disconnect()


def open_viewer(paths: list[Path]) -> None:
    """Open the rerun viewer on written recordings (and blueprints), without blocking."""
    import shutil
    import subprocess
    import sys

    viewer = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    subprocess.Popen([viewer, *(str(p) for p in paths)])
