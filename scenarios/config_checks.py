"""Value checks of a resolved scenario beyond the schema's types (`scenarios.config`).

The schema gives each key its type; these checks give the numbers their ranges, so a value
the plant, sensors or recording cannot use is refused with a `ScenarioError` naming the key
and the expected range before anything is built, instead of a traceback from deep inside the
run or a run that silently does something else. Ranges:

- `physics_step_s` 1e-4 .. 0.005 s (the plant's stability bound is 0.005 s; below 1e-4 s a run
  makes no visible progress);
- speeds (`initial.speed_kph`, `driver.set_speed_kph`, `driver.speed_profile`) 0 .. 250 km/h,
  the sedan's top speed;
- noise scales >= 0, `recording.decimate_3d` >= 1, `seed` >= 0, surface tolerances > 0;
- `initial.heading_error_deg` within +/- 90 deg (the car starts facing along the road);
- driver event lists: numbers, with non-negative times, durations and lengths.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from mjdrive.scenarios.scenario_error import ScenarioError

KINDS = ("drive", "model-check")
MAX_SPEED_KPH = 250.0
PHYSICS_STEP_RANGE_S = (1e-4, 0.005)


def _get(s: dict[str, Any], key: str) -> Any:
    node: Any = s
    for part in key.split("."):
        node = node[part]
    return node


def _in_range(s: dict[str, Any], key: str, low: float, high: float, what: str = "") -> None:
    value = _get(s, key)
    if not low <= value <= high:
        raise ScenarioError(
            f"scenario: '{key}' must be from {low:g} to {high:g}{what}, got {value!r}"
        )


def _at_least(s: dict[str, Any], key: str, low: float, *, strict: bool = False) -> None:
    value = _get(s, key)
    if value < low or (strict and value == low):
        raise ScenarioError(
            f"scenario: '{key}' must be {'>' if strict else '>='} {low:g}, got {value!r}"
        )


def _number_rows(s: dict[str, Any], key: str, form: str, nonnegative: tuple[int, ...]) -> None:
    """Each entry of the list `key` is a list of finite numbers, those at `nonnegative` >= 0."""
    for i, entry in enumerate(_get(s, key)):
        ok = isinstance(entry, list) and all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
            for v in entry
        )
        if not ok or any(entry[j] < 0 for j in nonnegative if j < len(entry)):
            raise ScenarioError(
                f"scenario: '{key}' entry {i + 1} must be {form} (finite numbers"
                f"{', times, durations and lengths >= 0' if nonnegative else ''}), got {entry!r}"
            )


def check_values(s: dict[str, Any]) -> None:
    """Raise ScenarioError for the first value outside its range."""
    if s["kind"] not in KINDS:
        raise ScenarioError(f"scenario: 'kind' = {s['kind']!r} is not one of {', '.join(KINDS)}")
    _at_least(s, "seed", 0)
    _in_range(s, "physics_step_s", *PHYSICS_STEP_RANGE_S, " s")
    for key in ("initial.speed_kph", "driver.set_speed_kph"):
        _in_range(s, key, 0.0, MAX_SPEED_KPH, " km/h")
    _in_range(s, "initial.heading_error_deg", -90.0, 90.0, " deg")
    _at_least(s, "initial.station_m", 0.0)
    for key in ("sensors.noise_scale", "sensors.camera_noise_scale", "metrics.settle_s"):
        _at_least(s, key, 0.0)
    _at_least(s, "recording.decimate_3d", 1)
    for key in ("road.surface_height_error_m", "road.surface_normal_error_deg"):
        _at_least(s, key, 0.0, strict=True)
    _number_rows(s, "driver.speed_profile", "[station_m, speed_kph]", (0, 1))
    for i, (_, speed) in enumerate(s["driver"]["speed_profile"]):
        if speed > MAX_SPEED_KPH:
            raise ScenarioError(
                f"scenario: 'driver.speed_profile' entry {i + 1} speed must be at most "
                f"{MAX_SPEED_KPH:g} km/h, got {speed!r}"
            )
    _number_rows(s, "driver.brake_events", "[start_s, decel_mps2, duration_s]", (0, 2))
    _number_rows(s, "driver.lane_change", "[start_station_m, target_m, length_m]", (0, 2))
    for i, (_, _, length) in enumerate(s["driver"]["lane_change"]):
        if length <= 0:
            raise ScenarioError(
                f"scenario: 'driver.lane_change' entry {i + 1} length_m must be > 0, got {length!r}"
            )


def absolute_paths(s: dict[str, Any], base: Path) -> None:
    """Make the road file and traffic trace paths given relative to `base` (the working folder
    of `--set`) absolute when they exist there, so `run.toml` reruns from any folder."""
    road = s["road"]["file"]
    if road and not Path(road).is_absolute():
        s["road"]["file"] = str((base / road).resolve())
    traffic = s["traffic"]
    if isinstance(traffic, dict) and isinstance(traffic.get("lead_trace"), str):
        traffic["lead_trace"] = _existing(traffic["lead_trace"], base)
    vehicles = traffic.get("vehicles") if isinstance(traffic, dict) else None
    for vehicle in vehicles if isinstance(vehicles, list) else []:
        if isinstance(vehicle, dict) and isinstance(vehicle.get("trace"), str):
            vehicle["trace"] = _existing(vehicle["trace"], base)


def _existing(text: str, base: Path) -> str:
    path = Path(text)
    if text and not path.is_absolute() and (base / path).is_file():
        return str((base / path).resolve())
    return text
