"""Plant validation against closed-form references (issue 3; thesis §2.6 and §3.2.3).

`run_validation()` drives the plant through the manoeuvres of `vehicle.validation_cases` and
returns one `ValidationRow` per check; `mjdrive validate` prints them and writes
`to_json_dict(rows)`. Every row's `error` is plant - reference in `unit`, and it passes when
|error| <= tolerance. References come from the NOMINAL parameters only:

- steady cornering: linear bicycle steady state, eq. 3.7-3.8 with zero bank, evaluated at the
  plant's measured speed and mean road-wheel angle (digest §2.3, axle stiffness 2 C);
- roll: steady state of eq. 2.23, phi = m_s h a_y / (k_phi - m_s g h), with h the sprung-mass CG
  height above the roll centre (the sprung CG follows from the total CG and the unsprung masses);
- coast-down and braking: eq. 2.14-2.17 with the wheels' rotating inertia added to the mass,
  m_eq = m + 4 J_w / r^2 (eq. 2.14 omits it by its stated assumption; it is 2.5 % here);
- parked: the accelerometer reads g sin(bank + roll) laterally and g sin(grade - pitch)
  longitudinally (digest §1.1, gravity in sensor axes).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from mjdrive.models.params import GRAVITY_MPS2, VehicleParams, load_vehicle
from mjdrive.models.sedan_mjcf import sprung_cg_m
from mjdrive.vehicle import validation_cases as cases

VEHICLE_WIDTH_M = 1.865  # Hyundai Azera (HG) overall width, manufacturer data (ISO 3888-1 b)
CORNERING_AY_MPS2 = 2.0
G = GRAVITY_MPS2


@dataclass(frozen=True, slots=True)
class ValidationRow:
    name: str
    plant: float
    reference: float
    error: float
    tolerance: float
    unit: str
    passed: bool

    def to_dict(self) -> dict:
        """JSON-ready: a report-only row's missing reference/error/tolerance become None."""
        return {
            k: (None if isinstance(v, float) and not math.isfinite(v) else v)
            for k, v in asdict(self).items()
        }


def _row(name: str, plant: float, reference: float, tolerance: float, unit: str) -> ValidationRow:
    error = float(plant) - float(reference)
    ok = bool(math.isfinite(error) and abs(error) <= tolerance)
    return ValidationRow(name, float(plant), float(reference), error, float(tolerance), unit, ok)


def to_json_dict(rows: list[ValidationRow]) -> dict:
    """`{"rows": [{"name", "plant", "reference", "error", "tolerance", "unit", "passed"}, ...]}`."""
    return {"rows": [row.to_dict() for row in rows]}


rows_to_json = to_json_dict  # the name `mjdrive validate` uses


def format_table(rows: list[ValidationRow]) -> str:
    """A fixed-width text table: name, plant, reference, error, tolerance, unit, pass."""

    def num(x: float) -> str:
        return f"{x:11.4g}" if math.isfinite(x) else f"{'-':>11s}"

    width = max(len(r.name) for r in rows)
    head = f"{'check':<{width}} {'plant':>11} {'reference':>11} {'error':>11} {'tolerance':>11}"
    lines = [head + "  unit    pass", "-" * (len(head) + 14)]
    for r in rows:
        lines.append(
            f"{r.name:<{width}} {num(r.plant)} {num(r.reference)} {num(r.error)} "
            f"{num(r.tolerance)}  {r.unit:<7} {'yes' if r.passed else 'NO'}"
        )
    passed = sum(r.passed for r in rows)
    lines.append(f"{passed}/{len(rows)} rows pass")
    return "\n".join(lines)


