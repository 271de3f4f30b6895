"""Derive rules: scenario keys a sweep computes from other values instead of setting directly.

A sweep axis sets a scenario key; some campaigns vary something that is not one key:

- `banked-curve` (inputs `derive.radius_m`, `derive.bank_deg`): a road like the built-in
  `banked-curve` (300 m lead-in, 250 m clothoids over which the bank ramps, a constant-radius
  left arc long enough for the run at its speed plus 30 %, 300 m run-out) with the drawn radius
  and bank, written as a road file; `road.file` points to it and the steady-state metric window
  (`metrics.steady_*_station_m`) is the arc from 100 m after its start.
- `platoon-window` (no inputs; reads `traffic.start_s`): the ego starts at platoon car 2's
  measured speed at the window start, and car 1 at the measured spacing IVS1 ahead of car 2,
  as `acc-traffic-platoon` does for its 1500 s window. The front car is the column of the
  first vehicle (`SpeedK`, default Speed2), and the second vehicle starts at IVS(K-1) ahead.
- `lead-window` (no inputs; reads `traffic.start_s`): the ego starts at the lead trace's speed
  at the window start (the first vehicle's column, else the trace's auto-detected one).

Each rule returns extra `--set` overrides and the files they name (name -> text).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from mjdrive.scenarios.config import ScenarioError, _literal

KPH = 1.0 / 3.6
LEAD_IN_M, SPIRAL_M, RUN_OUT_M = 300.0, 250.0, 300.0


def banked_curve_road(*, radius_m: float, bank_deg: float, arc_m: float) -> str:
    """Road-file TOML (docs/roads.md) of a left curve of `radius_m` banked `bank_deg` (a left
    curve raises its outer edge, so bank_rad < 0 in ISO 8855, docs/conventions.md)."""
    if not (math.isfinite(radius_m) and radius_m > 0 and math.isfinite(bank_deg)):
        raise ScenarioError(
            f"sweep: derive 'banked-curve' needs radius_m > 0 and a finite bank_deg, "
            f"got radius_m={radius_m!r}, bank_deg={bank_deg!r}"
        )
    k = 1.0 / radius_m
    s = np.cumsum([0.0, LEAD_IN_M, SPIRAL_M, arc_m, SPIRAL_M, RUN_OUT_M])
    bank = [0.0, 0.0, -bank_deg, -bank_deg, 0.0, 0.0]
    segments = [
        ("line", {"length_m": LEAD_IN_M}),
        ("spiral", {"length_m": SPIRAL_M, "curvature_start_1pm": 0.0, "curvature_end_1pm": k}),
        ("arc", {"length_m": arc_m, "curvature_1pm": k}),
        ("spiral", {"length_m": SPIRAL_M, "curvature_start_1pm": k, "curvature_end_1pm": 0.0}),
        ("line", {"length_m": RUN_OUT_M}),
    ]
    lines = [
        f'name = "curve-R{radius_m:.0f}-B{bank_deg:.2f}"',
        f'description = "R = {radius_m:.0f} m left curve, bank {-bank_deg:.2f} deg (sweep)"',
        "", "[lanes]", "count = 2", "width_m = 3.6", "shoulder_m = 1.5",
    ]  # fmt: skip
    for kind, values in segments:
        lines += ["", "[[plan_view]]", f'type = "{kind}"']
        lines += [f"{key} = {value!r}" for key, value in values.items()]
    lines += ["", "[bank_stations]", f"s_m = {_literal([float(x) for x in s])}"]
    lines.append(f"bank_deg = {_literal([float(b) for b in bank])}")
    return "\n".join(lines) + "\n"


def _banked_curve(scenario: dict[str, Any], inputs: dict[str, Any]):
    speed = max(scenario["initial"]["speed_kph"], scenario["driver"]["set_speed_kph"]) * KPH
    start = scenario["initial"]["station_m"]
    arc = max(500.0, 1.3 * speed * scenario["duration_s"] + start)
    radius, bank = float(inputs["radius_m"]), float(inputs["bank_deg"])
    text = banked_curve_road(radius_m=radius, bank_deg=bank, arc_m=round(arc, 1))
    name = f"curve_R{radius:.1f}_B{bank:.3f}_L{arc:.0f}.toml"
    arc_start = LEAD_IN_M + SPIRAL_M
    overrides = [
        f"road.file={_literal('@' + name)}",
        f"metrics.steady_start_station_m={arc_start + 100.0}",
        f"metrics.steady_end_station_m={arc_start + round(arc, 1)}",
    ]
    return overrides, {name: text}


def _platoon_window(scenario: dict[str, Any], inputs: dict[str, Any]):
    traffic = scenario["traffic"]
    start = float(traffic.get("start_s", 0.0))
    vehicles = [dict(v) for v in traffic.get("vehicles", [])]
    if len(vehicles) < 2:
        raise ScenarioError("sweep: derive 'platoon-window' needs traffic.vehicles for cars 2, 1")
    column = str(vehicles[0].get("column", "Speed2"))
    car = int(column[5:]) if column[:5] == "Speed" and column[5:].isdigit() else 0
    if car < 2:
        raise ScenarioError(
            f"sweep: derive 'platoon-window': traffic.vehicles[0].column must be SpeedK with "
            f"K >= 2 (a platoon follower), got {column!r}"
        )
    path, speed = _trace_speed(scenario, "platoon-window", column)
    table = _csv_table(str(path), path.stat().st_mtime_ns)
    spacing = float(np.interp(start, table["Time"], table[f"IVS{car - 1}"]))
    vehicles[1]["gap_m"] = round(spacing, 3)
    return [f"initial.speed_kph={speed}", f"traffic.vehicles={_literal(vehicles)}"], {}


def _trace_speed(scenario: dict[str, Any], rule: str, column: str | None):
    """(trace path, speed in km/h at traffic.start_s) of the lead trace's `column`."""
    from mjdrive.scenarios.traffic_spec import resolve_path

    traffic = scenario["traffic"]
    path = resolve_path(str(traffic.get("lead_trace", "")))
    if not path.is_file():
        raise ScenarioError(f"sweep: derive '{rule}' needs traffic.lead_trace ({path})")
    smoothing = float(traffic.get("smoothing_s", 1.0))
    trace = _speed_trace(str(path), path.stat().st_mtime_ns, column, smoothing)
    return path, round(trace.speed_at(float(traffic.get("start_s", 0.0))) / KPH, 3)


