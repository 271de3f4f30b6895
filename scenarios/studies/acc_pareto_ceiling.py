"""The ceiling on the acc-pareto windows: the DP bound (scenarios/studies/fuel_bound_dp.py) with
the gear free and the plant-consistent fuel model, against the LQ default's run of each window.

Per window (a Dask task on the campaign engine's cluster, `scenarios.sweep.engine.open_client`,
as `acc_pareto_bound` does): the LQ default's resolved scenario is run again, its trace
resampled to Ts = 0.2 s, and the DP solved for every multiplier of `fuel_bound_dp.LAMBDAS`.
Kept per window: each multiplier's dual value (so the bound can be pooled at any gap error),
the reference's model and plant fuel (the model's check against the plant), and the optimum's
braking onsets against the LQ's. The pooled bound at a gap error g is

    max over lambda of  sum_w V_w(lambda) - lambda W T g^2     (W windows of T seconds)

below the fuel of any set of paths whose pooled RMS gap error is g (the fronts' measure), so
it is the ceiling for the saving at g* of any controller with this model and these limits.
"""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from mjdrive.control.acc_evaluation import braking_lead_s, braking_onsets
from mjdrive.scenarios.studies.acc_pareto import ONSET_FROM_S, WINDOW_AXIS
from mjdrive.scenarios.studies.acc_pareto_bound import reference_scenarios
from mjdrive.scenarios.studies.fuel_bound import LIFT_OFF_MPS2
from mjdrive.scenarios.trace import Trace


@dataclass(frozen=True)
class WindowCeiling:
    """One window's DP bound (model fuel, g) against its LQ run; nan fields and `status` say
    why where there is none."""

    window: str
    status: str  # "solved" or the reason
    multipliers: tuple[float, ...]
    values_g: tuple[float, ...]  # the DP's value per multiplier
    duration_s: float
    reference_model_g: float  # plant-consistent model along the LQ run (0.2 s, its gears)
    reference_free_gear_g: float  # ... the cheapest gear at each step
    reference_plant_g: float  # the plant's own fuel (its engine map), same run
    reference_model_full_rate_g: float  # the model along the run's truth at the plant rate
    reference_gap_rms_m: float
    optimum_g: float  # the per-window bound (at the window's own LQ gap error)
    path_fuel_g: float  # the rolled-out optimal path at the best multiplier
    path_gap_rms_m: float
    band_margin_speed_mps: float
    band_margin_gap_m: float
    gear_changes: int  # of the optimal path
    reference_onsets_s: tuple[float, ...]  # braking onsets of the LQ's acceleration (0.2 s)
    optimum_onsets_s: tuple[float, ...]  # ... of the optimal path
    # lift-off onsets (the same rule at LIFT_OFF_MPS2: the deceleration starts, by coasting or
    # braking); empty in files written before they were added
    reference_liftoffs_s: tuple[float, ...] = ()
    optimum_liftoffs_s: tuple[float, ...] = ()

    @property
    def saving_pct(self) -> float:
        return 100.0 * (self.reference_model_g - self.optimum_g) / self.reference_model_g


def _resampled(trace: Trace, ts: float):
    t = trace.time_s
    grid = np.arange(t[0], t[-1] + 1e-9, ts)
    gears = trace.column("truth/gear")
    valid = np.flatnonzero(gears >= 1)
    if valid.size == 0:
        raise ValueError("the run never engaged a gear")
    gears = np.where(gears >= 1, gears, gears[valid[0]])
    gear = gears[np.searchsorted(t, grid).clip(0, t.size - 1)].astype(int)

    def column(name: str) -> np.ndarray:
        return np.interp(grid, t, trace.column(name))

    return (grid - grid[0], column("truth/speed_kph") / 3.6, column("traffic/front_gap_m"),
            column("traffic/front_speed_mps"), gear)  # fmt: skip


def trace_ceiling(window: str, trace: Trace, acc, plant_fuel_g: float, grid=None) -> WindowCeiling:
    """The DP bound of one finished LQ run (`acc`: the run's own `Acc`, for its config, params
    and engine map)."""
    from mjdrive.control.fuel_model_plant import PlantFuelModel
    from mjdrive.scenarios.studies.fuel_bound_dp import fuel_bound_dp
    from mjdrive.scenarios.studies.fuel_fit import trace_fuel_check

    cfg, ts = acc.config, acc.config.nmpc.sample_time_s
    model = PlantFuelModel.from_params(acc.params, acc.nmpc.engine_map)
    time_s, speed, gap, lead, gear = _resampled(trace, ts)
    bound = fuel_bound_dp(speed_mps=speed, gap_m=gap, lead_speed_mps=lead, gear=gear,
                          fuel_model=model, engine_map=acc.nmpc.engine_map, gap=cfg.gap,
                          limits=cfg.limits, gear_config=cfg.gear, sample_time_s=ts,
                          **({"grid": grid} if grid is not None else {}))  # fmt: skip
    check = trace_fuel_check(trace, plant_model=model, thesis_model=acc.fuel_model)
    best = bound.best
    ref_accel = np.diff(speed) / ts
    ref_on = braking_onsets(time_s[:-1], ref_accel)
    opt_on = braking_onsets(time_s[:-1], best.accel_mps2)
    return WindowCeiling(
        window=window, status="solved",
        multipliers=tuple(s.multiplier for s in bound.solutions),
        values_g=tuple(s.value_g for s in bound.solutions),
        duration_s=float(time_s[-1]),
        reference_model_g=bound.reference_fuel_g,
        reference_free_gear_g=bound.reference_free_gear_fuel_g,
        reference_plant_g=float(plant_fuel_g),
        reference_model_full_rate_g=check.plant_model_g,
        reference_gap_rms_m=bound.reference_gap_rms_m,
        optimum_g=bound.optimum_fuel_g,
        path_fuel_g=best.fuel_g,
        path_gap_rms_m=float(np.sqrt(best.gap_sq_sum_m2s / time_s[-1])),
        band_margin_speed_mps=best.band_margin_speed_mps,
        band_margin_gap_m=best.band_margin_gap_m,
        gear_changes=int(np.sum(np.diff(best.gears) != 0)),
        reference_onsets_s=ref_on, optimum_onsets_s=opt_on,
        reference_liftoffs_s=braking_onsets(time_s[:-1], ref_accel, LIFT_OFF_MPS2),
        optimum_liftoffs_s=braking_onsets(time_s[:-1], best.accel_mps2, LIFT_OFF_MPS2),
    )  # fmt: skip


