"""Low-level longitudinal controller: desired acceleration -> throttle or brake pressure.

A production ACC sends a desired acceleration to the engine and brake ECUs; the thesis models
the closed loop as a first-order lag (eq. 5.13). This is that loop, reading only the bus:

- feed-forward from the nominal longitudinal model (eq. 2.14-2.17, flat road):
  F = m a + 1/2 rho C_d A v^2 + F_roll; in drive, the engine torque
  T = F r / (i_g i_f eta_g) (divided by the converter torque ratio TR(w_t/w_e) while it slips,
  from the bus's engine and turbine speeds), throttle from the map inverse
  `throttle_for_torque`; in brake, P = (F_coast - F) / K_b (eq. 2.16), F_coast being the
  closed-throttle engine-braking force through the gear (the motoring torque when locked,
  the nominal converter's overrun torque at the bus's engine and turbine speeds when not, but
  within `RELEASE_DRAG_S` of the last locked sample at least the bus's engine torque while
  that is negative: a releasing lock-up clutch still drags, so the engine's torque reaches the
  wheels as when locked (its inertia torque is left out in both); the fluid torque alone made
  a 1060 N brake overshoot as the clutch began to slip, docs/acc-pareto.md, "The converter's
  unlock while braking". Long after the release the bound is off: at a crawl in 1st the idle
  governor's torque crosses zero and flipped the estimate, "The low level merged");
- PI feedback on acceleration from the wheel speeds (an alpha-beta tracker on their mean): it
  absorbs grade, mass and efficiency errors without any grade knowledge; conditional
  integration (anti-windup) freezes the integrator while full throttle or maximum brake
  saturates against it (at zero throttle or zero pressure it keeps integrating, which is what
  carries the controller across the coast band into the other actuator), and only while the
  error is below `INTEGRATION_BAND_MPS2`, so the lag after a large demand step cannot wind it
  up (the P term closes large errors; grades up to about 14 % stay within the band);
- throttle/brake hysteresis of +-`MODE_HYSTERESIS_MPS2` around F_coast: never both;
- stopping and standstill hold: below `STANDSTILL_MPS` = 0.3 m/s a non-positive demand means
  "stop": the tracker brakes at the demand, at least `STOP_DECEL_MPS2`, until the car has
  stopped (speed estimate at most `STOPPED_MPS`), and only then holds it at `HOLD_BRAKE_BAR`,
  reached from the stop's last pressure at `HOLD_RAMP_BAR_PER_S` (a tracker reset at rest holds
  at once); the stop and the hold last until a positive demand releases them.
  The hold must not come while the car still rolls: stepped on at 0.3 m/s, its 25 bar stopped
  the car at -2.3 to -3.0 m/s^2 within 0.1 s, and the body's rebound off that made 8.7-10.5
  m/s^3 of peak jerk at every ACC stop (docs/acc-pareto.md, "The final stop's jerk: the
  hold's step"). Stepped on at the last 0.03 m/s it still stopped the car at -0.9 m/s^2: the
  3.3 m/s^3 of every ACC's final stop ("The hold ramped"); the ramp keeps the stop's own rate.

Steering and the gear request pass through. Non-finite commands give zero outputs
(`vehicle.bus.finite_or_zero`); a lost wheel-speed sample is bridged by the tracker's
prediction.
"""

from __future__ import annotations

import math

from mjdrive.models.engine_map import EngineMap
from mjdrive.models.params import VehicleParams
from mjdrive.vehicle.bus import (
    DriverCommand,
    MotionCommand,
    SensorSample,
    as_floats,
    finite_or_zero,
)
from mjdrive.vehicle.engine import ScalarEngine
from mjdrive.vehicle.torque_converter import TorqueConverter

