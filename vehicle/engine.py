"""Scalar, allocation-free evaluation of `models.engine_map.EngineMap` for per-step plant code.

`EngineMap` is vectorised numpy (and a scipy interpolator for fuel); one call costs tens of
microseconds, too much at the 500 Hz physics step. `ScalarEngine` reads the same tables once
and evaluates them with plain floats and `bisect`, reproducing `EngineMap` exactly (the tests
compare the two on random operating points). Nothing here adds physics: the engine's
dynamics (torque lag, inertia, idle governor) live in `vehicle.powertrain`.

Compiled twin in `vehicle.powertrain_native` (the plant's hot path); change both together
(tests/test_powertrain_native.py compares them).
"""

from __future__ import annotations

from bisect import bisect_right

from mjdrive.models.engine_map import _SOURCE_MAX_SPEED_RADPS, IDLE_FUEL_RATE_GPS, EngineMap

# ADVISOR closed-throttle correlation (see models/engine_map.py), N m before torque scaling.
_CT_BASE_NM = -(4.448 / 3.281) * 3.0 * 61.02 / 24.0


def _interp(x: float, xs: list[float], ys: list[float]) -> float:
    """`numpy.interp` for one float: held at the end values outside [xs[0], xs[-1]]."""
    if x <= xs[0]:
        return ys[0]
    if x >= xs[-1]:
        return ys[-1]
    i = bisect_right(xs, x) - 1
    t = (x - xs[i]) / (xs[i + 1] - xs[i])
    return ys[i] + t * (ys[i + 1] - ys[i])


class ScalarEngine:
    """Full-load, closed-throttle, throttle-to-torque and fuel maps as float -> float calls."""

    __slots__ = (
        "_wot_w",
        "_wot_t",
        "_grid_w",
        "_grid_t",
        "_bsfc",
        "_scale",
        "idle_speed_radps",
        "max_speed_radps",
    )

    def __init__(self, engine_map: EngineMap) -> None:
        self._wot_w = [float(v) for v in engine_map.full_load_speed_radps]
        self._wot_t = [float(v) for v in engine_map.full_load_torque_nm]
        self._grid_w = [float(v) for v in engine_map.speed_grid_radps]
        self._grid_t = [float(v) for v in engine_map.torque_grid_nm]
        self._bsfc = [[float(v) for v in row] for row in engine_map.bsfc_gpkwh]
        self._scale = float(engine_map.torque_scale)
        self.idle_speed_radps = float(engine_map.idle_speed_radps)
        self.max_speed_radps = float(engine_map.max_speed_radps)

    def max_torque_nm(self, speed_radps: float) -> float:
        """Wide-open-throttle torque (`EngineMap.max_torque_nm`)."""
        return _interp(speed_radps, self._wot_w, self._wot_t)

    def motoring_torque_nm(self, speed_radps: float) -> float:
        """Closed-throttle torque, negative (`EngineMap.motoring_torque_nm`)."""
        r = speed_radps / _SOURCE_MAX_SPEED_RADPS
        return self._scale * _CT_BASE_NM * (9.0 * r * r + 14.0 * r)

    def motoring_slope(self, speed_radps: float) -> float:
        """d(motoring torque)/d(speed), N m s/rad (negative: friction rises with speed)."""
        r = speed_radps / _SOURCE_MAX_SPEED_RADPS
        return self._scale * _CT_BASE_NM * (18.0 * r + 14.0) / _SOURCE_MAX_SPEED_RADPS

    def torque_nm(self, speed_radps: float, throttle: float) -> float:
        """Torque at a throttle in [0, 1], linear between closed throttle and full load."""
        u = 0.0 if throttle < 0.0 else (1.0 if throttle > 1.0 else throttle)
        low = self.motoring_torque_nm(speed_radps)
        return low + u * (self.max_torque_nm(speed_radps) - low)

    def throttle_for_torque(self, speed_radps: float, torque_nm: float) -> float:
        """Inverse of `torque_nm`, clipped to [0, 1]."""
        low = self.motoring_torque_nm(speed_radps)
        span = max(self.max_torque_nm(speed_radps) - low, 1e-6)
        u = (torque_nm - low) / span
        return 0.0 if u < 0.0 else (1.0 if u > 1.0 else u)

    def _bsfc_at(self, w: float, t: float) -> float:
        """Bilinear BSFC on the grid; inputs already clipped to it."""
        gw, gt = self._grid_w, self._grid_t
        i = min(max(bisect_right(gw, w) - 1, 0), len(gw) - 2)
        j = min(max(bisect_right(gt, t) - 1, 0), len(gt) - 2)
        fw = (w - gw[i]) / (gw[i + 1] - gw[i])
        ft = (t - gt[j]) / (gt[j + 1] - gt[j])
        b = self._bsfc
        low = b[i][j] + ft * (b[i][j + 1] - b[i][j])
        high = b[i + 1][j] + ft * (b[i + 1][j + 1] - b[i + 1][j])
        return low + fw * (high - low)

    def fuel_rate_gps(self, speed_radps: float, torque_nm: float) -> float:
        """Fuel mass rate, g/s, with `EngineMap.fuel_rate_gps`'s extensions (Willans line to
        zero at closed throttle, idle floor of 1.13 kg/h at and below 1.05 x idle)."""
        w = max(speed_radps, 0.0)
        gw, gt = self._grid_w, self._grid_t
        lw = min(max(w, gw[0]), gw[-1])
        t_min = gt[0]
        lt = min(max(torque_nm, t_min), gt[-1])
        bsfc = self._bsfc_at(lw, lt)
        if torque_nm >= t_min:
            fuel = bsfc * torque_nm * w / 3.6e6
        else:
            t_closed = self.motoring_torque_nm(w)
            frac = (torque_nm - t_closed) / max(t_min - t_closed, 1e-6)
            frac = 0.0 if frac < 0.0 else (1.0 if frac > 1.0 else frac)
            fuel = frac * bsfc * t_min * w / 3.6e6
        if w <= 1.05 * self.idle_speed_radps and fuel < IDLE_FUEL_RATE_GPS:
            fuel = IDLE_FUEL_RATE_GPS
        return fuel
