"""Routes through an OpenDRIVE network: which roads, in which direction, in which lane.

A route is a chain of roads, each driven whole from the contact point where it is entered to
its other end (the first road from the route's start). The ego's lane follows the lane links:
across laneSections by the lanes' predecessor/successor ids, across road links by the same
ids, into a junction by the connection's laneLinks. A lane that ends (no link, width ~ 0 at
its end) merges into its neighbour towards the reference line: the section where it tapers is
driven as a blend from the ending lane's centre into the neighbour's (`LaneSpan.merge_into`).

`route_from_ids` checks an explicit list of road ids against the links (a link that does not
exist is refused, naming both roads); `shortest_route` finds the shortest chain (by length,
Dijkstra over (road, direction, lane)) from a start road and lane to a goal road.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass

from mjdrive.world.opendrive_model import OdrRoad, OpenDriveNetwork
from mjdrive.world.road_errors import RoadFileError

_ENDING_WIDTH_M = 0.05  # a lane narrower than this at its end has ended


@dataclass(frozen=True)
class LaneSpan:
    """The ego lane over one laneSection of one road (stations of that road, s0 < s1)."""

    section: int
    lane_id: int
    s0_m: float
    s1_m: float
    merge_into: int | None = None


@dataclass(frozen=True)
class RouteStep:
    """One road of a route: driven with `direction` (+1 = increasing s), its ego-lane spans in
    driving order."""

    road: OdrRoad
    direction: int
    spans: tuple[LaneSpan, ...]

    @property
    def entry_lane(self) -> int:
        return self.spans[0].lane_id

    @property
    def exit_lane(self) -> int:
        last = self.spans[-1]
        return last.merge_into if last.merge_into is not None else last.lane_id


def default_lane(road: OdrRoad, direction: int, s_m: float) -> int:
    """The driving lane nearest the reference line whose traffic runs in `direction`."""
    sec = road.sections[road.section_index(s_m)]
    ids = [i for i, ln in sec.lanes.items() if ln.kind == "driving"]
    ids = [i for i in ids if road.driving_direction(i) == direction]
    if not ids:
        raise RoadFileError(f"road '{road.road_id}' has no driving lane in direction {direction}")
    return min(ids, key=abs)


def follow_lane(road: OdrRoad, direction: int, lane_id: int, s_entry_m: float) -> tuple:
    """Spans of the ego lane from station `s_entry_m` to the road's end in `direction`."""
    k = road.section_index(s_entry_m if direction > 0 else s_entry_m - 1e-9)
    spans: list[LaneSpan] = []
    lane = lane_id
    while True:
        sec = road.sections[k]
        if lane not in sec.lanes:
            raise RoadFileError(
                f"road '{road.road_id}': lane {lane} does not exist in the laneSection at "
                f"s = {sec.s_m:g} m (lanes {sorted(sec.lanes)})"
            )
        lo, hi = sec.s_m, road.section_end_m(k)
        lo, hi = (max(lo, s_entry_m), hi) if direction > 0 else (lo, min(hi, s_entry_m))
        nxt = k + direction
        link = sec.lanes[lane].successor if direction > 0 else sec.lanes[lane].predecessor
        end_s = hi if direction > 0 else lo
        merge = None
        if 0 <= nxt < len(road.sections):
            if link is None and lane in road.sections[nxt].lanes:
                width_end = road.lane_borders(end_s, k)[lane]
                if abs(width_end[1] - width_end[0]) > _ENDING_WIDTH_M:
                    link = lane  # no link written, the same lane carries on
            if link is None:
                merge = _merge_target(road, k, lane, end_s)
        spans.append(LaneSpan(k, lane, lo, hi, merge))
        if not 0 <= nxt < len(road.sections):
            return tuple(spans)
        lane = link if link is not None else merge
        if lane not in road.sections[nxt].lanes:
            raise RoadFileError(
                f"road '{road.road_id}': lane {lane} does not continue into the laneSection at "
                f"s = {road.sections[nxt].s_m:g} m"
            )
        k = nxt


def _merge_target(road: OdrRoad, k: int, lane: int, end_s: float) -> int:
    borders = road.lane_borders(end_s, k)[lane]
    inner = lane - (1 if lane > 0 else -1)
    if abs(borders[1] - borders[0]) > _ENDING_WIDTH_M or inner == 0:
        raise RoadFileError(
            f"road '{road.road_id}': lane {lane} has no link into the next laneSection at "
            f"s = {end_s:g} m and does not end there (width {abs(borders[1] - borders[0]):.2f} m)"
        )
    return inner


