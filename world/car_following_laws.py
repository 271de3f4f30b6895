"""Longitudinal driver laws for kinematic traffic: the thesis's car-following model as the TRUE
driver (eq. 4.15-4.21 with hidden aggressivity factors, reaction delay, response lag, jerk and
acceleration limits), the Intelligent Driver Model (eq. 4.7-4.8, sign corrected) and a simple
constant-time-gap ACC for the ego.

Every law is a small stateful object: `acceleration(stimulus, dt_s=...)` is called once per
simulation step with what the driver perceives now and returns the acceleration it realises over
that step. A vehicle at standstill never gets a negative acceleration (it holds the brake).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Protocol

from mjdrive.models.car_following import (
    CarFollowingParams,
    desired_acceleration_scalar,
    free_road_acceleration,
    idm_acceleration_scalar,
)

STANDSTILL_MPS = 1e-3


@dataclass(frozen=True, slots=True)
class Stimulus:
    """What a driver perceives: own motion and, if a vehicle is ahead in its lane, the
    bumper-to-bumper gap and the leader's speed and acceleration (None: free road)."""

    time_s: float
    speed_mps: float
    accel_mps2: float
    gap_m: float | None = None
    lead_speed_mps: float = 0.0
    lead_accel_mps2: float = 0.0


class FollowingLaw(Protocol):
    """A driver law: realised acceleration for the step starting at `stimulus.time_s`."""

    def acceleration(self, stimulus: Stimulus, *, dt_s: float) -> float: ...

    def reset(self) -> None: ...


def _hold_at_standstill(speed_mps: float, accel: float) -> float:
    return max(accel, 0.0) if speed_mps <= STANDSTILL_MPS else accel


@dataclass
class ThesisDriverLaw:
    """True front driver: eq. 4.21 with factors `af_dis`, `af_vel`, then Step D's "reality":
    reaction delay (the stimulus is `reaction_delay_s` old), a first-order response lag
    (tau_x of eq. 4.24), a jerk limit and acceleration limits."""

    params: CarFollowingParams = field(default_factory=CarFollowingParams)
    af_dis: float = 1.0
    af_vel: float = 1.0
    reaction_delay_s: float = 0.4
    response_lag_s: float = 0.3
    jerk_max_mps3: float = 2.5
    accel_max_mps2: float = 2.5
    accel_min_mps2: float = -6.0
    _history: deque = field(default_factory=deque, init=False, repr=False)
    _accel: float | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        for name in ("af_dis", "af_vel", "response_lag_s", "jerk_max_mps3", "accel_max_mps2"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"ThesisDriverLaw.{name} must be > 0, got {getattr(self, name)}")
        if self.reaction_delay_s < 0.0 or self.accel_min_mps2 >= 0.0:
            raise ValueError("ThesisDriverLaw: reaction_delay_s must be >= 0, accel_min_mps2 < 0")

    def reset(self) -> None:
        self._history.clear()
        self._accel = None

    def commanded(self, stimulus: Stimulus) -> float:
        """Undelayed desired acceleration of eq. 4.21 (free road: set-speed tracking)."""
        if stimulus.gap_m is None:
            a = free_road_acceleration(self.params, speed_mps=stimulus.speed_mps)
        else:
            a = desired_acceleration_scalar(
                self.params,
                speed_mps=stimulus.speed_mps,
                gap_m=stimulus.gap_m,
                relative_speed_mps=stimulus.lead_speed_mps - stimulus.speed_mps,
                lead_accel_mps2=stimulus.lead_accel_mps2,
                af_dis=self.af_dis,
                af_vel=self.af_vel,
            )
        return float(a)

    def acceleration(self, stimulus: Stimulus, *, dt_s: float) -> float:
        if self._accel is None:
            self._accel = stimulus.accel_mps2
        self._history.append((stimulus.time_s, self.commanded(stimulus)))
        # the command acting over this step: the stimulus seen a reaction delay before the
        # step's midpoint, linearly interpolated in the history
        t_seen = stimulus.time_s + 0.5 * dt_s - self.reaction_delay_s
        while len(self._history) > 2 and self._history[1][0] <= t_seen:
            self._history.popleft()
        (t0, c0), (t1, c1) = self._history[0], self._history[min(1, len(self._history) - 1)]
        if t1 > t0:
            w = min(max((t_seen - t0) / (t1 - t0), 0.0), 1.0)
            delayed = c0 + w * (c1 - c0)
        else:
            delayed = c0
        target = min(max(delayed, self.accel_min_mps2), self.accel_max_mps2)
        decay = math.exp(-dt_s / self.response_lag_s)
        lagged = target + (self._accel - target) * decay
        step = self.jerk_max_mps3 * dt_s
        a = min(max(lagged, self._accel - step), self._accel + step)
        a = _hold_at_standstill(stimulus.speed_mps, a)
        self._accel = a
        return a


