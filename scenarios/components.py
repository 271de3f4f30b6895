"""Fills a run's stack slots: built-ins by name, user components by import path, entry point or
Python object; checks them against the slot's protocol and records where each came from.

A scenario file that names an import path runs that code when the run is built, as a Python
file would: treat it like one. Nothing is imported that the scenario does not name, and each
imported component is announced on stderr. `run.toml` records, per user slot, the import path,
the package and its version (or the module file and its SHA-256 when it is not installed).
"""

from __future__ import annotations

import copy
import hashlib
import importlib
import inspect
import sys
from collections.abc import Callable, Mapping
from importlib.machinery import PathFinder
from importlib.metadata import PackageNotFoundError, packages_distributions, version
from pathlib import Path
from typing import Any

from mjdrive.scenarios.component_specs import is_import_path, registered_component
from mjdrive.scenarios.config import ScenarioError
from mjdrive.scenarios.protocols import PROTOCOLS, SIGNATURES, SLOTS, ComponentContext
from mjdrive.scenarios.stack_io import LateralOutput, LongitudinalOutput

# What a `step` must accept, as a probe binding of its signature.
_CALL = {
    "estimator": ((None,), {}),
    "lead_estimator": ((), {"radar": None, "sample": None}),
    "lateral": ((None,), {}),
    "longitudinal": ((None,), {}),
}


def _announce(text: str) -> None:
    print(f"mjdrive: {text}", file=sys.stderr)


def _error(slot: str, label: str, text: str) -> ScenarioError:
    return ScenarioError(f"scenario: 'stack.{slot}' = '{label}': {text}")


def _import_module(slot: str, label: str, name: str, import_dir: str):
    """Import `name`, looking in `import_dir` first (as Python looks beside a script)."""
    top = name.split(".")[0]
    local = PathFinder.find_spec(top, [import_dir]) if import_dir else None
    if local is not None and top in sys.modules:
        loaded = getattr(sys.modules[top], "__file__", None)
        if loaded and local.origin and Path(loaded).resolve() != Path(local.origin).resolve():
            raise _error(
                slot, label, f"module '{top}' is already imported from {loaded}, but the "
                f"scenario's folder {import_dir} holds another"
            )  # fmt: skip
    if local is not None:
        sys.path.insert(0, import_dir)
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as exc:
        if exc.name is not None and name.startswith(exc.name):
            where = f"{import_dir} or sys.path" if import_dir else "sys.path"
            raise _error(
                slot, label, f"no module named '{exc.name}' (looked in {where}; is the package "
                "installed, or the module beside the scenario file?)"
            ) from exc  # fmt: skip
        raise _error(slot, label, f"importing '{name}' failed: {exc}") from exc
    except Exception as exc:
        raise _error(slot, label, f"importing '{name}' raised {type(exc).__name__}: {exc}") from exc
    finally:
        if local is not None:
            sys.path.remove(import_dir)


def load_factory(slot: str, label: str, import_path: str, import_dir: str = "") -> Callable:
    """The object an import path `module:Attribute` names."""
    module_name, _, attribute = import_path.partition(":")
    obj: Any = _import_module(slot, label, module_name, import_dir)
    for part in attribute.split("."):
        if not hasattr(obj, part):
            raise _error(slot, label, f"module '{module_name}' has no attribute '{attribute}'")
        obj = getattr(obj, part)
    if not callable(obj):
        raise _error(slot, label, f"'{import_path}' is not a class or factory")
    return obj


def construct(slot: str, label: str, factory: Callable, options: dict, context: ComponentContext):
    """`factory(**options)`, plus `context=` when the factory has a `context` parameter."""
    kwargs = dict(options)
    try:
        signature = inspect.signature(factory)
    except (TypeError, ValueError):
        signature = None
    if signature is not None:
        if "context" in signature.parameters:
            kwargs["context"] = context
        try:
            signature.bind(**kwargs)
        except TypeError as exc:
            raise ScenarioError(
                f"scenario: 'stack.{slot}_options' for '{label}': {exc} "
                f"({getattr(factory, '__name__', label)} takes {signature})"
            ) from exc
    try:
        return factory(**kwargs)
    except ScenarioError:
        raise
    except Exception as exc:
        raise _error(slot, label, f"building it raised {type(exc).__name__}: {exc}") from exc


