"""Scenario files: TOML with a fixed schema, strict validation and `--set key=value` overrides.

A scenario is the default scenario (`DEFAULTS`) overlaid with a file and then with overrides.
Every key a user writes must exist in the defaults, with a value of the same type; a misspelt
key gets a suggestion. The resolved scenario is written next to each run as `run.toml`.
Speeds in scenario files are in km/h and angles in degrees (the user-facing edge); they are
converted to SI when the runner reads them.
"""

from __future__ import annotations

import copy
import difflib
import tomllib
from pathlib import Path
from typing import Any

from mjdrive.scenarios.component_specs import is_import_path, spec_problem
from mjdrive.scenarios.scenario_error import ScenarioError

BUILTIN_DIR = Path(__file__).resolve().parent / "builtin"


# The complete schema: every key a scenario may set, with its default value and type.
DEFAULTS: dict[str, Any] = {
    "name": "",
    "kind": "drive",  # "drive" (closed-loop run) or "model-check" (scenarios/model_check.py)
    "description": "",
    "duration_s": 60.0,
    "seed": 0,
    "physics_step_s": 0.002,
    "road": {
        "name": "flat-straight",
        "file": "",
        "lane": 0,  # TOML roads: 0 = rightmost; .xodr: OpenDRIVE id (-1), 0 = nearest driving
        "contact": "planes",  # "planes" (analytic road under each wheel) or "tiles" (mesh)
        "route": [],  # .xodr networks: road ids in driving order (docs/roads.md)
        "start_road": "",  # ... or a start road (with road.lane) and a goal road
        "goal_road": "",
        "surface_height_error_m": 0.002,
        "surface_normal_error_deg": 0.05,
    },
    "vehicle": {"name": "sedan", "plant_overrides": {}, "nominal_overrides": {}},
    "initial": {
        "station_m": 50.0,
        "lateral_offset_m": 0.0,
        "heading_error_deg": 0.0,
        "speed_kph": 100.0,
    },
    # faults: [{kind, channel, start_s, duration_s, ...}, ...] (vehicle/faults.py, docs/faults.md)
    # radar_tracked_at_start: the run starts mid-drive, so the radar tracks of its first sample
    # are taken as confirmed (estimation/radar_gate.py); false to study track acquisition
    "sensors": {
        "noise_scale": 1.0,
        "overrides": {},
        "camera_noise_scale": 1.0,
        "faults": [],
        "radar_tracked_at_start": True,
    },
    "rates": {
        "sensor_hz": 100.0,
        "camera_hz": 20.0,
        "estimator_hz": 50.0,
        "lateral_hz": 10.0,
        "longitudinal_hz": 5.0,
        "radar_hz": 20.0,
        "lead_estimator_hz": 5.0,
        "record_hz": 20.0,
    },
    "stack": {
        "estimator": "none",
        "lead_estimator": "none",
        "lateral": "path-follower",
        "longitudinal": "speed",
        # a slot may name an import path "pkg.module:Factory" or a registered component
        # (scenarios/component_specs.py); its options table is passed to the factory
        "estimator_options": {},
        "lead_estimator_options": {},
        "lateral_options": {},
        "longitudinal_options": {},
        "import_dir": "",  # searched first for import paths; a file naming one sets its folder
        "provenance": {},  # written by the run: import path, package and version per slot
    },
    "driver": {
        "set_speed_kph": 100.0,
        "speed_profile": [],  # [[station_m, speed_kph], ...], overrides set_speed_kph
        "brake_events": [],  # [[start_s, decel_mps2, duration_s], ...]
        "lane_change": [],  # [[start_station_m, lateral_target_m, length_m], ...]
        "curve_lateral_accel_mps2": 3.0,  # curve speed limit sqrt(a / kappa) of the previewed road
        "set_speed_from_road": False,  # .xodr: the road type speed records set the speed
    },
    "lane_keeper": {"use_bank_estimate": True, "rhsc": {}, "lqr": {}},
    "acc": {"prediction": "car_following", "config": {}},
    "estimator": {"config": {}},  # DualUkfConfig overrides (estimation/dual_ukf_config.py)
    "traffic": {},  # free-form; validated by scenarios/traffic_runtime.py
    # run once per value of a dotted key (scenarios/comparison.py), e.g. stack.longitudinal
    "compare": {"key": "", "values": [], "labels": []},
    "metrics": {"settle_s": 5.0, "steady_start_station_m": -1.0, "steady_end_station_m": -1.0},
    "recording": {"decimate_3d": 5},
}


