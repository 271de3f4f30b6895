"""Where the acc-pareto fronts are measured: the spec's own platoon windows (behind car 2, the
issue's targets), behind the other recorded followers, and behind the HWFET drive cycle.

Every venue is the built-in spec `acc-pareto` (scenarios/sweeps/acc-pareto.toml) with its
controller axis unchanged, so every family's settings are the same everywhere; a venue
changes the base scenario, the window grid, the derive rule and, for the followers, adds a
`front` axis (which platoon car the ego follows, the car ahead of it seen by the radar too).
A window is then one (front, start) pair.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path

from mjdrive.scenarios.studies.acc_pareto import CONTROLLER_AXIS, WINDOW_AXIS, merge_tables
from mjdrive.scenarios.sweep.spec import Axis, SweepSpec, load_spec

SPEC = "acc-pareto"
FRONT_AXIS = "front"
QUICK_EVERY = 4  # --quick: every 4th window of a venue's own grid


def follower_vehicles(car: int) -> str:
    """`--set` of the platoon's car `car` ahead of the ego and car `car - 1` ahead of it (its
    spacing is set per window by derive 'platoon-window')."""
    return (
        f'traffic.vehicles=[{{id = {car}, driver = "trace", column = "Speed{car}", '
        f'gap_m = 5.0, time_gap_s = 1.665}}, {{id = {car - 1}, driver = "trace", '
        f'column = "Speed{car - 1}", gap_m = 20.0}}]'
    )


@dataclass(frozen=True)
class Venue:
    name: str
    where: str  # for the report's case name
    base: str = ""  # "": the spec's
    derive: str | None = None  # None: the spec's
    fixed: tuple[str, ...] = ()  # appended to the spec's `set`
    windows_s: tuple[float, ...] = ()  # (): the spec's window grid
    fronts: tuple[int, ...] = ()  # platoon cars the ego follows (a `front` axis)
    targets: bool = False  # the targets apply here (else reported)

    @property
    def window_keys(self) -> tuple[str, ...]:
        return (FRONT_AXIS, WINDOW_AXIS) if self.fronts else (WINDOW_AXIS,)


VENUES: dict[str, Venue] = {
    v.name: v
    for v in (
        Venue("platoon", "windows of 30 s of the FHWA platoon trace behind car 2", targets=True),
        Venue(
            "followers",
            "windows of 30 s behind the recorded followers cars 3, 4 and 5",
            windows_s=tuple(31.0 + 240.0 * k for k in range(9)),
            fronts=(3, 4, 5),
        ),
        Venue(
            "hwfet",
            "windows of 30 s behind the HWFET drive cycle",
            base="acc-traffic-cycle",
            derive="lead-window",
            fixed=("metrics.settle_s=0.0",),
            windows_s=tuple(30.0 * k for k in range(25)),
        ),
    )
}


def keep_controllers(axis: Axis, labels: tuple[str, ...]) -> Axis:
    """The controller axis with only the settings `labels` (in the axis's order); a label the
    spec does not have is an error naming it."""
    missing = [lab for lab in labels if lab not in axis.labels]
    if missing:
        raise ValueError(f"acc_pareto_venues: controller labels not in the spec '{SPEC}': "
                         f"{missing} (expected labels of its controller axis, e.g. "
                         f"{axis.labels[0]!r})")  # fmt: skip
    keep = [i for i, lab in enumerate(axis.labels) if lab in labels]
    return replace(axis, values=tuple(axis.values[i] for i in keep),
                   labels=tuple(axis.labels[i] for i in keep), quick=())  # fmt: skip


def venue_spec(
    venue: Venue, *, quick: bool = False, controllers: tuple[str, ...] = (), every: int = 1
) -> SweepSpec:
    """The campaign of `venue` (the spec's quick version with `quick`); `controllers` keeps
    only those settings of the controller axis (labels; (): all), `every` every n-th window
    of the venue's grid (on top of `quick`'s)."""
    if every < 1:
        raise ValueError(f"acc_pareto_venues: every must be >= 1, got {every}")
    spec = load_spec(SPEC)
    spec = spec.shortened() if quick else spec
    if controllers or every > 1:
        spec = replace(spec, axes=tuple(
            keep_controllers(a, controllers) if a.key == CONTROLLER_AXIS and controllers
            else replace(a, values=a.values[::every]) if a.key == WINDOW_AXIS and every > 1
            else a for a in spec.axes))  # fmt: skip
    if venue.name == "platoon":
        return spec
    axes = []
    if venue.fronts:
        labels = tuple(f"car{car}" for car in venue.fronts)
        sets = tuple([follower_vehicles(car)] for car in venue.fronts)
        axes.append(Axis(key=FRONT_AXIS, kind="sets", values=sets, labels=labels))
    for axis in spec.axes:
        if axis.key == WINDOW_AXIS and venue.windows_s:
            values = venue.windows_s[:: (QUICK_EVERY if quick else 1) * every]
            axis = Axis(key=WINDOW_AXIS, kind="grid", values=values)
        axes.append(axis)
    return replace(
        spec,
        name=f"{SPEC}-{venue.name}",
        description=f"{spec.description}; {venue.where}",
        base=venue.base or spec.base,
        derive=spec.derive if venue.derive is None else venue.derive,
        fixed=spec.fixed + venue.fixed,
        axes=tuple(axes),
    )


def load_campaign(folders: list[Path], merge_into: list[Path]):
    """(table, case name) of a finished campaign: `folders` are the parts of one campaign,
    whose families replace those of the `merge_into` campaigns (`acc_pareto.merge_tables`)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    for folder in (*merge_into, *folders):
        if not (folder / "runs.parquet").is_file():
            raise ValueError(f"{folder / 'runs.parquet'}: no campaign table there")
    summary = folders[0] / "summary.json"
    name = json.loads(summary.read_text()).get("name", SPEC) if summary.is_file() else SPEC
    case = f"{name} ({', '.join(str(f) for f in (*folders, *merge_into))})"
    parts = [pq.read_table(f / "runs.parquet") for f in folders]
    earlier = [pq.read_table(f / "runs.parquet") for f in merge_into]
    return merge_tables([*earlier, pa.concat_tables(parts, promote_options="permissive")]), case
