"""What `report.png` shows, taken from a run's trace without matplotlib: the panels (in the
spirit of the thesis's figures: lane offset and heading error, steering, speed, then every
estimate over its truth; a run that follows a front vehicle gets the ch. 5 panels instead,
Figs. 5.9-5.13) and their columns in the panel's unit. Kept apart from the drawing
(`scenarios.report`) so that the data can be handed to a report process
(`scenarios.report_process`) that imported matplotlib while the run was simulating."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mjdrive.scenarios.trace import Trace

_BASE_PANELS = (
    ("lateral offset [m]", ("truth/lateral_offset_m", "control/target_offset_m")),
    ("heading error [deg]", ("truth/heading_error_deg",)),
    ("steering wheel [deg]", ("sensors/steering_wheel_deg", "commands/steering_wheel_deg")),
    ("speed [km/h]", ("truth/speed_kph",)),
    ("lateral accel. [m/s²]", ("truth/ay_mps2", "sensors/ay_mps2")),
    ("road grade / bank [deg]", ("truth/grade_deg", "truth/bank_deg")),
)

_FOLLOWING_PANELS = (
    ("speed [km/h]", ("truth/speed_kph", "traffic/front_speed_mps")),
    ("gap [m]", ("traffic/front_gap_m", "control/acc_desired_gap_m")),
    ("acceleration [m/s²]", ("commands/acceleration_mps2", "truth/ax_mps2")),
    ("fuel rate [g/s]", ("truth/fuel_rate_gps",)),
    ("gear", ("truth/gear", "control/acc_gear_request")),
    ("engine speed [rpm]", ("truth/engine_speed_rpm",)),
    ("lateral offset [m]", ("truth/lateral_offset_m", "control/target_offset_m")),
    ("time gap [s]", ("traffic/time_gap_s",)),
)
_SCALE = {"traffic/front_speed_mps": 3.6}  # plotted in the panel's unit (km/h)

_PAIR_LABELS = {
    "grade_deg": "road grade [deg]",
    "bank_deg": "road bank [deg]",
    "roll_deg": "body roll [deg]",
    "bank_plus_roll_deg": "bank + roll [deg]",
    "vy_mps": "lateral speed [m/s]",
    "sideslip_deg": "side-slip [deg]",
}


Panels = tuple[tuple[str, tuple[str, ...]], ...]  # (y label, trace column names) per panel


@dataclass(frozen=True)
class ReportData:
    """The report's panels: (y label, trace column names) each, and those columns, scaled to
    the panel's unit, over `time_s`."""

    time_s: np.ndarray
    panels: Panels
    columns: dict[str, np.ndarray]


def report_panels(trace: Trace) -> Panels:
    """The panels a run's trace has data for (known from its first row on)."""
    following = "traffic/front_gap_m" in trace and "control/acc_desired_gap_m" in trace
    base = _FOLLOWING_PANELS if following else _BASE_PANELS
    panels = [(label, tuple(n for n in names if n in trace)) for label, names in base]
    pairs = [
        (label, (f"pairs/{name}/truth", f"pairs/{name}/estimate"))
        for name, label in _PAIR_LABELS.items()
        if f"pairs/{name}/estimate" in trace
    ]
    if pairs and not following:
        panels = [p for p in panels if not p[0].startswith("road grade")] + pairs
    return tuple(p for p in panels if p[1])


def report_data(trace: Trace) -> ReportData:
    """The panels a run's trace has data for, and their columns."""
    panels = report_panels(trace)
    columns = {
        name: trace.column(name) * _SCALE.get(name, 1.0) for _, names in panels for name in names
    }
    return ReportData(time_s=np.asarray(trace.time_s), panels=panels, columns=columns)