def _suggest(key: str, known: list[str]) -> str:
    match = difflib.get_close_matches(key, known, n=1, cutoff=0.5)
    return f"; did you mean '{match[0]}'?" if match else ""


def _check_type(source: str, key: str, value: Any, default: Any) -> Any:
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ScenarioError(f"{source}: '{key}' must be true or false, got {value!r}")
        return value
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ScenarioError(f"{source}: '{key}' must be a number, got {value!r}")
        if value != value or value in (float("inf"), float("-inf")):
            raise ScenarioError(f"{source}: '{key}' must be finite, got {value!r}")
        return float(value)
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"{source}: '{key}' must be an integer, got {value!r}")
        return value
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ScenarioError(f"{source}: '{key}' must be a string, got {value!r}")
        return value
    if isinstance(default, list):
        if not isinstance(value, list):
            raise ScenarioError(f"{source}: '{key}' must be a list, got {value!r}")
        return value
    if isinstance(default, dict) and not default:
        if not isinstance(value, dict):
            raise ScenarioError(f"{source}: '{key}' must be a table of key = value, got {value!r}")
        return value
    raise ScenarioError(f"{source}: '{key}' has an unsupported value {value!r}")


def _merge(base: dict[str, Any], layer: dict[str, Any], source: str, prefix: str = "") -> None:
    for key, value in layer.items():
        dotted = f"{prefix}{key}"
        if key not in base:
            known = [f"{prefix}{k}" for k in base]
            raise ScenarioError(f"{source}: unknown key '{dotted}'{_suggest(dotted, known)}")
        default = base[key]
        if isinstance(default, dict) and default:
            if not isinstance(value, dict):
                raise ScenarioError(f"{source}: '{dotted}' must be a table")
            _merge(default, value, source, prefix=f"{dotted}.")
        else:
            base[key] = _check_type(source, dotted, value, _schema_default(dotted, default))


def _schema_default(dotted: str, current: Any) -> Any:
    """The schema default for a dotted key (types come from the schema, not earlier layers)."""
    node: Any = DEFAULTS
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            return current
        node = node[part]
    return node


def _all_keys(node: dict[str, Any], prefix: str = "") -> list[str]:
    keys = []
    for key, value in node.items():
        if isinstance(value, dict) and value:
            keys.extend(_all_keys(value, f"{prefix}{key}."))
        else:
            keys.append(f"{prefix}{key}")
    return keys


def parse_override(text: str) -> tuple[str, Any]:
    """`key=value` with a TOML literal value (`1.5`, `true`, `"x"`, `[1, 2]`); bare words are
    strings."""
    key, sep, raw = text.partition("=")
    key, raw = key.strip(), raw.strip()
    if not sep or not key:
        raise ScenarioError(f"--set '{text}': expected key=value, for example duration_s=30")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key, value


def _nest(key: str, value: Any) -> dict[str, Any]:
    node: dict[str, Any] = {}
    cursor = node
    parts = key.split(".")
    for part in parts[:-1]:
        cursor = cursor.setdefault(part, {})
    cursor[parts[-1]] = value
    return node


def _apply_override(resolved: dict[str, Any], key: str, value: Any) -> None:
    """Apply one dotted override; keys inside free-form tables (overrides) are allowed."""
    parts = key.split(".")
    free_tables = (
        "vehicle.plant_overrides",
        "vehicle.nominal_overrides",
        "sensors.overrides",
        "lane_keeper.rhsc",
        "lane_keeper.lqr",
        "acc.config",
        "estimator.config",
        "traffic",
        "stack.estimator_options",
        "stack.lead_estimator_options",
        "stack.lateral_options",
        "stack.longitudinal_options",
        "stack.provenance",
    )
    for table in free_tables:
        if key.startswith(table + "."):
            target = resolved
            for part in table.split("."):
                target = target[part]
            target[key[len(table) + 1 :]] = value
            return
    if parts[0] not in resolved or key not in _all_keys(DEFAULTS):
        raise ScenarioError(f"--set: unknown key '{key}'{_suggest(key, _all_keys(DEFAULTS))}")
    _merge(resolved, _nest(key, value), "--set")


