"""`model-check`: the thesis's Fig. 3.2-3.7 comparison of lateral models against the plant.

The MuJoCo plant is driven open loop with a sine steer (slow 0.2 Hz, fast 1 Hz) at 20, 60 and
120 km/h, speed held by the low-level acceleration tracker. The kinematic (eq. 3.1), dynamic
(eq. 3.3-3.4, RK4) and steady-state-dynamic-with-lag (eq. 3.7-3.8, 3.15-3.16) models are fed
only bus signals, the measured road-wheel angle (steering-wheel angle / ratio) and the mean
wheel speed, at the 100 Hz sample rate; their yaw rate and side slip are scored against the
plant's ground truth (RMS error over the steered part).

Steer input: the desired road-wheel angle A sin(w t), with the first half-cycle at half
amplitude so that the heading oscillates about zero (the car stays near its lane), and the
command is that angle plus tau_s times its rate (the nominal actuator lag, eq. 3.32, inverted).
A is chosen for ~2 m/s^2 by the steady-state gain, capped by the actuator's angle and rate
limits (at 1 Hz and 20 km/h the rate limit allows only ~1.2 m/s^2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mjdrive.control.lateral_models import (
    DynamicModel,
    LateralParams,
    SteadyStateLagModel,
    YawSlip,
    dynamic_rates,
    kinematic,
    steady_state_gains,
)
from mjdrive.models.params import VehicleParams, load_vehicle
from mjdrive.vehicle.bus import DriverCommand, MotionCommand

SPEEDS_KPH = (20.0, 60.0, 120.0)
PROFILES = {"slow": 0.2, "fast": 1.0}  # steer frequency, Hz
MODELS = ("kinematic", "dynamic", "dynamic_euler", "steady_state")
EULER_STEP_S = 0.1  # the lateral control period (rates.lateral_hz = 10), eq. 3.28-3.32 style
TARGET_AY_MPS2 = 2.0
SAMPLE_S = 0.01
SETTLE_S = 1.0  # straight driving before the steer starts
DEG = 180.0 / math.pi


@dataclass(frozen=True)
class ModelCheckCase:
    """One open-loop run: truth and each model's yaw rate and side slip on the sample grid."""

    speed_kph: float
    profile: str
    frequency_hz: float
    amplitude_rad: float
    time_s: np.ndarray
    truth_yaw_radps: np.ndarray
    truth_sideslip_rad: np.ndarray
    predicted: dict[str, tuple[np.ndarray, np.ndarray]]  # model -> (yaw rate, side slip)
    peak_ay_mps2: float

    def rms_errors(self, model: str) -> tuple[float, float]:
        """(yaw-rate RMS error in rad/s, side-slip RMS error in rad)."""
        yaw, slip = self.predicted[model]
        return (
            float(np.sqrt(np.nanmean((yaw - self.truth_yaw_radps) ** 2))),
            float(np.sqrt(np.nanmean((slip - self.truth_sideslip_rad) ** 2))),
        )


@dataclass(frozen=True)
class PatternCheck:
    """The expected pattern of the thesis (ch. 3.2) and whether each part holds."""

    kinematic_fails_at_speed: bool
    dynamic_worse_at_low_speed: bool
    steady_state_good_everywhere: bool
    notes: list[str] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        return (
            self.kinematic_fails_at_speed
            and self.dynamic_worse_at_low_speed
            and self.steady_state_good_everywhere
        )