@dataclass
class IdmLaw:
    """Intelligent Driver Model, eq. 4.7-4.8, with the sign of the dynamic term corrected:
    d_des = d_min + tau_h v - v v_rel / (2 sqrt(a_max b_cmf)), v_rel = v_lead - v (eq. 4.11), so
    a closing leader (v_rel < 0) enlarges the desired gap (Treiber's form)."""

    accel_max_mps2: float = 1.5
    comfortable_decel_mps2: float = 2.0
    desired_speed_mps: float = 33.0
    min_gap_m: float = 2.0
    time_headway_s: float = 1.4
    exponent: float = 4.0
    decel_limit_mps2: float = -8.0

    def __post_init__(self) -> None:
        for name in ("accel_max_mps2", "comfortable_decel_mps2", "desired_speed_mps"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"IdmLaw.{name} must be > 0, got {getattr(self, name)}")

    def reset(self) -> None:
        """IDM is memoryless."""

    def acceleration(self, stimulus: Stimulus, *, dt_s: float) -> float:
        v = max(stimulus.speed_mps, 0.0)
        free = 1.0 - (v / self.desired_speed_mps) ** self.exponent
        if stimulus.gap_m is None:
            a = self.accel_max_mps2 * free
        else:
            a = idm_acceleration_scalar(
                speed_mps=v, gap_m=stimulus.gap_m, relative_speed_mps=stimulus.lead_speed_mps - v,
                accel_max_mps2=self.accel_max_mps2,
                comfortable_decel_mps2=self.comfortable_decel_mps2,
                desired_speed_mps=self.desired_speed_mps, min_gap_m=self.min_gap_m,
                time_headway_s=self.time_headway_s, exponent=self.exponent,
            )  # fmt: skip
        return _hold_at_standstill(stimulus.speed_mps, max(a, self.decel_limit_mps2))


@dataclass
class ConstantTimeGapAcc:
    """Simple ego ACC: a = k_gap (gap - d0 - tau_h v) + k_rel v_rel, clipped; free road tracks
    the set speed. Used to drive the ego in offline evaluations."""

    time_headway_s: float = 1.6
    standstill_gap_m: float = 5.0
    gap_gain_1ps2: float = 0.2
    relative_speed_gain_1ps: float = 0.6
    set_speed_mps: float = 33.0
    accel_max_mps2: float = 2.0
    accel_min_mps2: float = -5.0

    def reset(self) -> None:
        """Memoryless."""

    def acceleration(self, stimulus: Stimulus, *, dt_s: float) -> float:
        v = stimulus.speed_mps
        cruise = 0.4 * (self.set_speed_mps - v)
        if stimulus.gap_m is None:
            a = cruise
        else:
            gap_err = stimulus.gap_m - self.standstill_gap_m - self.time_headway_s * v
            follow = self.gap_gain_1ps2 * gap_err + self.relative_speed_gain_1ps * (
                stimulus.lead_speed_mps - v
            )
            a = min(follow, cruise)
        a = min(max(a, self.accel_min_mps2), self.accel_max_mps2)
        return _hold_at_standstill(v, a)
