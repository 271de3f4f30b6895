"""Longitudinal test bench for the ACC: a point mass with the nominal powertrain.

Not the MuJoCo plant: a fast, deterministic stand-in for controller tests and the offline
evaluation. Ego: M v' = F_engine + F_brake - F_air - F_rr on a flat road, first-order actuator
lag on the commanded acceleration, engine torque limited to [closed throttle, full load] of the
engine map (brakes supply any deceleration beyond engine braking), 6-speed gearbox following
the parameter file's shift schedule or the controller's gear request, torque converter locked
(engine speed held at idle or above). Fuel is always the ENGINE MAP's (`models.engine_map`),
never the controller's fit. The front vehicle follows a speed trace; events put a (new) front
vehicle at a given gap (cut-in) or remove it (cut-out).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from mjdrive.control.acc import Acc, AccOutput
from mjdrive.models.engine_map import EngineMap
from mjdrive.models.params import GRAVITY_MPS2, VehicleParams
from mjdrive.vehicle.bus import RadarSample, RadarTrack, SensorSample

Predictor = Literal["constant_acceleration", "oracle"]


@dataclass(frozen=True, slots=True)
class LeadEvent:
    """At `time_s` the front vehicle becomes one at `gap_m` (None: no front vehicle)."""

    time_s: float
    gap_m: float | None


@dataclass(frozen=True, slots=True)
class AccScenario:
    """The front vehicle's speed trace (held beyond its ends) and the initial condition."""

    lead_time_s: np.ndarray
    lead_speed_mps: np.ndarray
    initial_speed_mps: float
    initial_gap_m: float | None
    duration_s: float
    events: tuple[LeadEvent, ...] = ()

    def __post_init__(self) -> None:
        t, v = np.asarray(self.lead_time_s, float), np.asarray(self.lead_speed_mps, float)
        if t.ndim != 1 or t.shape != v.shape or t.size < 2 or np.any(np.diff(t) <= 0):
            raise ValueError("AccScenario: lead_time_s must be increasing, same length as speeds")
        if not (np.all(np.isfinite(v)) and self.duration_s > 0 and self.initial_speed_mps >= 0):
            raise ValueError("AccScenario: speeds must be finite, duration > 0, speed >= 0")

    def lead_speed(self, t):
        return np.maximum(np.interp(t, self.lead_time_s, self.lead_speed_mps), 0.0)

    def lead_accel(self, t, *, causal: bool, window_s: float = 0.5):
        """Derivative of the trace over a window (causal: as a radar tracker reports it)."""
        if causal:
            return (self.lead_speed(t) - self.lead_speed(t - window_s)) / window_s
        return (self.lead_speed(t + window_s / 2) - self.lead_speed(t - window_s / 2)) / window_s


@dataclass(frozen=True, slots=True)
class AccTrace:
    """Plant-rate log (`time_s` ...) and control-rate log (`control_time_s` ...)."""

    time_s: np.ndarray
    speed_mps: np.ndarray
    accel_mps2: np.ndarray
    accel_cmd_mps2: np.ndarray
    gap_m: np.ndarray  # nan without a front vehicle
    desired_gap_m: np.ndarray
    lead_speed_mps: np.ndarray
    lead_accel_mps2: np.ndarray
    fuel_rate_gps: np.ndarray
    gear: np.ndarray
    engine_speed_radps: np.ndarray
    engine_torque_nm: np.ndarray
    control_time_s: np.ndarray
    solve_time_s: np.ndarray
    following: tuple[str, ...]
    fallback: np.ndarray
    predicted_gap_m: np.ndarray  # (n_control, N + 1), nan rows where no plan
    predicted_speed_mps: np.ndarray
    outputs: list[AccOutput] = field(repr=False, default_factory=list)

    @property
    def fuel_g(self) -> float:
        dt = np.diff(self.time_s, prepend=self.time_s[0])
        return float(np.sum(self.fuel_rate_gps * dt))


@dataclass(slots=True)
class _Plant:
    params: VehicleParams
    engine_map: EngineMap
    speed: float
    gear: int
    accel: float = 0.0
    lagged: float = 0.0

    def schedule(self, request: int | None) -> None:
        pt = self.params.powertrain
        if request is not None:
            self.gear = int(np.clip(request, 1, len(pt.gear_ratios)))
            return
        if self.gear < len(pt.gear_ratios) and self.speed > pt.upshift_speed_mps[self.gear - 1]:
            self.gear += 1
        elif self.gear > 1 and self.speed < pt.downshift_speed_mps[self.gear - 2]:
            self.gear -= 1

    def step(self, accel_cmd: float, dt: float, lag_s: float) -> tuple[float, float, float]:
        """Advance dt; returns (engine speed, engine torque, fuel rate)."""
        p, pt, em = self.params, self.params.powertrain, self.engine_map
        self.lagged += (1.0 - np.exp(-dt / lag_s)) * (accel_cmd - self.lagged)
        ratio = pt.gear_ratios[self.gear - 1] * pt.final_drive_ratio / p.tire.radius_m
        eta = pt.efficiency_per_gear[self.gear - 1]
        w = np.array([max(ratio * self.speed, em.idle_speed_radps)])
        resist = 0.5 * p.aero.air_density_kgpm3 * p.aero.frontal_area_m2 * p.aero.drag_coefficient
        resist = resist * self.speed**2 + p.tire.rolling_resistance_n
        t_req = (p.chassis.mass_kg * self.lagged + resist) / (ratio * eta)
        t_max, t_min = float(em.max_torque_nm(w)[0]), float(em.motoring_torque_nm(w)[0])
        torque = float(np.clip(t_req, t_min, t_max))
        accel = (
            self.lagged if t_req <= t_max else (t_max * ratio * eta - resist) / p.chassis.mass_kg
        )
        if self.speed <= 0.0 and accel < 0.0:
            accel = 0.0
        self.accel = accel
        self.speed = max(self.speed + accel * dt, 0.0)
        fuel = float(np.asarray(em.fuel_rate_gps(w, np.array([torque])))[0])
        return float(w[0]), torque, fuel