def bicycle_steady_state(
    params: VehicleParams, *, speed_mps: float, delta_rad: float
) -> tuple[float, float]:
    """(yaw rate, side-slip) of eq. 3.7-3.8 with zero bank (digest §2.3, D form)."""
    c, t = params.chassis, params.tire
    cf, cr = t.cornering_stiffness_front_nprad, t.cornering_stiffness_rear_nprad
    lf, lr, L, m, v = c.cg_to_front_axle_m, c.cg_to_rear_axle_m, c.wheelbase_m, c.mass_kg, speed_mps
    d = m * v * v * (lr * cr - lf * cf) + 2.0 * cf * cr * L * L
    r = v * 2.0 * cf * cr * L * delta_rad / d
    beta = (2.0 * cf * cr * L * lr - m * v * v * lf * cf) * delta_rad / d
    return r, beta


def roll_gain_rad_per_mps2(params: VehicleParams) -> float:
    """Steady state of eq. 2.23 on a level road: phi / a_y = m_s h / (k_phi - m_s g h)."""
    c = params.chassis
    h = float(sprung_cg_m(params)[2]) - c.roll_centre_height_m
    k_phi = params.suspension.roll_stiffness_nmprad(c)
    return c.sprung_mass_kg * h / (k_phi - c.sprung_mass_kg * G * h)


def equivalent_mass_kg(params: VehicleParams) -> float:
    """m + 4 J_w / r^2: the coasting car also spins down its wheels."""
    return params.chassis.mass_kg + 4.0 * params.tire.wheel_inertia_kgm2 / params.tire.radius_m**2


def _resistance_n(params: VehicleParams, speeds: np.ndarray) -> float:
    a = params.aero
    drag = 0.5 * a.air_density_kgpm3 * a.drag_coefficient * a.frontal_area_m2 * speeds**2
    return float(np.mean(drag + params.tire.rolling_resistance_n))


def cornering_rows(params: VehicleParams, *, quick: bool) -> list[ValidationRow]:
    rows = []
    for kph in (20.0, 60.0, 120.0):
        res = cases.steady_cornering(params, speed_kph=kph, ay_mps2=CORNERING_AY_MPS2, quick=quick)
        r_ref, beta_ref = bicycle_steady_state(
            params, speed_mps=res.speed_mps, delta_rad=res.road_wheel_angle_rad
        )
        rows.append(
            _row(
                f"cornering {kph:.0f} km/h: yaw rate",
                math.degrees(res.yaw_rate_radps),
                math.degrees(r_ref),
                0.05 * abs(math.degrees(r_ref)),
                "deg/s",
            )
        )
        rows.append(
            _row(
                f"cornering {kph:.0f} km/h: side-slip",
                math.degrees(res.sideslip_rad),
                math.degrees(beta_ref),
                0.2,
                "deg",
            )
        )
        if kph == 60.0:
            gradient = math.degrees(res.roll_rad) / (res.ay_mps2 / G)
            reference = math.degrees(roll_gain_rad_per_mps2(params)) * G
            rows.append(
                _row("roll gradient (60 km/h, 2 m/s^2) in 3-6 deg/g", gradient, 4.5, 1.5, "deg/g")
            )
            rows.append(
                _row(
                    "roll gradient vs eq. 2.23", gradient, reference, 0.10 * abs(reference), "deg/g"
                )
            )
    return rows


