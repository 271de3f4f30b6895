"""Issue 20 rows for `mjdrive reproduce`: the tires on the analytic road, the speedway.

Every "ours" is computed here. `xodr-speedway` (data/roads/speedway.xodr: 2 km, 60 deg banked
turns of R = 125 m, 107 m clothoids) runs with the dual UKF and the RHSC at its neutral speed;
during the run the contact surface each tire touches is compared with the analytic road at
MuJoCo's contact points after every plant step (10 ms: `vehicle.wheel_contact.contact_errors`)
and the steps where a wheel touches two surfaces at once (a seam) or none (in the air) are
counted. The physics model of a 1 km and of a 100 km road
(`benchmarks.bench_road.long_road`) are compared by size. Targets from issue 20. `quick`
drives the speedway's first turn only (25 s).
"""

from __future__ import annotations

import math

import numpy as np

from mjdrive.scenarios.studies.reproduce import ResultRow

CASE = "road contact (issue 20)"
HEIGHT_BOUND_M = 1e-4
NORMAL_BOUND_DEG = 0.005
NEUTRAL_SPEED_KPH = 166.0
SPEED_BAND_KPH = 3.0
OFFSET_BOUND_M = 1.0  # the 1.8 m wide car stays inside the 4 m lane


def _speedway_run(quick: bool) -> dict[str, float]:
    """Run `xodr-speedway` in memory with the contact checks hooked after each plant step."""
    from mjdrive.scenarios.config import resolve_scenario
    from mjdrive.scenarios.outputs import run_metrics
    from mjdrive.scenarios.runner import ScenarioRun
    from mjdrive.vehicle.wheel_contact import contact_errors

    scenario = resolve_scenario("xodr-speedway", ["duration_s=25"] if quick else [])
    run = ScenarioRun(scenario)
    plant = run.plant
    worst = np.zeros(2)
    events = np.zeros(2)  # steps with a wheel on two or more surfaces (a seam), or on none
    step = plant.step

    def checked_step(command, n_steps: int = 1) -> None:
        step(command, n_steps)
        e = contact_errors(plant.model, plant.data, plant.road, plant.index)
        if e.size:
            worst[:] = np.maximum(worst, e[:, 1:].max(axis=0))
        count = np.bincount(e[:, 0].astype(int), minlength=4)
        events[:] += (np.any(count > 1), np.any(count == 0))

    plant.step = checked_step
    result = run.run()
    metrics = run_metrics(result)
    station = result.trace.column("truth/station_m")
    return {
        **metrics,
        "height_error_m": float(worst[0]),
        "normal_error_deg": math.degrees(worst[1]),
        "seam_events": float(events[0]),
        "airborne_steps": float(events[1]),
        "distance_m": float(station[-1] - station[0]),
        "failures": float(plant.contacts.failures),
        "inflations": float(getattr(run.estimator, "covariance_inflations", math.nan)),
        "reinitialisations": float(getattr(run.estimator, "reinitialisations", math.nan)),
    }


def _model_sizes() -> tuple[tuple[int, int], tuple[int, int]]:
    from mjdrive.benchmarks.bench_road import long_road
    from mjdrive.models.params import load_vehicle
    from mjdrive.vehicle.plant import InitialState, Plant
    from mjdrive.vehicle.sensors import SensorConfig

    sizes = []
    for length in (1000.0, 100_000.0):
        road = long_road(length)
        plant = Plant(
            road=road,
            params=load_vehicle("sedan"),
            initial=InitialState(station_m=100.0, lateral_offset_m=road.lane_center_t_m(1)),
            sensors=SensorConfig.default(),
            rng=np.random.default_rng(0),
        )
        sizes.append((plant.model.ngeom, plant.model.nmeshvert))
    return sizes[0], sizes[1]


def reproduction_rows(quick: bool) -> list[ResultRow]:
    r = _speedway_run(quick)
    run = "xodr-speedway" + (" (first turn, 25 s)" if quick else " (one lap, 41 s)")
    small, large = _model_sizes()
    return [
        ResultRow(
            case=CASE,
            quantity=f"contact height error at the tire contact points, {run}",
            thesis="-",
            ours=f"{r['height_error_m']:.2e} m",
            target=f"<= {HEIGHT_BOUND_M:.0e} m",
            met=r["height_error_m"] <= HEIGHT_BOUND_M,
        ),
        ResultRow(
            case=CASE,
            quantity=f"contact normal error at the tire contact points, {run}",
            thesis="-",
            ours=f"{r['normal_error_deg']:.2e} deg",
            target=f"<= {NORMAL_BOUND_DEG} deg",
            met=r["normal_error_deg"] <= NORMAL_BOUND_DEG,
        ),
        ResultRow(
            case=CASE,
            quantity=f"10 ms steps with a wheel on two surfaces at once (seams), {run}",
            thesis="-",
            ours=f"{r['seam_events']:.0f} (foot-point failures {r['failures']:.0f}; steps with "
            f"a wheel in the air {r['airborne_steps']:.0f})",
            target="0",
            met=r["seam_events"] == 0 and r["failures"] == 0,
        ),
        ResultRow(
            case=CASE,
            quantity=f"{run}: completed, distance, mean speed (dual UKF + RHSC)",
            thesis="-",
            ours=f"{'yes' if r['run_completed'] else 'no'}, {r['distance_m']:.0f} m, "
            f"{r['speed_mean_kph']:.1f} km/h",
            target=f"completed, {NEUTRAL_SPEED_KPH:.0f} +- {SPEED_BAND_KPH:.0f} km/h",
            met=bool(r["run_completed"])
            and abs(r["speed_mean_kph"] - NEUTRAL_SPEED_KPH) <= SPEED_BAND_KPH,
        ),
        ResultRow(
            case=CASE,
            quantity=f"{run}: max |lane offset| (RHSC)",
            thesis="-",
            ours=f"{r['offset_max_abs_m']:.2f} m (rms {r['offset_rms_m']:.2f} m)",
            target=f"<= {OFFSET_BOUND_M} m",
            met=r["offset_max_abs_m"] <= OFFSET_BOUND_M,
        ),
        ResultRow(
            case=CASE,
            quantity=f"{run}: bank estimate error rms (dual UKF)",
            thesis="-",
            ours=f"{r['bank_err_rms_deg']:.2f} deg",
            target="reported",
            met=None,
        ),
        ResultRow(
            case=CASE,
            quantity=f"{run}: innovation gate, filter steps with the covariance inflated for a "
            "fast real change (bank ramps) / filter restarts",
            thesis="-",
            ours=f"{r['inflations']:.0f} / {r['reinitialisations']:.0f}",
            target="reported",
            met=None,
        ),
        ResultRow(
            case=CASE,
            quantity="physics model of a 1 km vs a 100 km road (geoms, mesh vertices)",
            thesis="-",
            ours=f"{small} vs {large}",
            target="equal (no road tessellation)",
            met=small == large,
        ),
    ]
