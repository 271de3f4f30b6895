"""Other vehicles in a run: kinematic traffic, the forward radar that sees it, and its records.

The runner calls `build_traffic(scenario, ...)`; it returns None for a scenario without
traffic (an empty `[traffic]` table), else a `TrafficRuntime` (the table's schema is in
`scenarios.traffic_spec`). Traffic vehicles move along the road at their own station s and
offset t (`world.traffic`); their world poses come from the road geometry. The radar
(`vehicle.radar`) sees them from the ego's true pose. The truth "front vehicle" used by the
metrics is chosen with the radar's own in-path test, measured in road coordinates:
the nearest vehicle whose rear bumper is ahead of the ego's front bumper and whose offset is
within `in_lane_half_width_m` of the ego's. The radar's in-path test uses the ego's path
curvature (yaw rate / speed) low-passed over `PATH_FILTER_S`, as a radar's path prediction
does; unfiltered, a weaving ego drops its target at every swing.

Recorded per row (`record`): truth gap, speeds and accelerations of the front vehicle and of
every traffic vehicle, the radar tracks, the lead estimate against its truth
(`pairs/lead_speed_mps`, `pairs/af_dis`, `pairs/af_vel`, with the UKF's sigmas), each
predictor's speed for now made 1 s and 2 s ago against the actual speed
(`pairs/pred_2s_cfm_mps` ...: the fan against the truth), the fans themselves
(`lead/prediction/<method>/speed_mps`, first entry the prediction time), traffic poses
(`pose/traffic/<id>`: x, y, z, qw, qx, qy, qz, aligned with the road surface) and events
(cut-in, cut-out, radar target changes).

`broadcast` is the front vehicle's V2V message (`vehicle.bus.LeadBroadcast`): a trace-driven
vehicle's plan is its recorded future, which is what the thesis fed its NMPC in sec. 5.4.2; a
law-driven vehicle has no plan and sends none. The message is assumed associated with the radar
target without error.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

import mujoco
import numpy as np

from mjdrive.estimation.lead_ukf_config import STATE_NAMES
from mjdrive.scenarios.traffic_spec import TrafficPlan, build_plan
from mjdrive.vehicle.bus import LeadBroadcast, RadarSample, RadarTrack
from mjdrive.vehicle.radar import EgoPose, ForwardRadar, TargetPose
from mjdrive.vehicle.truth import road_frame_fast
from mjdrive.world.car_following_laws import ThesisDriverLaw
from mjdrive.world.traffic import Traffic, TrafficVehicle

PREDICTION_LAGS_S = (1.0, 2.0)
V_F, AF_DIS, AF_VEL = (STATE_NAMES.index(n) for n in ("v_f", "af_dis", "af_vel"))
PATH_FILTER_S = 1.0  # low-pass of the radar's path curvature (yaw rate / speed), as radars do
BROADCAST_STEP_S = 0.1
SHORT = {"car_following": "cfm", "constant_acceleration": "ca", "constant_speed": "cs"}


def ego_front_offset_m(params) -> float:
    """Front bumper ahead of the ego's reference point (the sedan body box of
    models/sedan_mjcf.py: centre 0.5 (a - b) + 0.1, length wheelbase + 1.9)."""
    c = params.chassis
    return 0.5 * (c.cg_to_front_axle_m - c.cg_to_rear_axle_m) + 0.1 + 0.5 * (c.wheelbase_m + 1.9)


def _road_aligned_quat(frame, vehicle: TrafficVehicle) -> np.ndarray:
    """w-x-y-z attitude of a traffic vehicle: the road frame (tangent, left, normal; grade and
    bank) turned about the road normal by the vehicle's heading relative to the lane."""
    heading = vehicle.state().heading_rad
    c, s = math.cos(heading), math.sin(heading)
    axes = np.column_stack([frame.tangent, frame.left, frame.normal])
    rotation = axes @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rotation.ravel())
    return quat


def build_traffic(scenario: dict[str, Any], *, road, lane, plant, rng):
    """None without traffic, else the run's `TrafficRuntime`."""
    if not scenario["traffic"]:
        return None
    truth = plant.truth()
    plan = build_plan(
        scenario["traffic"],
        ego_station_m=truth.station_m,
        ego_speed_mps=truth.speed_mps,
        ego_front_m=ego_front_offset_m(plant.params),
        lane_centre_m=lane.centre_offset_m,
        lane_width_m=lane.width_m,
    )
    return TrafficRuntime(plan=plan, road=road, lane=lane, rng=rng)


def _track_scalars(trace, prefix: str, track: RadarTrack | None) -> None:
    fields = ("track_id", "range_m", "range_rate_mps", "acceleration_mps2", "azimuth_rad")
    for name in fields:
        trace.scalar(f"radar/{prefix}_{name}", getattr(track, name) if track else math.nan)