def check_protocol(slot: str, label: str, component: object) -> None:
    """The component has a `step` callable the way the runner calls it, or a clear error."""
    protocol = PROTOCOLS[slot].__name__
    step = getattr(component, "step", None)
    if not callable(step):
        raise _error(
            slot, label, f"{type(component).__name__} has no step() method; the {protocol} "
            f"protocol is {SIGNATURES[slot]}"
        )  # fmt: skip
    try:
        signature = inspect.signature(step)
    except (TypeError, ValueError):
        return
    args, kwargs = _CALL[slot]
    try:
        signature.bind(*args, **kwargs)
    except TypeError as exc:
        raise _error(
            slot, label, f"{type(component).__name__}.step{signature} does not fit the "
            f"{protocol} protocol, {SIGNATURES[slot]} ({exc})"
        ) from exc  # fmt: skip


def _output_problem(slot: str, out: object) -> str | None:
    if slot == "lateral":
        if not isinstance(out, LateralOutput):
            return "a LateralOutput"
        if not isinstance(out.road_wheel_angle_rad, int | float) or not all(
            isinstance(v, int | float) for v in out.details.values()
        ):
            return "a LateralOutput with a float angle and float details"
        return None
    if slot == "longitudinal":
        return None if isinstance(out, LongitudinalOutput) else "a LongitudinalOutput"
    if slot == "estimator":
        from mjdrive.estimation.road_state import RoadStateEstimate

        return None if out is None or isinstance(out, RoadStateEstimate) else (
            "a RoadStateEstimate or None (mjdrive.road_estimate builds one)"
        )  # fmt: skip
    from mjdrive.estimation.lead_ukf_config import LeadEstimate

    if not (isinstance(out, tuple) and len(out) == 2 and isinstance(out[1], dict)):
        return "a tuple (LeadEstimate | None, dict of predictions)"
    return None if out[0] is None or isinstance(out[0], LeadEstimate) else "a LeadEstimate or None"


class CheckedComponent:
    """A user component in the loop: every output is checked against the slot's protocol, so a
    wrong return type stops the run with an error naming the key (not deep in the recorder)."""

    def __init__(self, slot: str, label: str, component: object) -> None:
        self.slot, self.label, self.component = slot, label, component

    def step(self, *args: Any, **kwargs: Any) -> Any:
        out = self.component.step(*args, **kwargs)
        problem = _output_problem(self.slot, out)
        if problem:
            raise _error(
                self.slot, self.label, f"step() returned {type(out).__name__}; the "
                f"{PROTOCOLS[self.slot].__name__} protocol returns {problem}"
            )  # fmt: skip
        return out


def provenance_of(kind: type | Callable, built_by: str) -> dict[str, str]:
    """Where a component's code comes from: import path, package and version, or the module
    file and its SHA-256 when the module is not part of an installed package."""
    module = sys.modules.get(getattr(kind, "__module__", ""), None)
    qualname = getattr(kind, "__qualname__", getattr(kind, "__name__", "?"))
    module_name = getattr(module, "__name__", "?")
    file = getattr(module, "__file__", None) or ""
    if module_name == "__main__" and file:
        module_name = Path(file).stem  # a script's classes import by its file name
    out = {"import_path": f"{module_name}:{qualname}", "built_by": built_by}
    if "<locals>" in qualname:
        out["note"] = "defined inside a function: not importable, the run cannot be repeated"
    top = module_name.split(".")[0]
    for dist in packages_distributions().get(top, []):
        try:
            out.update(package=dist, version=version(dist))
            return out
        except PackageNotFoundError:
            continue
    if file:
        out.update(file=str(Path(file).resolve()))
        out["sha256"] = hashlib.sha256(Path(file).read_bytes()).hexdigest()
    return out


