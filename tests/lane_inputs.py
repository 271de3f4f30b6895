"""Keyword arguments for one lane-keeper step on a straight, level lane (shared test helper)."""

from __future__ import annotations

import numpy as np
from bus_samples import sensor_sample

from mjdrive.vehicle.bus import LanePreview


def lane_keeper_inputs(
    t: float, *, ey: float, speed_mps: float, kappa: float = 0.0, sideslip_rad: float | None
) -> dict:
    """`LaneKeeper.step` / `LaneLqr.step` inputs: a car at `speed_mps` driving straight with
    lateral offset `ey` on a lane of constant curvature `kappa`."""
    sample = sensor_sample(
        time_s=t, wheel_speed_mps=np.full(4, speed_mps), engine_torque_nm=100.0, gear=5
    )
    preview = LanePreview(
        time_s=t,
        lateral_offset_m=ey,
        heading_error_rad=0.0,
        preview_distance_m=np.linspace(0, 150, 31),
        curvature_1pm=np.full(31, kappa),
        lane_width_m=3.6,
    )
    return dict(
        sample=sample,
        preview=preview,
        bank_estimate_rad=0.0,
        speed_mps=speed_mps,
        yaw_rate_radps=0.0,
        sideslip_rad=sideslip_rad,
    )
