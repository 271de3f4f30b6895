"""The dual UKF of thesis ch. 2 (Fig. 2.2): longitudinal and lateral filters that exchange their
previous-step estimates every `step_s`, fed only by `vehicle.bus.SensorSample`.

Samples arrive at 100 Hz; every filter step uses the NaN-aware average of the samples received
since the previous step (a pair at 100 Hz), which halves the white-noise variance and avoids
aliasing; between steps `step` returns the latest estimate unchanged. Derivation, signs and the
corrections to eq. 2.24-2.29: docs/dual-ukf.md.
"""

from __future__ import annotations

import logging
import math

from mjdrive.estimation import road_models as rm
from mjdrive.estimation import ukf_native
from mjdrive.estimation.drive_force import DriveForceModel
from mjdrive.estimation.dual_ukf_config import DualUkfConfig
from mjdrive.estimation.dual_ukf_start import FilterStart, lateral_start, longitudinal_start
from mjdrive.estimation.estimate_builder import build_estimate
from mjdrive.estimation.gyro_bias import GyroBiasObserver, YawRateBiasObserver
from mjdrive.estimation.innovation_gate import InnovationGate
from mjdrive.estimation.road_state import RoadStateEstimate
from mjdrive.estimation.sample_average import (
    BRAKE,
    FX,
    FY,
    STEER,
    TORQUE,
    W0,
    WE,
    WT,
    YAW,
    SampleAverager,
)
from mjdrive.estimation.ukf import UpdateResult, VectorisedUkf
from mjdrive.models.params import VehicleParams
from mjdrive.vehicle.bus import SensorSample
from mjdrive.vehicle.native_build import announce_fallback

LOG = logging.getLogger(__name__)

__all__ = ["DualUkf", "DualUkfConfig", "RoadStateEstimate"]

_HELD_INPUTS = {STEER: "steering", TORQUE: "engine_torque", BRAKE: "brake_pressure"}