KP = 0.4
KI = 1.5  # 1/s
INTEGRATOR_LIMIT_MPS2 = 3.0
INTEGRATION_BAND_MPS2 = 1.0  # integrate only small errors; the P term handles large ones
MODE_HYSTERESIS_MPS2 = 0.05
TRACKER_DISCOUNT = 0.88  # alpha-beta tracker, critically damped: double pole at ln(0.88)/T
MAX_BRAKE_BAR = 120.0
HOLD_BRAKE_BAR = 25.0
# The hold's rise from the stop's pressure (about 10 bar at -0.3 m/s^2): 0.8 s to the hold. That
# pressure already holds the stopped car against the idle creep, so it stays stopped.
HOLD_RAMP_BAR_PER_S = 20.0
STANDSTILL_MPS = 0.3  # below it a non-positive demand stops the car
# The hold engages at or below this speed estimate: 5 sigma of the four-wheel mean's noise
# (0.02 m/s a wheel), and what the hold's step can still take out of the car is 0.05 m/s.
STOPPED_MPS = 0.05
# The least deceleration of a stop below STANDSTILL_MPS (from 0.3 m/s: at most 1 s, 0.15 m),
# so a zero demand there still stops the car instead of rolling on.
STOP_DECEL_MPS2 = 0.3
LOCKED_SLIP = 0.03  # |w_e - w_t| / w_t below which the converter is taken as locked
# How long after the last locked sample the releasing lock-up clutch may still drag
RELEASE_DRAG_S = 0.5  # s; the plant's clutch ramps down over 0.3 s


