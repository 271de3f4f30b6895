"""The whole-window fuel bound (scenarios/studies/fuel_bound.py) on the acc-pareto windows.

For every window, the reference family's default setting is run again from its resolved
scenario (the campaign table's `scenario_toml`, so exactly the run of the front) and the bound
is solved against its trace: the fuel any ACC with this fuel model, the LQ's RMS gap error and
the whole window known could save. The runs go to the campaign engine's Dask cluster
(`scenarios.sweep.engine.open_client`). A window whose bound cannot be solved (the run does
not follow a front vehicle throughout) is reported with its reason, never dropped silently.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass

import numpy as np

from mjdrive.scenarios.studies.acc_pareto import CONTROLLER_AXIS, WINDOW_AXIS, window_ids


@dataclass(frozen=True)
class WindowBound:
    window: str  # its id (acc_pareto.window_ids)
    reference_fuel_g: float  # model fuel of the LQ run
    optimum_fuel_g: float
    status: str  # the solver's, or the reason there is no bound

    @property
    def saving_pct(self) -> float:
        return 100.0 * (self.reference_fuel_g - self.optimum_fuel_g) / self.reference_fuel_g


def window_bound(window: str, scenario_toml: str) -> WindowBound:
    """Run one window's reference scenario and solve its bound (a Dask task)."""
    from mjdrive.scenarios.runner import ScenarioRun
    from mjdrive.scenarios.studies.fuel_bound import trace_fuel_bound

    try:
        run = ScenarioRun(tomllib.loads(scenario_toml))
        result = run.run()
        acc = run.longitudinal.acc
        bound = trace_fuel_bound(result.trace, fuel_model=acc.fuel_model, config=acc.config)
    except (ValueError, RuntimeError) as exc:
        return WindowBound(window, math.nan, math.nan, f"{type(exc).__name__}: {exc}")
    return WindowBound(window, bound.reference_fuel_g, bound.optimum_fuel_g,
                       bound.solver_status)  # fmt: skip


def reference_scenarios(
    table, label: str, windows, window_keys: tuple[str, ...] = (WINDOW_AXIS,)
) -> list[tuple[str, str]]:
    """(window id, resolved scenario TOML) of `label`'s runs on `windows`."""
    labels = table.column(CONTROLLER_AXIS).to_pylist()
    ids = window_ids(table, window_keys)
    tomls = table.column("scenario_toml").to_pylist()
    chosen = {w: t for lab, w, t in zip(labels, ids, tomls, strict=True) if lab == label}
    missing = [w for w in windows if w not in chosen]
    if missing:
        raise ValueError(f"acc_pareto_bound: no '{label}' run for windows {missing}")
    return [(w, chosen[w]) for w in windows]


def window_bounds(
    table,
    label: str,
    windows,
    window_keys: tuple[str, ...] = (WINDOW_AXIS,),
    *,
    workers: int | None = None,
) -> list[WindowBound]:
    """The bound of every window, against `label`'s runs, on the embedded Dask cluster."""
    from mjdrive.scenarios.sweep.engine import open_client

    jobs = reference_scenarios(table, label, windows, window_keys)
    with open_client(workers=workers, scheduler=None) as client:
        futures = [client.submit(window_bound, w, t, pure=False) for w, t in jobs]
        return list(client.gather(futures))


def pooled_bound_pct(bounds: list[WindowBound]) -> tuple[float, int]:
    """The pooled bound (saved model fuel over reference model fuel, in %) over the windows
    that have one, and how many those are."""
    ok = [b for b in bounds if math.isfinite(b.optimum_fuel_g)]
    if not ok:
        return math.nan, 0
    ref = np.sum([b.reference_fuel_g for b in ok])
    opt = np.sum([b.optimum_fuel_g for b in ok])
    return float(100.0 * (ref - opt) / ref), len(ok)
