"""Sweep specs: a base scenario, fixed `--set` overrides and axes, expanded into runs.

    [sweep]
    name = "robust-est-road"
    base = "est-road"            # built-in scenario name, or a path relative to this file
    set = ["duration_s=60"]      # fixed overrides (`--set` syntax)
    mode = "monte-carlo"         # or "product"
    samples = 100                # monte-carlo: run count; product: runs per grid point
    seed = 1                     # seeds every random draw
    metrics = ["grade_err_rms_deg"]   # summarised and plotted (the table keeps every metric)
    worst = "grade_err_rms_deg"  # ranked by --record worst:K
    worst_is = "max"             # "max", "min" or "abs"
    quick_set = ["duration_s=20"]     # `--quick` (and `mjdrive reproduce --quick`) overrides
    quick_samples = 6            # --quick: monte-carlo run count, or product runs kept
    limit = 0                    # keep at most this many runs, evenly spread (0: all)

    [axes."vehicle.plant_overrides.chassis.mass_kg"]
    uniform = [1320.0, 1980.0]   # or grid / choice (lists), normal = [mean, std],
                                 # log_uniform = [lo, hi], integers = [lo, hi]
    also = []                    # more keys that take the same value
    labels = []                  # names for grid/choice values (the table column shows them)
    quick = []                   # grid/choice/sets: the values (or labels) kept by --quick

    [axes.controller]            # a column name: each value is a list of `--set` overrides
    sets = [["stack.longitudinal=\"acc-lq\"", "acc.config.lq={weight_gap=0.1}"], [...]]
    labels = ["lq:g0.1", ...]    # required with sets (the column shows them)

An axis key is any scenario key in `--set` syntax, or `derive.NAME` for an input of the
spec's `derive` rule (scenarios/sweep/derive.py); a `sets` axis sets several keys per value
(points that are not a product, e.g. controllers with different weight keys) and multiplies
like a grid. In product mode the grids multiply and the random axes are drawn once per run;
in monte-carlo mode every axis is drawn per run (a grid as a uniform choice). Draws come from
one `numpy.random.Generator(seed)` in run order, so a spec and seed give the same runs on any
number of workers.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mjdrive.scenarios.config import ScenarioError, _literal, named_toml

BUILTIN_DIR = Path(__file__).resolve().parent.parent / "sweeps"
KINDS = ("grid", "choice", "uniform", "normal", "log_uniform", "integers", "sets")
LISTED = ("grid", "choice", "sets")  # kinds whose values are listed (labels, quick)
SWEEP_KEYS = (
    "name", "description", "base", "set", "mode", "samples", "seed", "metrics", "worst",
    "worst_is", "derive", "quick_set", "quick_samples", "limit",
)  # fmt: skip
AXIS_KEYS = (*KINDS, "also", "labels", "quick")


@dataclass(frozen=True)
class Axis:
    key: str
    kind: str
    values: tuple[Any, ...]
    also: tuple[str, ...] = ()
    labels: tuple[str, ...] = ()
    quick: tuple[Any, ...] = ()  # the values (or labels) `shortened()` keeps

    @property
    def is_grid(self) -> bool:
        return self.kind in ("grid", "sets")

    def quick_subset(self) -> Axis:
        """This axis with only its `quick` values (itself when it has none)."""
        from dataclasses import replace

        if not self.quick:
            return self
        names = self.labels or self.values
        keep = [i for i, name in enumerate(names) if name in self.quick]
        labels = tuple(self.labels[i] for i in keep) if self.labels else ()
        values = tuple(self.values[i] for i in keep)
        return replace(self, values=values, labels=labels, quick=())

    def draw(self, rng: np.random.Generator) -> tuple[Any, int | None]:
        """(value, index of a listed value or None) for one run."""
        if self.kind in LISTED:
            index = int(rng.integers(len(self.values)))
            return self.values[index], index
        a, b = self.values
        if self.kind == "uniform":
            return float(rng.uniform(a, b)), None
        if self.kind == "normal":
            return float(rng.normal(a, b)), None
        if self.kind == "log_uniform":
            return float(math.exp(rng.uniform(math.log(a), math.log(b)))), None
        return int(rng.integers(a, b + 1)), None

    def column_value(self, value: Any, index: int | None) -> Any:
        """What the table shows: the label, the scalar, or the TOML literal of a table/list."""
        if index is not None and self.labels:
            return self.labels[index]
        if isinstance(value, dict | list):
            return _literal(value)
        return value


@dataclass(frozen=True)
class SweepSpec:
    name: str
    description: str
    base: str
    fixed: tuple[str, ...]
    mode: str
    samples: int
    seed: int
    axes: tuple[Axis, ...]
    metrics: tuple[str, ...]
    worst: str
    worst_is: str
    derive: str
    quick_set: tuple[str, ...] = ()
    quick_samples: int = 0
    source: str = ""
    limit: int = 0  # at most this many runs, evenly spread over the expansion (0: all)

    def shortened(self) -> SweepSpec:
        """The quick version (`mjdrive reproduce --quick`): quick_set appended to the fixed
        overrides; quick_samples runs (monte-carlo) or at most that many, evenly spread over
        the grid (product)."""
        from dataclasses import replace

        quick = replace(
            self,
            fixed=self.fixed + self.quick_set,
            quick_set=(),
            quick_samples=0,
            axes=tuple(a.quick_subset() for a in self.axes),
        )
        if not self.quick_samples:
            return quick
        if self.mode == "monte-carlo":
            return replace(quick, samples=self.quick_samples)
        return replace(quick, limit=self.quick_samples)

    def to_dict(self) -> dict[str, Any]:
        sweep = {
            "name": self.name, "description": self.description, "base": self.base,
            "set": list(self.fixed), "mode": self.mode, "samples": self.samples,
            "seed": self.seed, "metrics": list(self.metrics), "worst": self.worst,
            "worst_is": self.worst_is, "derive": self.derive,
        }  # fmt: skip
        if self.limit:
            sweep["limit"] = self.limit
        axes = {}
        for axis in self.axes:
            table: dict[str, Any] = {axis.kind: list(axis.values)}
            if axis.also:
                table["also"] = list(axis.also)
            if axis.labels:
                table["labels"] = list(axis.labels)
            if axis.quick:
                table["quick"] = list(axis.quick)
            axes[axis.key] = table
        return {"sweep": sweep, "axes": axes}

    @property
    def hash(self) -> str:
        """Identifies the campaign: same spec, same hash (for --resume)."""
        text = json.dumps(self.to_dict(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def to_toml(self) -> str:
        d = self.to_dict()
        lines = [f"# mjdrive sweep spec (resolved); spec hash {self.hash}", "[sweep]"]
        lines += [f"{k} = {_literal(v)}" for k, v in d["sweep"].items()]
        for key, table in d["axes"].items():
            lines += ["", f"[axes.{_literal(key)}]"]
            lines += [f"{k} = {_literal(v)}" for k, v in table.items()]
        return "\n".join(lines) + "\n"


@dataclass
class RunPlan:
    """One run of a campaign: its id, the values of the axes and its `--set` overrides."""

    run_id: int
    columns: dict[str, Any]
    overrides: list[str]
    derived: dict[str, Any] = field(default_factory=dict)


def builtin_sweep_names() -> list[str]:
    return sorted(p.stem for p in BUILTIN_DIR.glob("*.toml"))


def sweep_file(name_or_path: str | Path) -> Path:
    found = named_toml(name_or_path, BUILTIN_DIR, what="sweep spec")
    if found is not None:
        return found
    raise ScenarioError(
        f"unknown sweep spec '{name_or_path}' (built-in: {', '.join(builtin_sweep_names())}; "
        "or give a path to a .toml file)"
    )


def _err(source: str, key: str, expected: str, got: Any) -> ScenarioError:
    return ScenarioError(f"{source}: '{key}' must be {expected}, got {got!r}")


def _strings(source: str, key: str, value: Any) -> tuple[str, ...]:
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise _err(source, key, "a list of strings", value)
    return tuple(value)


def _axis(source: str, key: str, table: Any) -> Axis:
    where = f"axes.{key}"
    if not isinstance(table, dict):
        raise _err(source, where, "a table such as {uniform = [lo, hi]}", table)
    unknown = [k for k in table if k not in AXIS_KEYS]
    kinds = [k for k in table if k in KINDS]
    if unknown or len(kinds) != 1:
        raise ScenarioError(
            f"{source}: '{where}' needs exactly one of {', '.join(KINDS)} "
            f"(plus optional also, labels, quick); got keys {', '.join(table) or 'none'}"
        )
    kind, values = kinds[0], table[kinds[0]]
    if not isinstance(values, list) or not values:
        raise _err(source, f"{where}.{kind}", "a non-empty list", values)
    if kind == "sets" and not all(
        isinstance(v, list) and v and all(isinstance(x, str) for x in v) for v in values
    ):
        raise _err(source, f"{where}.sets", "a list of non-empty lists of `--set` strings", values)
    if kind not in LISTED:
        numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)
        if len(values) != 2 or not numeric or not all(math.isfinite(v) for v in values):
            raise _err(source, f"{where}.{kind}", "two finite numbers [a, b]", values)
        a, b = values
        if kind == "normal" and b < 0:
            raise _err(source, f"{where}.normal", "[mean, std >= 0]", values)
        if kind in ("uniform", "integers") and b < a:
            raise _err(source, f"{where}.{kind}", "[lo, hi] with lo <= hi", values)
        if kind == "log_uniform" and not 0 < a <= b:
            raise _err(source, f"{where}.log_uniform", "[lo, hi] with 0 < lo <= hi", values)
        if kind == "integers" and not all(isinstance(v, int) for v in values):
            raise _err(source, f"{where}.integers", "two integers [lo, hi]", values)
    labels = _strings(source, f"{where}.labels", table.get("labels", []))
    if labels and (kind not in LISTED or len(labels) != len(values)):
        raise _err(source, f"{where}.labels", f"one label per {kind} value", list(labels))
    if kind == "sets" and (not labels or len(set(labels)) != len(labels)):
        raise _err(source, f"{where}.labels", "one distinct label per sets value", list(labels))
    also = _strings(source, f"{where}.also", table.get("also", []))
    if also and kind == "sets":
        raise _err(source, f"{where}.also", "empty for a sets axis (each set names its keys)", also)
    quick = table.get("quick", [])
    names = labels or tuple(values)
    if not isinstance(quick, list) or (quick and kind not in LISTED):
        raise _err(source, f"{where}.quick", "a list of grid/choice/sets values or labels", quick)
    missing = [q for q in quick if q not in names]
    if missing:
        known = f"values or labels of the axis ({list(names)})"
        raise _err(source, f"{where}.quick", known, missing)
    return Axis(
        key=key, kind=kind, values=tuple(values), also=also, labels=labels, quick=tuple(quick)
    )


def parse_spec(data: dict[str, Any], *, source: str, base_dir: Path | None = None) -> SweepSpec:
    """Validate a spec table (as read from TOML); every error names the file and the key."""
    from mjdrive.scenarios.sweep.derive import DERIVE_RULES

    unknown = [k for k in data if k not in ("sweep", "axes")]
    if unknown or not isinstance(data.get("sweep"), dict):
        raise ScenarioError(f"{source}: a sweep spec has a [sweep] table and [axes.KEY] tables")
    s = data["sweep"]
    for key in s:
        if key not in SWEEP_KEYS:
            raise ScenarioError(
                f"{source}: unknown key 'sweep.{key}' (known: {', '.join(SWEEP_KEYS)})"
            )
    base = s.get("base")
    if not isinstance(base, str) or not base:
        raise _err(source, "sweep.base", "a scenario name or .toml path", base)
    if base.endswith(".toml") and base_dir is not None and not Path(base).is_absolute():
        base = str((base_dir / base).resolve())
    mode = s.get("mode", "product")
    if mode not in ("product", "monte-carlo"):
        raise _err(source, "sweep.mode", "'product' or 'monte-carlo'", mode)
    ints = {}
    for key, default, low in (
        ("samples", 1, 1), ("seed", 0, 0), ("quick_samples", 0, 0), ("limit", 0, 0),
    ):  # fmt: skip
        value = s.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise _err(source, f"sweep.{key}", f"an integer >= {low}", value)
        ints[key] = value
    worst_is = s.get("worst_is", "abs")
    if worst_is not in ("max", "min", "abs"):
        raise _err(source, "sweep.worst_is", "'max', 'min' or 'abs'", worst_is)
    derive = s.get("derive", "")
    if derive and derive not in DERIVE_RULES:
        raise _err(source, "sweep.derive", f"one of {', '.join(DERIVE_RULES)}", derive)
    axes_table = data.get("axes", {})
    if not isinstance(axes_table, dict):
        raise _err(source, "axes", "tables [axes.KEY]", axes_table)
    axes = tuple(_axis(source, k, v) for k, v in axes_table.items())
    for axis in axes:
        if axis.key.startswith("derive.") and axis.key[7:] not in DERIVE_RULES.get(derive, ()):
            raise ScenarioError(
                f"{source}: 'axes.{axis.key}' is not an input of sweep.derive = '{derive}'"
            )
    name = s.get("name", Path(source).stem)
    if not isinstance(name, str) or not name:
        raise _err(source, "sweep.name", "a non-empty string", name)
    return SweepSpec(
        name=name,
        description=str(s.get("description", "")),
        base=base,
        fixed=_strings(source, "sweep.set", s.get("set", [])),
        mode=mode,
        samples=ints["samples"],
        seed=ints["seed"],
        axes=axes,
        metrics=_strings(source, "sweep.metrics", s.get("metrics", [])),
        worst=str(s.get("worst", "")),
        worst_is=worst_is,
        derive=derive,
        quick_set=_strings(source, "sweep.quick_set", s.get("quick_set", [])),
        quick_samples=ints["quick_samples"],
        source=source,
        limit=ints["limit"],
    )


def load_spec(name_or_path: str | Path) -> SweepSpec:
    path = sweep_file(name_or_path)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: malformed TOML: {exc}") from exc
    return parse_spec(data, source=str(path), base_dir=path.parent)


def expand(spec: SweepSpec) -> list[RunPlan]:
    """Every run of the campaign, in a fixed order (run ids 0..n-1)."""
    rng = np.random.default_rng(spec.seed)
    grids = [a for a in spec.axes if a.is_grid] if spec.mode == "product" else []
    points = list(itertools.product(*[range(len(a.values)) for a in grids])) or [()]
    if spec.mode == "monte-carlo":
        points = [()] * spec.samples
        repeats = 1
    else:
        repeats = spec.samples
    plans: list[RunPlan] = []
    for point in points:
        chosen = {a.key: (a.values[i], i) for a, i in zip(grids, point, strict=True)}
        for _ in range(repeats):
            values = dict(chosen)
            for axis in spec.axes:
                if axis.key not in values:
                    values[axis.key] = axis.draw(rng)
            plans.append(_plan(spec, len(plans), values))
    if spec.limit and spec.limit < len(plans):
        keep = np.unique(np.linspace(0, len(plans) - 1, spec.limit).round().astype(int))
        plans = [plans[i] for i in keep]
    return plans


def _plan(spec: SweepSpec, run_id: int, values: dict[str, tuple[Any, int | None]]) -> RunPlan:
    columns, overrides, derived = {}, [], {}
    for axis in spec.axes:
        value, index = values[axis.key]
        columns[axis.key] = axis.column_value(value, index)
        if axis.key.startswith("derive."):
            derived[axis.key[7:]] = value
            continue
        if axis.kind == "sets":
            overrides.extend(value)
            continue
        for key in (axis.key, *axis.also):
            overrides.append(f"{key}={_literal(copy.deepcopy(value))}")
    return RunPlan(run_id=run_id, columns=columns, overrides=overrides, derived=derived)