def builtin_scenario_names() -> list[str]:
    return sorted(p.stem for p in BUILTIN_DIR.glob("*.toml"))


def named_toml(name_or_path: str | Path, folder: Path, *, what: str) -> Path | None:
    """A path to a TOML file (an error names it if it is missing), or the built-in
    `folder/NAME.toml`; None when the name is neither (the caller names the choices)."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise ScenarioError(f"{path}: no such {what}")
        return path
    builtin = folder / f"{name_or_path}.toml"
    return builtin if builtin.is_file() else None


def scenario_file(name_or_path: str) -> Path:
    """A built-in scenario name or a path to a TOML file."""
    found = named_toml(name_or_path, BUILTIN_DIR, what="scenario file")
    if found is not None:
        return found
    names = builtin_scenario_names()
    raise ScenarioError(
        f"unknown scenario '{name_or_path}'{_suggest(name_or_path, names)} "
        f"(built-in: {', '.join(names)}; or give a path to a .toml file)"
    )


def resolve_scenario(name_or_path: str, overrides: list[str] | None = None) -> dict[str, Any]:
    """Defaults <- scenario file <- `--set` overrides; returns the validated resolved scenario."""
    path = scenario_file(name_or_path)
    try:
        layer = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: malformed TOML: {exc}") from exc
    resolved = copy.deepcopy(DEFAULTS)
    _merge(resolved, layer, str(path))
    road_file = resolved["road"]["file"]
    if road_file and not Path(road_file).is_absolute():
        # A road named in a scenario file is relative to that file; on --set, to the caller.
        resolved["road"]["file"] = str((path.parent / road_file).resolve())
    if not resolved["name"]:
        resolved["name"] = path.stem
    stack = resolved["stack"]
    compare = resolved["compare"]
    named = [stack[k] for k in _STACK_CHOICES]
    named += compare["values"] if compare["key"].startswith("stack.") else []
    if not stack["import_dir"] and any(is_import_path(str(value)) for value in named):
        # components named by import path in a file are found beside it, as a script's are
        stack["import_dir"] = str(path.parent.resolve())
    for text in overrides or []:
        key, value = parse_override(text)
        _apply_override(resolved, key, value)
    _validate_ranges(resolved)
    _absolute_paths(resolved)
    return resolved


def override_resolved(resolved: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """A validated copy of a resolved scenario with dotted-key overrides whose values are
    already parsed (the Python API's form of `--set key=value`)."""
    out = copy.deepcopy(resolved)
    for key, value in overrides.items():
        _apply_override(out, key, value)
    _validate_ranges(out)
    return out


def _absolute_paths(resolved: dict[str, Any]) -> None:
    """Paths given on --set are relative to the caller: store them absolute (`run.toml`)."""
    from mjdrive.scenarios.config_checks import absolute_paths

    absolute_paths(resolved, Path.cwd())


# The ACC's front-vehicle prediction: a ch. 4 predictor (estimation.lead_prediction) or the
# front vehicle's V2V broadcast of its plan (vehicle.bus.LeadBroadcast, thesis sec. 5.4.2).
ACC_PREDICTIONS = ("car_following", "constant_acceleration", "constant_speed", "broadcast")


def _validate_ranges(s: dict[str, Any]) -> None:
    if s["duration_s"] <= 0.0:
        raise ScenarioError("scenario: 'duration_s' must be > 0")
    _validate_faults(s["sensors"]["faults"])
    if s["physics_step_s"] <= 0.0:
        raise ScenarioError("scenario: 'physics_step_s' must be > 0")
    for key, rate in s["rates"].items():
        if rate <= 0.0:
            raise ScenarioError(f"scenario: 'rates.{key}' must be > 0")
    if not s["driver"]["curve_lateral_accel_mps2"] > 0.0:
        raise ScenarioError("scenario: 'driver.curve_lateral_accel_mps2' must be > 0 (m/s^2)")
    if s["road"]["contact"] not in ("planes", "tiles"):
        raise ScenarioError(
            f"scenario: 'road.contact' = '{s['road']['contact']}' is not one of planes, tiles"
        )
    for key, allowed in _STACK_CHOICES.items():
        problem = spec_problem(key, s["stack"][key], allowed)
        if problem:
            raise ScenarioError(f"scenario: 'stack.{key}' = {problem}")
    if s["acc"]["prediction"] not in ACC_PREDICTIONS:
        raise ScenarioError(
            f"scenario: 'acc.prediction' = '{s['acc']['prediction']}' is not one of "
            f"{', '.join(ACC_PREDICTIONS)}"
        )
    if s["acc"]["prediction"] == "broadcast" and not s["traffic"]:
        raise ScenarioError(
            "scenario: 'acc.prediction' = 'broadcast' needs a [traffic] table (the front "
            "vehicle sends the message)"
        )
    for entry in s["driver"]["speed_profile"]:
        if not (isinstance(entry, list) and len(entry) == 2):
            raise ScenarioError(
                "scenario: 'driver.speed_profile' entries must be [station_m, speed_kph]"
            )
    for entry in s["driver"]["brake_events"]:
        if not (isinstance(entry, list) and len(entry) == 3):
            raise ScenarioError(
                "scenario: 'driver.brake_events' entries must be [start_s, decel_mps2, duration_s]"
            )
    for entry in s["driver"]["lane_change"]:
        if not (isinstance(entry, list) and len(entry) == 3):
            raise ScenarioError(
                "scenario: 'driver.lane_change' entries must be "
                "[start_station_m, target_m, length_m]"
            )
    _check_values(s)


def _check_values(s: dict[str, Any]) -> None:
    """The value ranges of `scenarios.config_checks` (after the types and list shapes)."""
    from mjdrive.scenarios.config_checks import check_values

    check_values(s)


def _validate_faults(faults: list) -> None:
    from mjdrive.vehicle.faults import parse_faults

    try:
        parse_faults(faults)
    except ValueError as exc:
        raise ScenarioError(f"scenario: {exc}") from exc


_STACK_CHOICES: dict[str, tuple[str, ...]] = {
    "estimator": ("none", "dual-ukf"),
    "lead_estimator": ("none", "aggressivity-ukf", "aggressivity-ukf-adaptive"),
    "lateral": ("path-follower", "rhsc", "lqr"),
    "longitudinal": ("speed", "acc-lq", "acc-nmpc", "acc-nmpc-gear", "acc-economic"),
}


def builtin_components() -> dict[str, tuple[str, ...]]:
    """The built-in component names of each stack slot."""
    return dict(_STACK_CHOICES)


def to_toml(resolved: dict[str, Any]) -> str:
    """Serialise a resolved scenario (tables after scalars, as TOML requires)."""
    lines: list[str] = []
    _emit(resolved, "", lines)
    return "\n".join(lines) + "\n"


def _literal(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(_literal(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f'"{k}" = {_literal(v)}' for k, v in value.items()) + "}"
    return repr(value)


def _emit(node: dict[str, Any], prefix: str, lines: list[str]) -> None:
    tables = {k: v for k, v in node.items() if isinstance(v, dict) and k in _table_keys(prefix)}
    for key, value in node.items():
        if key not in tables:
            lines.append(f"{key} = {_literal(value)}")
    for key, value in tables.items():
        lines.append("")
        lines.append(f"[{prefix}{key}]")
        _emit(value, f"{prefix}{key}.", lines)


def _table_keys(prefix: str) -> set[str]:
    node: Any = DEFAULTS
    for part in [p for p in prefix.split(".") if p]:
        node = node[part]
    return {k for k, v in node.items() if isinstance(v, dict) and v}
