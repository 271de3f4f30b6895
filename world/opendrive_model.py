"""The OpenDRIVE network's data model: roads with their links, lane sections, lanes and the
junctions' connections, as `world.opendrive_network.load_network` reads them from a file."""

from __future__ import annotations

from dataclasses import dataclass, field

from mjdrive.world.lateral_shape import RoadShape
from mjdrive.world.planview import PlanView
from mjdrive.world.planview_curves import find_interval
from mjdrive.world.profiles import CubicProfile


@dataclass(frozen=True)
class LinkRef:
    """A road's predecessor or successor: a road (with its contact point) or a junction."""

    element_type: str
    element_id: str
    contact_point: str | None


@dataclass(frozen=True)
class Lane:
    """One lane of a section: width records (sOffset from the section start), lane links."""

    lane_id: int
    kind: str
    width: CubicProfile
    predecessor: int | None
    successor: int | None
    heights: tuple[tuple[float, float, float], ...] = ()  # (sOffset, inner, outer), `height`

    def width_m(self, ds: float) -> float:
        return float(self.width.evaluate(ds))


@dataclass(frozen=True)
class LaneSection:
    s_m: float
    lanes: dict[int, Lane]


@dataclass(frozen=True)
class Connection:
    connection_id: str
    incoming: str
    connecting: str
    contact_point: str
    lane_links: dict[int, int]


@dataclass(frozen=True)
class Junction:
    junction_id: str
    name: str
    connections: tuple[Connection, ...]


@dataclass(frozen=True, eq=False)
class OdrRoad:
    """One `<road>` in its own frame (station s from 0 to length, lateral t positive left)."""

    road_id: str
    name: str
    length_m: float
    junction: str
    rule: str
    plan_view: PlanView
    elevation: CubicProfile
    superelevation: CubicProfile
    lane_offset: CubicProfile
    sections: tuple[LaneSection, ...]
    predecessor: LinkRef | None
    successor: LinkRef | None
    speeds: tuple[tuple[float, float], ...] = ()  # (s_m, max speed m/s), road type records
    crossfall_left: CubicProfile = field(default_factory=CubicProfile.zero)  # rad, t > 0 side
    crossfall_right: CubicProfile = field(default_factory=CubicProfile.zero)
    shape: RoadShape | None = None  # lateralProfile/shape records
    _section_s: list = field(default_factory=list, repr=False)

    def __post_init__(self) -> None:
        self._section_s.extend(sec.s_m for sec in self.sections)

    def section_index(self, s_m: float) -> int:
        return find_interval(self._section_s, s_m)

    def section_end_m(self, index: int) -> float:
        return self.sections[index + 1].s_m if index + 1 < len(self.sections) else self.length_m

    def lane_borders(self, s_m: float, index: int | None = None) -> dict[int, tuple[float, float]]:
        """{lane id: (t of the inner border, t of the outer border)} at station s, in the
        section `index` (default: the section containing s)."""
        k = self.section_index(s_m) if index is None else index
        sec = self.sections[k]
        ds = s_m - sec.s_m
        base = float(self.lane_offset.evaluate(s_m))
        out: dict[int, tuple[float, float]] = {}
        for side in (1, -1):
            t = base
            for lane_id in sorted((i for i in sec.lanes if i * side > 0), key=abs):
                w = sec.lanes[lane_id].width_m(ds)
                out[lane_id] = (t, t + side * w)
                t += side * w
        return out

    def driving_direction(self, lane_id: int) -> int:
        """+1 if traffic in lane `lane_id` drives towards increasing s (RHT: right lanes)."""
        right = lane_id < 0
        return 1 if right == (self.rule == "RHT") else -1


@dataclass(frozen=True, eq=False)
class OpenDriveNetwork:
    file: str
    roads: dict[str, OdrRoad]
    junctions: dict[str, Junction]
    ignored: tuple[str, ...]
