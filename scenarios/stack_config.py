"""A built-in component's config from a scenario table: unknown keys and bad values refused
with a `ScenarioError` naming the key (`where.key`) and listing the known ones."""

from __future__ import annotations

from dataclasses import fields
from typing import Any

from mjdrive.scenarios.scenario_error import ScenarioError


def config_from(cls, overrides: dict[str, Any], where: str):
    """`cls(**overrides)`, the errors naming `where`'s key."""
    known = {f.name for f in fields(cls) if not f.name.startswith("_")}
    for key in overrides:
        if key not in known:
            raise ScenarioError(
                f"scenario: unknown '{where}.{key}'; known: {', '.join(sorted(known))}"
            )
    try:
        return cls(**overrides)
    except (TypeError, ValueError) as exc:  # the config's own check names the field
        raise ScenarioError(f"scenario: '{where}': {exc}") from exc


def fields_of(obj) -> dict[str, Any]:
    """A dataclass instance's fields by name."""
    return {f.name: getattr(obj, f.name) for f in fields(obj)}
