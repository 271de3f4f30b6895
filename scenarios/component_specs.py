"""How a scenario names the component of a stack slot, checked without importing anything.

`stack.<slot>` is one of:
- a built-in name (`rhsc`, `dual-ukf`, ...; `scenarios/config.py` lists them);
- an import path `package.module:Attribute` (the factory, usually a class);
- the name of a component an installed package registers in the `mjdrive.components`
  entry-point group as `<slot>.<name>`, e.g. in the package's pyproject.toml:

      [project.entry-points."mjdrive.components"]
      "lateral.pid-keeper" = "mypkg.keeper:PidKeeper"

Checking a name reads package metadata only; the code is imported when a run is built.
"""

from __future__ import annotations

import difflib
import functools
import re
import sys
from dataclasses import dataclass
from importlib.metadata import entry_points

ENTRY_POINT_GROUP = "mjdrive.components"
_IDENT = r"[A-Za-z_][A-Za-z0-9_]*"
IMPORT_PATH = re.compile(rf"^{_IDENT}(\.{_IDENT})*:{_IDENT}(\.{_IDENT})*$")


def is_import_path(value: str) -> bool:
    """`package.module:Attribute` (a colon marks an import path; built-in names have none)."""
    return ":" in value


@dataclass(frozen=True, slots=True)
class Registered:
    """A component an installed package registers (`mjdrive.components` entry point)."""

    slot: str
    name: str
    import_path: str
    package: str
    version: str


def registered_components(slot: str | None = None) -> list[Registered]:
    """Every registered component (of one slot), from installed packages' metadata."""
    return [r for r in _all_registered(tuple(sys.path)) if slot is None or r.slot == slot]


@functools.lru_cache(maxsize=4)
def _all_registered(search_path: tuple[str, ...]) -> tuple[Registered, ...]:
    """Read once per import search path: scanning every installed distribution's metadata costs
    ~25 ms, and a campaign worker builds thousands of runs (a path added to `sys.path` is seen
    at once; a package installed into a path already searched, by the next process)."""
    found = []
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        ep_slot, _, name = ep.name.partition(".")
        if not name:
            continue
        dist = ep.dist
        found.append(
            Registered(
                slot=ep_slot,
                name=name,
                import_path=ep.value.replace(" ", ""),
                package=dist.name if dist is not None else "",
                version=dist.version if dist is not None else "",
            )
        )
    return tuple(sorted(found, key=lambda r: (r.slot, r.name)))


def registered_component(slot: str, name: str) -> Registered | None:
    matches = [r for r in registered_components(slot) if r.name == name]
    return matches[0] if matches else None


def spec_problem(slot: str, value: str, builtin: tuple[str, ...]) -> str | None:
    """Why `stack.<slot> = value` cannot name a component (None if it can)."""
    if value in builtin:
        return None
    if is_import_path(value):
        if IMPORT_PATH.match(value):
            return None
        return (
            f"'{value}' is not an import path of the form 'package.module:Attribute' "
            "(dotted Python names, one colon)"
        )
    if registered_component(slot, value) is not None:
        return None
    names = [*builtin, *(r.name for r in registered_components(slot))]
    match = difflib.get_close_matches(value, names, n=1, cutoff=0.5)
    hint = f"; did you mean '{match[0]}'?" if match else ""
    return (
        f"'{value}' is not one of {', '.join(names)}{hint} (or give an import path "
        "'package.module:Attribute', or a component registered in the "
        f"'{ENTRY_POINT_GROUP}' entry-point group as '{slot}.<name>')"
    )


def print_components(builtin: dict[str, tuple[str, ...]]) -> None:
    """`mjdrive list`'s components section: built-ins, then registered ones (not imported)."""
    print("components (stack.<slot> = name, or an import path 'package.module:Factory'):")
    for slot, names in builtin.items():
        print(f"  {slot:<15} built-in: {', '.join(names)}")
        for r in registered_components(slot):
            shadowed = " (shadowed by the built-in)" if r.name in names else ""
            print(f"  {'':<15} {r.name} = {r.import_path} ({r.package} {r.version}){shadowed}")
