"""Typed, frozen vehicle parameter sets: one source of truth for the MJCF and the nominal models.

A vehicle's parameters live in `models/<name>/params.toml`. `load_vehicle(name_or_path)` reads
and validates them; the same object builds the MuJoCo model (`models.sedan_mjcf`) and is the
nominal model that estimators and controllers read. A mismatch study takes an explicitly
perturbed copy: `params.with_overrides({"chassis.mass_kg": 1800.0})`.

Every field is SI (angles in rad) unless its name carries the unit (`_bar`, `_rpm`).
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, get_args, get_origin, get_type_hints

MODELS_DIR = Path(__file__).resolve().parent
GRAVITY_MPS2 = 9.80665


class ParameterError(ValueError):
    """A parameter file or override is invalid; the message names the file and the field."""


@dataclass(frozen=True, slots=True)
class ChassisParams:
    """Rigid-body masses, geometry and inertias."""

    mass_kg: float  # total vehicle mass incl. unsprung masses
    unsprung_mass_per_corner_kg: float
    wheelbase_m: float
    cg_to_front_axle_m: float  # l_f
    cg_height_m: float  # total-vehicle CG above ground, static
    track_front_m: float
    track_rear_m: float
    roll_centre_height_m: float  # roll-axis height under the CG
    yaw_inertia_kgm2: float  # total vehicle, about the CG
    roll_inertia_kgm2: float  # sprung mass, about its own CG (I_xx of eq. 2.23)
    pitch_inertia_kgm2: float  # sprung mass, about its own CG

    @property
    def cg_to_rear_axle_m(self) -> float:
        """l_r."""
        return self.wheelbase_m - self.cg_to_front_axle_m

    @property
    def sprung_mass_kg(self) -> float:
        """m_s of eq. 2.23."""
        return self.mass_kg - 4.0 * self.unsprung_mass_per_corner_kg

    @property
    def roll_arm_m(self) -> float:
        """h_R of eq. 2.23: CG height above the roll axis (total CG used for the sprung CG)."""
        return self.cg_height_m - self.roll_centre_height_m


@dataclass(frozen=True, slots=True)
class SuspensionParams:
    """Per-corner wheel rates (at the contact patch), dampers, anti-roll bars and travel."""

    spring_rate_front_npm: float
    spring_rate_rear_npm: float
    damper_front_nspm: float
    damper_rear_nspm: float
    anti_roll_front_nmprad: float
    anti_roll_rear_nmprad: float
    travel_m: float  # bump-stop free travel either side of static ride height
    bump_stop_rate_npm: float

    def roll_stiffness_nmprad(self, chassis: ChassisParams) -> float:
        """k_phi of eq. 2.23: springs (k t^2 / 2 per axle) plus anti-roll bars."""
        springs = 0.5 * (
            self.spring_rate_front_npm * chassis.track_front_m**2
            + self.spring_rate_rear_npm * chassis.track_rear_m**2
        )
        return springs + self.anti_roll_front_nmprad + self.anti_roll_rear_nmprad

    def roll_damping_nmsprad(self, chassis: ChassisParams) -> float:
        """c_phi of eq. 2.23 from the dampers (c t^2 / 2 per axle)."""
        return 0.5 * (
            self.damper_front_nspm * chassis.track_front_m**2
            + self.damper_rear_nspm * chassis.track_rear_m**2
        )


@dataclass(frozen=True, slots=True)
class TireParams:
    """Tire model parameters. Cornering stiffnesses are per tire (thesis §2.6.2: axle = 2 C)."""

    cornering_stiffness_front_nprad: float
    cornering_stiffness_rear_nprad: float
    longitudinal_stiffness_n: float  # dFx/dkappa per tire at kappa = 0
    friction_coefficient: float
    radius_m: float  # loaded rolling radius
    relaxation_length_m: float
    wheel_inertia_kgm2: float  # spin inertia of one wheel incl. brake disc
    rolling_resistance_n: float  # whole vehicle (thesis §2.6.1: 191 N)


@dataclass(frozen=True, slots=True)
class SteeringParams:
    """Steering ratio and actuator (thesis §3.3.2.1: tau_s = 0.85 s, tau_v = 0.06 s)."""

    ratio: float  # steering-wheel angle / road-wheel angle
    actuator_lag_s: float  # tau_s
    vehicle_response_lag_s: float  # tau_v (a model parameter of ch. 3, not a plant setting)
    max_road_wheel_angle_rad: float
    max_rate_radps: float  # road-wheel angle rate limit


@dataclass(frozen=True, slots=True)
class AeroParams:
    drag_coefficient: float
    frontal_area_m2: float
    air_density_kgpm3: float


@dataclass(frozen=True, slots=True)
class PowertrainParams:
    """Engine, torque converter, 6-speed automatic, final drive and brakes."""

    engine_map: str  # folder under data/ holding the BSFC and full-load torque maps
    peak_torque_nm: float  # the map's torque axis is scaled to this peak
    idle_speed_rpm: float
    max_speed_rpm: float
    engine_inertia_kgm2: float
    gear_ratios: tuple[float, ...]
    final_drive_ratio: float
    efficiency_per_gear: tuple[float, ...]
    lockup_speed_mps: float  # torque converter locks above this vehicle speed
    converter_k_factor: float  # capacity factor, rad/s per sqrt(N m)
    upshift_speed_mps: tuple[float, ...]  # shift schedule, gear g -> g+1 above this speed
    downshift_speed_mps: tuple[float, ...]  # gear g+1 -> g below this speed
    brake_gain_n_per_bar: float  # K_b (thesis §2.6.1: 210 N/bar), whole vehicle
    brake_front_share: float  # fraction of brake force on the front axle


@dataclass(frozen=True, slots=True)
class VehicleParams:
    """A whole vehicle. Build the MJCF from it; hand it to estimators as the nominal model."""

    name: str
    chassis: ChassisParams
    suspension: SuspensionParams
    tire: TireParams
    steering: SteeringParams
    aero: AeroParams
    powertrain: PowertrainParams

    def with_overrides(self, overrides: Mapping[str, Any]) -> VehicleParams:
        """A perturbed copy; keys are dotted paths such as `chassis.mass_kg`."""
        nested: dict[str, dict[str, Any]] = {}
        for key, value in overrides.items():
            group, _, name = key.partition(".")
            if group == "name" and not name:
                continue
            if group not in _GROUPS or not name:
                raise ParameterError(_unknown("override", key, _all_keys()))
            nested.setdefault(group, {})[name] = value
        raw = dataclasses.asdict(self)
        for group, values in nested.items():
            for name, value in values.items():
                if name not in raw[group]:
                    raise ParameterError(_unknown("override", f"{group}.{name}", _all_keys()))
                raw[group][name] = value
        return _build(raw, source="override")

    def scaled(self, **factors: float) -> VehicleParams:
        """A copy with dotted-path fields multiplied (`scaled(**{"chassis.mass_kg": 1.1})`)."""
        raw = dataclasses.asdict(self)
        return self.with_overrides(
            {k: raw[k.split(".")[0]][k.split(".")[1]] * f for k, f in factors.items()}
        )


_GROUPS: dict[str, type] = {
    "chassis": ChassisParams,
    "suspension": SuspensionParams,
    "tire": TireParams,
    "steering": SteeringParams,
    "aero": AeroParams,
    "powertrain": PowertrainParams,
}

# Physical ranges: a value outside is a typo or a unit error, not a vehicle.
_RANGES: dict[str, tuple[float, float]] = {
    "chassis.mass_kg": (300.0, 5000.0),
    "chassis.unsprung_mass_per_corner_kg": (5.0, 150.0),
    "chassis.wheelbase_m": (1.5, 4.5),
    "chassis.cg_height_m": (0.2, 1.5),
    "tire.cornering_stiffness_front_nprad": (5_000.0, 300_000.0),
    "tire.cornering_stiffness_rear_nprad": (5_000.0, 300_000.0),
    "tire.friction_coefficient": (0.05, 2.0),
    "tire.radius_m": (0.15, 0.6),
    "steering.ratio": (5.0, 30.0),
    "powertrain.brake_front_share": (0.0, 1.0),
}


def _all_keys() -> list[str]:
    return [f"{g}.{f.name}" for g, cls in _GROUPS.items() for f in fields(cls)]


def _unknown(where: str, key: str, known: list[str]) -> str:
    hint = difflib.get_close_matches(key, known, n=1)
    suggestion = f"; did you mean '{hint[0]}'?" if hint else ""
    return f"{where}: unknown parameter '{key}'{suggestion}"


def _coerce(source: str, key: str, value: Any, annotation: Any) -> Any:
    if get_origin(annotation) is tuple:
        if not isinstance(value, list | tuple) or not value:
            raise ParameterError(f"{source}: '{key}' must be a non-empty list of numbers")
        (item_type, _) = get_args(annotation)
        return tuple(_coerce(source, f"{key}[{i}]", v, item_type) for i, v in enumerate(value))
    if annotation is str:
        if not isinstance(value, str):
            raise ParameterError(f"{source}: '{key}' must be a string, got {value!r}")
        return value
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParameterError(f"{source}: '{key}' must be a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise ParameterError(f"{source}: '{key}' must be finite, got {value!r}")
    low, high = _RANGES.get(key, (0.0, math.inf))
    if not low <= number <= high:
        raise ParameterError(f"{source}: '{key}' = {number} is outside [{low}, {high}]")
    return number


def _build(raw: Mapping[str, Any], source: str) -> VehicleParams:
    unknown_groups = set(raw) - set(_GROUPS) - {"name"}
    for group in sorted(unknown_groups):
        raise ParameterError(_unknown(source, group, list(_GROUPS)))
    if not isinstance(raw.get("name"), str):
        raise ParameterError(f"{source}: 'name' must be a string")
    built: dict[str, Any] = {}
    for group, cls in _GROUPS.items():
        table = raw.get(group)
        if not isinstance(table, Mapping):
            raise ParameterError(f"{source}: missing table [{group}]")
        hints = get_type_hints(cls)
        names = [f.name for f in fields(cls)]
        for key in table:
            if key not in names:
                raise ParameterError(_unknown(source, f"{group}.{key}", _all_keys()))
        values = {}
        for name in names:
            if name not in table:
                raise ParameterError(f"{source}: missing parameter '{group}.{name}'")
            values[name] = _coerce(source, f"{group}.{name}", table[name], hints[name])
        built[group] = cls(**values)
    params = VehicleParams(name=raw["name"], **built)
    _check_consistency(params, source)
    return params


def _check_consistency(p: VehicleParams, source: str) -> None:
    c, pt = p.chassis, p.powertrain
    if not 0.0 < c.cg_to_front_axle_m < c.wheelbase_m:
        raise ParameterError(f"{source}: 'chassis.cg_to_front_axle_m' must lie in (0, wheelbase)")
    if not 0.0 <= c.roll_centre_height_m < c.cg_height_m:
        raise ParameterError(f"{source}: 'chassis.roll_centre_height_m' must lie in [0, cg_height)")
    if c.sprung_mass_kg <= 0.0:
        raise ParameterError(f"{source}: 'chassis.unsprung_mass_per_corner_kg' exceeds mass / 4")
    n = len(pt.gear_ratios)
    for key in ("efficiency_per_gear",):
        if len(getattr(pt, key)) != n:
            raise ParameterError(f"{source}: 'powertrain.{key}' needs {n} entries, one a gear")
    for key in ("upshift_speed_mps", "downshift_speed_mps"):
        if len(getattr(pt, key)) != n - 1:
            raise ParameterError(f"{source}: 'powertrain.{key}' needs {n - 1} entries")
    if any(e > 1.0 for e in pt.efficiency_per_gear):
        raise ParameterError(f"{source}: 'powertrain.efficiency_per_gear' entries must be <= 1")
    if any(d >= u for d, u in zip(pt.downshift_speed_mps, pt.upshift_speed_mps, strict=True)):
        raise ParameterError(
            f"{source}: 'powertrain.downshift_speed_mps' must lie below "
            "upshift_speed_mps (hysteresis)"
        )


def vehicle_file(name_or_path: str | Path) -> Path:
    """Resolve a built-in vehicle name (`sedan`) or a path to its `params.toml`."""
    path = Path(name_or_path)
    if path.suffix == ".toml":
        return path
    builtin = MODELS_DIR / str(name_or_path) / "params.toml"
    if builtin.is_file():
        return builtin
    known = sorted(p.parent.name for p in MODELS_DIR.glob("*/params.toml"))
    raise ParameterError(f"unknown vehicle '{name_or_path}'; built-in vehicles: {', '.join(known)}")


def load_vehicle(name_or_path: str | Path = "sedan") -> VehicleParams:
    """Load and validate a vehicle parameter file; errors name the file and the field."""
    path = vehicle_file(name_or_path)
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError as exc:
        raise ParameterError(f"{path}: no such vehicle parameter file") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{path}: malformed TOML: {exc}") from exc
    return _build(raw, source=str(path))
