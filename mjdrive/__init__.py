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

_API = {
    "sweep": ("mjdrive.scenarios.sweep", "sweep"),
}


def __getattr__(name: str) -> Any:
    if name in _API:
        module_name, attribute = _API[name]
        return getattr(import_module(module_name), attribute)
    raise AttributeError(f"module 'mjdrive' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_API])
