"""Forward radar on the ego car (thesis sec. 4.5: Delphi 77 GHz, up to 200 m, 20 deg cone): the
in-lane front vehicle and the vehicle ahead of it, with range, range rate and the target's
acceleration, noisy and with dropouts. It sees ground truth (the runner passes world poses), so
it lives in `vehicle/`; estimators only get its `vehicle.bus.RadarSample`.

Geometry, in the ego frame at the radar (ISO 8855: x forward, y left): a target's reflection
point is its rear-bumper centre. `range_m` is that point's x (the distance along the lane for a
straight lane), `azimuth_rad` its bearing. A target is a candidate if 0 < x <= max range,
|azimuth| <= half the field of view and it is in the ego's path: |y - kappa x^2 / 2| <=
`in_lane_half_width_m`, kappa the ego's path curvature. The nearest candidate is `front`, the
next `front_of_front` (the radar sees past the front car; occlusion is not modelled). A dropout
blanks a track for one sample without promoting the next target. Track ids are kept per target
while it stays a front/front-of-front candidate at least every `track_timeout_s`; a new or
re-acquired target gets a new id, so a cut-in or cut-out shows as a change of `front.track_id`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mjdrive.vehicle.bus import RadarSample, RadarTrack


@dataclass(frozen=True, slots=True)
class RadarConfig:
    max_range_m: float = 200.0
    half_fov_rad: float = math.radians(10.0)
    in_lane_half_width_m: float = 1.6
    mount_offset_m: float = 0.0  # radar ahead of the ego pose point, along the ego x axis
    range_noise_std_m: float = 0.1
    range_rate_noise_std_mps: float = 0.1
    accel_noise_std_mps2: float = 0.15
    dropout_probability: float = 0.02
    track_timeout_s: float = 1.0

    def __post_init__(self) -> None:
        if not (self.max_range_m > 0.0 and 0.0 < self.half_fov_rad < math.pi / 2):
            raise ValueError("RadarConfig: max_range_m must be > 0 and half_fov_rad in (0, pi/2)")
        if not 0.0 <= self.dropout_probability < 1.0:
            raise ValueError(
                f"RadarConfig.dropout_probability must be in [0, 1), got {self.dropout_probability}"
            )
        for name in ("range_noise_std_m", "range_rate_noise_std_mps", "accel_noise_std_mps2"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"RadarConfig.{name} must be >= 0")


@dataclass(frozen=True, slots=True)
class EgoPose:
    """Ego truth: world position of the pose point, yaw, speed, yaw rate, path curvature."""

    x_m: float
    y_m: float
    yaw_rad: float
    speed_mps: float
    yaw_rate_radps: float = 0.0
    path_curvature_1pm: float = 0.0


@dataclass(frozen=True, slots=True)
class TargetPose:
    """Target truth: world position of its centre, yaw, speed, longitudinal acceleration."""

    target_id: int
    x_m: float
    y_m: float
    yaw_rad: float
    speed_mps: float
    accel_mps2: float
    length_m: float = 4.8


@dataclass(frozen=True, slots=True)
class _Seen:
    target: TargetPose
    x: float
    y: float
    range_rate: float


class ForwardRadar:
    """Seeded forward radar; call `measure` at the radar rate (the thesis ran at 0.2 s)."""

    def __init__(self, *, rng: np.random.Generator, config: RadarConfig | None = None) -> None:
        if not isinstance(rng, np.random.Generator):
            raise TypeError("ForwardRadar: rng must be a numpy.random.Generator")
        self.config = config or RadarConfig()
        self._rng = rng
        self._tracks: dict[int, tuple[int, float]] = {}  # target id -> (track id, last seen)
        self._next_id = 1

    def _relative(self, ego: EgoPose, tgt: TargetPose) -> _Seen:
        c, s = math.cos(ego.yaw_rad), math.sin(ego.yaw_rad)
        rx = ego.x_m + self.config.mount_offset_m * c
        ry = ego.y_m + self.config.mount_offset_m * s
        px = tgt.x_m - 0.5 * tgt.length_m * math.cos(tgt.yaw_rad) - rx
        py = tgt.y_m - 0.5 * tgt.length_m * math.sin(tgt.yaw_rad) - ry
        x, y = c * px + s * py, -s * px + c * py
        dyaw = tgt.yaw_rad - ego.yaw_rad
        # d/dt of x in the rotating ego frame: target velocity minus ego velocity, plus w*y.
        range_rate = tgt.speed_mps * math.cos(dyaw) - ego.speed_mps + ego.yaw_rate_radps * y
        return _Seen(tgt, x, y, range_rate)

    def _candidates(self, ego: EgoPose, targets: Sequence[TargetPose]) -> list[_Seen]:
        cfg = self.config
        out = []
        for tgt in targets:
            seen = self._relative(ego, tgt)
            if not 0.0 < seen.x <= cfg.max_range_m:
                continue
            if abs(math.atan2(seen.y, seen.x)) > cfg.half_fov_rad:
                continue
            if abs(seen.y - 0.5 * ego.path_curvature_1pm * seen.x**2) > cfg.in_lane_half_width_m:
                continue
            out.append(seen)
        return sorted(out, key=lambda s: s.x)

    def _track_id(self, target_id: int, time_s: float) -> int:
        known = self._tracks.get(target_id)
        if known is None or time_s - known[1] > self.config.track_timeout_s:
            known = (self._next_id, time_s)
            self._next_id += 1
        self._tracks[target_id] = (known[0], time_s)
        return known[0]

    def _track(self, seen: _Seen | None, time_s: float) -> RadarTrack | None:
        if seen is None:
            return None
        track_id = self._track_id(seen.target.target_id, time_s)  # the tracker coasts dropouts
        if self._rng.random() < self.config.dropout_probability:
            return None
        cfg, rng = self.config, self._rng
        rng_m = seen.x + cfg.range_noise_std_m * rng.standard_normal()
        return RadarTrack(
            track_id=track_id,
            range_m=float(rng_m),
            range_rate_mps=float(
                seen.range_rate + cfg.range_rate_noise_std_mps * rng.standard_normal()
            ),
            acceleration_mps2=float(
                seen.target.accel_mps2 + cfg.accel_noise_std_mps2 * rng.standard_normal()
            ),
            azimuth_rad=float(math.atan2(seen.y, seen.x)),
        )

    def measure(self, *, time_s: float, ego: EgoPose, targets: Sequence[TargetPose]) -> RadarSample:
        """One radar sample from truth poses."""
        seen = self._candidates(ego, targets)
        front = seen[0] if seen else None
        ff = seen[1] if len(seen) > 1 else None
        return RadarSample(
            time_s=float(time_s),
            front=self._track(front, time_s),
            front_of_front=self._track(ff, time_s),
        )
