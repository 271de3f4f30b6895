"""Six-speed automatic: shift schedule with hysteresis, gear-request override, neutral.

Gears are 1..N (N = len(params.powertrain.gear_ratios)), 0 is neutral. The schedule shifts
g -> g+1 above `upshift_speed_mps[g-1]` and g+1 -> g below `downshift_speed_mps[g-1]`
(vehicle speed) at light load, one gear at a time, with a minimum dwell between shifts
so a shift's own torque transient cannot trigger the next one. Like a production TCU's map,
both thresholds rise with the (low-pass filtered) driver demand -- the demanded engine torque
as a fraction of full-load torque, what a torque-based ECU passes to the TCU -- above
`SHIFT_DEMAND_KNEE` (upshifts) or `KICKDOWN_DEMAND_KNEE` (downshifts), by up to a factor
1 + `SHIFT_DEMAND_GAIN` at full load: the engine revs higher before an upshift, and flooring the
pedal kicks the box down a gear; a scheduled downshift never takes the turbine above
`MAX_SCHEDULED_RPM`.

A driver/controller request (`gear_request`) is honoured if the turbine speed in the
requested gear lies within the thesis's gear-change limits (§5.3.3: upshift only above
800 rpm, downshift only below 4000 rpm; first gear is always allowed at low speed, it is the
launch gear); otherwise the schedule decides. Neutral (0) is always honoured and never
chosen by the schedule.

A shift is not instantaneous: during its inertia phase (`SHIFT_TIME_S`, typical of a
clutch-to-clutch 6-speed automatic) the ratio between turbine and wheels moves linearly from
the old to the new gear, so the engine and turbine are accelerated through the shift rather
than by a step (a step would put a torque spike through the converter). The published gear is
the new one from the start of the shift, as a TCU reports its target gear.

Compiled twin in `vehicle.powertrain_native` (the plant's hot path); change both together
(tests/test_powertrain_native.py compares them).
"""

from __future__ import annotations

import operator

from mjdrive.models.params import PowertrainParams

RPM_PER_RADPS = 30.0 / 3.141592653589793
MIN_SHIFT_RPM = 800.0  # thesis §5.3.3
MAX_SHIFT_RPM = 4000.0  # thesis §5.3.3
SHIFT_DWELL_S = 0.8
SHIFT_TIME_S = 0.4
SHIFT_DEMAND_KNEE = 0.3
# Downshifts wait for a larger demand than upshifts are delayed by: with one knee, the demand
# jitter of steady 70 km/h following (0.2-0.4) made the economy schedule hunt 6-5-6.
KICKDOWN_DEMAND_KNEE = 0.5
SHIFT_DEMAND_GAIN = 1.8  # full-load shift speeds 2.8x light-load: WOT upshifts near 5,200 rpm
SHIFT_DEMAND_FILTER_S = 0.3
MAX_SCHEDULED_RPM = 5500.0


