"""Road files: TOML roads (format in docs/roads.md), OpenDRIVE `.xodr`, and the built-in set.

Validation is strict: a negative length, an unknown segment type, a missing or misspelt key
(with a suggestion), a non-finite number or a non-monotonic station raises `RoadFileError`
naming the file, the field and the expected form.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from pathlib import Path

import numpy as np

from mjdrive.world.planview import SEGMENT_TYPES, PlanView, Segment
from mjdrive.world.profiles import CubicProfile, elevation_from_grades, piecewise_linear
from mjdrive.world.road import Road
from mjdrive.world.road_errors import RoadFileError
from mjdrive.world.road_limits import (
    curvature_problem,
    lane_width_problem,
    road_length_problem,
    segment_length_problem,
)

BUILTIN_DIR = Path(__file__).with_name("roads")


class _Table:
    """Checked access to one TOML table: every key must be known, required keys present."""

    def __init__(
        self,
        data: object,
        *,
        file: str,
        where: str,
        required: tuple[str, ...],
        optional: tuple[str, ...] = (),
    ) -> None:
        self.file, self.where = file, where
        if not isinstance(data, dict):
            raise RoadFileError(f"{file}: {where}: expected a table, got {type(data).__name__}")
        allowed = required + optional
        for key in data:
            if key not in allowed:
                near = difflib.get_close_matches(key, allowed, n=1)
                hint = f"; did you mean '{near[0]}'?" if near else ""
                raise RoadFileError(
                    f"{file}: {where}: unknown key '{key}'{hint} (allowed: {', '.join(allowed)})"
                )
        for key in required:
            if key not in data:
                raise RoadFileError(f"{file}: {where}: missing required key '{key}'")
        self.data = data

    def error(self, key: str, expected: str, got: object) -> RoadFileError:
        return RoadFileError(f"{self.file}: {self.where}.{key}: expected {expected}, got {got!r}")

    def number(
        self,
        key: str,
        default: float | None = None,
        *,
        positive: bool = False,
        nonnegative: bool = False,
    ) -> float:
        if key not in self.data:
            return default  # type: ignore[return-value]
        v = self.data[key]
        kind = (
            "a positive number"
            if positive
            else "a non-negative number"
            if nonnegative
            else "a finite number"
        )
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise self.error(key, kind, v)
        if (positive and v <= 0) or (nonnegative and v < 0):
            raise self.error(key, kind, v)
        return float(v)

    def string(self, key: str, default: str | None = None) -> str:
        v = self.data.get(key, default)
        if not isinstance(v, str):
            raise self.error(key, "a string", v)
        return v

    def numbers(self, key: str, *, increasing: bool = False) -> np.ndarray:
        v = self.data.get(key)
        if (
            not isinstance(v, list)
            or len(v) < 2
            or not all(
                isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)
                for x in v
            )
        ):
            raise self.error(key, "a list of at least two finite numbers", v)
        arr = np.array(v, dtype=float)
        if increasing and np.any(np.diff(arr) <= 0):
            raise self.error(key, "strictly increasing stations (m)", v)
        return arr


def _within(tab: _Table, key: str, value: float, problem) -> None:
    """Raise the table's error for `key` when `problem(value)` names a limit it breaks."""
    reason = problem(value)
    if reason is not None:
        raise tab.error(key, reason, value)


def _records(rows: object, *, file: str, name: str) -> CubicProfile:
    if not isinstance(rows, list) or not rows:
        raise RoadFileError(f"{file}: [[{name}]]: expected an array of tables with s_m, a, b, c, d")
    s, coef = [], []
    for i, row in enumerate(rows):
        tab = _Table(
            row,
            file=file,
            where=f"[[{name}]] #{i + 1}",
            required=("s_m", "a"),
            optional=("b", "c", "d"),
        )
        s.append(tab.number("s_m", nonnegative=True))
        coef.append([tab.number(k, 0.0) for k in ("a", "b", "c", "d")])
        if i and s[-1] <= s[-2]:
            raise tab.error("s_m", f"a station greater than the previous one ({s[-2]} m)", s[-1])
    return CubicProfile(s_m=np.array(s), coefficients=np.array(coef))


def _stations(
    data: object, *, file: str, name: str, value_key: str, scale: float, extra: tuple[str, ...] = ()
) -> tuple[_Table, np.ndarray, np.ndarray]:
    tab = _Table(data, file=file, where=f"[{name}]", required=("s_m", value_key), optional=extra)
    s = tab.numbers("s_m", increasing=True)
    v = tab.numbers(value_key)
    if len(v) != len(s):
        raise tab.error(value_key, f"{len(s)} values (one per station in s_m)", len(v))
    if s[0] != 0.0:
        raise tab.error("s_m", "a first station of 0", float(s[0]))
    return tab, s, v * scale