class DualUkf:
    """`DualUkf(params, config)`; call `step(sample)` with every bus sample (100 Hz: pairs are
    averaged; called at 50 Hz, every call runs the filters on its single sample)."""

    def __init__(self, params: VehicleParams, config: DualUkfConfig | None = None) -> None:
        self.config = cfg = config or DualUkfConfig()
        self.constants = rm.ModelConstants.from_params(
            params,
            pitch_gradient_radpmps2=cfg.pitch_gradient_radpmps2,
            min_speed_mps=cfg.min_speed_mps,
            bank_rotation=cfg.bank_rotation and not cfg.lumped_bank_roll,
        )
        self.drive = DriveForceModel.from_params(params)
        self.steering_ratio = params.steering.ratio
        self._gyro_bias = (
            YawRateBiasObserver(
                track_rear_m=params.chassis.track_rear_m,
                time_constant_s=cfg.yaw_rate_bias_time_constant_s,
                wheel_yaw_rate_std_radps=cfg.r_wheel_yaw_rate_std,
            )
            if cfg.estimate_yaw_rate_bias
            else None
        )
        self._wheels = tuple(cfg.speed_wheels)
        self._window = max(1, round(cfg.divergence_window_s / cfg.step_s))
        self._samples = SampleAverager()
        self._roll_gyro = cfg.roll_rate_gyro and not cfg.lumped_bank_roll
        self._roll_sum = [0.0, 0]  # roll-rate samples since the last filter step: sum, count
        # the roll-rate gyro's bias (kept over filter restarts: the sensor's), and the estimate's
        # bank + roll after the last gyro update with the start time of that filter run
        self._roll_bias = (
            GyroBiasObserver(
                time_constant_s=cfg.roll_rate_bias_time_constant_s,
                min_window_s=cfg.roll_rate_bias_min_window_s,
            )
            if self._roll_gyro and cfg.estimate_roll_rate_bias
            else None
        )
        self._roll_angle: tuple[float, float, float] | None = None  # (time, bank + roll, start)
        self._held = {k: 0.0 for k in _HELD_INPUTS}
        self._gear_reported = -1
        self._long: VectorisedUkf | None = None
        self._lat: VectorisedUkf | None = None
        self._last_run_s = -math.inf
        self._estimate: RoadStateEstimate | None = None
        self._prev_engine = math.nan
        self._prev_brake = 0.0
        self._prev_gear = 0
        self._prev_rvy = 0.0
        self._force_ok_since = math.inf
        self._long_start_s = 0.0
        self._lat_start_s = 0.0
        self.reinitialisations = 0
        self._gated_since: dict[str, float] = {}  # measurement -> start of its rejection run
        self._lat_system_cache: tuple[rm.LateralInputs, rm.LinearSystem] | None = None
        self._gates: dict[str, InnovationGate] = {}  # per filter: fault / fast-change gate
        self._inflations_before = 0  # inflations of the gates of earlier (re)starts
        # which filter step runs: "compiled" (ukf_native) or "python" (announced, recorded)
        self.compute_path = "compiled" if ukf_native.load_kernel() is not None else "python"
        if self.compute_path == "python":
            announce_fallback("the dual UKF", ukf_native.STEM)

    # --- public ---

    def step(self, sample: SensorSample) -> RoadStateEstimate:
        """Accumulate a sample; run both filters when `step_s` has elapsed since the last run."""
        if self._roll_gyro and math.isfinite(sample.roll_rate_radps):
            self._roll_sum[0] += sample.roll_rate_radps
            self._roll_sum[1] += 1
        if sample.gear is not None:
            self._gear_reported = int(sample.gear)
        t = float(sample.time_s)
        if not math.isfinite(t) or t < self._last_run_s - 1e-9:
            self._samples.add(sample)
            raise ValueError(
                f"SensorSample.time_s must be finite and not go backwards: got {t} after "
                f"{self._last_run_s}; use a new DualUkf for a new run"
            )
        if self._estimate is not None and t - self._last_run_s < self.config.step_s - 1e-3:
            self._samples.add(sample)
            return self._estimate
        self._estimate = self._run(self._samples.add_and_take(sample), t)
        return self._estimate

    @property
    def estimate(self) -> RoadStateEstimate | None:
        """The latest estimate (None before the first sample)."""
        return self._estimate

    @property
    def filters(self) -> tuple[VectorisedUkf | None, VectorisedUkf | None]:
        """(longitudinal, lateral) filters, for inspection (covariances, NIS)."""
        return self._long, self._lat

    # --- one filter step ---

    def _run(self, avg: list[float], t: float) -> RoadStateEstimate:
        cfg = self.config
        skipped: list[str] = []
        for k, name in _HELD_INPUTS.items():
            if math.isfinite(avg[k]):
                self._held[k] = avg[k]
            else:
                skipped.append(name)
        all_wheels = avg[W0 : W0 + 4]
        any_wheels = [w for w in all_wheels if w == w]  # w == w: not NaN
        vx_any = sum(any_wheels) / len(any_wheels) if any_wheels else math.nan
        gear = self.drive.gear(
            reported=self._gear_reported, turbine_speed_radps=avg[WT], wheel_speed_mps=vx_any
        )
        if gear == 0 and self._gear_reported != 0:
            skipped.append("gear")
        engine = self.drive.engine_specific_force(engine_torque_nm=self._held[TORQUE], gear=gear)
        slip = self.drive.wheel_slip(
            engine_specific_force=engine, brake_pressure_bar=self._held[BRAKE]
        )
        wheels = [all_wheels[i] / (1.0 + slip[i]) for i in self._wheels]
        wheels = [w for w in wheels if w == w]
        vx_meas = sum(wheels) / len(wheels) if wheels else math.nan
        locked = self.drive.locked(engine_speed_radps=avg[WE], turbine_speed_radps=avg[WT])
        z_long = [vx_meas, avg[FX]]
        if cfg.estimate_ax_bias:
            z_long.append(self._force_model(t, gear, engine, locked, vx_meas))
        yaw = avg[YAW]
        if self._gyro_bias is not None:
            first = self._lat is None
            if first and abs(vx_any) < cfg.standstill_speed_mps:
                self._gyro_bias.start_at_rest(yaw)
            elif not first:
                self._gyro_bias.update(
                    gyro_radps=yaw,
                    rear_left_mps=avg[W0 + 2],
                    rear_right_mps=avg[W0 + 3],
                    dt=t - self._last_run_s,
                )
            yaw = yaw - self._gyro_bias.bias_radps
        z_lat = [avg[FY], yaw]  # the measurements as floats: the filters copy them once
        if self._long is None or self._lat is None:
            self._start_long(z_long, t)
            self._start_lat(z_lat, t)
            self._last_run_s = t
            self._prev_gear = gear
            self._prev_engine = engine
            self._prev_brake = self.drive.brake_specific_force(brake_pressure_bar=self._held[BRAKE])
            return self._build(t, None, None, tuple(skipped), reinitialised=False)

        dt = min(max(t - self._last_run_s, 1e-3), 10.0 * cfg.step_s)
        self._last_run_s = t
        scale = dt / cfg.step_s
        # previous-step estimates exchanged between the filters (Fig. 2.2)
        vx, _, grade, grade_rate = self._long.x.tolist()[:4]
        vy, r = self._lat.x.tolist()[:2]
        rvy = r * vy
        long_in = rm.LongitudinalInputs(
            accel_increment_mps2=self._force_increment(gear, engine, locked)
            + (rvy - self._prev_rvy),
            yaw_rate_times_vy=rvy,
            rotating_mass_ratio=self.drive.rotating_mass_ratio(gear=gear if locked else 0),
        )
        self._prev_rvy = rvy
        lat_in = rm.LateralInputs(
            road_wheel_angle_rad=self._held[STEER] / self.steering_ratio,
            vx_mps=float(vx),
            grade_rad=float(grade) if cfg.couple_grade else 0.0,
            grade_rate_radps=float(grade_rate) if cfg.couple_grade else 0.0,
        )
        gates = self._gates
        up_long = self._long.step(
            dt=dt, inputs=long_in, z=z_long, noise_scale=scale, gate=gates.get("long")
        )
        roll_bias, roll_rate, z_roll = self._roll_bias, None, math.nan
        if self._roll_gyro:  # the gyro's (z - bias, r_std), updated after the UKF's
            z_roll = self._roll_rate_mean()
            bias = roll_bias.bias_radps if roll_bias is not None else 0.0
            roll_rate = (z_roll - bias, cfg.r_roll_rate_std)
        up_lat = self._lat.step(
            dt=dt,
            inputs=lat_in,
            z=z_lat,
            noise_scale=scale,
            gate=gates.get("lat"),
            roll_rate=roll_rate,
        )
        if roll_bias is not None:
            self._roll_bias_step(t, z_roll, roll_bias)
        skipped.extend(n for n in up_long.skipped + up_lat.skipped if n != "force_model")
        accept_long, accept_lat = self._persistent_rejections(t, up_long.gated, up_lat.gated)
        if accept_long or accept_lat:
            LOG.warning(
                "dual UKF: %s rejected by the innovation gate for %.1f s at t=%.2f s: a new "
                "level (bias step); re-initialised",
                ", ".join(accept_long + accept_lat), cfg.gate_accept_s, t,
            )  # fmt: skip
        reinit = False
        if accept_long:
            self._start_long(z_long, t)
            reinit = True
        if accept_lat:
            self._start_lat(z_lat, t)
            reinit = True
        bound = cfg.max_road_angle_rad
        if self._long.diverged or abs(self._long.x.item(2)) > bound:
            LOG.warning("dual UKF: longitudinal filter diverged at t=%.2f s; re-initialised", t)
            self._start_long(z_long, t)
            reinit = True
        x_lat = self._lat.x.tolist()
        roll_bad = not cfg.lumped_bank_roll and abs(x_lat[4]) > cfg.max_roll_rad
        if self._lat.diverged or abs(x_lat[2]) > bound or roll_bad:
            LOG.warning("dual UKF: lateral filter diverged at t=%.2f s; re-initialised", t)
            self._start_lat(z_lat, t)
            reinit = True
        self.reinitialisations += int(reinit)
        return self._build(
            t,
            up_long,
            up_lat,
            tuple(skipped),
            reinitialised=reinit,
            gated=up_long.gated + up_lat.gated,
        )

    def _roll_rate_mean(self) -> float:
        """The roll-rate gyro's measurement for this filter step: the mean of the samples since
        the last step (none: NaN, no update).

        Its update follows the UKF's in the lateral filter's step (`roll_rate` of
        `VectorisedUkf.step`, compiled in `NativeUkf.step`: `estimation.roll_gyro`), with the
        mean less its estimated bias. Not gated: the gyro is what sees a fast bank change
        first, and a gate against the random-walk bank rate's prediction rejects it through a
        bank ramp (docs/dual-ukf.md §12). Not recorded as an innovation."""
        total, count = self._roll_sum
        self._roll_sum = [0.0, 0]
        return total / count if count else math.nan

    def _roll_bias_step(self, t: float, z: float, observer: GyroBiasObserver) -> None:
        """The bias (`estimate_roll_rate_bias`) after the gyro's update: the running mean of the
        gyro minus the rate of the estimate's bank + roll between updates. Over a window T that
        mean is (integral of the gyro - the estimate's change) / T, the true change's integral
        cancels and the estimate's bounded error (ay anchors bank + roll) enters as error / T. A
        bias left in the gyro would make the estimate lag the gyro by a constant offset, which
        the running mean then sees; the same observer as the yaw gyro's (`gyro_bias`)."""
        x = self._lat.x
        angle = x.item(2) + x.item(4)
        last = self._roll_angle
        if last is not None and last[2] == self._lat_start_s and t > last[0]:
            observer.fold(z - (angle - last[1]) / (t - last[0]), t - last[0])
        self._roll_angle = (t, angle, self._lat_start_s)

    @property
    def roll_rate_bias_radps(self) -> float:
        """The roll-rate gyro's estimated bias, rad/s (0 when not estimated)."""
        return self._roll_bias.bias_radps if self._roll_bias is not None else 0.0

    def _persistent_rejections(
        self, t: float, gated_long: tuple[str, ...], gated_lat: tuple[str, ...]
    ) -> tuple[list[str], list[str]]:
        """Track how long each measurement has been gated; the names rejected for longer than
        `gate_accept_s`, per filter (their runs restart)."""
        if not (gated_long or gated_lat or self._gated_since):
            return [], []  # nothing gated now or before (the usual step)
        gated = set(gated_long + gated_lat)
        for name in list(self._gated_since):
            if name not in gated:
                del self._gated_since[name]
        for name in gated:
            self._gated_since.setdefault(name, t)
        due = {
            n for n, since in self._gated_since.items()
            if t - since >= self.config.gate_accept_s - 1e-9
        }  # fmt: skip
        for name in due:
            del self._gated_since[name]
        return sorted(due & set(gated_long)), sorted(due & set(gated_lat))

    def _force_model(self, t: float, gear: int, engine: float, locked: bool, vx: float) -> float:
        """Absolute force-model specific force (eq. 2.14-2.17 without gravity) as a measurement
        for the accelerometer bias, or NaN unless the converter has been locked in the same gear
        for `force_model_settle_s` above `force_model_min_speed_mps`."""
        cfg = self.config
        if not (locked and gear >= 1 and gear == self._prev_gear):
            self._force_ok_since = t
        steady = t - self._force_ok_since >= cfg.force_model_settle_s - 1e-9
        if not (steady and vx >= cfg.force_model_min_speed_mps and math.isfinite(engine)):
            return math.nan
        brake = self.drive.brake_specific_force(brake_pressure_bar=self._held[BRAKE])
        return engine + brake + self.drive.resistance_specific_force(vx_mps=vx)

    def _force_increment(self, gear: int, engine: float, locked: bool) -> float:
        """Step change of the force-model specific force (eq. 2.14-2.16). The engine term is used
        only with the converter locked and the same gear as in the previous step."""
        brake = self.drive.brake_specific_force(brake_pressure_bar=self._held[BRAKE])
        increment = brake - self._prev_brake
        if locked and gear == self._prev_gear and math.isfinite(engine + self._prev_engine):
            increment += engine - self._prev_engine
        self._prev_engine, self._prev_brake, self._prev_gear = engine, brake, gear
        return increment

    # --- start-up and re-initialisation from the current measurements ---

    def _start_long(self, z_long: list[float], t: float) -> None:
        start = longitudinal_start(
            z_long, config=self.config, gravity_mps2=self.constants.gravity_mps2
        )
        if self._long is None:
            self._long = self._new_filter("long", start, fx=self._long_fx, hx=self._long_hx)
        else:
            self._long.reset(x0=start.x0, P0=start.P0)
        self._new_gate("long", len(start.measurement_names))
        self._long_start_s = t

    def _start_lat(self, z_lat: list[float], t: float) -> None:
        vx = float(self._long.x[0]) if self._long is not None else 0.0
        start = lateral_start(z_lat, config=self.config, constants=self.constants, vx_mps=vx)
        if self._lat is None:
            if self.config.lumped_bank_roll:
                model, fx, hx = "lumped", self._lumped_fx, self._lumped_hx
            else:
                model, fx, hx = "lat", self._lat_fx, self._lat_hx
            self._lat = self._new_filter(model, start, fx=fx, hx=hx)
        else:
            self._lat.reset(x0=start.x0, P0=start.P0)
        self._new_gate("lat", len(start.measurement_names))
        self._lat_start_s = t

    def _new_filter(self, model: str, start: FilterStart, *, fx, hx) -> VectorisedUkf:
        """The compiled filter of `model` (`ukf_native`), or the Python one without it."""
        cfg = self.config
        kwargs = dict(
            fx=fx, hx=hx, x0=start.x0, P0=start.P0, Q=start.Q, R=start.R,
            alpha=cfg.alpha, beta=cfg.beta, kappa=cfg.kappa,
            measurement_names=start.measurement_names, nis_window=self._window,
            nis_threshold_per_dof=cfg.divergence_nis_per_dof,
        )  # fmt: skip
        lib = ukf_native.load_kernel() if self.compute_path == "compiled" else None
        if lib is None:
            return VectorisedUkf(**kwargs)
        return ukf_native.NativeUkf(model=model, constants=self.constants, lib=lib, **kwargs)

    def _new_gate(self, which: str, size: int) -> None:
        """A fresh innovation gate for a (re)started filter (none when the gate is off)."""
        sigma = self.config.innovation_gate_sigma
        old = self._gates.get(which)
        self._inflations_before += old.inflations if old is not None else 0
        if sigma:
            self._gates[which] = InnovationGate(size, gate_sigma=sigma)

    @property
    def covariance_inflations(self) -> int:
        """Filter steps on which the gate took a fast real change and inflated P (this run)."""
        return self._inflations_before + sum(g.inflations for g in self._gates.values())

    # model adapters (bound once; the UKF passes dt and inputs by keyword)
    def _long_fx(self, x, *, dt, inputs):
        return rm.longitudinal_process(x, dt=dt, inputs=inputs, c=self.constants)

    def _long_hx(self, x, *, inputs):
        return rm.longitudinal_measurement(x, inputs=inputs, c=self.constants)

    def _lat_system(self, inputs: rm.LateralInputs) -> rm.LinearSystem:
        """The lateral linear system of these inputs, built once per step (the prediction and
        the update share the step's inputs object)."""
        cached = self._lat_system_cache
        if cached is None or cached[0] is not inputs:
            cached = (inputs, rm.lateral_linear_system(inputs=inputs, c=self.constants))
            self._lat_system_cache = cached
        return cached[1]

    def _lat_fx(self, x, *, dt, inputs):
        system = self._lat_system(inputs)
        return rm.lateral_process(x, dt=dt, inputs=inputs, c=self.constants, system=system)

    def _lat_hx(self, x, *, inputs):
        system = self._lat_system(inputs)
        return rm.lateral_measurement(x, inputs=inputs, c=self.constants, system=system)

    def _lumped_fx(self, x, *, dt, inputs):
        return rm.lumped_process(x, dt=dt, inputs=inputs, c=self.constants)

    def _lumped_hx(self, x, *, inputs):
        return rm.lumped_measurement(x, inputs=inputs, c=self.constants)

    # --- result ---

    def _build(
        self,
        t: float,
        up_long: UpdateResult | None,
        up_lat: UpdateResult | None,
        skipped: tuple[str, ...],
        *,
        reinitialised: bool,
        gated: tuple[str, ...] = (),
    ) -> RoadStateEstimate:
        gyro = self._gyro_bias
        warm = max(self._long_start_s, self._lat_start_s) + self.config.warmup_s
        return build_estimate(
            time_s=t,
            long_x=self._long.x,
            long_P=self._long.P,
            lat_x=self._lat.x,
            lat_P=self._lat.P,
            # the state vy = v_rel - h p; the estimate's vy is v_rel (docs/dual-ukf.md §12)
            bank_height_m=self.constants.bank_height_m,
            lumped=self.config.lumped_bank_roll,
            gyro_bias=(gyro.bias_radps, gyro.std_radps) if gyro else (0.0, 0.0),
            up_long=up_long,
            up_lat=up_lat,
            skipped=skipped,
            valid=t >= warm - 1e-9 and not reinitialised,
            reinitialised=reinitialised,
            gated=gated,
        )
