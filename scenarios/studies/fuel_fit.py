"""How well do the ACC's fuel models match the plant? (issue 19, point 1)

Two checks of a controller fuel model against the plant:
- on the map (`fit_plant_fuel` reports it): relative error over the ACC's operating grid;
- on a run: the model evaluated along the run's true speed, acceleration and gear, integrated,
  against the plant's own fuel (`truth/fuel_rate_gps`, from `models.engine_map` at the plant's
  engine speed and torque). This one also carries what the map check cannot: the converter,
  the inertias, the low-level controller's throttle/brake split.
It reads the truth of a finished run, so it is an evaluation, never a controller.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mjdrive.control.fuel_model import FuelModel
from mjdrive.control.fuel_model_plant import PlantFuelModel
from mjdrive.scenarios.trace import Trace


@dataclass(frozen=True, slots=True)
class TraceFuelCheck:
    """Integrated fuel of the run (plant) and of each model along it."""

    plant_g: float
    plant_model_g: float  # PlantFuelModel
    thesis_model_g: float  # the five-term eq. 5.4 fit with its floor, as the thesis NMPC sees it

    @property
    def plant_model_error_pct(self) -> float:
        return 100.0 * (self.plant_model_g - self.plant_g) / self.plant_g

    @property
    def thesis_model_error_pct(self) -> float:
        return 100.0 * (self.thesis_model_g - self.plant_g) / self.plant_g


def trace_fuel_check(
    trace: Trace, *, plant_model: PlantFuelModel, thesis_model: FuelModel
) -> TraceFuelCheck:
    """Both models along the run's truth (trapezoidal integrals over the trace's time)."""
    t = trace.time_s
    speed = trace.column("truth/speed_kph") / 3.6
    accel = trace.column("truth/ax_mps2")
    gears = trace.column("truth/gear")
    ok = (gears >= 1) & np.isfinite(speed) & np.isfinite(accel)
    if not np.any(ok):
        raise ValueError("trace_fuel_check: the run never engaged a gear")
    t, speed, accel, gears = t[ok], speed[ok], accel[ok], gears[ok].astype(int)
    plant = trace.column("truth/fuel_rate_gps")[ok]
    model = np.empty_like(speed)
    thesis = np.empty_like(speed)
    for g in np.unique(gears):
        k = gears == g
        model[k] = plant_model.rate_gps(speed[k], accel[k], int(g))
        thesis[k] = thesis_model.rate_gps(speed[k], accel[k], int(g))
    return TraceFuelCheck(
        plant_g=float(np.trapezoid(plant, t)),
        plant_model_g=float(np.trapezoid(model, t)),
        thesis_model_g=float(np.trapezoid(thesis, t)),
    )