def simulate_acc(
    *,
    acc: Acc,
    scenario: AccScenario,
    engine_map: EngineMap,
    predictor: Predictor = "constant_acceleration",
    plant_dt_s: float = 0.05,
    actuator_lag_s: float | None = None,
) -> AccTrace:
    """Closed loop of `acc` on the point-mass plant; the prediction handed to the ACC is None
    (the ACC's own constant-acceleration prediction from the radar track) or the future trace."""
    cfg = acc.follow_config
    lag = cfg.actuator_lag_s if actuator_lag_s is None else actuator_lag_s
    every = max(int(round(cfg.sample_time_s / plant_dt_s)), 1)
    n_steps = int(round(scenario.duration_s / plant_dt_s))
    pt = acc.params.powertrain
    gear0 = 1 + int(np.sum(scenario.initial_speed_mps > np.asarray(pt.upshift_speed_mps)))
    plant = _Plant(acc.params, engine_map, scenario.initial_speed_mps, gear0)
    ego_x, lead_x = 0.0, scenario.initial_gap_m
    events = sorted(scenario.events, key=lambda e: e.time_s)
    rows, ctrl, outputs = [], [], []
    out: AccOutput | None = None
    horizon_t = cfg.sample_time_s * np.arange(cfg.horizon)
    for i in range(n_steps):
        t = i * plant_dt_s
        while events and events[0].time_s <= t + 1e-9:
            ev = events.pop(0)
            lead_x = None if ev.gap_m is None else ego_x + ev.gap_m
        v_lead = float(scenario.lead_speed(t))
        a_lead = float(scenario.lead_accel(t, causal=True))
        gap = np.nan if lead_x is None else lead_x - ego_x
        if i % every == 0:
            sample = SensorSample(
                time_s=t,
                specific_force_mps2=np.array([plant.accel, 0.0, GRAVITY_MPS2]),
                yaw_rate_radps=0.0,
                roll_rate_radps=0.0,
                wheel_speed_mps=np.full(4, plant.speed),
                steering_wheel_angle_rad=0.0,
                engine_speed_radps=np.nan,
                turbine_speed_radps=np.nan,
                engine_torque_nm=np.nan,
                brake_pressure_bar=0.0,
                gear=plant.gear,
            )
            track = (
                None if lead_x is None else RadarTrack(0, gap, v_lead - plant.speed, a_lead, 0.0)
            )
            prediction = None
            if predictor == "oracle" and lead_x is not None:
                prediction = _Prediction(
                    t + horizon_t,
                    scenario.lead_speed(t + horizon_t),
                    scenario.lead_accel(t + horizon_t, causal=False),
                )
            out = acc.step(
                sample=sample,
                radar=RadarSample(t, front=track),
                prediction=prediction,
                preview=None,
            )
            outputs.append(out)
            plan = out.plan
            ctrl.append(
                (
                    t,
                    out.solve_time_s,
                    out.following,
                    out.fallback,
                    plan.gap_m if plan is not None else np.full(cfg.horizon + 1, np.nan),
                    plan.speed_mps if plan is not None else np.full(cfg.horizon + 1, np.nan),
                )
            )
            plant.schedule(out.gear)
        a_cmd = out.acceleration_mps2
        v_before = plant.speed
        w, torque, fuel = plant.step(a_cmd, plant_dt_s, lag)
        rows.append(
            (
                t,
                v_before,
                plant.accel,
                a_cmd,
                gap,
                out.desired_gap_m,
                v_lead,
                a_lead,
                fuel,
                plant.gear,
                w,
                torque,
            )
        )
        ego_x += 0.5 * (v_before + plant.speed) * plant_dt_s
        if lead_x is not None:
            lead_x += 0.5 * (v_lead + float(scenario.lead_speed(t + plant_dt_s))) * plant_dt_s
    cols = [np.array(c, dtype=float) for c in zip(*rows, strict=True)]
    ct, st, fol, fb, pg, ps = zip(*ctrl, strict=True)
    return AccTrace(
        *cols,
        control_time_s=np.array(ct),
        solve_time_s=np.array(st),
        following=tuple(fol),
        fallback=np.array(fb, dtype=bool),
        predicted_gap_m=np.array(pg),
        predicted_speed_mps=np.array(ps),
        outputs=outputs,
    )


@dataclass(frozen=True, slots=True)
class _Prediction:
    time_s: np.ndarray
    speed_mps: np.ndarray
    acceleration_mps2: np.ndarray