@dataclass(frozen=True)
class ModelCheckReport:
    cases: list[ModelCheckCase]

    def _errors(self, model: str, speed_kph: float, profile: str | None = None) -> np.ndarray:
        """RMS over the concatenated errors of the matching cases: [yaw, slip]."""
        sq_yaw, sq_slip, n = 0.0, 0.0, 0
        for c in self.cases:
            if c.speed_kph != speed_kph or (profile is not None and c.profile != profile):
                continue
            yaw, slip = c.predicted[model]
            sq_yaw += float(np.nansum((yaw - c.truth_yaw_radps) ** 2))
            sq_slip += float(np.nansum((slip - c.truth_sideslip_rad) ** 2))
            n += int(np.count_nonzero(np.isfinite(yaw)))  # dynamic_euler: its update instants
        return np.sqrt(np.array([sq_yaw, sq_slip]) / max(n, 1))

    def _signal_rms(self, speed_kph: float) -> np.ndarray:
        yaw = np.concatenate([c.truth_yaw_radps for c in self.cases if c.speed_kph == speed_kph])
        slip = np.concatenate(
            [c.truth_sideslip_rad for c in self.cases if c.speed_kph == speed_kph]
        )
        return np.array([np.sqrt(np.mean(yaw**2)), np.sqrt(np.mean(slip**2))])

    def speeds(self) -> list[float]:
        return sorted({c.speed_kph for c in self.cases})

    def metrics(self) -> dict[str, float]:
        """Flat keys: `yaw_rate_rms_err_degps_<model>_<v>kph` (both profiles) and `_<profile>`."""
        out: dict[str, float] = {}
        for v in self.speeds():
            tag = f"{v:.0f}kph"
            for model in MODELS:
                for suffix, profile in [("", None), *[(f"_{p}", p) for p in PROFILES]]:
                    yaw, slip = self._errors(model, v, profile)
                    out[f"yaw_rate_rms_err_degps_{model}_{tag}{suffix}"] = yaw * DEG
                    out[f"sideslip_rms_err_deg_{model}_{tag}{suffix}"] = slip * DEG
            rms = self._signal_rms(v)
            out[f"yaw_rate_rms_degps_truth_{tag}"] = rms[0] * DEG
            out[f"sideslip_rms_deg_truth_{tag}"] = rms[1] * DEG
            out[f"peak_ay_mps2_{tag}"] = max(c.peak_ay_mps2 for c in self.cases if c.speed_kph == v)
        out["pattern_passed"] = 1.0 if self.pattern().passed else 0.0
        return out

    def pattern(self) -> PatternCheck:
        """The thesis's conclusions (§3.2, Fig. 3.2-3.7) as checks on the yaw rate, relative to
        the truth's RMS at each speed: the kinematic model's error at the top speed > 25 % and
        > 3x the steady-state model's; the discrete (Euler) dynamic model's error at the
        lowest speed > 3x the steady-state model's while within 25 % at the top speed; the
        steady-state model within 20 % at every speed (side slip reported, not judged: it is
        a tenth of a degree at 120 km/h)."""
        speeds = self.speeds()
        lo, hi = speeds[0], speeds[-1]

        def rel(model: str, v: float) -> float:
            return float(self._errors(model, v)[0] / max(self._signal_rms(v)[0], 1e-9))

        kin = rel("kinematic", hi) > 0.25 and rel("kinematic", hi) > 3.0 * rel("steady_state", hi)
        dyn = rel("dynamic_euler", lo) > 3.0 * rel("steady_state", lo)
        dyn = dyn and rel("dynamic_euler", hi) <= 0.25
        good = all(rel("steady_state", v) <= 0.20 for v in speeds)
        notes = [
            f"{v:.0f} km/h yaw error / RMS: " + ", ".join(_pct(m, rel(m, v)) for m in MODELS)
            for v in speeds
        ]
        return PatternCheck(bool(kin), bool(dyn), bool(good), notes)

    def table(self) -> str:
        """Markdown: RMS yaw-rate (deg/s) and side-slip (deg) error per model and speed."""
        head = "| speed | truth RMS r / beta | " + " | ".join(f"{m} r / beta" for m in MODELS)
        lines = [head + " |", "|---" * (len(MODELS) + 2) + "|"]
        for v in self.speeds():
            rms = self._signal_rms(v) * DEG
            cells = []
            for model in MODELS:
                e = self._errors(model, v) * DEG
                cells.append(
                    " / ".join(f"{x:.3f}" if x < 1e3 else f"{x:.1e} (diverges)" for x in e)
                )
            lines.append(
                f"| {v:.0f} km/h | {rms[0]:.2f} / {rms[1]:.3f} | " + " | ".join(cells) + " |"
            )
        p = self.pattern()
        lines.append("")
        lines.append(
            f"pattern: kinematic fails at speed {p.kinematic_fails_at_speed}, dynamic worse at "
            f"low speed {p.dynamic_worse_at_low_speed}, steady state good everywhere "
            f"{p.steady_state_good_everywhere}; " + "; ".join(p.notes)
        )
        return "\n".join(lines)