def window_ceiling(window: str, scenario_toml: str) -> WindowCeiling:
    """Run one window's reference scenario and solve its DP bound (a Dask task)."""
    from mjdrive.scenarios.metrics import compute_metrics
    from mjdrive.scenarios.runner import ScenarioRun

    try:
        run = ScenarioRun(tomllib.loads(scenario_toml))
        result = run.run()
        plant = compute_metrics(result.trace, result.scenario, completed=result.completed,
                                wall_time_s=result.wall_time_s,
                                simulated_s=result.simulated_s)["fuel_g"]  # fmt: skip
        return trace_ceiling(window, result.trace, run.longitudinal.acc, plant)
    except (ValueError, RuntimeError) as exc:
        nan = math.nan
        return WindowCeiling(window, f"{type(exc).__name__}: {exc}", (), (), nan, nan, nan, nan,
                             nan, nan, nan, nan, nan, nan, nan, 0, (), ())  # fmt: skip


def window_ceilings(table, label: str, windows, window_keys=(WINDOW_AXIS,), *,
                    workers: int | None = None, save_to: Path | None = None,
                    ) -> list[WindowCeiling]:  # fmt: skip
    """Every window's ceiling against `label`'s runs, on the embedded Dask cluster, in window
    order; with `save_to`, the finished ones are written there as they come in."""
    from dask.distributed import as_completed

    from mjdrive.scenarios.sweep.engine import open_client

    jobs = reference_scenarios(table, label, windows, window_keys)
    done: dict[str, WindowCeiling] = {}
    with open_client(workers=workers, scheduler=None) as client:
        futures = [client.submit(window_ceiling, w, t, pure=False) for w, t in jobs]
        for future in as_completed(futures):
            result = future.result()
            done[result.window] = result
            if save_to is not None:
                save([done[w] for w, _ in jobs if w in done], save_to)
    return [done[w] for w, _ in jobs]


def solved(ceilings: list[WindowCeiling]) -> list[WindowCeiling]:
    return [c for c in ceilings if c.status == "solved"]


def pooled_ceiling(ceilings: list[WindowCeiling], gap_m: float) -> tuple[float, float]:
    """(bound on the pooled model fuel, the multiplier that gives it) at pooled RMS gap error
    `gap_m` over the solved windows (all with the same multipliers)."""
    ok = solved(ceilings)
    if not ok:
        return math.nan, math.nan
    lams = np.asarray(ok[0].multipliers)
    if any(c.multipliers != ok[0].multipliers for c in ok):
        raise ValueError("pooled_ceiling: the windows were solved with different multipliers")
    values = np.sum([c.values_g for c in ok], axis=0)
    budget = sum(c.duration_s for c in ok) * gap_m**2
    dual = values - lams * budget
    best = int(np.argmax(dual))
    return float(dual[best]), float(lams[best])


def pooled_saving_pct(ceilings: list[WindowCeiling], gap_m: float | None = None) -> float:
    """The pooled ceiling in % of the LQ runs' model fuel: at pooled gap error `gap_m`, or
    (None) each window at its own LQ gap error."""
    ok = solved(ceilings)
    ref = sum(c.reference_model_g for c in ok)
    if gap_m is None:
        return 100.0 * (ref - sum(c.optimum_g for c in ok)) / ref
    return 100.0 * (ref - pooled_ceiling(ok, gap_m)[0]) / ref


def bound_braking_lead(ceilings: list[WindowCeiling], *, lift_off: bool = False
                       ) -> tuple[float, int]:  # fmt: skip
    """Median lead of the optimum's braking (or `lift_off`) onsets over the LQ's (those from
    ONSET_FROM_S into a window, matched as `braking_lead_s` does), and how many matched."""

    def onsets(c):
        if lift_off:
            return c.reference_liftoffs_s, c.optimum_liftoffs_s
        return c.reference_onsets_s, c.optimum_onsets_s

    leads = [braking_lead_s((t,), onsets(c)[1]) for c in solved(ceilings)
             for t in onsets(c)[0] if t >= ONSET_FROM_S]  # fmt: skip
    leads = [x for x in leads if math.isfinite(x)]
    return (float(np.median(leads)) if leads else math.nan), len(leads)


def save(ceilings: list[WindowCeiling], path: Path) -> None:
    path.write_text(json.dumps([asdict(c) for c in ceilings], indent=1, allow_nan=True))


def load(path: Path) -> list[WindowCeiling]:
    """Ceilings written by `save`; a malformed file raises naming it."""
    try:
        rows = json.loads(path.read_text())
        return [WindowCeiling(**{k: tuple(v) if isinstance(v, list) else v for k, v in r.items()})
                for r in rows]  # fmt: skip
    except (OSError, ValueError, TypeError) as exc:
        raise ValueError(f"{path}: expected a list of window ceilings (acc_pareto_ceiling.save): "
                         f"{exc}") from exc  # fmt: skip
