"""A deterministic multi-rate schedule on integer physics-step counts.

Every component declares a rate; its period must be a whole multiple of the physics step
(dm_control refuses a control step that is not). The runner advances the plant by the
greatest common period and runs, at each such tick, the components that are due, in a fixed
order. Integer arithmetic keeps the schedule free of floating-point drift over long runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


class ScheduleError(ValueError):
    """A rate does not fit the physics step."""


@dataclass(frozen=True, slots=True)
class MultiRateSchedule:
    physics_step_s: float
    period_steps: dict[str, int]  # component name -> period in physics steps
    tick_steps: int  # physics steps per schedule tick (gcd of all periods)

    @classmethod
    def build(cls, *, physics_step_s: float, rates_hz: dict[str, float]) -> MultiRateSchedule:
        periods: dict[str, int] = {}
        for name, rate in rates_hz.items():
            if rate <= 0.0:
                raise ScheduleError(f"rate of '{name}' must be > 0 Hz, got {rate}")
            steps = 1.0 / (rate * physics_step_s)
            whole = round(steps)
            if whole < 1 or abs(steps - whole) > 1e-6 * max(1.0, steps):
                raise ScheduleError(
                    f"the period of '{name}' ({1.0 / rate:g} s at {rate:g} Hz) is not a whole "
                    f"multiple of the physics step {physics_step_s:g} s"
                )
            periods[name] = whole
        tick = math.gcd(*periods.values()) if periods else 1
        return cls(physics_step_s=physics_step_s, period_steps=periods, tick_steps=tick)

    @property
    def tick_s(self) -> float:
        return self.tick_steps * self.physics_step_s

    def period_s(self, name: str) -> float:
        return self.period_steps[name] * self.physics_step_s

    def ticks_for(self, duration_s: float) -> int:
        return int(round(duration_s / self.tick_s))

    def due(self, name: str, tick: int) -> bool:
        """Is `name` due at this tick (tick 0 runs everything)?"""
        return (tick * self.tick_steps) % self.period_steps[name] == 0

    def due_at(self, tick: int) -> dict[str, bool]:
        """`due` of every component at this tick, in one pass (the runner asks every tick)."""
        phase = tick * self.tick_steps
        return {name: phase % steps == 0 for name, steps in self.period_steps.items()}
