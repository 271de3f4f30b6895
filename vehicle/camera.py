"""Forward lane camera and map preview: lane offset, heading error and curvature ahead.

A production lane camera (the thesis used a Mobileye unit at the windscreen) reports the
vehicle's offset and heading relative to the lane and the lane's curvature ahead. This sensor
sits in `vehicle/` because it reads the true road and pose; what it publishes is a noisy
`LanePreview`, the only road knowledge controllers get. It never reports bank or grade.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mjdrive.vehicle.bus import LanePreview
from mjdrive.vehicle.camera_native import CompiledPreview, compiled_preview, preview_applies


@dataclass(frozen=True, slots=True)
class CameraConfig:
    """Noise levels are 1-sigma; typical of production lane cameras (offset a few cm).

    A lane camera reports the output of its own lane tracker, so its errors are correlated in
    time, not white: each error is a first-order Gauss-Markov process with correlation time
    `noise_correlation_s` (stationary std as given).
    """

    offset_noise_std_m: float = 0.02
    heading_noise_std_rad: float = 0.002
    curvature_noise_std_1pm: float = 2e-5
    noise_correlation_s: float = 0.5
    preview_time_s: float = 3.0
    min_preview_m: float = 30.0
    preview_points: int = 16

    def scaled(self, factor: float) -> CameraConfig:
        return CameraConfig(
            offset_noise_std_m=self.offset_noise_std_m * factor,
            heading_noise_std_rad=self.heading_noise_std_rad * factor,
            curvature_noise_std_1pm=self.curvature_noise_std_1pm * factor,
            noise_correlation_s=self.noise_correlation_s,
            preview_time_s=self.preview_time_s,
            min_preview_m=self.min_preview_m,
            preview_points=self.preview_points,
        )


@dataclass(frozen=True, slots=True)
class LaneGeometry:
    """Where the ego lane is: its centre's lateral offset from the road reference line (at the
    start). With `lanes` (`world.route_lanes.RouteLanes`, OpenDRIVE roads) the centre and width
    follow the lane along the road: lane offsets, width polynomials, merges."""

    centre_offset_m: float
    width_m: float
    lanes: object | None = None

    def centre_at(self, station_m: float) -> float:
        if self.lanes is None:
            return self.centre_offset_m
        return self.lanes.ego_centre_m(station_m)

    def heading_at(self, station_m: float) -> float:
        """Heading of the lane centre relative to the reference line, atan(dtau/ds) (the
        factor 1 - k tau of a curved reference line is left out: the trace's heading error)."""
        if self.lanes is None:
            return 0.0
        return float(np.arctan(self.lanes.ego_centre_derivatives(station_m)[1]))

    def width_at(self, station_m: float) -> float:
        if self.lanes is None:
            return self.width_m
        return self.lanes.ego(station_m)[1]


class LaneCamera:
    """Samples the lane relative to the vehicle and adds seeded measurement noise."""

    def __init__(
        self, *, road, lane: LaneGeometry, config: CameraConfig, rng: np.random.Generator
    ) -> None:
        self._road = road
        self._lane = lane
        self._config = config
        self._rng = rng
        self._noise = [0.0, 0.0, 0.0]
        self._last_time: float | None = None
        self._ramp = np.arange(0, config.preview_points, dtype=float)  # np.linspace's ramp
        # the preview in C where it applies (no OpenDRIVE lanes), else None: numpy
        self._compiled: CompiledPreview | None = compiled_preview(
            road=road, lane=lane, points=config.preview_points
        )
        # the Gauss-Markov step of the last interval (the camera's period, mostly): (dt, decay,
        # std * sqrt(1 - decay^2))
        self._step_for: tuple[float, float, list[float]] | None = None
        self._std = [
            config.offset_noise_std_m,
            config.heading_noise_std_rad,
            config.curvature_noise_std_1pm,
        ]
        self._std_array = np.array(self._std)

    @property
    def compute_path(self) -> str:
        """The preview's code: "compiled" (`vehicle.camera_native`), "python" (no library,
        announced), or "" where only the numpy path applies (OpenDRIVE lanes, curve objects)."""
        if self._compiled is not None:
            return "compiled"
        return "python" if preview_applies(road=self._road, lane=self._lane) else ""

    def _correlated_noise(self, time_s: float) -> list[float]:
        """Advance the Gauss-Markov errors to `time_s` (exact discretisation), in Python floats
        (the same products and sums, element by element, as the 3-vector arithmetic)."""
        z = self._rng.standard_normal(3).tolist()
        if self._last_time is None:
            self._noise = [s * v for s, v in zip(self._std, z, strict=True)]
        else:
            dt = time_s - self._last_time
            step = self._step_for
            if step is None or step[0] != dt:
                decay = np.exp(-dt / self._config.noise_correlation_s)
                drive_std = (self._std_array * np.sqrt(1.0 - decay**2)).tolist()
                step = self._step_for = (dt, float(decay), drive_std)
            _, decay, drive_std = step
            self._noise = [
                decay * n + s * v for n, s, v in zip(self._noise, drive_std, z, strict=True)
            ]
        self._last_time = time_s
        return self._noise

    def observe(self, *, time_s: float, truth) -> LanePreview:
        """Measure the lane from the true pose (`vehicle.truth.GroundTruth`: station, offset from
        the reference line, heading error, speed)."""
        cfg = self._config
        lane = self._lane
        speed_mps = truth.speed_mps
        horizon = max(cfg.min_preview_m, speed_mps * cfg.preview_time_s)
        if lane.lanes is None:
            offset = truth.lateral_offset_m - lane.centre_offset_m
            heading_error = truth.heading_error_rad
            width = lane.width_m
            compiled = self._compiled
            preview = None if compiled is None else compiled(truth.station_m, horizon)
            if preview is None:
                distances, stations = self._stations(truth.station_m, horizon)
                kappa = self._road.plan_view.curvature(stations)
                kappa_lane = kappa / np.maximum(1.0 - kappa * lane.centre_offset_m, 1e-3)
                kappa_lane = self._on_surface(stations, kappa_lane, lane.centre_offset_m)
            else:
                distances, kappa_lane = preview  # the same numbers (vehicle.camera_native)
        else:
            distances, stations = self._stations(truth.station_m, horizon)
            kappa = self._road.plan_view.curvature(stations)
            offset, heading_error, kappa_lane, tau = self._lane_centre(truth, stations, kappa)
            kappa_lane = self._on_surface(stations, kappa_lane, tau)
            width = lane.width_at(truth.station_m)
        n_offset, n_heading, n_curvature = self._correlated_noise(time_s)
        return LanePreview(
            time_s=time_s,
            lateral_offset_m=offset + n_offset,
            heading_error_rad=heading_error + n_heading,
            preview_distance_m=distances,
            curvature_1pm=kappa_lane + n_curvature,
            lane_width_m=width,
        )

    def _stations(self, station_m: float, horizon: float) -> tuple[np.ndarray, np.ndarray]:
        """The preview distances and their stations on the road (clipped to its ends)."""
        distances = self._distances(horizon)
        stations = station_m + distances
        # distances run from 0 to the horizon: every station on the road leaves the clip a no-op
        if not (station_m + 0.0 > 0.0 and station_m + horizon < self._road.length_m):
            stations = np.clip(stations, 0.0, self._road.length_m)
        return distances, stations

    def _on_surface(self, stations: np.ndarray, kappa_lane: np.ndarray, tau) -> np.ndarray:
        """The camera sees the lane markings in the road surface: their geodesic curvature,
        kappa cos(phi) - tau phi_s^2 (a plan curvature kappa on a bank phi curves in that plane
        by kappa cos(phi): 0.5 % less at 6 deg, half at 60 deg; the lane at tau from the
        reference line that the superelevation turns about gains -tau phi_s^2 where the bank
        changes, phi_s = d phi / ds, docs/lane-keeping.md §7.2 (d))."""
        superelevation = self._road.superelevation
        if superelevation.is_zero:
            return kappa_lane
        phi, phi_s = superelevation.values_and_slopes(stations)
        return kappa_lane * np.cos(phi) - tau * (phi_s * phi_s)  # phi_s**2's bits

    def _distances(self, horizon: float) -> np.ndarray:
        """`np.linspace(0.0, horizon, preview_points)` by linspace's own steps (ramp times
        step, plus start, the last point set to the end) without its per-call overhead."""
        n = self._ramp.size
        step = horizon / (n - 1) if n > 1 else 0.0
        if not (step > 0.0 and math.isfinite(step)):
            return np.linspace(0.0, horizon, n)
        y = self._ramp * step  # linspace's `+ start` (0.0) left out: no -0.0 with step > 0
        y[-1] = horizon
        return y

    def _lane_centre(self, truth, stations: np.ndarray, kappa: np.ndarray):
        """Offset, heading error and curvature ahead relative to the lane's true centre
        c(s) = r(s) + tau(s) N(s): heading atan(tau' / (1 - k tau)) off the reference line,
        curvature ((1 - k tau)(k (1 - k tau) + tau'') + tau' (k' tau + 2 k tau'))
        / ((1 - k tau)^2 + tau'^2)^(3/2) (k' dropped: the reference line's curvature rate
        times tau is below the camera's curvature noise); last, the centre's offset tau ahead."""
        lanes = self._lane.lanes
        tau, t1, t2 = lanes.ego_centre_derivatives(stations)
        k0 = float(kappa[0])
        offset = truth.lateral_offset_m - self._lane.centre_at(truth.station_m)
        heading_error = truth.heading_error_rad - float(np.arctan2(t1[0], 1.0 - k0 * tau[0]))
        f = 1.0 - kappa * tau
        out = (f * (kappa * f + t2) + 2.0 * kappa * t1 * t1) / np.maximum(
            f * f + t1 * t1, 1e-6
        ) ** 1.5
        return offset, heading_error, out, tau
