"""A per-process cache of loaded roads, so a process that runs many scenarios on one road
(an `mjdrive sweep` worker) parses it, and tessellates its surface (world/surface.py caches
per road object), once instead of per run.

A road file is keyed by its resolved path, modification time and size, so an edited file is
reloaded; roads are immutable (`world.road.Road` is frozen), so sharing one is safe.
"""

from __future__ import annotations

import functools
from pathlib import Path

from mjdrive.world.road import Road
from mjdrive.world.road_file import BUILTIN_DIR, builtin_road_names, load_road


@functools.lru_cache(maxsize=16)
def _load(path: str, mtime_ns: int, size: int) -> Road:
    return load_road(path)


def cached_road(name_or_path: str | Path) -> Road:
    """`load_road`, cached per process (errors are raised by `load_road`, never cached)."""
    path = Path(name_or_path)
    if path.suffix == "" and str(name_or_path) in builtin_road_names():
        path = BUILTIN_DIR / f"{name_or_path}.toml"
    if not path.is_file():
        return load_road(name_or_path)
    stat = path.stat()
    return _load(str(path.resolve()), stat.st_mtime_ns, stat.st_size)
