"""A deterministic multi-rate schedule on integer physics-step counts.

Every component declares a rate; its period must be a whole multiple of the physics step
(dm_control refuses a control step that is not). The runner advances the plant by the
greatest common period and runs, at each such tick, the components that are due, in a fixed
order. Integer arithmetic keeps the schedule free of floating-point drift over long runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

MAX_CYCLE_TICKS = 4096  # `due_at` tables a schedule whose pattern repeats within this many ticks


class ScheduleError(ValueError):
    """A rate does not fit the physics step."""


@dataclass(frozen=True, slots=True)
class MultiRateSchedule:
    physics_step_s: float
    period_steps: dict[str, int]  # component name -> period in physics steps
    tick_steps: int  # physics steps per schedule tick (gcd of all periods)
    # `due_at` of one whole cycle (the ticks after which every component is due again), made
    # at the first call; empty when the cycle is longer than MAX_CYCLE_TICKS
    _cycle: list[dict[str, bool]] | None = field(default=None, repr=False, compare=False)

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
        """`due` of every component at this tick, in one pass (the runner asks every tick;
        a copy of the cycle's table entry where the cycle is short)."""
        cycle = self._cycle
        if cycle is None:
            cycle = self._make_cycle()
        if cycle:
            return dict(cycle[tick % len(cycle)])
        return self._due_at(tick)

    def _due_at(self, tick: int) -> dict[str, bool]:
        phase = tick * self.tick_steps
        return {name: phase % steps == 0 for name, steps in self.period_steps.items()}

    def _make_cycle(self) -> list[dict[str, bool]]:
        period = math.lcm(*self.period_steps.values()) if self.period_steps else 1
        ticks = period // self.tick_steps  # tick_steps divides every period, so the lcm too
        cycle = [self._due_at(t) for t in range(ticks)] if ticks <= MAX_CYCLE_TICKS else []
        object.__setattr__(self, "_cycle", cycle)
        return cycle