class AccelerationTracker:
    """Tracks `MotionCommand.acceleration_mps2` with throttle or brake; one call per sample."""

    def __init__(self, *, params: VehicleParams, engine_map: EngineMap) -> None:
        pt = params.powertrain
        self._engine = ScalarEngine(engine_map)
        self._mass = params.chassis.mass_kg
        self._radius = params.tire.radius_m
        self._k_aero = 0.5 * params.aero.air_density_kgpm3 * params.aero.drag_coefficient
        self._k_aero *= params.aero.frontal_area_m2
        self._f_roll = params.tire.rolling_resistance_n
        self._ratios = (0.0, *pt.gear_ratios)
        self._final = pt.final_drive_ratio
        self._eta = (1.0, *pt.efficiency_per_gear)
        self._k_b = pt.brake_gain_n_per_bar
        self._converter = TorqueConverter(k_factor=pt.converter_k_factor)
        self.reset()

    def reset(self) -> None:
        """Forget the speed estimate, the integrator and the mode."""
        self._v: float | None = None
        self._a = 0.0
        self._integral = 0.0
        self._braking = False
        self._stopping = False
        self._holding = False
        self._pressure = HOLD_BRAKE_BAR  # the last command's; at rest after a reset: the hold
        self._since_locked_s = math.inf

    @property
    def acceleration_estimate_mps2(self) -> float:
        """The wheel-speed acceleration estimate the feedback uses."""
        return self._a

    def _track(self, sample: SensorSample, dt: float) -> float:
        """Alpha-beta tracker on the mean finite wheel speed; returns the speed estimate."""
        total, count = 0.0, 0
        for w in as_floats(sample.wheel_speed_mps):
            if math.isfinite(w):
                total += w
                count += 1
        if self._v is None:
            self._v = total / count if count else 0.0
            return self._v
        v_pred = self._v + self._a * dt
        if count:
            theta = TRACKER_DISCOUNT
            residual = total / count - v_pred
            self._v = v_pred + (1.0 - theta * theta) * residual
            self._a += (1.0 - theta) ** 2 / dt * residual
        else:
            self._v = v_pred
        return self._v

    def _gear(self, sample: SensorSample, v: float) -> int:
        """The engaged gear from the bus; else from turbine speed / wheel speed; 0 if neither."""
        if 0 <= sample.gear < len(self._ratios):
            return int(sample.gear)
        w_t = sample.turbine_speed_radps
        if not (math.isfinite(w_t) and v > 1.0):
            return 0
        ratio = w_t * self._radius / (v * self._final)
        return min(range(1, len(self._ratios)), key=lambda g: abs(self._ratios[g] - ratio))

    def command(self, *, motion: MotionCommand, sample: SensorSample, dt_s: float) -> DriverCommand:
        """Throttle or brake for the desired acceleration; steering and gear pass through."""
        if not dt_s > 0.0:
            raise ValueError(f"AccelerationTracker.command: dt_s must be > 0, got {dt_s}")
        steer = finite_or_zero(motion.road_wheel_angle_rad)
        a_des = motion.acceleration_mps2
        if not math.isfinite(a_des):
            self._pressure = 0.0
            return DriverCommand(road_wheel_angle_rad=steer, gear=motion.gear)
        v = self._track(sample, dt_s)
        speed = v if v > 0.0 else 0.0

        # A stop, once begun below STANDSTILL_MPS, lasts until a positive demand: the idle creep
        # (not in F_coast) may push the car back above it before the integrator has caught up.
        self._stopping = a_des <= 0.0 and (self._stopping or speed < STANDSTILL_MPS)
        stopping = self._stopping
        self._holding = stopping and (self._holding or speed <= STOPPED_MPS)
        if self._holding:
            self._integral, self._braking = 0.0, True
            self._pressure = min(HOLD_BRAKE_BAR, self._pressure + HOLD_RAMP_BAR_PER_S * dt_s)
            return DriverCommand(
                road_wheel_angle_rad=steer, brake_pressure_bar=self._pressure, gear=motion.gear
            )
        if stopping:
            a_des = min(a_des, -STOP_DECEL_MPS2)

        error = a_des - self._a
        a_cmd = a_des + KP * error + self._integral
        force = self._mass * a_cmd + self._k_aero * speed * speed
        force += self._f_roll if speed > STANDSTILL_MPS else 0.0

        gear = self._gear(sample, speed)
        n = self._ratios[gear] * self._final
        w_e = sample.engine_speed_radps
        w_t = sample.turbine_speed_radps
        if not math.isfinite(w_e):
            w_e = max(speed / self._radius * n, self._engine.idle_speed_radps)
        locked = math.isfinite(w_t) and w_t > 1.0 and abs(w_e - w_t) < LOCKED_SLIP * w_t
        self._since_locked_s = 0.0 if locked else self._since_locked_s + dt_s
        coast = 0.0  # closed-throttle drive force through the gear (engine braking)
        if gear and locked:
            coast = self._engine.motoring_torque_nm(w_e) * n / (self._eta[gear] * self._radius)
        elif gear and math.isfinite(w_t) and w_t > w_e:
            overrun, _ = self._converter.pump_torque(w_e, w_t)
            t_eng = sample.engine_torque_nm
            releasing = self._since_locked_s <= RELEASE_DRAG_S  # the clutch still drags
            if releasing and math.isfinite(t_eng) and t_eng < 0.0:
                overrun = min(overrun, t_eng)
            coast = overrun * n / (self._eta[gear] * self._radius)

        band = MODE_HYSTERESIS_MPS2 * self._mass
        if self._braking and force > coast + band:
            self._braking = False
        elif not self._braking and force < coast - band:
            self._braking = True

        throttle, pressure = 0.0, 0.0
        if self._braking:
            pressure = min(max(coast - force, 0.0) / self._k_b, MAX_BRAKE_BAR)
            saturated = pressure >= MAX_BRAKE_BAR and error < 0.0
        elif gear:
            eta = self._eta[gear]
            t_turbine = force * self._radius / n * (1.0 / eta if force > 0.0 else eta)
            if not locked and t_turbine > 0.0 and math.isfinite(w_t):
                t_turbine /= TorqueConverter.torque_ratio(w_t / max(w_e, 1e-6))
            throttle = self._engine.throttle_for_torque(w_e, t_turbine)
            saturated = throttle >= 1.0 and error > 0.0
        else:
            saturated = error > 0.0  # neutral: no drive available
        if not saturated and abs(error) < INTEGRATION_BAND_MPS2:
            self._integral += KI * error * dt_s
            lim = INTEGRATOR_LIMIT_MPS2
            self._integral = -lim if self._integral < -lim else min(self._integral, lim)
        self._pressure = finite_or_zero(pressure)
        return DriverCommand(
            road_wheel_angle_rad=steer,
            throttle=finite_or_zero(throttle),
            brake_pressure_bar=self._pressure,
            gear=motion.gear,
        )