class StackBuilder:
    """Builds each slot of one run (built-in, named in the scenario, or given by the caller)."""

    def __init__(
        self,
        scenario: dict[str, Any],
        *,
        context: Callable[[str], ComponentContext],
        given: Mapping[str, object] | None = None,
    ) -> None:
        unknown = set(given or {}) - set(SLOTS)
        if unknown:
            raise ScenarioError(f"components: unknown slot(s) {', '.join(sorted(unknown))}; "
                                f"the slots are {', '.join(SLOTS)}")  # fmt: skip
        self._scenario, self._context, self._given = scenario, context, dict(given or {})
        self._provenance: dict[str, dict[str, str]] = {}

    def build(self, slot: str, builtin: Callable[[], Any]) -> Any:
        stack = self._scenario["stack"]
        spec, options = stack[slot], stack[f"{slot}_options"]
        if slot in self._given:
            return self._from_caller(slot, self._given[slot], options)
        if not is_import_path(spec) and registered_component(slot, spec) is None:
            if options:
                raise ScenarioError(
                    f"scenario: 'stack.{slot}_options' is for components named by import path; "
                    f"the built-in '{spec}' takes its options from its own table"
                )
            return builtin()
        registered = None if is_import_path(spec) else registered_component(slot, spec)
        import_path = registered.import_path if registered else spec
        factory = load_factory(slot, spec, import_path, stack["import_dir"])
        component = construct(slot, spec, factory, options, self._context(slot))
        check_protocol(slot, spec, component)
        record = provenance_of(factory, built_by="scenario")
        record["import_path"] = import_path
        if registered is not None:
            record.update(registered_as=spec, package=registered.package,
                          version=registered.version)  # fmt: skip
        self._note(slot, spec, record, "imports")
        return CheckedComponent(slot, spec, component)

    def _from_caller(self, slot: str, given: object, options: dict) -> CheckedComponent:
        is_factory = isinstance(given, type) or (
            callable(given) and not callable(getattr(given, "step", None))
        )
        kind = given if is_factory else type(given)
        record = provenance_of(kind, built_by="caller")  # type: ignore[arg-type]
        label = record["import_path"]
        if is_factory:
            component = construct(slot, label, given, options, self._context(slot))  # type: ignore[arg-type]
        else:
            component = given
            if options:
                raise ScenarioError(
                    f"scenario: 'stack.{slot}_options' cannot apply to an already built "
                    f"{type(given).__name__}; pass the class instead"
                )
            record["note"] = record.get("note", "constructed by the caller; arguments not recorded")
        check_protocol(slot, label, component)
        self._note(slot, label, record, "uses the caller's")
        return CheckedComponent(slot, label, component)

    def _note(self, slot: str, label: str, record: dict[str, str], verb: str) -> None:
        previous = self._scenario["stack"]["provenance"].get(slot)
        if isinstance(previous, dict):
            for key in ("version", "sha256"):
                if previous.get(key) and record.get(key) and previous[key] != record[key]:
                    _announce(
                        f"stack.{slot}: the scenario recorded {key} {previous[key]} of "
                        f"{previous.get('import_path')}; this run uses {record[key]}"
                    )
        origin = (
            f"{record['package']} {record['version']}" if "package" in record
            else f"{record.get('file', '?')}, not an installed package"
        )  # fmt: skip
        _announce(f"stack.{slot} {verb} {record['import_path']} ({origin})")
        self._provenance[slot] = {**record, "label": label}

    def recorded_scenario(self) -> dict[str, Any]:
        """The scenario as run: caller-given slots named by their import path, and the
        provenance of every user component (`stack.provenance`), for `run.toml`."""
        if not self._provenance:
            return self._scenario
        out = copy.deepcopy(self._scenario)
        stack = out["stack"]
        for slot, record in self._provenance.items():
            label = record.pop("label")
            if record["built_by"] == "caller":
                stack[slot] = record["import_path"]
                if record.get("file") and not stack["import_dir"]:
                    stack["import_dir"] = str(Path(record["file"]).parent)
            elif slot not in self._given:
                stack[slot] = label
        stack["provenance"] = {slot: dict(r) for slot, r in self._provenance.items()}
        return out
