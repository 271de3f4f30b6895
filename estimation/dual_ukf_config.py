"""Settings of the dual UKF: sigma-point scaling (Table 2.1), noise, ablations, divergence.

Noise is given as 1-sigma per filter step of `step_s` (process) or per 50 Hz measurement after
pair-averaging of the 100 Hz samples. Assumed sensors (typical production MEMS / ABS): ax, ay
white noise 0.05 m/s^2 at 100 Hz (0.035 after averaging a pair); yaw rate 0.005 rad/s at 100 Hz;
wheel speeds 0.03 m/s noise, quantised. R adds margin for model error: the accelerometer rows
cover body pitch and IMU-location error, ay also the tyre model; the wheel-speed row covers the
rolling-radius and slip error of the non-driven axle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields


@dataclass(frozen=True, slots=True)
class DualUkfConfig:
    """Dual UKF settings; the thesis gives none of the noise values (digest §1.5)."""

    step_s: float = 0.02  # thesis §2.7.2: the logic ran every 0.02 s
    # Table 2.1 scaling; alpha = 1, kappa = 0 keep all weights non-negative.
    alpha: float = 1.0
    beta: float = 2.0
    kappa: float = 0.0
    # process noise per step: [vx, vx_rate, grade, grade_rate]
    q_long_std: tuple[float, ...] = (2e-3, 0.05, 2e-5, 1e-3)
    # [vy, yaw_rate, bank, bank_rate, roll, roll_rate]
    q_lat_std: tuple[float, ...] = (2e-3, 1e-3, 2e-5, 2e-3, 2e-4, 5e-3)
    # lumped ablation [vy, yaw_rate, bank_plus_roll, its rate]
    q_lumped_std: tuple[float, ...] = (2e-3, 1e-3, 2e-5, 2e-3)
    # measurement noise: [vx_wheel, ax], [ay, yaw_rate]
    r_long_std: tuple[float, ...] = (0.025, 0.05)
    r_lat_std: tuple[float, ...] = (0.08, 0.005)
    # initial 1-sigma: [vx, vx_rate, grade, grade_rate], [vy, r, bank, bank_rate, roll, roll_rate]
    p0_long_std: tuple[float, ...] = (0.3, 0.5, math.radians(3.0), 0.01)
    p0_lat_std: tuple[float, ...] = (0.3, 0.02, math.radians(3.0), 0.01, math.radians(1.0), 0.05)
    # accelerometer-x bias against the absolute force model (not in the thesis; docs §3)
    estimate_ax_bias: bool = True
    q_ax_bias_std: float = 1e-5  # random walk per step
    r_force_model_std: float = 0.5  # force-model error (efficiency, inertia, transients)
    p0_ax_bias_std: float = 0.1
    force_model_settle_s: float = 1.0  # locked converter, same gear this long before use
    force_model_min_speed_mps: float = 5.0
    # yaw-gyro bias against the rear wheel-speed difference (not in the thesis; docs §4)
    estimate_yaw_rate_bias: bool = True
    yaw_rate_bias_time_constant_s: float = 60.0
    r_wheel_yaw_rate_std: float = 0.03  # (v_rr - v_rl) / t_r: 2 x 0.03 m/s over 1.62 m, margin
    lumped_bank_roll: bool = False  # ablation: no roll state, bank and roll as one angle
    couple_grade: bool = True  # False: the lateral filter holds grade and grade rate at zero
    speed_wheels: tuple[int, ...] = (2, 3)  # wheel indices for vx: the non-driven rear axle
    pitch_gradient_radpmps2: float | None = None  # None: from the suspension (road_models)
    min_speed_mps: float = 3.0  # slip angles use max(vx, this)
    # the CG's acceleration h p' from the road's rotation about its bank axis in the lateral
    # model (docs/dual-ukf.md §12)
    bank_rotation: bool = True
    # the roll-rate gyro as a measurement of bank rate + roll rate (docs/dual-ukf.md §12);
    # its 1-sigma covers the sample noise and the roll rate's model error
    roll_rate_gyro: bool = True
    r_roll_rate_std: float = 0.01
    # the roll-rate gyro's bias: the running mean of gyro minus the estimate's d(bank + roll)/dt
    # (docs/dual-ukf.md §12), a growing window that becomes exponential with this time constant
    estimate_roll_rate_bias: bool = True
    roll_rate_bias_time_constant_s: float = 60.0
    # ... starting at this window: the bias loop must be slower than ay's hold on the bank
    roll_rate_bias_min_window_s: float = 5.0
    warmup_s: float = 2.0  # estimates are flagged not valid for this long after (re)start
    divergence_window_s: float = 2.0  # NIS window
    divergence_nis_per_dof: float = 10.0  # mean NIS per dof over the window that means diverged
    # physical bounds: an estimate beyond them is a divergence (public roads stay within 12 %)
    max_road_angle_rad: float = math.radians(15.0)  # |grade|, |bank| (or bank + roll, lumped)
    max_roll_rad: float = math.radians(10.0)
    standstill_speed_mps: float = 0.3  # below this at start-up, grade and bank come from gravity
    # innovation gating (docs/faults.md): a measurement component further than this many
    # predicted sigmas from its prediction is rejected as a sensor fault (0: no gate); one
    # rejected without a break for gate_accept_s is a new level (a bias step): the filter that
    # uses it is re-initialised from the measurements and the step is announced.
    innovation_gate_sigma: float = 5.0
    gate_accept_s: float = 5.0

    def __post_init__(self) -> None:
        sizes = {
            "q_long_std": 4,
            "q_lat_std": 6,
            "q_lumped_std": 4,
            "r_long_std": 2,
            "r_lat_std": 2,
            "p0_long_std": 4,
            "p0_lat_std": 6,
        }
        for name, n in sizes.items():
            value = getattr(self, name)
            if len(value) != n or not all(math.isfinite(v) and v > 0.0 for v in value):
                raise ValueError(f"DualUkfConfig.{name} needs {n} positive finite values")
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name.endswith("_s") and not (isinstance(value, float | int) and value > 0.0):
                raise ValueError(f"DualUkfConfig.{f.name} must be a positive number of seconds")
        for name in (
            "q_ax_bias_std",
            "r_force_model_std",
            "p0_ax_bias_std",
            "r_wheel_yaw_rate_std",
            "r_roll_rate_std",
        ):
            value = getattr(self, name)
            if not (isinstance(value, float | int) and math.isfinite(value) and value > 0.0):
                raise ValueError(f"DualUkfConfig.{name} must be a positive finite number")
        if not self.speed_wheels or not all(0 <= i < 4 for i in self.speed_wheels):
            raise ValueError("DualUkfConfig.speed_wheels must list wheel indices 0..3")
        if not (0.0 < self.max_road_angle_rad < 1.5 and 0.0 < self.max_roll_rad < 1.5):
            raise ValueError(
                "DualUkfConfig.max_road_angle_rad and max_roll_rad lie in (0, 1.5) rad"
            )
        gate = self.innovation_gate_sigma
        if not (isinstance(gate, float | int) and math.isfinite(gate) and (gate == 0 or gate > 1)):
            raise ValueError("DualUkfConfig.innovation_gate_sigma must be 0 (off) or > 1 sigma")
        if self.divergence_nis_per_dof <= 1.0:
            raise ValueError("DualUkfConfig.divergence_nis_per_dof must exceed 1")
