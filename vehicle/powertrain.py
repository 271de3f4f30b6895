"""Powertrain: engine, torque converter with lock-up, 6-speed automatic, final drive, brakes.

Implements the drive side of thesis eq. 2.14-2.16 with the sub-models the thesis leaves out
(§2.6 assumes the converter locked and lumps wheel dynamics into eta):

- engine: T_eng = T_motoring(w_e) + C, where the combustion torque C follows the map's
  throttle torque `ScalarEngine.torque_nm(w_e, u) - T_motoring(w_e)` with a first-order lag
  `ENGINE_TORQUE_LAG_S` (intake-manifold filling and induction-to-power delay of a mean-value
  engine model, Hendricks & Sorenson, SAE 900616); friction responds at once;
- idle governor: when the converter slips, the throttle is raised to at least the value that
  holds w_e at idle against the converter load (P on speed, `IDLE_GOVERNOR_GAIN`);
- engine inertia J_e: J_e dw_e/dt = T_eng - T_pump - T_lockup, integrated linearly implicitly
  (the converter and friction slopes enter the denominator), stable at any physics step;
- converter (`vehicle.torque_converter`) below lock-up; a lock-up clutch whose capacity ramps
  up above `lockup_speed_mps` outside shifts (kept through clutch-to-clutch shifts) and,
  1.5 m/s lower or under hard braking, ramps down over `LOCKUP_RELEASE_S`; it sticks
  (w_e = w_t, converter bypassed) while its capacity carries the engine torque, and slips
  otherwise;
- gearbox (`vehicle.transmission`): turbine speed w_t = i_g i_f w_wheel, axle torque
  eta_g i_g i_f T_t driving, i_g i_f T_t / eta_g on overrun (losses always oppose); during a
  shift's inertia phase i_g moves linearly from the old to the new ratio;
- brakes (`vehicle.brakes`): K_b P split front/rear (eq. 2.16).

The plant integrates wheel spin. The engine-side inertia that turns with the wheels (J_e + J_t
locked, J_t slipping, none in neutral) is reported as `driveline_inertia_kgm2` reflected to
the driven axle, for the plant to add to the front wheels' rotational inertia (MuJoCo
armature, half per wheel): adding it implicitly there is stable at any step, while feeding it
back as an explicit torque -J dw/dt is not (J_e i^2 is 18 x a wheel pair's inertia in 1st).

Compiled twin: `vehicle.powertrain_native` runs `step` (with `Transmission.select`) in C for
the plant's hot path; a change here must be made there too (tests/test_powertrain_native.py
compares the two step by step).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mjdrive.models.engine_map import EngineMap
from mjdrive.models.params import VehicleParams
from mjdrive.vehicle.brakes import Brakes
from mjdrive.vehicle.engine import ScalarEngine
from mjdrive.vehicle.torque_converter import TorqueConverter
from mjdrive.vehicle.transmission import Transmission

ENGINE_TORQUE_LAG_S = 0.1
IDLE_GOVERNOR_GAIN = 2.0  # N m per rad/s below idle
TURBINE_INERTIA_KGM2 = 0.06  # turbine, input shaft and gear-set inertia at the turbine
TURBINE_DRAG_NMSPRAD = 0.02  # spin loss of the free turbine in neutral
LOCKUP_HYSTERESIS_MPS = 1.5
LOCKUP_DELAY_AFTER_SHIFT_S = 1.0  # engage only once a shift has settled
LOCKUP_CAPACITY_NM = 600.0
LOCKUP_RAMP_NMPS = 2000.0
LOCKUP_RELEASE_S = 0.3
LOCKUP_RELEASE_BRAKE_BAR = 40.0  # TCUs open the lock-up clutch under hard braking


@dataclass(frozen=True, slots=True)
class PowertrainOutput:
    """One step's powertrain result. Torques at the wheels are in N m.

    `drive_torque_nm` is the total at the driven (front) axle, split equally by the plant
    (open differential). `brake_torque_nm` are per-wheel magnitudes in `WHEEL_ORDER`,
    opposing wheel rotation. `driveline_inertia_kgm2` is engine-side rotating inertia
    reflected to the driven axle (see the module docstring)."""

    drive_torque_nm: float
    brake_torque_nm: np.ndarray
    engine_speed_radps: float
    turbine_speed_radps: float
    engine_torque_nm: float
    gear: int
    fuel_rate_gps: float
    converter_locked: bool
    driveline_inertia_kgm2: float = 0.0


class Powertrain:
    """Engine + converter + gearbox + brakes; `step` is called every physics step."""

    def __init__(self, *, params: VehicleParams, engine_map: EngineMap) -> None:
        pt = params.powertrain
        self._engine = ScalarEngine(engine_map)
        self._converter = TorqueConverter(k_factor=pt.converter_k_factor)
        self._gearbox = Transmission(pt)
        self._brakes = Brakes(params)
        self._j_e = float(pt.engine_inertia_kgm2)
        self._radius = float(params.tire.radius_m)
        self._lock_on = float(pt.lockup_speed_mps)
        self._lock_off = self._lock_on - LOCKUP_HYSTERESIS_MPS
        self._w_idle = self._engine.idle_speed_radps
        self._w_max = self._engine.max_speed_radps
        aero = params.aero
        self._k_aero = 0.5 * aero.air_density_kgpm3 * aero.drag_coefficient * aero.frontal_area_m2
        self._f_roll = params.tire.rolling_resistance_n
        self.revision = -1  # counts resets: compiled copies reload the state on a change
        self.reset(vehicle_speed_mps=0.0)

    @property
    def gear(self) -> int:
        return self._gearbox.gear

    def reset(self, *, vehicle_speed_mps: float, gear: int | None = None) -> None:
        """Settle at a steady speed on a flat road: the schedule's (or the given) gear, lock-up
        as the schedule would have it, and engine speed and torque holding the road load."""
        self.revision += 1
        box = self._gearbox
        v = float(vehicle_speed_mps)
        box.set_gear(box.initial_gear(v) if gear is None else gear)
        n = box.overall_ratio(box.gear)
        w_t = v / self._radius * n
        self._locked = box.gear > 0 and v > self._lock_on and w_t > 1.1 * self._w_idle
        self._lock_cap = LOCKUP_CAPACITY_NM if self._locked else 0.0
        self._release_rate = 0.0 if self._locked else 1.0
        self._lock_wanted = self._locked
        # Turbine torque that holds the speed on a flat road (eq. 2.14 with a_x = 0).
        t_road = 0.0
        if box.gear and v > 0.0:
            road_force = self._k_aero * v * v + self._f_roll
            t_road = road_force * self._radius / (n * box.efficiency[box.gear])
        if self._locked:
            self._w_e = w_t
            load = t_road
        elif box.gear:
            # Converter in its coupling range: w_e (w_e - w_t) c = t_road, at least idle.
            c = self._converter.coupling_coefficient
            self._w_e = max(self._w_idle, 0.5 * (w_t + math.sqrt(w_t * w_t + 4.0 * t_road / c)))
            load, _ = self._converter.pump_torque(self._w_e, w_t)
        else:
            self._w_e, load = self._w_idle, 0.0
        self._w_t_free = self._w_e
        self._w_t_prev = w_t if box.gear else self._w_e
        t_mot = self._engine.motoring_torque_nm(self._w_e)
        t_max = self._engine.max_torque_nm(self._w_e)
        self._combustion = min(max(load - t_mot, 0.0), t_max - t_mot)
        self._t_eng = t_mot + self._combustion
        self._demand = 0.0

    def step(
        self,
        *,
        dt_s: float,
        throttle: float,
        brake_pressure_bar: float,
        gear_request: int | None,
        driven_wheel_speed_radps: float,
        vehicle_speed_mps: float,
    ) -> PowertrainOutput:
        """Advance dt_s. Non-finite throttle/pressure are treated as 0 (released)."""
        if not dt_s > 0.0:
            raise ValueError(f"Powertrain.step: dt_s must be > 0, got {dt_s}")
        u = throttle if throttle > 0.0 else 0.0  # NaN -> 0
        u = 1.0 if u > 1.0 else u
        wheel = driven_wheel_speed_radps if math.isfinite(driven_wheel_speed_radps) else 0.0
        speed = vehicle_speed_mps if math.isfinite(vehicle_speed_mps) else 0.0
        eng, box = self._engine, self._gearbox

        box.select(
            dt_s=dt_s,
            gear_request=gear_request,
            speed_mps=speed,
            wheel_speed_radps=wheel,
            demand=self._demand,  # driver demand of the previous step (TCU input)
        )
        gear = box.gear
        n = box.effective_ratio()
        w_t = wheel * n if gear else self._w_t_free

        # The TCU's lock-up command, with speed hysteresis on the command (not on whether the
        # clutch happens to stick this step). While commanded, the capacity ramps up (it stays
        # on through clutch-to-clutch shifts and engages only once a shift has settled); once
        # released, it ramps down over LOCKUP_RELEASE_S from the torque it carried.
        want_lock = (
            gear > 0
            and not brake_pressure_bar > LOCKUP_RELEASE_BRAKE_BAR  # hard braking releases it
            and speed > (self._lock_off if self._lock_wanted else self._lock_on)
            and w_t > 1.1 * self._w_idle
            and (self._lock_wanted or box.time_since_shift_s >= LOCKUP_DELAY_AFTER_SHIFT_S)
        )
        self._lock_wanted = want_lock
        if want_lock:
            self._lock_cap = min(self._lock_cap + LOCKUP_RAMP_NMPS * dt_s, LOCKUP_CAPACITY_NM)
            self._release_rate = 0.0
        else:
            if self._release_rate == 0.0:
                self._lock_cap = min(self._lock_cap, abs(self._t_eng))
                self._release_rate = max(self._lock_cap, 1.0) / LOCKUP_RELEASE_S
            self._lock_cap = max(self._lock_cap - self._release_rate * dt_s, 0.0)
        if gear == 0:
            self._lock_cap, self._locked = 0.0, False
        cap = self._lock_cap

        w_e = w_t if self._locked else self._w_e
        u_driver = u
        if w_e > self._w_max:
            u = 0.0  # rev limiter: fuel cut
        t_mot = eng.motoring_torque_nm(w_e)
        if self._locked:
            t_pump, slope = 0.0, 0.0
        else:
            t_pump, slope = self._converter.pump_torque(w_e, w_t)
            t_gov = t_pump + IDLE_GOVERNOR_GAIN * (self._w_idle - w_e)
            u_gov = eng.throttle_for_torque(w_e, t_gov)
            u = u_gov if u_gov > u else u
        t_max = eng.max_torque_nm(w_e)
        demand = (t_mot + u_driver * (t_max - t_mot)) / t_max
        self._demand = demand if demand > 0.0 else 0.0
        target = u * (t_max - t_mot)
        self._combustion += (target - self._combustion) * dt_s / (ENGINE_TORQUE_LAG_S + dt_s)
        t_eng = t_mot + self._combustion
        self._t_eng = t_eng

        # Stick-slip clutch, engine speed linearly implicit (converter and friction slopes).
        # The clutch sticks while it can carry the torque that makes the engine follow the
        # turbine: T_eng - T_pump - J_e dw_t/dt (turbine acceleration from its history).
        a_t = (w_t - self._w_t_prev) / dt_s
        self._w_t_prev = w_t
        slip = w_e - w_t
        t_hold = t_eng - t_pump - self._j_e * a_t
        if cap > 0.0 and abs(t_hold) <= cap and (self._locked or abs(slip) < 1e-9):
            self._locked, t_turbine, w_e_new = True, t_eng, w_t
        else:
            direction = slip if slip != 0.0 else t_hold
            t_clutch = math.copysign(cap, direction) if cap > 0.0 else 0.0
            denom = self._j_e + dt_s * (slope - eng.motoring_slope(w_e))
            w_e_new = w_e + dt_s * (t_eng - t_pump - t_clutch) / denom
            crossed = cap > 0.0 and (w_e_new - w_t) * direction <= 0.0
            if crossed and abs(t_hold) <= cap:
                self._locked, t_turbine, w_e_new = True, t_eng, w_t
            else:
                self._locked = False
                if crossed:
                    w_e_new = w_t  # slip reaches zero; next step's direction comes from t_hold
                sr = w_t / w_e if w_e > 1e-6 else 1.0
                ratio = self._converter.torque_ratio(sr) if t_pump > 0.0 else 1.0
                t_turbine = ratio * t_pump + t_clutch
                w_e_new = w_e_new if w_e_new > 0.0 else 0.0
        self._w_e = w_e_new

        if gear:
            eta = box.efficiency[gear]
            drive = t_turbine * n * eta if t_turbine >= 0.0 else t_turbine * n / eta
            j_side = TURBINE_INERTIA_KGM2 + (self._j_e if self._locked else 0.0)
            j_refl = j_side * n * n
            # Inertia phase of a downshift: d(n w)/dt = n dw/dt + w dn/dt; the first part is
            # the reflected inertia the plant integrates, the second is applied here. In an
            # upshift the engine's released inertia energy is absorbed by the oncoming clutch
            # and the ECU's torque reduction (ignition retard), as production units do.
            rate = box.ratio_rate()
            if rate > 0.0:
                drive -= j_side * n * wheel * rate
        else:
            # Free turbine, linearly implicit in its own speed (converter slope ~ w_e / K^2).
            k_slope = TURBINE_DRAG_NMSPRAD + self._converter.turbine_slope(w_e)
            self._w_t_free += (
                dt_s
                * (t_turbine - TURBINE_DRAG_NMSPRAD * self._w_t_free)
                / (TURBINE_INERTIA_KGM2 + dt_s * k_slope)
            )
            drive, j_refl = 0.0, 0.0

        return PowertrainOutput(
            drive_torque_nm=drive,
            brake_torque_nm=self._brakes.torque_nm(brake_pressure_bar),
            engine_speed_radps=w_e_new,
            turbine_speed_radps=w_t,
            engine_torque_nm=t_eng,
            gear=gear,
            fuel_rate_gps=eng.fuel_rate_gps(w_e_new, t_eng),
            converter_locked=self._locked,
            driveline_inertia_kgm2=j_refl,
        )
