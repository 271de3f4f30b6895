"""The truth boundary: estimators and controllers never reach MuJoCo, the plant or the truth."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

FORBIDDEN_EVERYWHERE = ("mujoco", "dm_control", "scenarios")
ALLOWED_PROJECT = {
    "estimation": ("models", "vehicle.bus", "world.superelevation", "estimation"),
    "control": ("models", "vehicle.bus", "world.superelevation", "estimation", "control"),
}


def _imports(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    names: list[str] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.extend(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.append(node.module)
            names.extend(f"{node.module}.{alias.name}" for alias in node.names)
    # Judge project modules by their path inside the one namespace: "mjdrive.vehicle.bus" is
    # "vehicle.bus".
    return [n.removeprefix("mjdrive.") for n in names]


def _project_module(name: str) -> bool:
    return name.split(".")[0] in {
        "models",
        "world",
        "vehicle",
        "estimation",
        "control",
        "scenarios",
        "benchmarks",
    }


@pytest.mark.parametrize("package", sorted(ALLOWED_PROJECT))
def test_stack_imports_only_bus_params_and_map(package: str) -> None:
    offences = []
    for path in sorted((ROOT / package).rglob("*.py")):
        for name in _imports(path):
            top = name.split(".")[0]
            if top in FORBIDDEN_EVERYWHERE:
                offences.append(f"{path.relative_to(ROOT)} imports {name}")
            elif _project_module(name):
                allowed = ALLOWED_PROJECT[package]
                # `from vehicle import bus` gives "vehicle" and "vehicle.bus": judge the longest.
                if not any(name == a or name.startswith(a + ".") for a in allowed) and not any(
                    a.startswith(name + ".") or a == name for a in allowed
                ):
                    offences.append(f"{path.relative_to(ROOT)} imports {name}")
    assert not offences, "truth boundary crossed:\n" + "\n".join(offences)


def test_bus_module_imports_numpy_and_stdlib_only() -> None:
    names = _imports(ROOT / "vehicle" / "bus.py")
    allowed = {"numpy", "math", "dataclasses", "__future__"}  # numpy and the standard library
    assert all(n.split(".")[0] in allowed for n in names), names


def test_vehicle_package_init_imports_nothing() -> None:
    """Importing `vehicle.bus` must not pull in MuJoCo through `vehicle/__init__.py`."""
    assert _imports(ROOT / "vehicle" / "__init__.py") == []


def test_world_does_not_import_the_stack() -> None:
    offences = [
        f"{path.relative_to(ROOT)} imports {name}"
        for path in sorted((ROOT / "world").rglob("*.py"))
        for name in _imports(path)
        if name.split(".")[0] in {"vehicle", "estimation", "control", "scenarios"}
    ]
    assert not offences, offences
