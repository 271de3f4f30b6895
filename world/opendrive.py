"""OpenDRIVE import: a road, or a route through a network, of an ASAM OpenDRIVE `.xodr` file.

`world.opendrive_network` reads the file (roads, links, lanes, junctions; what is not read is
named in one warning), `world.opendrive_route` chains roads into a route and follows the ego
lane, `world.route_road` turns the route into one `Road` (checked for continuity at every
joint) whose `lanes` (`world.route_lanes.RouteLanes`) give every lane border and the ego lane's
true centre along it. A single-road file is the route of its one road.
"""

from __future__ import annotations

from pathlib import Path

from mjdrive.world.opendrive_model import OpenDriveNetwork
from mjdrive.world.opendrive_network import load_network
from mjdrive.world.opendrive_route import route_from_ids, shortest_route
from mjdrive.world.road import Road
from mjdrive.world.road_errors import RoadFileError
from mjdrive.world.route_road import build_route_road


def route_road(
    net: OpenDriveNetwork,
    *,
    route: list[str] | None = None,
    lane: int | None = None,
    start_road: str | None = None,
    goal_road: str | None = None,
    start_station_m: float = 0.0,
    shoulder_m: float = 1.0,
) -> Road:
    """The `Road` of a route: an explicit list of road ids (optionally from `lane`), or the
    shortest route from `start_road` in `lane` to `goal_road`; a one-road file needs neither."""
    if route and (start_road or goal_road):
        raise RoadFileError(f"{net.file}: give either a route or a start and goal road, not both")
    if start_road or goal_road:
        if not (start_road and goal_road and lane):
            raise RoadFileError(
                f"{net.file}: a route search needs a start road, a lane (OpenDRIVE id, e.g. -1) "
                "and a goal road"
            )
        steps = shortest_route(
            net, start=start_road, lane=lane, goal=goal_road, station_m=start_station_m
        )
    elif route:
        steps = route_from_ids(net, [str(r) for r in route], lane=lane)
    elif len(net.roads) == 1:
        steps = route_from_ids(net, list(net.roads), lane=lane)
    else:
        raise RoadFileError(
            f"{net.file}: a network of {len(net.roads)} roads needs a route (road.route = "
            "[road ids]) or road.start_road, road.lane and road.goal_road; roads: "
            + ", ".join(net.roads)
        )
    ids = [s.road.road_id for s in steps]
    only = next(iter(net.roads.values()))
    name = (
        (only.name or Path(net.file).stem)
        if len(net.roads) == 1
        else (f"{Path(net.file).stem}:" + "-".join(ids))
    )
    return build_route_road(steps, file=net.file, name=name, shoulder_m=shoulder_m)


def load_opendrive(path: str | Path, *, shoulder_m: float = 1.0, **route) -> Road:
    """Load an `.xodr` file as a `Road` (see `route_road` for the route keywords)."""
    return route_road(load_network(path), shoulder_m=shoulder_m, **route)