def parse_road_toml(data: dict, *, file: str) -> Road:
    """Build a Road from parsed TOML (see docs/roads.md for the format)."""
    top = _Table(
        data,
        file=file,
        where="top level",
        required=("name", "lanes", "plan_view"),
        optional=(
            "description",
            "start",
            "elevation",
            "superelevation",
            "grade_stations",
            "bank_stations",
            "design_speed_kph",
        ),
    )
    lanes = _Table(
        data["lanes"],
        file=file,
        where="[lanes]",
        required=("count", "width_m"),
        optional=("shoulder_m", "right_edge_t_m"),
    )
    count = lanes.data["count"]
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise lanes.error("count", "a positive integer", count)
    width = lanes.number("width_m", positive=True)
    _within(lanes, "width_m", width, lane_width_problem)
    start = _Table(
        data.get("start", {}),
        file=file,
        where="[start]",
        required=(),
        optional=("x_m", "y_m", "heading_deg"),
    )
    segments = []
    rows = data["plan_view"]
    if not isinstance(rows, list) or not rows:
        raise RoadFileError(f"{file}: [[plan_view]]: expected an array of segment tables")
    for i, row in enumerate(rows):
        where = f"[[plan_view]] #{i + 1}"
        kind = row.get("type") if isinstance(row, dict) else None
        if kind not in SEGMENT_TYPES:
            near = difflib.get_close_matches(str(kind), SEGMENT_TYPES, n=1)
            hint = f"; did you mean '{near[0]}'?" if near else ""
            raise RoadFileError(
                f"{file}: {where}.type: expected one of {', '.join(SEGMENT_TYPES)}, "
                f"got {kind!r}{hint}"
            )
        need = {
            "line": (),
            "arc": ("curvature_1pm",),
            "spiral": ("curvature_start_1pm", "curvature_end_1pm"),
        }[kind]
        seg = _Table(row, file=file, where=where, required=("type", "length_m", *need))
        length = seg.number("length_m", positive=True)
        _within(seg, "length_m", length, segment_length_problem)
        if kind == "line":
            k0 = k1 = 0.0
        elif kind == "arc":
            k0 = k1 = seg.number("curvature_1pm")
        else:
            k0, k1 = seg.number("curvature_start_1pm"), seg.number("curvature_end_1pm")
        for key in need:
            _within(seg, key, seg.number(key), curvature_problem)
        segments.append(
            Segment(kind=kind, length_m=length, curvature_start_1pm=k0, curvature_end_1pm=k1)
        )
    total = sum(seg.length_m for seg in segments)
    if road_length_problem(total):
        raise RoadFileError(
            f"{file}: [[plan_view]]: expected {road_length_problem(total)}, got {total:g} m"
        )
    pv = PlanView(
        segments,
        x0_m=start.number("x_m", 0.0),
        y0_m=start.number("y_m", 0.0),
        heading0_rad=math.radians(start.number("heading_deg", 0.0)),
    )
    for a, b in (("elevation", "grade_stations"), ("superelevation", "bank_stations")):
        if a in data and b in data:
            raise RoadFileError(f"{file}: give either [[{a}]] records or [{b}], not both")
    if "elevation" in data:
        elevation = _records(data["elevation"], file=file, name="elevation")
    elif "grade_stations" in data:
        tab, s, g = _stations(
            data["grade_stations"],
            file=file,
            name="grade_stations",
            value_key="grade_pct",
            scale=0.01,
            extra=("z0_m",),
        )
        elevation = elevation_from_grades(stations_m=s, grades=g, z0_m=tab.number("z0_m", 0.0))
    else:
        elevation = CubicProfile.zero()
    if "superelevation" in data:
        superelevation = _records(data["superelevation"], file=file, name="superelevation")
    elif "bank_stations" in data:
        _, s, b = _stations(
            data["bank_stations"],
            file=file,
            name="bank_stations",
            value_key="bank_deg",
            scale=math.pi / 180.0,
        )
        superelevation = piecewise_linear(stations_m=s, values=b)
    else:
        superelevation = CubicProfile.zero()
    top.number("design_speed_kph", None, positive=True)
    return Road(
        name=top.string("name"),
        plan_view=pv,
        elevation=elevation,
        superelevation=superelevation,
        lane_count=count,
        lane_width_m=width,
        right_edge_t_m=lanes.number("right_edge_t_m", -0.5 * count * width),
        shoulder_m=lanes.number("shoulder_m", 1.0, nonnegative=True),
        source=file,
    )


def builtin_road_names() -> list[str]:
    """Names of the built-in roads (world/roads/*.toml)."""
    return sorted(p.stem for p in BUILTIN_DIR.glob("*.toml"))


def load_road(name_or_path: str | Path) -> Road:
    """Load a built-in road by name, a `.toml` road file or an OpenDRIVE `.xodr` file."""
    path = Path(name_or_path)
    if path.suffix == "" and str(name_or_path) in builtin_road_names():
        path = BUILTIN_DIR / f"{name_or_path}.toml"
    if not path.is_file():
        raise RoadFileError(
            f"{name_or_path}: no such road file and not a built-in road name "
            f"(expected a .toml or .xodr path or one of: {', '.join(builtin_road_names())})"
        )
    if path.suffix == ".xodr":
        from mjdrive.world.opendrive import load_opendrive

        return load_opendrive(path)
    if path.suffix != ".toml":
        raise RoadFileError(f"{path}: expected a .toml or .xodr road file")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise RoadFileError(f"{path}: not valid TOML ({exc})") from exc
    return parse_road_toml(data, file=str(path))