class TrafficRuntime:
    """Kinematic traffic + forward radar + recording, driven by the scenario runner."""

    def __init__(self, *, plan: TrafficPlan, road, lane, rng: np.random.Generator) -> None:
        self.plan = plan
        self.traffic = Traffic(list(plan.vehicles), lane_half_width_m=0.5 * lane.width_m)
        self.sensor = ForwardRadar(rng=rng, config=plan.radar)
        self._road, self._lane = road, lane
        self._ego_front_m = plan.radar.mount_offset_m
        self._front_id: int | None = None
        self._track_id: int | None = None
        self._predictions: deque = deque()  # (time_s, {method: LeadPrediction})
        self._changing: set[int] = set()
        self._curvature, self._curvature_time_s = 0.0, None
        self._noted = False  # plan notes go into the events once

    @property
    def vehicles(self) -> list[TrafficVehicle]:
        return self.traffic.vehicles

    def step(self, *, dt_s: float) -> None:
        self.traffic.step(dt_s)

    def _frame(self, v: TrafficVehicle):
        return road_frame_fast(self._road, station_m=v.s_m, offset_m=v.t_m)

    def radar(self, *, time_s: float, ego) -> RadarSample:
        speed = max(ego.speed_mps, 0.0)
        raw = ego.yaw_rate_radps / speed if speed > 1.0 else 0.0
        dt = time_s - self._curvature_time_s if self._curvature_time_s is not None else 0.0
        self._curvature += (1.0 - math.exp(-max(dt, 0.0) / PATH_FILTER_S)) * (raw - self._curvature)
        self._curvature_time_s, curvature = time_s, self._curvature
        pose = EgoPose(
            x_m=ego.x_m, y_m=ego.y_m, yaw_rad=ego.yaw_rad, speed_mps=speed,
            yaw_rate_radps=ego.yaw_rate_radps, path_curvature_1pm=curvature,
        )  # fmt: skip
        targets = []
        for v in self.vehicles:
            frame = self._frame(v)
            state = v.state()
            x, y = frame.position_m[:2]
            targets.append(
                TargetPose(
                    target_id=v.vehicle_id,
                    x_m=float(x),
                    y_m=float(y),
                    yaw_rad=frame.heading_rad + state.heading_rad,
                    speed_mps=state.speed_mps,
                    accel_mps2=state.accel_mps2,
                    length_m=v.length_m,
                )  # fmt: skip
            )
        return self.sensor.measure(time_s=time_s, ego=pose, targets=targets)

    def broadcast(self, *, time_s: float, ego) -> LeadBroadcast | None:
        """The in-path front vehicle's planned motion over the plan's `broadcast_horizon_s`
        (default 4 s, twice the thesis's NMPC horizon of N = 10 at 0.2 s), or None."""
        front = self.truth_front(ego)
        if front is None or (front.trace is None and front.motion is None):
            return None
        count = round(self.plan.broadcast_horizon_s / BROADCAST_STEP_S) + 1
        horizon = BROADCAST_STEP_S * np.arange(count)
        at = self.traffic.time_s + front.trace_time_offset_s + horizon
        if front.motion is not None:  # a recorded vehicle's plan: its recorded future
            rows = np.array([front.motion.at(float(t))[1:] for t in at])
            speed, accel = rows[:, 0], rows[:, 1]
        else:
            speed = np.interp(at, front.trace.time_s, front.trace.speed_mps)
            accel = front.trace.accels_at(at)
        return LeadBroadcast(
            time_s=time_s, sender_id=front.vehicle_id, horizon_s=horizon, speed_mps=speed,
            acceleration_mps2=accel,
        )  # fmt: skip

    def truth_front(self, ego) -> TrafficVehicle | None:
        """The in-path vehicle nearest ahead of the ego's front bumper (road coordinates)."""
        front_s = ego.station_m + self._ego_front_m
        half = self.plan.radar.in_lane_half_width_m
        ahead = [
            v for v in self.vehicles
            if v.s_m - 0.5 * v.length_m > front_s and abs(v.t_m - ego.lateral_offset_m) <= half
        ]  # fmt: skip
        return min(ahead, key=lambda v: v.s_m) if ahead else None

    def gap_m(self, ego, vehicle: TrafficVehicle) -> float:
        return vehicle.s_m - 0.5 * vehicle.length_m - (ego.station_m + self._ego_front_m)

    def record(self, *, trace, ego, radar: RadarSample | None, estimates, pose_due: bool) -> None:
        now = ego.time_s
        front = self.truth_front(ego)
        for note in self.plan.notes if not self._noted else ():
            trace.event(now, note)
        self._noted = True
        self._events(trace, now, ego, front, radar)
        s = trace.scalar
        nan = math.nan
        if front is not None:
            gap = self.gap_m(ego, front)
            s("traffic/front_id", front.vehicle_id)
            s("traffic/front_gap_m", gap)
            s("traffic/front_speed_mps", front.speed_mps)
            s("traffic/front_accel_mps2", front.accel_mps2)
            s("traffic/relative_speed_mps", front.speed_mps - ego.speed_mps)
            s("traffic/time_gap_s", gap / ego.speed_mps if ego.speed_mps > 1.0 else nan)
        for v in self.vehicles:
            s(f"traffic/vehicle_{v.vehicle_id}/speed_kph", 3.6 * v.speed_mps)
            s(f"traffic/vehicle_{v.vehicle_id}/accel_mps2", v.accel_mps2)
            s(f"traffic/vehicle_{v.vehicle_id}/lane_offset_m", v.t_m - self._lane.centre_offset_m)
            s(f"traffic/vehicle_{v.vehicle_id}/gap_to_ego_m", self.gap_m(ego, v))
        if radar is not None:
            s("radar/time_s", radar.time_s)
            _track_scalars(trace, "front", radar.front)
            _track_scalars(trace, "ff", radar.front_of_front)
        self._record_estimates(trace, now, front, estimates)
        if pose_due:
            for v in self.vehicles:
                frame = self._frame(v)
                trace.vector(
                    f"pose/traffic/{v.vehicle_id}",
                    np.concatenate([frame.position_m, _road_aligned_quat(frame, v)]),
                )

    def _events(self, trace, now: float, ego, front, radar) -> None:
        for v in self.vehicles:
            moving = abs(v.lateral_speed_mps) > 1e-3
            if moving and v.vehicle_id not in self._changing:
                trace.event(now, f"vehicle {v.vehicle_id} starts a lane change")
            if moving:
                self._changing.add(v.vehicle_id)
            else:
                self._changing.discard(v.vehicle_id)
        new_id = front.vehicle_id if front is not None else None
        if new_id != self._front_id:
            old = self._front_id
            if new_id is not None and old is not None and self.gap_m(ego, front) > 0.0:
                kind = "cut-in" if front.s_m < self._vehicle(old).s_m else "cut-out"
            else:
                kind = "front vehicle appears" if new_id is not None else "front vehicle gone"
            trace.event(now, f"{kind}: front vehicle {old} -> {new_id}")
            self._front_id = new_id
        track = radar.front.track_id if radar is not None and radar.front is not None else None
        if track is not None and track != self._track_id:
            trace.event(now, f"radar front target: track {self._track_id} -> {track}")
            self._track_id = track

    def _vehicle(self, vehicle_id: int) -> TrafficVehicle:
        return next(v for v in self.vehicles if v.vehicle_id == vehicle_id)

    def _record_estimates(self, trace, now: float, front, estimates) -> None:
        law = front.law if front is not None else None
        truth_dis = law.af_dis if isinstance(law, ThesisDriverLaw) else math.nan
        truth_vel = law.af_vel if isinstance(law, ThesisDriverLaw) else math.nan
        v_true = front.speed_mps if front is not None else math.nan
        lead = getattr(estimates, "lead", None)
        if lead is not None:
            std = np.sqrt(np.clip(np.diag(lead.covariance), 0.0, None))  # the UKF's own sigmas
            trace.pair("lead_speed_mps", estimate=lead.speed_mps, truth=v_true, std=std[V_F])
            trace.pair("af_dis", estimate=lead.af_dis, truth=truth_dis, std=std[AF_DIS])
            trace.pair("af_vel", estimate=lead.af_vel, truth=truth_vel, std=std[AF_VEL])
        predictions = getattr(estimates, "lead_predictions", None) or {}
        if predictions:
            t0 = float(next(iter(predictions.values())).time_s[0])
            if not self._predictions or self._predictions[-1][0] < t0:
                self._predictions.append((t0, predictions))
                for method, p in predictions.items():
                    fan = np.concatenate([[t0], p.speed_mps])
                    trace.vector(f"lead/prediction/{method}/speed_mps", fan)
        while self._predictions and self._predictions[0][0] < now - max(PREDICTION_LAGS_S) - 0.5:
            self._predictions.popleft()
        for lag in PREDICTION_LAGS_S:
            made = [p for t, p in self._predictions if t <= now - lag]
            if not made:
                continue
            for method, p in made[-1].items():
                estimate = float(np.interp(now, p.time_s, p.speed_mps))
                trace.pair(f"pred_{lag:g}s_{SHORT[method]}_mps", estimate=estimate, truth=v_true)