def parked_rows(params: VehicleParams, *, quick: bool) -> list[ValidationRow]:
    rows = []
    bank = math.radians(6.0)
    res = cases.parked(params, bank_deg=6.0, grade_pct=0.0, quick=quick)
    rows.append(
        _row(
            "parked 6 deg bank: ay = g sin(bank + roll)",
            res.specific_force_mps2[1],
            G * math.sin(bank + res.roll_rad),
            0.02,
            "m/s^2",
        )
    )
    roll_ref = roll_gain_rad_per_mps2(params) * G * math.sin(bank)
    rows.append(
        _row(
            "parked 6 deg bank: body roll (physical sign, eq. 2.23)",
            math.degrees(res.roll_rad),
            math.degrees(roll_ref),
            abs(math.degrees(roll_ref)),
            "deg",
        )
    )
    hold = "3 s" if quick else "10 s"
    rows.append(_row(f"parked 6 deg bank: creep in {hold}", 100.0 * res.creep_m, 0.0, 1.0, "cm"))
    grade = math.atan(0.10)
    res = cases.parked(params, bank_deg=0.0, grade_pct=10.0, quick=quick)
    rows.append(
        _row(
            "parked 10 % grade: ax = g sin(grade - pitch)",
            res.specific_force_mps2[0],
            G * math.sin(grade - res.pitch_rad),
            0.02,
            "m/s^2",
        )
    )
    c, s = params.chassis, params.suspension
    transfer = c.mass_kg * G * math.sin(grade) * c.cg_height_m / c.wheelbase_m
    pitch_ref = (
        -0.5
        * transfer
        * (1.0 / s.spring_rate_front_npm + 1.0 / s.spring_rate_rear_npm)
        / (c.wheelbase_m)
    )
    rows.append(
        _row(
            "parked 10 % grade: body pitch (nose up, physical sign)",
            math.degrees(res.pitch_rad),
            math.degrees(pitch_ref),
            abs(math.degrees(pitch_ref)),
            "deg",
        )
    )
    rows.append(_row(f"parked 10 % grade: creep in {hold}", 100.0 * res.creep_m, 0.0, 1.0, "cm"))
    return rows


def longitudinal_rows(params: VehicleParams, *, quick: bool) -> list[ValidationRow]:
    m_eq = equivalent_mass_kg(params)
    coast = cases.straight_deceleration(
        params, speed_kph=100.0, brake_bar=0.0, window_s=(0.5, 3.0 if quick else 10.0)
    )
    ref = _resistance_n(params, coast.speeds_mps) / m_eq
    rows = [
        _row(
            "coast-down from 100 km/h in neutral (eq. 2.14-2.17)",
            coast.deceleration_mps2,
            ref,
            0.03 * ref,
            "m/s^2",
        )
    ]
    pressure = 40.0
    brake = cases.straight_deceleration(
        params, speed_kph=80.0, brake_bar=pressure, window_s=(0.5, 1.5 if quick else 2.5)
    )
    force = params.powertrain.brake_gain_n_per_bar * pressure + _resistance_n(
        params, brake.speeds_mps
    )
    ref = force / m_eq
    rows.append(
        _row(
            "braking at 40 bar in neutral (K_b P / m + resistances)",
            brake.deceleration_mps2,
            ref,
            0.03 * ref,
            "m/s^2",
        )
    )
    return rows


def lane_change_rows(params: VehicleParams) -> list[ValidationRow]:
    res = cases.double_lane_change(params, speed_kph=60.0, vehicle_width_m=VEHICLE_WIDTH_M)
    clearance = res.min_cone_clearance_m
    return [
        ValidationRow(
            "ISO 3888-1 at 60 km/h: min cone clearance (cones not hit)",
            clearance,
            0.0,
            clearance,
            0.0,
            "m",
            bool(clearance > 0.0),
        ),
        ValidationRow(
            "ISO 3888-1 at 60 km/h: peak ay (report)",
            res.peak_ay_mps2,
            math.nan,
            math.nan,
            math.nan,
            "m/s^2",
            True,
        ),
        ValidationRow(
            "ISO 3888-1 at 60 km/h: peak roll (report)",
            math.degrees(res.peak_roll_rad),
            math.nan,
            math.nan,
            math.nan,
            "deg",
            True,
        ),
    ]


def run_validation(
    *, quick: bool = False, params: VehicleParams | None = None
) -> list[ValidationRow]:
    """All validation rows for the nominal sedan (or `params`); `quick` shortens manoeuvres."""
    params = params or load_vehicle("sedan")
    return (
        cornering_rows(params, quick=quick)
        + parked_rows(params, quick=quick)
        + longitudinal_rows(params, quick=quick)
        + lane_change_rows(params)
    )
