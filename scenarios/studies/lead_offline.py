"""Truth side of the front-vehicle prediction study (thesis sec. 4.5): a kinematic three-vehicle
string on a straight lane, ff driven by a speed trace, f by `front_law` (the thesis model with
hidden true factors, or IDM for a model mismatch), the ego by `ego_law` (a simple ACC), and the
ego's forward radar sampled every 0.2 s. `evaluate_prediction` then scores the estimator and the
predictors with `estimation.lead_evaluation.score_predictions`, which sees only the radar
samples and a noisy ego speed. It lives in `scenarios/` because it joins the truth side
(`world`, `vehicle.radar`) and the stack, which `tests/test_boundaries.py` forbids in `world/`
and `estimation/`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mjdrive.estimation.car_following import CarFollowingParams
from mjdrive.estimation.lead_evaluation import PredictionReport, score_predictions
from mjdrive.estimation.lead_prediction import PredictionConfig
from mjdrive.estimation.lead_ukf_config import LeadUkfConfig
from mjdrive.vehicle.bus import RadarSample
from mjdrive.vehicle.radar import EgoPose, ForwardRadar, RadarConfig, TargetPose
from mjdrive.world.car_following_laws import FollowingLaw
from mjdrive.world.traffic import SpeedTrace, Traffic, TrafficVehicle

ID_FF, ID_F, ID_EGO = 1, 2, 3


@dataclass(frozen=True, slots=True)
class PlatoonRun:
    """Truth log (every simulation step) and the radar samples with the measured ego speed."""

    time_s: np.ndarray
    speed_mps: dict[str, np.ndarray]  # "ff", "f", "ego"
    gap_f_m: np.ndarray  # gap between f and ff
    samples: tuple[RadarSample, ...]
    ego_speed_measured_mps: np.ndarray
    station_f_m: np.ndarray | None = None  # centre station of f


def simulate_platoon(
    *,
    lead_trace: SpeedTrace,
    front_law: FollowingLaw,
    ego_law: FollowingLaw,
    duration_s: float,
    rng: np.random.Generator,
    radar_config: RadarConfig | None = None,
    radar_period_s: float = 0.2,
    sim_dt_s: float = 0.05,
    ego_speed_noise_mps: float = 0.05,
    vehicle_length_m: float = 4.8,
    initial_gap_m: float = 4.0 + 4.8,
    time_headway_s: float = 1.4,
) -> PlatoonRun:
    """Run ff -> f -> ego from equilibrium gaps (initial_gap + time_headway * v0)."""
    if not duration_s > 0.0:
        raise ValueError(f"simulate_platoon: duration_s must be > 0, got {duration_s}")
    v0 = lead_trace.speed_at(0.0)
    spacing = initial_gap_m + time_headway_s * v0
    ff = TrafficVehicle(ID_FF, s_m=2.0 * spacing, trace=lead_trace, length_m=vehicle_length_m)
    f = TrafficVehicle(ID_F, s_m=spacing, speed_mps=v0, law=front_law, length_m=vehicle_length_m)
    ego = TrafficVehicle(ID_EGO, s_m=0.0, speed_mps=v0, law=ego_law, length_m=vehicle_length_m)
    return simulate_string(
        ff=ff, f=f, ego=ego, duration_s=duration_s, rng=rng, radar_config=radar_config,
        radar_period_s=radar_period_s, sim_dt_s=sim_dt_s, ego_speed_noise_mps=ego_speed_noise_mps,
    )  # fmt: skip


def simulate_string(
    *,
    ff: TrafficVehicle,
    f: TrafficVehicle,
    ego: TrafficVehicle,
    duration_s: float,
    rng: np.random.Generator,
    radar_config: RadarConfig | None = None,
    radar_period_s: float = 0.2,
    sim_dt_s: float = 0.05,
    ego_speed_noise_mps: float = 0.05,
) -> PlatoonRun:
    """Step ff -> f -> ego (placed by the caller) and sample the ego's radar every
    `radar_period_s`; `PlatoonRun.time_s` counts from 0 at the start."""
    if not duration_s > 0.0:
        raise ValueError(f"simulate_string: duration_s must be > 0, got {duration_s}")
    config = radar_config or RadarConfig(mount_offset_m=0.5 * ego.length_m)
    radar = ForwardRadar(rng=rng, config=config)
    for v in (ff, f, ego):
        if v.law is not None:
            v.law.reset()
    traffic = Traffic([ff, f, ego])
    radar_every = max(int(round(radar_period_s / sim_dt_s)), 1)
    n_steps = int(round(duration_s / sim_dt_s))
    log = {"t": [], "ff": [], "f": [], "ego": [], "gap": [], "station_f": []}
    samples, ego_meas = [], []
    for k in range(n_steps + 1):
        t = traffic.time_s
        for key, value in (("t", t), ("ff", ff.speed_mps), ("f", f.speed_mps)):
            log[key].append(value)
        log["ego"].append(ego.speed_mps)
        log["gap"].append(ff.s_m - f.s_m - 0.5 * (ff.length_m + f.length_m))
        log["station_f"].append(f.s_m)
        if k % radar_every == 0:
            ego_pose = EgoPose(x_m=ego.s_m, y_m=ego.t_m, yaw_rad=0.0, speed_mps=ego.speed_mps)
            targets = [
                TargetPose(v.vehicle_id, v.s_m, v.t_m, 0.0, v.speed_mps, v.accel_mps2, v.length_m)
                for v in (ff, f)
            ]
            samples.append(radar.measure(time_s=t, ego=ego_pose, targets=targets))
            ego_meas.append(ego.speed_mps + ego_speed_noise_mps * rng.standard_normal())
        if k < n_steps:
            traffic.step(sim_dt_s)
    return PlatoonRun(
        time_s=np.array(log["t"]),
        speed_mps={key: np.array(log[key]) for key in ("ff", "f", "ego")},
        gap_f_m=np.array(log["gap"]),
        samples=tuple(samples),
        ego_speed_measured_mps=np.array(ego_meas),
        station_f_m=np.array(log["station_f"]),
    )


def evaluate_prediction(
    *,
    lead_trace: SpeedTrace,
    front_law: FollowingLaw,
    ego_law: FollowingLaw,
    duration_s: float,
    seed: int,
    params: CarFollowingParams | None = None,
    ukf_config: LeadUkfConfig | None = None,
    prediction_config: PredictionConfig | None = None,
    radar_config: RadarConfig | None = None,
    sim_dt_s: float = 0.05,
    warmup_s: float = 10.0,
    ego_speed_noise_mps: float = 0.05,
) -> PredictionReport:
    """Simulate the string and score the car-following, constant-acceleration and
    constant-speed predictors (plus the AF estimates against the front law's true factors)."""
    if not duration_s > warmup_s + 2.0:
        raise ValueError(f"duration_s must exceed warmup_s + 2 s, got {duration_s}")
    params = params or CarFollowingParams()
    ukf_config = ukf_config or LeadUkfConfig()
    run = simulate_platoon(
        lead_trace=lead_trace,
        front_law=front_law,
        ego_law=ego_law,
        duration_s=duration_s,
        rng=np.random.default_rng(seed),
        radar_config=radar_config,
        radar_period_s=ukf_config.dt_s,
        sim_dt_s=sim_dt_s,
        ego_speed_noise_mps=ego_speed_noise_mps,
        initial_gap_m=params.standstill_gap_m + 4.8,
        time_headway_s=params.time_headway_s,
    )
    return score_predictions(
        samples=run.samples,
        ego_speed_mps=run.ego_speed_measured_mps,
        truth_time_s=run.time_s,
        truth_front_speed_mps=run.speed_mps["f"],
        af_dis_true=float(getattr(front_law, "af_dis", np.nan)),
        af_vel_true=float(getattr(front_law, "af_vel", np.nan)),
        params=params,
        ukf_config=ukf_config,
        prediction_config=prediction_config,
        warmup_s=warmup_s,
    )


def main(argv: list[str] | None = None) -> None:
    """`python -m scenarios.lead_offline [trace.csv] [duration_s]`: known-model and IDM rows."""
    import sys

    from mjdrive.world.car_following_laws import ConstantTimeGapAcc, IdmLaw, ThesisDriverLaw
    from mjdrive.world.traffic import load_speed_trace

    args = sys.argv[1:] if argv is None else argv
    root = __import__("pathlib").Path(__file__).resolve().parents[2]
    trace = load_speed_trace(args[0] if args else root / "data/traffic/fhwa_acc_platoon_10hz.csv")
    duration = float(args[1]) if len(args) > 1 else trace.duration_s - 5.0
    for name, law in (("thesis_model", ThesisDriverLaw(af_dis=1.4, af_vel=0.7)), ("idm", IdmLaw())):
        report = evaluate_prediction(
            lead_trace=trace, front_law=law, ego_law=ConstantTimeGapAcc(), duration_s=duration,
            seed=1,
        )  # fmt: skip
        print(name, {k: round(v, 3) for k, v in report.metrics().items()})


if __name__ == "__main__":
    main()
