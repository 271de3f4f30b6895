"""A synthetic truth generator for the dual UKF tests (no MuJoCo).

It integrates, at a fine step, the physics derived in docs/dual-ukf.md independently of the
estimator's code: a bicycle model with linear tyres (front force through cos delta), body roll on
the roll axis (eq. 2.23 with the absolute roll acceleration, bank acceleration included), body
pitch lagging the static pitch gradient, a speed-holding driver and a car-like powertrain (locked
converter above the lock-up speed, shift schedule). Road grade and bank are smooth functions of
the distance travelled. Sensors: specific force of a body IMU at the sprung CG (gravity enters
exactly as for a real accelerometer), a body yaw gyro, four ABS wheel speeds (steer, track and
slip effects), CAN torque / speeds / brake pressure, all with white noise, wheel-speed
quantisation and optional accelerometer, yaw-gyro and steering-angle biases.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from mjdrive.models.params import GRAVITY_MPS2, VehicleParams
from mjdrive.vehicle.bus import SensorSample


@dataclass(frozen=True)
class RoadProfile:
    """grade(s) = offset + amp sin(2 pi s / wavelength), bank(s) likewise (public signs)."""

    grade_offset_rad: float = math.radians(1.0)
    grade_amp_rad: float = math.radians(3.0)
    grade_wavelength_m: float = 700.0
    bank_offset_rad: float = 0.0
    bank_amp_rad: float = math.radians(3.0)
    bank_wavelength_m: float = 450.0

    def grade(self, s: float) -> tuple[float, float]:
        """Grade and d grade / ds."""
        k = 2.0 * math.pi / self.grade_wavelength_m
        return (
            self.grade_offset_rad + self.grade_amp_rad * math.sin(k * s),
            self.grade_amp_rad * k * math.cos(k * s),
        )

    def bank(self, s: float) -> tuple[float, float, float]:
        """Bank, d bank / ds, d2 bank / ds2."""
        k = 2.0 * math.pi / self.bank_wavelength_m
        a = self.bank_amp_rad
        return (
            self.bank_offset_rad + a * math.sin(k * s),
            a * k * math.cos(k * s),
            -a * k * k * math.sin(k * s),
        )


@dataclass(frozen=True)
class SensorNoise:
    """1-sigma white noise at the sample rate; wheel speeds quantised to `wheel_quantum_mps`."""

    accel_std_mps2: float = 0.05
    yaw_rate_std_radps: float = 0.005
    wheel_std_mps: float = 0.03
    wheel_quantum_mps: float = 0.01
    accel_bias_mps2: tuple[float, float] = (0.0, 0.0)
    yaw_rate_bias_radps: float = 0.0
    steering_wheel_bias_rad: float = 0.0
    scale: float = 1.0  # multiplies every noise std (sensor-noise sweep)


@dataclass
class SyntheticDrive:
    """The bus samples and the truth at each sample time (public signs)."""

    samples: list[SensorSample] = field(default_factory=list)
    truth: dict[str, list[float]] = field(default_factory=dict)

    def column(self, name: str) -> np.ndarray:
        return np.asarray(self.truth[name])


def default_steer(t: float) -> float:
    """Road-wheel angle: slow weaving plus lane-change-like pulses (about 2-3 m/s^2 at 25 m/s)."""
    weave = 0.012 * math.sin(2.0 * math.pi * t / 9.0)
    pulse = 0.02 * math.sin(2.0 * math.pi * t / 3.0) if (t % 30.0) < 6.0 else 0.0
    return weave + pulse


def default_speed(t: float) -> float:
    """Reference speed: 25 m/s with a braking episode and re-acceleration every 60 s."""
    phase = t % 60.0
    if 40.0 <= phase < 46.0:
        return 25.0 - 2.0 * (phase - 40.0)
    if 46.0 <= phase < 52.0:
        return 13.0 + 2.0 * (phase - 46.0)
    return 25.0


def simulate(
    params: VehicleParams,
    *,
    duration_s: float,
    rng: np.random.Generator,
    road: RoadProfile | None = None,
    noise: SensorNoise | None = None,
    steer: Callable[[float], float] = default_steer,
    speed: Callable[[float], float] = default_speed,
    sample_s: float = 0.01,
    substeps: int = 5,
    v0_mps: float | None = None,
    truth_params: VehicleParams | None = None,
) -> SyntheticDrive:
    """Integrate the truth for `duration_s` and return noisy samples every `sample_s`.

    `truth_params` (default `params`) is the vehicle the truth uses; the estimator gets
    `params`, so a perturbed copy studies model mismatch.
    """
    p = truth_params or params
    road, noise = road or RoadProfile(), noise or SensorNoise()
    g = GRAVITY_MPS2
    ch, su, ti, pt = p.chassis, p.suspension, p.tire, p.powertrain
    m, lf, lr, izz = ch.mass_kg, ch.cg_to_front_axle_m, ch.cg_to_rear_axle_m, ch.yaw_inertia_kgm2
    cf, cr = 2.0 * ti.cornering_stiffness_front_nprad, 2.0 * ti.cornering_stiffness_rear_nprad
    ms, h = ch.sprung_mass_kg, ch.roll_arm_m
    ieq = ch.roll_inertia_kgm2 + ms * h * h
    kphi, cphi = su.roll_stiffness_nmprad(ch), su.roll_damping_nmsprad(ch)
    drag = 0.5 * p.aero.air_density_kgpm3 * p.aero.drag_coefficient * p.aero.frontal_area_m2
    k_pitch = 2.0 * (su.spring_rate_front_npm * lf**2 + su.spring_rate_rear_npm * lr**2)
    pitch_gradient = ms * (ch.cg_height_m - ti.radius_m) / k_pitch
    half_f, half_r = 0.5 * ch.track_front_m, 0.5 * ch.track_rear_m
    rw, i_f = ti.radius_m, pt.final_drive_ratio

    vx = speed(0.0) if v0_mps is None else v0_mps
    s = vy = r = roll = roll_rate = pitch = 0.0
    gear = 1
    for i, up in enumerate(pt.upshift_speed_mps):
        if vx > up:
            gear = i + 2
    h_step = sample_s / substeps
    out = SyntheticDrive(truth={k: [] for k in _TRUTH_KEYS})
    n_samples = int(round(duration_s / sample_s))
    bias_x, bias_y = noise.accel_bias_mps2
    for k in range(n_samples + 1):
        t = k * sample_s
        for _ in range(substeps if k > 0 else 0):
            grade, dgrade = road.grade(s)
            bank, dbank, ddbank = road.bank(s)
            # driver: road-plane specific force that holds the reference speed
            a_drive = g * math.sin(grade) + 1.5 * (speed(t) - vx)
            a_drive = min(max(a_drive, -6.0), 3.0)
            delta = steer(t)
            v = max(vx, 1.0)
            f_front = cf * (delta - (vy + lf * r) / v)
            f_rear = -cr * (vy - lr * r) / v
            vx_dot = a_drive - g * math.sin(grade) + r * vy
            ay_kin = (f_front * math.cos(delta) + f_rear) / m - g * math.cos(grade) * math.sin(bank)
            vy_dot = ay_kin - r * vx
            r_dot = (lf * f_front * math.cos(delta) - lr * f_rear) / izz
            bank_acc = ddbank * vx * vx + dbank * vx_dot
            roll_acc = (
                -kphi * roll
                - cphi * roll_rate
                + ms * h * (g * math.cos(grade) * math.sin(roll + bank) + ay_kin * math.cos(roll))
            ) / ieq - bank_acc
            pitch_target = pitch_gradient * (vx_dot - r * vy + g * math.sin(grade))
            s += h_step * vx
            vx += h_step * vx_dot
            vy += h_step * vy_dot
            r += h_step * r_dot
            roll_rate += h_step * roll_acc
            roll += h_step * roll_rate
            pitch += h_step * (pitch_target - pitch) / 0.1
        # --- outputs at the sample time (derivatives re-evaluated at the current state) ---
        grade, dgrade = road.grade(s)
        bank, dbank, ddbank = road.bank(s)
        a_drive = min(max(g * math.sin(grade) + 1.5 * (speed(t) - vx), -6.0), 3.0)
        delta = steer(t)
        v = max(vx, 1.0)
        f_front = cf * (delta - (vy + lf * r) / v)
        f_rear = -cr * (vy - lr * r) / v
        vx_dot = a_drive - g * math.sin(grade) + r * vy
        ay_kin = (f_front * math.cos(delta) + f_rear) / m - g * math.cos(grade) * math.sin(bank)
        bank_acc = ddbank * vx * vx + dbank * vx_dot
        roll_acc = (
            -kphi * roll
            - cphi * roll_rate
            + ms * h * (g * math.cos(grade) * math.sin(roll + bank) + ay_kin * math.cos(roll))
        ) / ieq - bank_acc
        grade_rate = dgrade * vx
        a_road = vx_dot - r * vy + g * math.sin(grade)
        fx = a_road * math.cos(pitch) + g * math.cos(grade) * math.sin(pitch)
        fy = (
            ay_kin * math.cos(roll)
            - h * (roll_acc + bank_acc)
            + g * math.cos(grade) * math.sin(bank + roll)
        )
        q_road = (-grade_rate + r * math.sin(bank)) / math.cos(bank)
        gyro = r * math.cos(roll) - q_road * math.sin(roll)
        # powertrain and brakes: F_eng - F_brake = m a_drive + drag + rolling + rotating inertia
        for j, (up, down) in enumerate(
            zip(pt.upshift_speed_mps, pt.downshift_speed_mps, strict=True)
        ):
            if gear == j + 1 and vx > up:
                gear = j + 2
            elif gear == j + 2 and vx < down:
                gear = j + 1
        eta, i_g = pt.efficiency_per_gear[gear - 1], pt.gear_ratios[gear - 1]
        j_rot = 4.0 * ti.wheel_inertia_kgm2
        if vx > pt.lockup_speed_mps:
            j_rot += pt.engine_inertia_kgm2 * (i_g * i_f) ** 2
        f_need = m * a_drive + drag * vx * vx + ti.rolling_resistance_n + j_rot / rw**2 * vx_dot
        torque = max(f_need, 0.0) * rw / (eta * i_g * i_f)
        brake_bar = max(-f_need, 0.0) / pt.brake_gain_n_per_bar
        f_brake = brake_bar * pt.brake_gain_n_per_bar
        slip_f = (max(f_need, 0.0) - pt.brake_front_share * f_brake) / (
            2.0 * ti.longitudinal_stiffness_n
        )
        slip_r = -(1.0 - pt.brake_front_share) * f_brake / (2.0 * ti.longitudinal_stiffness_n)
        v_front = [
            ((vx - side * half_f * r) * math.cos(delta) + (vy + lf * r) * math.sin(delta))
            * (1.0 + slip_f)
            for side in (1.0, -1.0)
        ]
        v_rear = [(vx - side * half_r * r) * (1.0 + slip_r) for side in (1.0, -1.0)]
        wheels = np.array(v_front + v_rear)
        turbine = 0.5 * (v_front[0] + v_front[1]) / rw * i_g * i_f
        engine = turbine if vx > pt.lockup_speed_mps else turbine * 1.08 + 20.0
        sc = noise.scale
        wheels = wheels + rng.normal(0.0, noise.wheel_std_mps * sc, 4)
        if noise.wheel_quantum_mps > 0.0:
            wheels = np.round(wheels / noise.wheel_quantum_mps) * noise.wheel_quantum_mps
        force = np.array(
            [
                fx + bias_x + rng.normal(0.0, noise.accel_std_mps2 * sc),
                fy + bias_y + rng.normal(0.0, noise.accel_std_mps2 * sc),
                g,
            ]
        )
        out.samples.append(
            SensorSample(
                time_s=t,
                specific_force_mps2=force,
                yaw_rate_radps=gyro
                + noise.yaw_rate_bias_radps
                + float(rng.normal(0.0, noise.yaw_rate_std_radps * sc)),
                roll_rate_radps=roll_rate + dbank * vx,
                wheel_speed_mps=wheels,
                steering_wheel_angle_rad=delta * p.steering.ratio + noise.steering_wheel_bias_rad,
                engine_speed_radps=engine,
                turbine_speed_radps=turbine,
                engine_torque_nm=torque,
                brake_pressure_bar=brake_bar,
                gear=gear,
            )
        )
        row = (t, vx, vx_dot, vy, r, grade, grade_rate, bank, roll, roll_rate, fx, fy, gyro)
        for key, value in zip(_TRUTH_KEYS, row, strict=True):
            out.truth[key].append(value)
    return out


_TRUTH_KEYS = (
    "time_s",
    "vx_mps",
    "vx_rate_mps2",
    "vy_mps",
    "yaw_rate_radps",
    "grade_rad",
    "grade_rate_radps",
    "bank_rad",
    "roll_rad",
    "roll_rate_radps",
    "ax_mps2",
    "ay_mps2",
    "gyro_radps",
)