# A campaign derives every run from the same trace file: read it once per file version (the
# modification time is in the key), not once per run (1235 runs took minutes before the first
# task was sent). Callers only read what these return.
@functools.lru_cache(maxsize=8)
def _csv_table(path: str, mtime_ns: int) -> np.ndarray:
    return np.genfromtxt(path, delimiter=",", names=True)


@functools.lru_cache(maxsize=32)
def _speed_trace(path: str, mtime_ns: int, column: str | None, smoothing_s: float):
    from mjdrive.world.traffic import load_speed_trace

    return load_speed_trace(Path(path), speed_column=column, smoothing_s=smoothing_s)


def _lead_window(scenario: dict[str, Any], inputs: dict[str, Any]):
    vehicles = scenario["traffic"].get("vehicles", [])
    column = vehicles[0].get("column") if vehicles else None
    _, speed = _trace_speed(scenario, "lead-window", column)
    return [f"initial.speed_kph={speed}"], {}


# rule -> (its `derive.NAME` inputs, the function)
_RULES: dict[str, tuple[tuple[str, ...], Callable]] = {
    "banked-curve": (("radius_m", "bank_deg"), _banked_curve),
    "platoon-window": ((), _platoon_window),
    "lead-window": ((), _lead_window),
}
DERIVE_RULES: dict[str, tuple[str, ...]] = {k: v[0] for k, v in _RULES.items()}


def derive(rule: str, scenario: dict[str, Any], inputs: dict[str, Any]):
    """(extra overrides, files) for one run; a file is named in overrides as '@NAME'."""
    needed = DERIVE_RULES[rule]
    missing = [n for n in needed if n not in inputs]
    if missing:
        raise ScenarioError(
            f"sweep: derive '{rule}' needs axes {', '.join('derive.' + m for m in missing)}"
        )
    return _RULES[rule][1](scenario, inputs)
