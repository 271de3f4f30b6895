"""The public Python API (exported as `mjdrive.load_scenario`, `mjdrive.run`, `mjdrive.compare`).

    import mjdrive
    scenario = mjdrive.load_scenario("lk-bank", overrides={"duration_s": 30.0})
    result = mjdrive.run(scenario, lateral=MyKeeper, out="runs/mine")
    result.metrics["offset_max_abs_m"], result.trace["truth/lateral_offset_m"], result.folder

A slot (`lateral`, `longitudinal`, `estimator`, `lead_estimator`) takes a built-in or
registered name or an import path (a string, as in a scenario file), a class or factory (built
with the slot's `stack.<slot>_options` and, if it asks, a `ComponentContext`), or a built
object. Runs go through the same engine as `mjdrive run` (`scenarios/outputs.py`,
`scenarios/comparison.py`) and write the same output folder. Docs: docs/api.md.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from mjdrive.scenarios.comparison import run_comparison, run_labelled
from mjdrive.scenarios.config import (
    ScenarioError,
    override_resolved,
    resolve_scenario,
    to_toml,
)
from mjdrive.scenarios.outputs import RunOutputs, run_built
from mjdrive.scenarios.protocols import SLOTS
from mjdrive.scenarios.runner import ScenarioRun

Overrides = Mapping[str, object] | Sequence[str] | None


def _freeze(value: Any) -> Any:
    if isinstance(value, dict):
        return MappingProxyType({k: _freeze(v) for k, v in value.items()})
    if isinstance(value, list):
        return tuple(_freeze(v) for v in value)
    return value


def _thaw(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {k: _thaw(v) for k, v in value.items()}
    if isinstance(value, tuple | list):
        return [_thaw(v) for v in value]
    return value


@dataclass(frozen=True, slots=True)
class StackChoice:
    """The component named for each slot (built-in name, registered name or import path)."""

    estimator: str
    lead_estimator: str
    lateral: str
    longitudinal: str


@dataclass(frozen=True, slots=True)
class Scenario:
    """A resolved, validated scenario (defaults <- file <- overrides), read-only.

    The typed fields are the ones most scripts read; `config` is the whole resolved scenario
    as a read-only mapping (the schema of `scenarios/config.py`, km/h and degrees as in files),
    `get("road.lane")` reads one dotted key."""

    name: str
    kind: str
    description: str
    duration_s: float
    seed: int
    stack: StackChoice
    config: Mapping[str, Any]

    @classmethod
    def from_resolved(cls, resolved: dict[str, Any]) -> Scenario:
        return cls(
            name=resolved["name"],
            kind=resolved["kind"],
            description=resolved["description"],
            duration_s=resolved["duration_s"],
            seed=resolved["seed"],
            stack=StackChoice(**{slot: resolved["stack"][slot] for slot in SLOTS}),
            config=_freeze(resolved),
        )

    def get(self, key: str) -> Any:
        """The value of a dotted key (`"initial.speed_kph"`)."""
        node: Any = self.config
        for part in key.split("."):
            if not isinstance(node, Mapping) or part not in node:
                raise ScenarioError(f"scenario '{self.name}' has no key '{key}'")
            node = node[part]
        return _thaw(node)

    def to_dict(self) -> dict[str, Any]:
        """A mutable deep copy of the resolved scenario (the engine's form)."""
        return _thaw(self.config)

    def to_toml(self) -> str:
        return to_toml(self.to_dict())

    def with_overrides(self, overrides: Overrides) -> Scenario:
        """A new scenario with dotted-key overrides (`{"duration_s": 10.0}` or
        `["duration_s=10"]`), validated as `--set` is."""
        return Scenario.from_resolved(_apply(self.to_dict(), overrides))


def _apply(resolved: dict[str, Any], overrides: Overrides) -> dict[str, Any]:
    if not overrides:
        return resolved
    if isinstance(overrides, str):
        raise ScenarioError("overrides: give a mapping {key: value} or a list of 'key=value'")
    if isinstance(overrides, Mapping):
        return override_resolved(resolved, {k: _thaw(v) for k, v in overrides.items()})
    from mjdrive.scenarios.config import parse_override

    return override_resolved(resolved, dict(parse_override(text) for text in overrides))


def load_scenario(name_or_path: str | Path, overrides: Overrides = None) -> Scenario:
    """A built-in scenario by name, or a TOML file by path, with overrides applied."""
    if isinstance(overrides, Sequence) and not isinstance(overrides, str):
        return Scenario.from_resolved(resolve_scenario(str(name_or_path), list(overrides)))
    return Scenario.from_resolved(_apply(resolve_scenario(str(name_or_path)), overrides))


@dataclass(frozen=True, slots=True)
class Result:
    """One finished (or interrupted) run: its metrics, its trace as arrays and its folder.

    `trace` maps every recorded channel (`truth/lateral_offset_m`, `sensors/ay_mps2`,
    `pairs/bank_deg/estimate`, ...) and `time_s` to a numpy array; `scenario` is the scenario
    as run (caller-given components named by import path, with their provenance)."""

    scenario: Scenario
    metrics: Mapping[str, float]
    trace: Mapping[str, np.ndarray]
    folder: Path
    completed: bool
    summary: str

    def table(self, keys: Sequence[str] | None = None) -> str:
        """The metrics (or the given ones) as an aligned two-column table."""
        return metric_table({"value": self.metrics}, keys)


@dataclass(frozen=True, slots=True)
class Comparison:
    """Variants of one scenario, run on the same road and seed: one `Result` per label and
    the merged metrics (`<metric>_<label>`, as `metrics.json` in the folder)."""

    scenario: Scenario
    runs: Mapping[str, Result]
    metrics: Mapping[str, float]
    folder: Path
    summary: str

    def table(self, keys: Sequence[str] | None = None) -> str:
        """One row per metric, one column per variant."""
        return metric_table({label: r.metrics for label, r in self.runs.items()}, keys)


def metric_table(
    columns: Mapping[str, Mapping[str, float]], keys: Sequence[str] | None = None
) -> str:
    """Metrics side by side: one row per key, one column per run."""
    names = list(keys) if keys is not None else sorted({k for m in columns.values() for k in m})
    width = max([len(n) for n in names] + [6])
    labels = list(columns)
    cols = [max(len(label), 10) for label in labels]
    lines = [
        f"{'metric':<{width}}  "
        + "  ".join(f"{lb:>{w}}" for lb, w in zip(labels, cols, strict=True))
    ]
    for name in names:
        cells = [columns[lb].get(name, float("nan")) for lb in labels]
        lines.append(f"{name:<{width}}  " + "  ".join(
            f"{v:>{w}}" if isinstance(v, str) else f"{v:>{w}.4g}"  # end_reason, plant_path
            for v, w in zip(cells, cols, strict=True)))  # fmt: skip
    return "\n".join(lines)


def _result(as_run: dict[str, Any], outputs: RunOutputs) -> Result:
    trace = outputs.trace
    arrays: dict[str, np.ndarray] = {}
    if trace is not None:
        arrays = {"time_s": trace.time_s, **{name: trace.column(name) for name in trace.names()}}
        for array in arrays.values():
            array.setflags(write=False)
    return Result(
        scenario=Scenario.from_resolved(as_run),
        metrics=MappingProxyType(dict(outputs.metrics)),
        trace=MappingProxyType(arrays),
        folder=outputs.folder,
        completed=outputs.completed,
        summary=outputs.summary,
    )


def _prepare(
    scenario: Scenario | str | Path,
    slots: Mapping[str, object],
    overrides: Overrides,
    duration_s: float | None,
) -> tuple[dict[str, Any], dict[str, object]]:
    """(the resolved scenario with string slots and the duration applied, the object slots)."""
    base = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    resolved = _apply(base.to_dict(), overrides)
    named = {f"stack.{s}": v for s, v in slots.items() if isinstance(v, str)}
    if duration_s is not None:
        named["duration_s"] = float(duration_s)
    resolved = _apply(resolved, named)
    if resolved["kind"] != "drive":
        raise ScenarioError(
            f"scenario '{resolved['name']}' is a '{resolved['kind']}' study, not a drive"
        )
    objects = {s: v for s, v in slots.items() if v is not None and not isinstance(v, str)}
    return resolved, objects


def run(
    scenario: Scenario | str | Path,
    *,
    lateral: object = None,
    longitudinal: object = None,
    estimator: object = None,
    lead_estimator: object = None,
    out: str | Path | None = None,
    duration_s: float | None = None,
    record: bool = True,
    overrides: Overrides = None,
) -> Result:
    """Run one scenario with any slot replaced; writes `out` (default `runs/<name>`) as
    `mjdrive run` does (`record=False`: no `recording.rrd`) and returns the `Result`."""
    slots = {"lateral": lateral, "longitudinal": longitudinal, "estimator": estimator,
             "lead_estimator": lead_estimator}  # fmt: skip
    resolved, objects = _prepare(scenario, slots, overrides, duration_s)
    if resolved["compare"]["key"]:
        raise ScenarioError(
            f"scenario '{resolved['name']}' has a [compare] table: use mjdrive.compare()"
        )
    built = ScenarioRun(resolved, components=objects)  # validates before anything is written
    folder = Path(out) if out is not None else Path("runs") / resolved["name"]
    return _result(built.scenario, run_built(built, folder, record=record))


def _check_variants(variants: Mapping[str, Mapping[str, object]]) -> None:
    """Labels are folder names; a built component object belongs to one variant only."""
    seen: dict[int, str] = {}
    for label, spec in variants.items():
        if not isinstance(label, str) or not label or "/" in label:
            raise ScenarioError(f"compare: variant label {label!r} must be a non-empty name")
        for slot in SLOTS:
            value = spec.get(slot)
            if value is None or isinstance(value, str | type):
                continue
            if id(value) in seen:
                raise ScenarioError(
                    f"compare: variants '{seen[id(value)]}' and '{label}' share one "
                    f"{type(value).__name__} object in '{slot}'; give the class instead"
                )
            seen[id(value)] = label


def compare(
    scenario: Scenario | str | Path,
    variants: Mapping[str, Mapping[str, object]] | None = None,
    *,
    out: str | Path | None = None,
    duration_s: float | None = None,
    record: bool = True,
) -> Comparison:
    """Run variants of one scenario on the same road and seed into `<out>/<label>/`.

    Each variant maps slot names (`lateral`, ...) to components and any other dotted key to a
    scenario value: `{"pid": {"lateral": PidKeeper}, "nobank":
    {"lane_keeper.use_bank_estimate": False}}`. Without `variants`, the scenario's own
    `[compare]` table is run, as `mjdrive run` does. Give classes, not built objects, for
    components used in several variants (each run needs its own state)."""
    base = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    if variants is None:
        resolved, _ = _prepare(base, {}, None, duration_s)
        folder = Path(out) if out is not None else Path("runs") / resolved["name"]
        outputs = run_comparison(resolved, folder, record=record)
        return Comparison(base, MappingProxyType({}), MappingProxyType(dict(outputs.metrics)),
                          outputs.folder, outputs.summary)  # fmt: skip
    if not variants:
        raise ScenarioError("compare: give at least one variant")
    _check_variants(variants)
    runs = []
    for label, spec in variants.items():
        slots = {k: v for k, v in spec.items() if k in SLOTS}
        others = {k: v for k, v in spec.items() if k not in SLOTS}
        resolved, objects = _prepare(base, slots, others, duration_s)
        resolved["name"] = f"{base.name}-{label}"
        resolved["compare"] = {"key": "", "values": [], "labels": []}
        runs.append((label, ScenarioRun(resolved, components=objects)))
    root = _apply(base.to_dict(), None if duration_s is None else {"duration_s": duration_s})
    root["compare"] = {"key": "", "values": [], "labels": []}  # the variants replace it
    folder = Path(out) if out is not None else Path("runs") / base.name
    kept: dict[str, RunOutputs] = {}
    as_run = {label: built.scenario for label, built in runs}  # the runs are released as they end
    merged = run_labelled(root, runs, folder, record=record, keep=kept)
    results = {label: _result(as_run[label], outputs) for label, outputs in kept.items()}
    return Comparison(
        scenario=base,
        runs=MappingProxyType(results),
        metrics=MappingProxyType(dict(merged.metrics)),
        folder=merged.folder,
        summary=merged.summary,
    )
