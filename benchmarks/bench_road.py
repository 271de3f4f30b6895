"""Road benchmark: what a road costs the plant, for 1, 5, 10 and 100 km, and the tiling it replaced.

Run: `.venv/bin/python -m mjdrive.benchmarks.bench_road` (or `mjdrive bench road`). The roads
are `public-road`'s 11 km alignment (curves R = 600-2000 m, clothoids, bank ramps, grades)
repeated end to end and cut to length (`long_road`). For each length: the time (untraced) and
the peak Python allocation (tracemalloc, a second pass) of loading the road (its records,
O(length): plan-view knots every <= 50 m, profile records, the 2 m projection table) and of
building a `Plant` on it (MJCF with the wheel contact planes, compile, settle; flat in length,
since the physics never tessellates the road, `vehicle.wheel_contact`), and their sum
`road_build_s_*`; the per-call cost of placing the four planes from Python and the worst
contact height / normal error over a short drive. For reference the tiling
(`world.surface.add_road_surface`, the former contact) is built over the first 1 km with its
default tolerances. Timings on a loaded machine are noisy.
"""

from __future__ import annotations

import math
import time
import tracemalloc

import mujoco
import numpy as np
from dm_control import mjcf

from mjdrive.models.params import load_vehicle
from mjdrive.vehicle import bus
from mjdrive.vehicle.plant import InitialState, Plant
from mjdrive.vehicle.sensors import SensorConfig
from mjdrive.vehicle.wheel_contact import contact_errors
from mjdrive.world.planview import PlanView, Segment
from mjdrive.world.profiles import CubicProfile
from mjdrive.world.road import Road
from mjdrive.world.road_file import load_road
from mjdrive.world.surface import add_road_surface

LENGTHS_KM = (1, 5, 10, 100)  # 5 km: issue 15 names `road_build_s_5km`


def _repeat(profile: CubicProfile, period_m: float, rise: float, count: int) -> CubicProfile:
    """`profile` repeated `count` times every `period_m`, each copy raised by `rise` more."""
    s = np.concatenate([profile.s_m + k * period_m for k in range(count)])
    coef = np.concatenate(
        [profile.coefficients + np.array([k * rise, 0.0, 0.0, 0.0]) for k in range(count)]
    )
    return CubicProfile(s_m=s, coefficients=coef)


def long_road(length_m: float) -> Road:
    """`public-road` repeated until `length_m` and cut there (a chained plan view; the
    elevation continues from each copy's end height, the bank starts and ends at zero)."""
    base = load_road("public-road")
    period = base.length_m
    count = int(math.ceil(length_m / period))
    segments, s = [], 0.0
    for _ in range(count):
        for seg in base.plan_view.segments:
            if s >= length_m - 1e-9:
                break
            take = min(seg.length_m, length_m - s)
            k1 = (
                seg.curvature_start_1pm
                + (seg.curvature_end_1pm - seg.curvature_start_1pm) * take / seg.length_m
            )
            segments.append(Segment(seg.kind, take, seg.curvature_start_1pm, k1))
            s += take
    rise = float(base.elevation.evaluate(period) - base.elevation.evaluate(0.0))
    return Road(
        name=f"public-road-x{count}-{length_m / 1000:.0f}km",
        plan_view=PlanView(segments),
        elevation=_repeat(base.elevation, period, rise, count),
        superelevation=_repeat(base.superelevation, period, 0.0, count),
        lane_count=base.lane_count,
        lane_width_m=base.lane_width_m,
        right_edge_t_m=base.right_edge_t_m,
        shoulder_m=base.shoulder_m,
    )


def _plant(road: Road) -> Plant:
    return Plant(
        road=road,
        params=load_vehicle("sedan"),
        initial=InitialState(
            station_m=100.0, lateral_offset_m=road.lane_center_t_m(1), speed_mps=30.0
        ),
        sensors=SensorConfig.default(),
        rng=np.random.default_rng(0),
    )


def _build(length_m: float) -> tuple[Plant, dict[str, float]]:
    """The plant and, separately for loading the road (its records: plan-view knots, profiles,
    the 2 m projection table) and building the plant on it, wall seconds (an untraced pass)
    and peak MB allocated (a second pass under tracemalloc, which slows allocation)."""
    out = {}
    t0 = time.perf_counter()
    road = long_road(length_m)
    out["load_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    plant = _plant(road)
    out["plant_s"] = time.perf_counter() - t0
    tracemalloc.start()
    road = long_road(length_m)
    out["load_peak_mb"] = tracemalloc.get_traced_memory()[1] / 1e6
    tracemalloc.reset_peak()
    _plant(road)
    out["plant_peak_mb"] = tracemalloc.get_traced_memory()[1] / 1e6
    tracemalloc.stop()
    return plant, out


def _placement_us(plant: Plant, calls: int = 2000) -> float:
    """Wall time of one placement of the four planes (kinematics + foot points), best of 3."""
    best = math.inf
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(calls):
            plant.contacts.place()
        best = min(best, (time.perf_counter() - t0) / calls * 1e6)
    return best


def bench_road(lengths_km: tuple[int, ...] = LENGTHS_KM, drive_steps: int = 500) -> dict:
    """Flat numeric results (seconds, MB, microseconds, metres, degrees)."""
    out: dict[str, float] = {}
    for km in lengths_km:
        plant, cost = _build(1000.0 * km)
        out[f"road_build_s_{km}km"] = cost["load_s"] + cost["plant_s"]
        out[f"road_load_s_{km}km"] = cost["load_s"]
        out[f"road_plant_build_s_{km}km"] = cost["plant_s"]
        out[f"road_load_peak_mb_{km}km"] = cost["load_peak_mb"]
        out[f"road_plant_build_peak_mb_{km}km"] = cost["plant_peak_mb"]
        out[f"road_model_geoms_{km}km"] = float(plant.model.ngeom)
    worst = np.zeros(3)
    for _ in range(drive_steps):
        plant.step(bus.DriverCommand(road_wheel_angle_rad=0.0, throttle=0.25))
        e = contact_errors(plant.model, plant.data, plant.road, plant.index)
        worst = np.maximum(worst, e.max(axis=0, initial=0.0))
    out["road_contact_height_error_m"] = float(worst[1])
    out["road_contact_normal_error_deg"] = math.degrees(worst[2])
    out["road_contact_native"] = float(plant.contacts.native)
    out["road_contact_place_us"] = _placement_us(plant)
    # the former contact: the convex tiling of the first kilometre
    root = mjcf.RootElement()
    t0 = time.perf_counter()
    info = add_road_surface(root, load_road("public-road"), s_range=(0.0, 1000.0))
    model = mjcf.Physics.from_mjcf_model(root).model.ptr
    out["road_tiles_build_s_1km"] = time.perf_counter() - t0
    out["road_tiles_pieces_1km"] = float(info.piece_count)
    out["road_tiles_model_geoms_1km"] = float(model.ngeom)
    mujoco.MjData(model)
    return out


if __name__ == "__main__":
    for key, value in bench_road().items():
        print(f"{key:36s} {value:.6g}")