def _pct(model: str, ratio: float) -> str:
    return f"{model} {ratio:.0%}" if ratio < 10.0 else f"{model} diverges"


def steer_amplitude(
    lat: LateralParams, params: VehicleParams, *, speed_mps: float, hz: float
) -> float:
    """Road-wheel amplitude for ~2 m/s^2 (steady-state gain), capped by the actuator limits."""
    gains = steady_state_gains(lat, speed_mps=speed_mps)
    wanted = TARGET_AY_MPS2 / (speed_mps * gains.yaw_per_steer)
    w = 2.0 * math.pi * hz
    st = params.steering
    by_rate = 0.7 * st.max_rate_radps / w
    by_angle = 0.9 * st.max_road_wheel_angle_rad / math.hypot(1.0, w * lat.actuator_lag_s)
    return min(wanted, by_rate, by_angle)


def _euler_step(
    lat: LateralParams, x: YawSlip, *, speed_mps: float, road_wheel_angle_rad: float
) -> YawSlip:
    """Forward Euler of eq. 3.3-3.4 over EULER_STEP_S, as a discrete controller would run it;
    its factor 1 - EULER_STEP_S 2 (C_f + C_r) / (m V) goes below -1 at low speed (chattering)."""
    d = dynamic_rates(
        lat,
        speed_mps=speed_mps,
        sideslip_rad=x.sideslip_rad,
        yaw_rate_radps=x.yaw_rate_radps,
        road_wheel_angle_rad=road_wheel_angle_rad,
    )
    with np.errstate(over="ignore"):
        return YawSlip(
            yaw_rate_radps=float(
                np.clip(x.yaw_rate_radps + EULER_STEP_S * d.yaw_accel_radps2, -1e6, 1e6)
            ),
            sideslip_rad=float(
                np.clip(x.sideslip_rad + EULER_STEP_S * d.sideslip_rate_radps, -1e6, 1e6)
            ),
        )


def _desired_steer(t: float, amplitude: float, hz: float) -> tuple[float, float]:
    """(angle, rate) of the half-then-full-amplitude sine (heading oscillates about zero)."""
    w = 2.0 * math.pi * hz
    scale = 0.5 if t < 0.5 / hz else 1.0
    return scale * amplitude * math.sin(w * t), scale * amplitude * w * math.cos(w * t)