class Transmission:
    """Gear state and selection logic; `select` is called every physics step."""

    __slots__ = (
        "ratios",
        "final_drive",
        "efficiency",
        "_up",
        "_down",
        "gear",
        "time_since_shift_s",
        "_min_w",
        "_max_w",
        "_ratio_from",
        "_demand",
    )

    def __init__(self, params: PowertrainParams) -> None:
        self.ratios = (0.0, *(float(r) for r in params.gear_ratios))
        self.final_drive = float(params.final_drive_ratio)
        self.efficiency = (1.0, *(float(e) for e in params.efficiency_per_gear))
        self._up = tuple(float(v) for v in params.upshift_speed_mps)
        self._down = tuple(float(v) for v in params.downshift_speed_mps)
        self._min_w = MIN_SHIFT_RPM / RPM_PER_RADPS
        self._max_w = MAX_SHIFT_RPM / RPM_PER_RADPS
        self.gear = 1
        self.time_since_shift_s = 1e9
        self._ratio_from = 0.0
        self._demand = 0.0

    @property
    def top_gear(self) -> int:
        return len(self.ratios) - 1

    def overall_ratio(self, gear: int) -> float:
        """Gear ratio times final drive (0 in neutral)."""
        return self.ratios[gear] * self.final_drive

    def set_gear(self, gear: int) -> None:
        """Engage a gear at once, as if settled there long ago (for resets)."""
        if not 0 <= gear <= self.top_gear:
            raise ValueError(f"gear must be in 0..{self.top_gear}, got {gear!r}")
        self.gear, self.time_since_shift_s, self._ratio_from = int(gear), 1e9, 0.0
        self._demand = 0.0

    def effective_ratio(self) -> float:
        """Turbine-to-wheel ratio now: blended from the old gear during a shift's inertia
        phase, the engaged gear's overall ratio otherwise (0 in neutral)."""
        target = self.overall_ratio(self.gear)
        progress = self.time_since_shift_s / SHIFT_TIME_S
        if progress >= 1.0 or self.gear == 0 or self._ratio_from == 0.0:
            return target
        return self._ratio_from + (target - self._ratio_from) * progress

    def ratio_rate(self) -> float:
        """d(effective ratio)/dt, 1/s: non-zero only during a shift's inertia phase."""
        if self.gear == 0 or self._ratio_from == 0.0 or self.time_since_shift_s >= SHIFT_TIME_S:
            return 0.0
        return (self.overall_ratio(self.gear) - self._ratio_from) / SHIFT_TIME_S

    @staticmethod
    def demand_factor(demand: float, knee: float = SHIFT_DEMAND_KNEE) -> float:
        """Multiplier on the shift speeds at a (filtered) driver demand in [0, 1]: upshifts
        from `SHIFT_DEMAND_KNEE`, downshifts (kickdown) from `KICKDOWN_DEMAND_KNEE`."""
        excess = max(demand - knee, 0.0) / (1.0 - knee)
        return 1.0 + SHIFT_DEMAND_GAIN * min(excess, 1.0)

    def scheduled_gear(
        self,
        *,
        speed_mps: float,
        current: int,
        demand: float = 0.0,
        wheel_speed_radps: float = 0.0,
    ) -> int:
        """The schedule's gear at a speed and demand, from the current gear (hysteresis)."""
        g = max(current, 1)
        if g < self.top_gear and speed_mps > self._up[g - 1] * self.demand_factor(demand):
            return g + 1
        if g > 1 and speed_mps < self._down[g - 2] * self.demand_factor(
            demand, KICKDOWN_DEMAND_KNEE
        ):
            w_t = abs(wheel_speed_radps) * self.overall_ratio(g - 1)
            if w_t * RPM_PER_RADPS <= MAX_SCHEDULED_RPM:
                return g - 1
        return g

    def initial_gear(self, speed_mps: float) -> int:
        """The schedule's settled gear at a steady speed (used by `reset`)."""
        g = 1
        while g < self.top_gear and speed_mps > self._up[g - 1]:
            g += 1
        return g

    def request_allowed(self, *, gear: int, wheel_speed_radps: float) -> bool:
        """Thesis §5.3.3 limits on the turbine speed the requested gear would give."""
        if gear == 0 or gear == self.gear:
            return True
        w_t = abs(wheel_speed_radps) * self.overall_ratio(gear)
        if w_t > self._max_w:
            return False
        return gear == 1 or w_t >= self._min_w

    def checked_request(self, gear_request: int | None) -> int:
        """A gear request as an int in 0..top gear (-1 for None); a ValueError otherwise."""
        if gear_request is None:
            return -1
        try:
            requested = operator.index(gear_request)
        except TypeError:
            requested = -1
        if not 0 <= requested <= self.top_gear:
            raise ValueError(
                f"gear_request must be None or an int in 0..{self.top_gear}, got {gear_request!r}"
            )
        return requested

    def select(
        self,
        *,
        dt_s: float,
        gear_request: int | None,
        speed_mps: float,
        wheel_speed_radps: float,
        demand: float = 0.0,
    ) -> bool:
        """Advance the shift logic one step; returns True when the gear changed."""
        self.time_since_shift_s += dt_s
        self._demand += (demand - self._demand) * dt_s / (SHIFT_DEMAND_FILTER_S + dt_s)
        if gear_request is not None:
            requested = self.checked_request(gear_request)
            if self.request_allowed(gear=requested, wheel_speed_radps=wheel_speed_radps):
                return self._engage(requested)
        if self.time_since_shift_s < SHIFT_DWELL_S and self.gear != 0:
            return False
        if self.gear == 0:
            return self._engage(self.initial_gear(speed_mps))
        scheduled = self.scheduled_gear(
            speed_mps=speed_mps,
            current=self.gear,
            demand=self._demand,
            wheel_speed_radps=wheel_speed_radps,
        )
        return self._engage(scheduled)

    def _engage(self, gear: int) -> bool:
        if gear == self.gear:
            return False
        self._ratio_from = self.effective_ratio()
        self.gear = gear
        self.time_since_shift_s = 0.0
        return True
