"""The lead UKF's constants (`LeadUkfConfig`, and the adaptive set for recorded traffic) and
its posterior (`LeadEstimate`): the state layout of eq. 4.22 (`estimation.lead_ukf`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

N_STATES = 9
STIM = 4  # delayed-stimulus block: v_f, d_rel_f, v_rel_f, a_ff
STATE_NAMES = ("v_f", "a_f", "d_rel_f", "v_rel_f", "a_ff", "a_des_f", "j_ff", "af_dis", "af_vel")


@dataclass(frozen=True, slots=True)
class LeadUkfConfig:
    """Filter constants. Noise values are per-step standard deviations (SI)."""

    dt_s: float = 0.2
    response_lag_s: float = 0.3  # tau_x, eq. 4.24 (not printed in the thesis)
    reaction_delay_s: float = 0.4  # n_d = round(delay / dt)
    front_length_m: float = 4.8  # assumed l_f
    accel_min_mps2: float = -6.0
    accel_max_mps2: float = 2.5
    af_bounds: tuple[float, float] = (0.2, 3.0)
    process_std: tuple[float, ...] = (0.01, 0.05, 0.01, 0.01, 0.1, 0.05, 0.2, 0.004, 0.004)
    measurement_std: tuple[float, ...] = (0.12, 0.15, 0.15, 0.15, 0.15)
    initial_std: tuple[float, ...] = (0.2, 0.3, 0.3, 0.2, 0.3, 0.5, 0.5, 0.3, 0.3)
    lost_timeout_s: float = 1.0
    sigma_alpha: float = 0.7
    sigma_beta: float = 2.0
    # Extension (not in the thesis, which fixes tau_h): the front driver's own time headway as a
    # tenth state, x9, random walk; eq. 4.18 becomes d_des,f = d0 + x9 v_f. Off by default.
    estimate_time_headway: bool = False
    time_headway_bounds: tuple[float, float] = (0.3, 3.0)
    time_headway_initial_std: float = 0.4
    time_headway_process_std: float = 0.004

    def __post_init__(self) -> None:
        if not (self.dt_s > 0.0 and self.response_lag_s > 0.0 and self.reaction_delay_s >= 0.0):
            raise ValueError("LeadUkfConfig: dt_s, response_lag_s > 0 and reaction_delay_s >= 0")
        lo, hi = self.time_headway_bounds
        if not (0.0 < lo < hi and self.time_headway_initial_std > 0.0):
            raise ValueError("LeadUkfConfig: time_headway_bounds 0 < lo < hi, initial std > 0")
        if not self.time_headway_process_std > 0.0:
            raise ValueError("LeadUkfConfig.time_headway_process_std must be > 0")
        lengths = {"process_std": 9, "measurement_std": 5, "initial_std": 9}
        for name, n in lengths.items():
            if len(getattr(self, name)) != n or min(getattr(self, name)) <= 0.0:
                raise ValueError(f"LeadUkfConfig.{name} needs {n} positive values")

    @property
    def delay_steps(self) -> int:
        return int(round(self.reaction_delay_s / self.dt_s))

    @property
    def core_states(self) -> int:
        """9 thesis states, plus x9 = tau_h when `estimate_time_headway`."""
        return N_STATES + int(self.estimate_time_headway)


@dataclass(frozen=True, slots=True)
class LeadEstimate:
    """Posterior after one 0.2 s step. `pending_commands_mps2` are eq. 4.21 with the current AF
    estimates on the stimuli of steps k-n_d .. k: the commands the front driver is already
    committed to over its reaction delay (the command ramps linearly between them). `state` and
    `covariance` are the nine states of eq. 4.22 (the delayed-stimulus entries stay internal)."""

    time_s: float
    front_track_id: int
    has_front_of_front: bool
    state: np.ndarray
    covariance: np.ndarray
    pending_commands_mps2: np.ndarray
    reinitialised: bool
    time_headway_s: float = float("nan")  # estimated tau_h (NaN: the model's fixed value)

    @property
    def speed_mps(self) -> float:
        return float(self.state[0])

    @property
    def accel_mps2(self) -> float:
        return float(self.state[1])

    @property
    def gap_m(self) -> float:
        return float(self.state[2])

    @property
    def relative_speed_mps(self) -> float:
        return float(self.state[3])

    @property
    def lead_accel_mps2(self) -> float:
        return float(self.state[4])

    @property
    def desired_accel_mps2(self) -> float:
        return float(self.state[5])

    @property
    def af_dis(self) -> float:
        return float(self.state[7])

    @property
    def af_vel(self) -> float:
        return float(self.state[8])


def adaptive_config() -> LeadUkfConfig:
    """The lead UKF for drivers the base model does not describe (recorded traffic; chosen
    once for every pair and trace, docs/car-following.md §6): the front driver's own time
    headway is estimated (x9), v_f and a_f get process noise for the model's mismatch (0.05 m/s
    and 0.2 m/s² per step instead of 0.01 and 0.05, so the measured motion, not the model,
    carries the kinematic states), the AFs a wider band (0.05 to 5) with faster random walks, and
    tau_h a random walk of 0.02 s per step, fast enough to leave the start-up transient behind."""
    return LeadUkfConfig(
        process_std=(0.05, 0.2, 0.01, 0.01, 0.1, 0.05, 0.2, 0.01, 0.01),
        af_bounds=(0.05, 5.0),
        estimate_time_headway=True,
        time_headway_process_std=0.02,
    )
