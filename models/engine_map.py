"""Engine maps: full-load torque, closed-throttle torque and fuel mass rate of the sedan's V6.

The data are the ADVISOR `FC_SI102_emis` 3.0 L V6 maps in `data/engine/` (see its README). The
torque axis and the full-load curve are scaled to the vehicle's peak torque, keeping BSFC per cell
(ADVISOR's own convention for a larger engine). The plant's fuel figures come from this map; a
controller's fuel model is a separate fit to it (thesis eq. 5.4) and never replaces it.

Outside the measured grid the fuel rate is extended physically rather than by clamping BSFC:
- below the lowest mapped torque, fuel falls linearly (a Willans line) to zero at the
  closed-throttle torque (fuel cut-off on overrun);
- at and below idle speed, fuel never falls below the idle flow, 1.13 kg/h (thesis §5.2.1);
- below the lowest mapped speed, BSFC is taken from the lowest speed row.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mjdrive.models.params import PowertrainParams

DATA_DIR = Path(__file__).resolve().parent.parent / "data"
IDLE_FUEL_RATE_GPS = 1.13e3 / 3600.0  # thesis §5.2.1: 1.13 kg/h
_SOURCE_DISPLACEMENT_L = 3.0
_SOURCE_MAX_SPEED_RADPS = 510.5
RPM_PER_RADPS = 60.0 / (2.0 * np.pi)


class EngineMapError(ValueError):
    """An engine map file is missing or malformed; the message names the file."""


def _read_grid(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    try:
        with path.open() as handle:
            rows = list(csv.reader(handle))
        columns = np.array([float(v) for v in rows[0][1:]])
        speeds = np.array([float(r[0]) for r in rows[1:]])
        values = np.array([[float(v) for v in r[1:]] for r in rows[1:]])
    except (OSError, ValueError, IndexError) as exc:
        raise EngineMapError(
            f"{path}: expected a CSV grid (speed rows x torque columns): {exc}"
        ) from exc
    if values.shape != (speeds.size, columns.size) or not np.all(np.isfinite(values)):
        raise EngineMapError(f"{path}: grid is ragged or holds non-finite values")
    return speeds, columns, values


def _read_curve(path: Path) -> tuple[np.ndarray, np.ndarray]:
    try:
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except (OSError, ValueError) as exc:
        raise EngineMapError(
            f"{path}: expected two numeric columns (speed, torque): {exc}"
        ) from exc
    return data[:, 0], data[:, 1]


@dataclass(frozen=True)
class EngineMap:
    """Scaled engine maps, vectorised over numpy arrays of engine speed (rad/s) and torque (N m)."""

    speed_grid_radps: np.ndarray
    torque_grid_nm: np.ndarray
    bsfc_gpkwh: np.ndarray
    full_load_speed_radps: np.ndarray
    full_load_torque_nm: np.ndarray
    torque_scale: float
    idle_speed_radps: float
    max_speed_radps: float

    def __post_init__(self) -> None:
        fuel_grid = (
            self.bsfc_gpkwh * self.torque_grid_nm[None, :] * self.speed_grid_radps[:, None] / 3.6e6
        )
        object.__setattr__(self, "_fuel_grid", fuel_grid)
        object.__setattr__(self, "_bsfc_interpolator", None)

    def _bsfc(self, points: np.ndarray) -> np.ndarray:
        """Bilinear BSFC at (speed, torque) points; the interpolator (and scipy.interpolate,
        ~0.5 s to import) is built on first use: runs on the compiled plant never need it."""
        if self._bsfc_interpolator is None:
            from scipy.interpolate import RegularGridInterpolator

            interpolator = RegularGridInterpolator(
                (self.speed_grid_radps, self.torque_grid_nm), self.bsfc_gpkwh, bounds_error=False
            )
            object.__setattr__(self, "_bsfc_interpolator", interpolator)
        return self._bsfc_interpolator(points)

    def max_torque_nm(self, speed_radps: np.ndarray | float) -> np.ndarray:
        """Wide-open-throttle torque; held at the end values outside the measured range."""
        return np.interp(speed_radps, self.full_load_speed_radps, self.full_load_torque_nm)

    def motoring_torque_nm(self, speed_radps: np.ndarray | float) -> np.ndarray:
        """Closed-throttle (friction and pumping) torque, negative: ADVISOR's correlation,
        scaled like the torque axis."""
        ratio = np.asarray(speed_radps) / _SOURCE_MAX_SPEED_RADPS
        base = (
            -(4.448 / 3.281) * _SOURCE_DISPLACEMENT_L * 61.02 / 24.0 * (9 * ratio**2 + 14 * ratio)
        )
        return self.torque_scale * base

    def torque_nm(
        self, speed_radps: np.ndarray | float, throttle: np.ndarray | float
    ) -> np.ndarray:
        """Brake torque at a throttle position in [0, 1]: closed-throttle to full-load, linear."""
        throttle = np.clip(throttle, 0.0, 1.0)
        low = self.motoring_torque_nm(speed_radps)
        return low + throttle * (self.max_torque_nm(speed_radps) - low)

    def throttle_for_torque(
        self, speed_radps: np.ndarray | float, torque_nm: np.ndarray | float
    ) -> np.ndarray:
        """Inverse of `torque_nm`, clipped to [0, 1]."""
        low = self.motoring_torque_nm(speed_radps)
        span = np.maximum(self.max_torque_nm(speed_radps) - low, 1e-6)
        return np.clip((np.asarray(torque_nm) - low) / span, 0.0, 1.0)

    def fuel_rate_gps(
        self, speed_radps: np.ndarray | float, torque_nm: np.ndarray | float
    ) -> np.ndarray:
        """Fuel mass rate in g/s: BSFC * P inside the map, extended as the module docstring says."""
        speed = np.maximum(np.asarray(speed_radps, dtype=float), 0.0)
        torque = np.asarray(torque_nm, dtype=float)
        speed, torque = np.broadcast_arrays(speed, torque)
        lookup_speed = np.clip(speed, self.speed_grid_radps[0], self.speed_grid_radps[-1])
        t_min = self.torque_grid_nm[0]
        lookup_torque = np.clip(torque, t_min, self.torque_grid_nm[-1])
        bsfc = self._bsfc(np.stack([lookup_speed, lookup_torque], axis=-1)).reshape(speed.shape)
        mapped = bsfc * np.maximum(torque, t_min) * speed / 3.6e6
        # Willans-line extension below the lowest mapped torque, to zero at closed throttle.
        fuel_at_t_min = bsfc * t_min * speed / 3.6e6
        t_closed = self.motoring_torque_nm(speed)
        fraction = np.clip((torque - t_closed) / np.maximum(t_min - t_closed, 1e-6), 0.0, 1.0)
        fuel = np.where(torque >= t_min, mapped, fraction * fuel_at_t_min)
        at_idle = speed <= 1.05 * self.idle_speed_radps
        fuel = np.where(at_idle, np.maximum(fuel, IDLE_FUEL_RATE_GPS), fuel)
        return fuel if fuel.ndim else float(fuel)


def load_engine_map(params: PowertrainParams, data_dir: Path = DATA_DIR) -> EngineMap:
    """Read `data/<params.engine_map>/` and scale the torque axis to `params.peak_torque_nm`."""
    folder = data_dir / params.engine_map
    speeds, torques, bsfc = _read_grid(folder / "si_3p0l_v6_bsfc_gpkwh.csv")
    wot_speed, wot_torque = _read_curve(folder / "max_torque_nm.csv")
    scale = params.peak_torque_nm / float(np.max(wot_torque))
    return EngineMap(
        speed_grid_radps=speeds,
        torque_grid_nm=torques * scale,
        bsfc_gpkwh=bsfc,
        full_load_speed_radps=wot_speed,
        full_load_torque_nm=wot_torque * scale,
        torque_scale=scale,
        idle_speed_radps=params.idle_speed_rpm / RPM_PER_RADPS,
        max_speed_radps=params.max_speed_rpm / RPM_PER_RADPS,
    )