def _exits(net: OpenDriveNetwork, road: OdrRoad, direction: int, lane: int):
    """(next road, its direction, entry lane) reachable from the end driven towards."""
    end = "end" if direction > 0 else "start"
    link = road.successor if direction > 0 else road.predecessor
    if link is None:
        return []
    sec = road.sections[-1 if direction > 0 else 0]
    lane_link = sec.lanes[lane].successor if direction > 0 else sec.lanes[lane].predecessor
    out = []
    if link.element_type == "road":
        nxt = net.roads.get(link.element_id)
        if nxt is not None and lane_link is not None:
            out.append((nxt, 1 if link.contact_point == "start" else -1, lane_link))
        return out
    junction = net.junctions.get(link.element_id)
    if junction is None:
        raise RoadFileError(
            f"road '{road.road_id}' links to a missing junction '{link.element_id}'"
        )
    for c in junction.connections:
        if c.incoming != road.road_id or lane not in c.lane_links:
            continue
        nxt = net.roads.get(c.connecting)
        if nxt is None:
            continue
        # the connecting road must touch this road's `end` at the contact point it is entered
        back = nxt.predecessor if c.contact_point == "start" else nxt.successor
        if (
            back is not None
            and back.element_type == "road"
            and (back.element_id != road.road_id or back.contact_point != end)
        ):
            continue
        out.append((nxt, 1 if c.contact_point == "start" else -1, c.lane_links[lane]))
    return out


def _step(road: OdrRoad, direction: int, lane: int, s_entry: float | None = None) -> RouteStep:
    if road.driving_direction(lane) != direction:
        raise RoadFileError(
            f"road '{road.road_id}': lane {lane} carries traffic the other way ({road.rule}); "
            f"driving it towards {'increasing' if direction > 0 else 'decreasing'} s is refused"
        )
    if s_entry is None:
        s_entry = 0.0 if direction > 0 else road.length_m
    return RouteStep(road, direction, follow_lane(road, direction, lane, s_entry))


def _start_direction(net: OpenDriveNetwork, road: OdrRoad, following: OdrRoad) -> int:
    for direction in (1, -1):
        link = road.successor if direction > 0 else road.predecessor
        if link is None:
            continue
        if link.element_type == "road" and link.element_id == following.road_id:
            return direction
        if link.element_type == "junction":
            j = net.junctions.get(link.element_id)
            if j and any(
                c.incoming == road.road_id and c.connecting == following.road_id
                for c in j.connections
            ):
                return direction
        if link.element_type == "junction" and link.element_id == following.junction:
            return direction
    raise RoadFileError(
        f"{net.file}: route: road '{road.road_id}' has no link to road '{following.road_id}'"
    )


def route_from_ids(
    net: OpenDriveNetwork, ids: list[str], *, lane: int | None = None
) -> list[RouteStep]:
    """The route through the roads `ids` in order, from lane `lane` (None: the default lane)."""
    missing = [i for i in ids if i not in net.roads]
    if missing:
        raise RoadFileError(
            f"{net.file}: route: no road with id {missing} (roads: {', '.join(net.roads)})"
        )
    first = net.roads[ids[0]]
    if len(ids) == 1:
        direction = 1 if lane is None else first.driving_direction(lane)
    else:
        direction = _start_direction(net, first, net.roads[ids[1]])
    start_s = 0.0 if direction > 0 else first.length_m
    steps = [
        _step(first, direction, default_lane(first, direction, start_s) if lane is None else lane)
    ]
    for nxt_id in ids[1:]:
        cur = steps[-1]
        options = [
            o for o in _exits(net, cur.road, cur.direction, cur.exit_lane) if o[0].road_id == nxt_id
        ]
        if not options:
            reach = sorted(
                {o[0].road_id for o in _exits(net, cur.road, cur.direction, cur.exit_lane)}
            )
            raise RoadFileError(
                f"{net.file}: route: no link from road '{cur.road.road_id}' (lane "
                f"{cur.exit_lane}) to road '{nxt_id}'; from there the lane leads to "
                f"{reach or 'no road'}"
            )
        road, direction, entry = options[0]
        steps.append(_step(road, direction, entry))
    return steps


def shortest_route(
    net: OpenDriveNetwork, *, start: str, lane: int, goal: str, station_m: float = 0.0
) -> list[RouteStep]:
    """Shortest chain of roads (by driven length) from `start` in `lane` to `goal`. The route
    covers the start road from the end it is entered at; the lane is followed from station
    `station_m` of the start road (a lane that opens later along the road needs it)."""
    for rid in (start, goal):
        if rid not in net.roads:
            raise RoadFileError(f"{net.file}: route: no road with id '{rid}'")
    road = net.roads[start]
    direction = road.driving_direction(lane)
    first = _step(road, direction, lane, s_entry=station_m)
    seen: set = set()
    heap = [(0.0, 0, [first])]
    counter = 1
    while heap:
        cost, _, steps = heapq.heappop(heap)
        cur = steps[-1]
        if cur.road.road_id == goal and len(steps) > 1 or (start == goal and len(steps) == 1):
            return steps
        key = (cur.road.road_id, cur.direction, cur.entry_lane)
        if key in seen:
            continue
        seen.add(key)
        for nxt, d, entry in _exits(net, cur.road, cur.direction, cur.exit_lane):
            try:
                step = _step(nxt, d, entry)
            except RoadFileError:
                continue
            heapq.heappush(heap, (cost + nxt.length_m, counter, [*steps, step]))
            counter += 1
    raise RoadFileError(
        f"{net.file}: route: road '{goal}' cannot be reached from road '{start}' lane {lane} "
        "through the links"
    )
