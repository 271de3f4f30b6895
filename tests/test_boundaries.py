"""The import rules of `docs/architecture.md`, read from its table and checked on every module.

The table is the rule (no copy of it here): a change to the documented boundaries changes what
this test enforces, and an import that the table does not allow fails with the file and name.
"""

from __future__ import annotations

import re
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
from import_graph import PACKAGES, ROOT, import_cycles, import_graph, imported_names

ARCHITECTURE = ROOT / "docs" / "architecture.md"


@dataclass(frozen=True)
class Rule:
    """One row: `scope` is a package folder ("vehicle") or a file ("vehicle/bus.py")."""

    scope: str
    everything: bool
    third_party: tuple[str, ...]
    project: tuple[str, ...]


def _rules() -> dict[str, Rule]:
    text = ARCHITECTURE.read_text()
    section = text[text.index("## Who may import whom") :]
    rules: dict[str, Rule] = {}
    for line in section.splitlines()[1:]:
        if line.startswith("## "):
            break
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 3 or not cells[0].startswith("`"):
            continue
        scope = cells[0].strip("`").rstrip("/")
        allowed = re.sub(r"\([^)]*\)", "", cells[1])  # remarks in parentheses
        items = [item.strip() for item in allowed.split(",") if item.strip()]
        everything = items and items[0].startswith("everything")
        third = tuple(i for i in items if not i.startswith("`") and not everything)
        project = tuple(i.split("`")[1] for i in items if i.startswith("`"))
        rules[scope] = Rule(scope, bool(everything), third, project)
    return rules


RULES = _rules()


def _rule_for(path: Path) -> Rule:
    relative = path.relative_to(ROOT).as_posix()
    if relative in RULES:
        return RULES[relative]
    return RULES[relative.split("/")[0]]


def _allowed(name: str, allowed: tuple[str, ...]) -> bool:
    # `from vehicle import bus` gives "vehicle" and "vehicle.bus": a package on the way to an
    # allowed module is fine, the module itself is judged on its full name.
    return any(name == a or name.startswith(a + ".") or a.startswith(name + ".") for a in allowed)


def test_table_is_read() -> None:
    assert {"models", "world", "vehicle", "vehicle/bus.py", "estimation", "control"} <= set(RULES)
    assert "numpy" in RULES["vehicle/bus.py"].third_party
    assert "vehicle.bus" in RULES["estimation"].project


def test_every_package_has_a_row() -> None:
    packages = {*PACKAGES, "mjdrive"}
    assert packages <= set(RULES), f"no row in docs/architecture.md for {packages - set(RULES)}"


@pytest.mark.parametrize("scope", sorted(s for s, r in RULES.items() if not r.everything))
def test_imports_follow_the_architecture_table(scope: str) -> None:
    target = ROOT / scope
    paths = [target] if target.suffix == ".py" else sorted(target.rglob("*.py"))
    package = scope.split("/")[0]
    offences = []
    for path in paths:
        rule = _rule_for(path)
        if rule.scope != scope:
            continue  # a file with its own row is judged by that row
        for name in imported_names(path):
            top = name.split(".")[0]
            if top in sys.stdlib_module_names or top == "__future__":
                continue
            if top in PACKAGES or top == "mjdrive":
                own = name == package or name.startswith(package + ".")
                if rule.scope.endswith(".py"):
                    own = False  # a file's own row lists everything it may import
                if not own and not _allowed(name, rule.project):
                    offences.append(f"{path.relative_to(ROOT)} imports {name}")
            elif not _allowed(name, rule.third_party):
                offences.append(f"{path.relative_to(ROOT)} imports {name} (third-party)")
    assert not offences, "docs/architecture.md rule broken:\n" + "\n".join(offences)


def test_vehicle_package_init_imports_nothing() -> None:
    """Importing `vehicle.bus` must not pull in MuJoCo through `vehicle/__init__.py`."""
    assert imported_names(ROOT / "vehicle" / "__init__.py") == []


def test_no_import_circles() -> None:
    cycles = import_cycles(import_graph())
    assert not cycles, "import circles:\n" + "\n".join(" <-> ".join(c) for c in cycles)


def test_every_project_import_resolves() -> None:
    """Each `from mjdrive.x import name` in the project, inside functions too, names a module
    or an attribute that exists (a local import is not run until its function is)."""
    import ast
    import importlib

    missing = []
    for path in sorted(p for package in PACKAGES for p in (ROOT / package).rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if not (isinstance(node, ast.ImportFrom) and (node.module or "").startswith("mjdrive")):
                continue
            module = importlib.import_module(node.module)
            for alias in node.names:
                if hasattr(module, alias.name):
                    continue
                try:
                    importlib.import_module(f"{node.module}.{alias.name}")
                except ImportError:
                    missing.append(f"{path.relative_to(ROOT)}: {node.module} has no {alias.name}")
    assert not missing, "\n".join(missing)