def run_case(
    *,
    speed_kph: float,
    profile: str,
    cycles: float,
    params: VehicleParams,
    seed: int = 0,
    noise_scale: float = 1.0,
) -> ModelCheckCase:
    """Drive the plant open loop and run the three models on its bus signals."""
    from mjdrive.models.engine_map import load_engine_map
    from mjdrive.scenarios.scenario_setup import ego_lane
    from mjdrive.vehicle.lowlevel import AccelerationTracker
    from mjdrive.vehicle.plant import InitialState, Plant
    from mjdrive.vehicle.sensors import SensorConfig
    from mjdrive.world.road_file import load_road

    hz = PROFILES[profile]
    road = load_road("flat-straight")
    lane = ego_lane(road, 1)
    v_set = speed_kph / 3.6
    plant = Plant(
        road=road,
        params=params,
        initial=InitialState(
            station_m=50.0, lateral_offset_m=lane.centre_offset_m, speed_mps=v_set
        ),
        sensors=SensorConfig.default().scaled_noise(noise_scale),
        rng=np.random.default_rng(seed),
    )
    tracker = AccelerationTracker(params=params, engine_map=load_engine_map(params.powertrain))
    lat = LateralParams.from_vehicle(params)
    amp = steer_amplitude(lat, params, speed_mps=v_set, hz=hz)
    ratio, tau_s = params.steering.ratio, lat.actuator_lag_s
    dyn, ssl = DynamicModel(lat), SteadyStateLagModel(lat)
    euler = YawSlip(yaw_rate_radps=0.0, sideslip_rad=0.0)
    euler_every = max(1, round(EULER_STEP_S / SAMPLE_S))
    n_steps = plant.steps_for_period(SAMPLE_S)
    total = SETTLE_S + cycles / hz
    rows: list[tuple[float, ...]] = []
    for k in range(int(round(total / SAMPLE_S))):
        t = k * SAMPLE_S
        sample = plant.sense()
        speed = float(np.nanmean(sample.wheel_speed_mps))
        delta = sample.steering_wheel_angle_rad / ratio
        t_steer = t - SETTLE_S
        cmd = 0.0
        if t_steer >= 0.0:
            angle, rate = _desired_steer(t_steer, amp, hz)
            cmd = angle + tau_s * rate
            v_model = max(speed, 0.5)
            kin = kinematic(lat, speed_mps=v_model, road_wheel_angle_rad=delta)
            d = dyn.step(dt_s=SAMPLE_S, speed_mps=v_model, road_wheel_angle_rad=delta)
            s = ssl.step(dt_s=SAMPLE_S, speed_mps=v_model, road_wheel_angle_rad=delta)
            e_yaw = e_slip = math.nan
            if len(rows) % euler_every == 0:
                e_yaw, e_slip = euler.yaw_rate_radps, euler.sideslip_rad
                euler = _euler_step(lat, euler, speed_mps=v_model, road_wheel_angle_rad=delta)
            truth = plant.truth()
            rows.append(
                (
                    t_steer,
                    truth.yaw_rate_radps,
                    truth.sideslip_rad,
                    kin.yaw_rate_radps,
                    kin.sideslip_rad,
                    d.yaw_rate_radps,
                    d.sideslip_rad,
                    e_yaw,
                    e_slip,
                    s.yaw_rate_radps,
                    s.sideslip_rad,
                    truth.ay_mps2,
                )
            )
        accel = 0.5 * (v_set - speed) if math.isfinite(speed) else 0.0
        command: DriverCommand = tracker.command(
            motion=MotionCommand(road_wheel_angle_rad=cmd, acceleration_mps2=accel),
            sample=sample,
            dt_s=SAMPLE_S,
        )
        plant.step(command, n_steps=n_steps)
    a = np.asarray(rows)
    return ModelCheckCase(
        speed_kph=speed_kph,
        profile=profile,
        frequency_hz=hz,
        amplitude_rad=amp,
        time_s=a[:, 0],
        truth_yaw_radps=a[:, 1],
        truth_sideslip_rad=a[:, 2],
        predicted={m: (a[:, 3 + 2 * i], a[:, 4 + 2 * i]) for i, m in enumerate(MODELS)},
        peak_ay_mps2=float(np.max(np.abs(a[:, 3 + 2 * len(MODELS)]))),
    )


def run_model_check(
    quick: bool = False,
    *,
    vehicle: str = "sedan",
    seed: int = 0,
    noise_scale: float = 1.0,
    speeds_kph: tuple[float, ...] = SPEEDS_KPH,
) -> ModelCheckReport:
    """All speeds x profiles; `quick` drives 1 slow and 2 fast cycles instead of 2 and 5."""
    params = load_vehicle(vehicle)
    cycles = {"slow": 1.0, "fast": 2.0} if quick else {"slow": 2.0, "fast": 5.0}
    cases = [
        run_case(
            speed_kph=v,
            profile=profile,
            cycles=cycles[profile],
            params=params,
            seed=seed + i,
            noise_scale=noise_scale,
        )
        for i, (v, profile) in enumerate((v, p) for v in speeds_kph for p in PROFILES)
    ]
    return ModelCheckReport(cases=cases)
