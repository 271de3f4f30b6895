"""What a scenario's run is built on, before any component: its road (TOML or OpenDRIVE, parsed
once per process), the ego's lane, the stations a run can reach (only those become MuJoCo
surface with `road.contact = "tiles"`), the plant's surface options, the vehicle parameters
(plant and nominal, each an explicit perturbation of the file), the speed profile from an
OpenDRIVE route's speed records, and the sensor configuration."""

from __future__ import annotations

import math
from typing import Any

from mjdrive.models.params import VehicleParams, load_vehicle
from mjdrive.scenarios.config import ScenarioError
from mjdrive.scenarios.driver import KPH
from mjdrive.vehicle.camera import LaneGeometry
from mjdrive.world.road_cache import cached_road


def ego_lane(road, lane: int, station_m: float = 0.0) -> LaneGeometry:
    """The ego's lane (TOML roads: 0 = rightmost, as in right-hand traffic; OpenDRIVE roads:
    the route's ego lane, chosen when the route was built, followed along the road)."""
    if road.lanes is not None:
        centre, width, _, _ = road.lanes.ego(station_m)
        return LaneGeometry(centre_offset_m=centre, width_m=width, lanes=road.lanes)
    if not 0 <= lane < road.lane_count:
        raise ScenarioError(
            f"scenario: 'road.lane' = {lane} does not exist; "
            f"the road has lanes 0..{road.lane_count - 1}"
        )
    return LaneGeometry(centre_offset_m=road.lane_center_t_m(lane), width_m=road.lane_width_m)


def reachable_stations(scenario: dict[str, Any], road) -> tuple[float, float]:
    """The stations a run can reach: its start to start + duration x a speed bound (the larger
    of the initial, set and profile speeds, plus 30 %), with margins; only these are built as
    MuJoCo surface, which keeps long roads cheap for short runs."""
    driver = scenario["driver"]
    profile = [row[1] for row in driver["speed_profile"]]
    speed = max([scenario["initial"]["speed_kph"], driver["set_speed_kph"], *profile]) * KPH
    start = scenario["initial"]["station_m"]
    end = start + 1.3 * speed * scenario["duration_s"] + 100.0
    return max(0.0, start - 30.0), min(road.length_m, end)


def surface_options(scenario: dict[str, Any], road) -> dict[str, Any]:
    """`Plant` surface options: the contact kind; the tiling's tolerances and the stations
    it covers apply to `road.contact = "tiles"` only (planes cost the same on any road)."""
    spec = scenario["road"]
    if spec["contact"] == "planes":
        return {"contact": "planes"}
    return {
        "contact": "tiles",
        "s_range": reachable_stations(scenario, road),
        "max_height_error_m": spec["surface_height_error_m"],
        "max_normal_error_rad": math.radians(spec["surface_normal_error_deg"]),
    }


def build_params(scenario: dict[str, Any]) -> tuple[VehicleParams, VehicleParams]:
    """(plant parameters, nominal parameters): each an explicit perturbation of the file."""
    base = load_vehicle(scenario["vehicle"]["name"])
    plant = base.with_overrides(scenario["vehicle"]["plant_overrides"])
    nominal = base.with_overrides(scenario["vehicle"]["nominal_overrides"])
    return plant, nominal


def load_scenario_road(scenario: dict[str, Any]):
    """The scenario's road: a TOML road from the cache, or an OpenDRIVE file with its route."""
    spec = scenario["road"]
    path = spec["file"] or spec["name"]
    if not str(path).endswith(".xodr"):
        if spec["route"] or spec["start_road"] or spec["goal_road"]:
            raise ScenarioError(
                "scenario: 'road.route', 'road.start_road' and 'road.goal_road' need an "
                f"OpenDRIVE road.file (.xodr), got '{path}'"
            )
        return cached_road(path)  # parsed once per process (sweep workers)
    from mjdrive.world.opendrive import load_opendrive

    return load_opendrive(
        path,
        route=[str(r) for r in spec["route"]] or None,
        lane=spec["lane"] or None,
        start_road=spec["start_road"] or None,
        goal_road=spec["goal_road"] or None,
    )


def road_speed_profile(road) -> list[list[float]]:
    """`driver.speed_profile` rows [station_m, speed_kph] from the route's road type speed
    records: a lower limit is reached 50 m before its record, a higher one 50 m after."""
    rows: list[list[float]] = []
    for station, speed in road.lanes.speed_records():
        kph = speed / KPH
        if rows and kph < rows[-1][1]:
            rows.append([max(station - 50.0, rows[-1][0]), rows[-1][1]])
            rows.append([station, kph])
        elif rows:
            rows.append([station, rows[-1][1]])
            rows.append([station + 50.0, kph])
        else:
            rows.append([station, kph])
    return rows


def sensor_config(scenario: dict[str, Any]):
    """The sensors' configuration: the defaults with `sensors.noise_scale` and `.overrides`."""
    from mjdrive.vehicle.sensors import SensorConfig

    config = SensorConfig.default().scaled_noise(scenario["sensors"]["noise_scale"])
    if scenario["sensors"]["overrides"]:
        try:
            config = config.with_overrides(scenario["sensors"]["overrides"])
        except (ValueError, TypeError) as exc:
            raise ScenarioError(f"scenario: 'sensors.overrides': {exc}") from exc
    return config
