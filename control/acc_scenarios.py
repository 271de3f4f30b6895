"""The thesis's three basic ACC scenarios (Tables 5.1-5.3) for the point-mass bench.

Readings of the tables (docs/acc.md): d_des(80 km/h) = 42 m (Tables 5.1-5.2).
1. Following an 80 km/h vehicle at 42 m; it cuts out and the ego meets another 80 km/h vehicle
   at 59 m (distance error +17 m). Set speed 100 km/h.
2. Following at 42 m (error 0); the front vehicle accelerates at 1 m/s^2 and keeps its speed,
   then brakes at -2 m/s^2 and keeps its speed. Set speed 100 km/h.
3. Set speed and ego 80 km/h; a slow 70 km/h vehicle cuts in at 50 m. (Table 5.3's "18 m error"
   does not match the 42 m policy; the gap and speeds are kept, the error follows from them.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mjdrive.control.acc_sim import AccScenario, LeadEvent

KPH = 1.0 / 3.6


@dataclass(frozen=True, slots=True)
class BasicScenario:
    scenario: AccScenario
    set_speed_mps: float


def basic_scenario(number: int, *, duration_s: float = 40.0) -> BasicScenario:
    """Table 5.<number> as an `AccScenario` plus its set speed."""
    v80 = 80.0 * KPH
    if number == 1:
        t = np.array([0.0, 1000.0])
        sc = AccScenario(
            lead_time_s=t,
            lead_speed_mps=np.full(2, v80),
            initial_speed_mps=v80,
            initial_gap_m=42.0,
            duration_s=duration_s,
            events=(LeadEvent(2.0, None), LeadEvent(2.4, 59.0)),
        )
        return BasicScenario(sc, 100.0 * KPH)
    if number == 2:
        t = np.array([0.0, 3.0, 7.0, 16.0, 20.0, 1000.0])
        v = v80 + np.array([0.0, 0.0, 4.0, 4.0, -4.0, -4.0])
        sc = AccScenario(
            lead_time_s=t,
            lead_speed_mps=v,
            initial_speed_mps=v80,
            initial_gap_m=42.0,
            duration_s=duration_s,
        )
        return BasicScenario(sc, 100.0 * KPH)
    if number == 3:
        t = np.array([0.0, 1000.0])
        sc = AccScenario(
            lead_time_s=t,
            lead_speed_mps=np.full(2, 70.0 * KPH),
            initial_speed_mps=v80,
            initial_gap_m=None,
            duration_s=duration_s,
            events=(LeadEvent(1.0, 50.0),),
        )
        return BasicScenario(sc, v80)
    raise ValueError(f"basic_scenario: number must be 1, 2 or 3 (Tables 5.1-5.3), got {number}")
