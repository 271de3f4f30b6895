"""mjdrive: a MuJoCo vehicle testbed for disturbance-aware driver-assistance controllers.

Every module lives under this one namespace (`mjdrive.models`, `mjdrive.world`,
`mjdrive.vehicle`, `mjdrive.estimation`, `mjdrive.control`, `mjdrive.scenarios`,
`mjdrive.benchmarks`); the repository keeps them as top-level folders and the build maps them
here. Importing `mjdrive` itself is cheap: the public API below loads on first use.
"""

from __future__ import annotations

from importlib import import_module
from importlib.metadata import PackageNotFoundError, version
from typing import Any

try:
    __version__ = version("mjdrive")
except PackageNotFoundError:  # a source tree that was never installed
    __version__ = "0+unknown"

_API: dict[str, tuple[str, str]] = {
    # run scenarios from Python (scenarios/api.py, docs/api.md)
    "load_scenario": ("mjdrive.scenarios.api", "load_scenario"),
    "run": ("mjdrive.scenarios.api", "run"),
    "compare": ("mjdrive.scenarios.api", "compare"),
    "Scenario": ("mjdrive.scenarios.api", "Scenario"),
    "Result": ("mjdrive.scenarios.api", "Result"),
    "Comparison": ("mjdrive.scenarios.api", "Comparison"),
    "metric_table": ("mjdrive.scenarios.api", "metric_table"),
    "ScenarioError": ("mjdrive.scenarios.config", "ScenarioError"),
    # the slots' protocols and what a factory may receive (scenarios/protocols.py)
    "RoadEstimator": ("mjdrive.scenarios.protocols", "RoadEstimator"),
    "LeadEstimator": ("mjdrive.scenarios.protocols", "LeadEstimator"),
    "LateralController": ("mjdrive.scenarios.protocols", "LateralController"),
    "LongitudinalController": ("mjdrive.scenarios.protocols", "LongitudinalController"),
    "ComponentContext": ("mjdrive.scenarios.protocols", "ComponentContext"),
    "road_estimate": ("mjdrive.scenarios.protocols", "road_estimate"),
    "registered_components": ("mjdrive.scenarios.component_specs", "registered_components"),
    # the bus types components see and return
    "LateralInputs": ("mjdrive.scenarios.stack_io", "LateralInputs"),
    "LateralOutput": ("mjdrive.scenarios.stack_io", "LateralOutput"),
    "LongitudinalInputs": ("mjdrive.scenarios.stack_io", "LongitudinalInputs"),
    "LongitudinalOutput": ("mjdrive.scenarios.stack_io", "LongitudinalOutput"),
    "Estimates": ("mjdrive.scenarios.stack_io", "Estimates"),
    "RoadStateEstimate": ("mjdrive.estimation.road_state", "RoadStateEstimate"),
    "SensorSample": ("mjdrive.vehicle.bus", "SensorSample"),
    "LanePreview": ("mjdrive.vehicle.bus", "LanePreview"),
    "RadarSample": ("mjdrive.vehicle.bus", "RadarSample"),
    "LeadBroadcast": ("mjdrive.vehicle.bus", "LeadBroadcast"),
    "VehicleParams": ("mjdrive.models.params", "VehicleParams"),
    # campaigns on Dask distributed (scenarios/sweep/, README "Campaigns")
    "sweep": ("mjdrive.scenarios.sweep", "sweep"),
}


def __getattr__(name: str) -> Any:
    if name in _API:
        module_name, attribute = _API[name]
        return getattr(import_module(module_name), attribute)
    raise AttributeError(f"module 'mjdrive' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_API])
