"""OpenDRIVE networks: every `<road>` of a file with its links, lanes and the `<junction>`s.

Read (ASAM OpenDRIVE 1.4-1.6): planView geometry (line, arc, spiral, poly3, paramPoly3 in both
pRange forms), elevationProfile, lateralProfile (superelevation, crossfall, shape), road links
(predecessor, successor, contactPoint), road type speed records, lanes/laneOffset, every
laneSection with its lanes' width polynomials (sOffset records), heights and lane links, junction
connections with laneLinks, the road `rule` (RHT/LHT). Every other element is ignored and
named in one warning per file (`OpenDriveNetwork.ignored`).
"""

from __future__ import annotations

import math
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from mjdrive.world import xodr_checks
from mjdrive.world.lateral_shape import RoadShape
from mjdrive.world.opendrive_model import (
    Connection,
    Junction,
    Lane,
    LaneSection,
    LinkRef,
    OdrRoad,
    OpenDriveNetwork,
)
from mjdrive.world.planview import PlanView, Segment
from mjdrive.world.planview_curves import ParamCubic
from mjdrive.world.profiles import CubicProfile
from mjdrive.world.road_errors import RoadFileError

READ_ELEMENTS = frozenset(
    [
        "OpenDRIVE",
        "header",
        "road",
        "link",
        "predecessor",
        "successor",
        "type",
        "speed",
        "planView",
        "geometry",
        "line",
        "arc",
        "spiral",
        "poly3",
        "paramPoly3",
        "elevationProfile",
        "elevation",
        "lateralProfile",
        "superelevation",
        "crossfall",
        "shape",
        "lanes",
        "laneOffset",
        "laneSection",
        "left",
        "center",
        "right",
        "lane",
        "width",
        "height",
        "junction",
        "connection",
        "laneLink",
    ]
)
_SPEED_UNITS = {"m/s": 1.0, "km/h": 1.0 / 3.6, "mph": 0.44704}


class OpenDriveIgnoredWarning(UserWarning):
    """Elements of an `.xodr` file that mjdrive does not read (named in the message)."""


def _num(el: ET.Element, key: str, *, file: str, default: float | None = None) -> float:
    raw = el.get(key)
    if raw is None:
        if default is None:
            raise RoadFileError(f"{file}: <{el.tag}> is missing attribute '{key}' (a number)")
        return default
    try:
        v = float(raw)
    except ValueError as exc:
        raise RoadFileError(f"{file}: <{el.tag} {key}='{raw}'>: expected a number") from exc
    if not math.isfinite(v):
        raise RoadFileError(f"{file}: <{el.tag} {key}='{raw}'>: expected a finite number")
    return v


def cubic_records(rows: list[ET.Element], *, file: str, tag: str, key: str = "s") -> CubicProfile:
    """Piecewise cubic from records with `s` (or `sOffset`) and a, b, c, d."""
    if not rows:
        return CubicProfile.zero()
    s = [_num(r, key, file=file) for r in rows]
    if any(b <= a for a, b in zip(s, s[1:], strict=False)):
        raise RoadFileError(f"{file}: <{tag}> records: expected strictly increasing {key}, got {s}")
    coef = [[_num(r, k, file=file, default=0.0) for k in "abcd"] for r in rows]
    return CubicProfile(s_m=np.array(s), coefficients=np.array(coef))


def _link(el: ET.Element | None, *, file: str, where: str) -> LinkRef | None:
    if el is None:
        return None
    kind, eid = el.get("elementType", "road"), el.get("elementId")
    if eid is None or kind not in ("road", "junction"):
        raise RoadFileError(
            f"{file}: {where}: expected elementType 'road' or 'junction' and an elementId"
        )
    cp = el.get("contactPoint")
    if kind == "road" and cp not in ("start", "end"):
        raise RoadFileError(f"{file}: {where}: a road link needs contactPoint 'start' or 'end'")
    return LinkRef(kind, eid, cp)


def _segments(road: ET.Element, *, file: str, rid: str) -> list[Segment]:
    plan = road.find("planView")
    if plan is None or not plan.findall("geometry"):
        raise RoadFileError(f"{file}: <road id='{rid}'> has no <planView><geometry> records")
    out = []
    for g in plan.findall("geometry"):
        where = f"<road id='{rid}'><geometry s='{g.get('s')}'>"
        length = _num(g, "length", file=file)
        if length <= 0:
            raise RoadFileError(f"{file}: {where}: expected length > 0")
        x, y, hdg = (_num(g, k, file=file) for k in ("x", "y", "hdg"))
        kind = g[0].tag if len(g) else "?"
        curve = None
        k0 = k1 = 0.0
        if kind == "arc":
            k0 = k1 = _num(g[0], "curvature", file=file)
        elif kind == "spiral":
            k0, k1 = _num(g[0], "curvStart", file=file), _num(g[0], "curvEnd", file=file)
        elif kind == "poly3":
            v = tuple(_num(g[0], k, file=file) for k in "abcd")
            curve = ParamCubic(
                x_m=x,
                y_m=y,
                heading_rad=hdg,
                u=(0.0, 1.0, 0.0, 0.0),
                v=v,
                length_m=length,
                p_end=None,
            )
        elif kind == "paramPoly3":
            rng = g[0].get("pRange", "normalized")
            if rng not in ("arcLength", "normalized"):
                raise RoadFileError(
                    f"{file}: {where}<paramPoly3 pRange='{rng}'>: expected 'arcLength' or "
                    "'normalized'"
                )
            u = tuple(_num(g[0], f"{c}U", file=file) for c in "abcd")
            v = tuple(_num(g[0], f"{c}V", file=file) for c in "abcd")
            curve = ParamCubic(
                x_m=x,
                y_m=y,
                heading_rad=hdg,
                u=u,
                v=v,
                length_m=length,
                p_end=length if rng == "arcLength" else 1.0,
            )
        elif kind != "line":
            raise RoadFileError(
                f"{file}: {where}: unsupported <{kind}> "
                "(expected <line>, <arc>, <spiral>, <poly3> or <paramPoly3>)"
            )
        xodr_checks.check_geometry(g, file=file, length=length, curvatures=(k0, k1))
        out.append(
            Segment(
                kind=kind if kind != "arc" or k0 else "line",
                length_m=length,
                curvature_start_1pm=k0,
                curvature_end_1pm=k1,
                x_m=x,
                y_m=y,
                heading_rad=hdg,
                curve=curve,
            )
        )
    stations = [_num(g, "s", file=file) for g in plan.findall("geometry")]
    xodr_checks.check_stations(stations, [seg.length_m for seg in out], file=file)
    return out


def _lane_link(lane: ET.Element, tag: str) -> int | None:
    link = lane.find("link")
    el = None if link is None else link.find(tag)
    return None if el is None or el.get("id") is None else int(el.get("id"))


def _check_width(rows: list[ET.Element], lane_id: int, *, driving: bool, file: str) -> None:
    """No width record starts negative; a driving lane of constant width (b = c = d = 0) is
    one a car fits (`world.road_limits`); lanes that open or close (non-constant) may start or
    end at zero."""
    for w in rows:
        a = _num(w, "a", file=file, default=0.0)
        constant = all(_num(w, k, file=file, default=0.0) == 0.0 for k in "bcd")
        if driving and constant:
            xodr_checks.check_lane_width(a, lane_id, file=file)
        elif a < 0.0:
            raise RoadFileError(
                f"{file}: <lane id='{lane_id}'><width a>: expected a width >= 0, got {a:g}"
            )


def _heights(rows: list[ET.Element], *, file: str, where: str) -> tuple:
    """Lane `<height sOffset inner outer>` records (OpenDRIVE 1.6 sec. 9.5.7), sOffset >= 0
    and strictly increasing."""
    out = tuple(
        (_num(r, "sOffset", file=file), _num(r, "inner", file=file), _num(r, "outer", file=file))
        for r in rows
    )
    offsets = [r[0] for r in out]
    increasing = all(b > a for a, b in zip(offsets, offsets[1:], strict=False))
    if any(v < 0.0 for v in offsets) or not increasing:
        raise RoadFileError(
            f"{file}: {where}<height>: expected sOffset >= 0 and strictly increasing, got {offsets}"
        )
    return out


def _sections(road: ET.Element, *, file: str, rid: str) -> list[LaneSection]:
    lanes = road.find("lanes")
    secs = [] if lanes is None else lanes.findall("laneSection")
    if not secs:
        raise RoadFileError(f"{file}: <road id='{rid}'> has no <lanes><laneSection>")
    out = []
    for sec in secs:
        s0 = _num(sec, "s", file=file)
        found: dict[int, Lane] = {}
        for lane in sec.iter("lane"):
            lane_id = xodr_checks.lane_id(lane, file=file)
            if lane_id == 0:
                continue
            where = f"<road id='{rid}'><laneSection s='{sec.get('s')}'><lane id='{lane_id}'>"
            rows = lane.findall("width")
            if not rows and lane.find("border") is None:
                raise RoadFileError(f"{file}: {where} has no <width> records")
            width = cubic_records(rows, file=file, tag=f"{where}<width>", key="sOffset")
            _check_width(rows, lane_id, driving=lane.get("type") == "driving", file=file)
            heights = _heights(lane.findall("height"), file=file, where=where)
            found[lane_id] = Lane(
                lane_id=lane_id,
                kind=lane.get("type", "none"),
                width=width,
                predecessor=_lane_link(lane, "predecessor"),
                successor=_lane_link(lane, "successor"),
                heights=heights,
            )
        out.append(LaneSection(s_m=s0, lanes=found))
    if any(b.s_m <= a.s_m for a, b in zip(out, out[1:], strict=False)):
        raise RoadFileError(f"{file}: <road id='{rid}'>: laneSection s must increase")
    return out


def _speeds(road: ET.Element, *, file: str) -> tuple[tuple[float, float], ...]:
    out = []
    for t in road.findall("type"):
        sp = t.find("speed")
        if sp is None or sp.get("max") in (None, "no limit", "undefined"):
            continue
        unit = sp.get("unit", "m/s")
        if unit not in _SPEED_UNITS:
            raise RoadFileError(f"{file}: <speed unit='{unit}'>: expected m/s, km/h or mph")
        out.append((_num(t, "s", file=file), _num(sp, "max", file=file) * _SPEED_UNITS[unit]))
    return tuple(out)


def _crossfall(lateral: ET.Element | None, *, file: str, rid: str) -> tuple:
    """(left, right) crossfall profiles from `<crossfall side=...>` records."""
    rows = [] if lateral is None else lateral.findall("crossfall")
    for r in rows:
        if r.get("side", "both") not in ("left", "right", "both"):
            raise RoadFileError(
                f"{file}: <road id='{rid}'><crossfall side='{r.get('side')}'>: expected left, "
                "right or both"
            )
    return tuple(
        cubic_records(
            [r for r in rows if r.get("side", "both") in (side, "both")],
            file=file,
            tag=f"road id='{rid}' crossfall side={side}",
        )
        for side in ("left", "right")
    )


def _shape(lateral: ET.Element | None, *, file: str, rid: str) -> RoadShape | None:
    """Lateral shape records grouped by s (t increasing within a group)."""
    rows = [] if lateral is None else lateral.findall("shape")
    if not rows:
        return None
    groups: dict[float, list] = {}
    for r in rows:
        vals = [_num(r, k, file=file, default=0.0 if k in "bcd" else None) for k in "stabcd"]
        groups.setdefault(vals[0], []).append(tuple(vals[1:]))
    out = []
    for s in sorted(groups):
        recs = sorted(groups[s])
        if any(b[0] <= a[0] for a, b in zip(recs, recs[1:], strict=False)):
            raise RoadFileError(
                f"{file}: <road id='{rid}'><shape s='{s:g}'>: expected strictly increasing t"
            )
        out.append((s, tuple(recs)))
    return RoadShape(groups=tuple(out))


def _road(road: ET.Element, *, file: str, rule_default: str) -> OdrRoad:
    rid = road.get("id")
    if rid is None:
        raise RoadFileError(f"{file}: <road> without an id")
    segments = _segments(road, file=file, rid=rid)
    pv = PlanView(segments)
    xodr_checks.check_continuity(pv, file=file)
    xodr_checks.check_road_length(
        _num(road, "length", file=file, default=pv.length_m), pv, file=file
    )
    link = road.find("link")
    lanes = road.find("lanes")
    rule = road.get("rule", rule_default)
    if rule not in ("RHT", "LHT"):
        raise RoadFileError(f"{file}: <road id='{rid}' rule='{rule}'>: expected RHT or LHT")
    elevation = road.find("elevationProfile")
    lateral = road.find("lateralProfile")
    return OdrRoad(
        road_id=rid,
        name=road.get("name") or "",
        length_m=_num(road, "length", file=file, default=pv.length_m),
        junction=road.get("junction", "-1"),
        rule=rule,
        plan_view=pv,
        elevation=cubic_records(
            [] if elevation is None else elevation.findall("elevation"), file=file, tag="elevation"
        ),
        superelevation=cubic_records(
            [] if lateral is None else lateral.findall("superelevation"),
            file=file,
            tag="superelevation",
        ),
        lane_offset=cubic_records(
            [] if lanes is None else lanes.findall("laneOffset"), file=file, tag="laneOffset"
        ),
        sections=tuple(_sections(road, file=file, rid=rid)),
        predecessor=_link(
            None if link is None else link.find("predecessor"),
            file=file,
            where=f"<road id='{rid}'><predecessor>",
        ),
        successor=_link(
            None if link is None else link.find("successor"),
            file=file,
            where=f"<road id='{rid}'><successor>",
        ),
        speeds=_speeds(road, file=file),
        crossfall_left=(cross := _crossfall(lateral, file=file, rid=rid))[0],
        crossfall_right=cross[1],
        shape=_shape(lateral, file=file, rid=rid),
    )


def _junction(j: ET.Element, *, file: str) -> Junction:
    conns = []
    for c in j.findall("connection"):
        missing = [k for k in ("incomingRoad", "connectingRoad") if c.get(k) is None]
        if missing:
            raise RoadFileError(
                f"{file}: <junction id='{j.get('id')}'><connection> needs {missing}"
            )
        links = {int(ll.get("from")): int(ll.get("to")) for ll in c.findall("laneLink")}
        conns.append(
            Connection(
                connection_id=c.get("id", ""),
                incoming=c.get("incomingRoad"),
                connecting=c.get("connectingRoad"),
                contact_point=c.get("contactPoint", "start"),
                lane_links=links,
            )
        )
    return Junction(junction_id=j.get("id", ""), name=j.get("name", ""), connections=tuple(conns))


def load_network(path: str | Path) -> OpenDriveNetwork:
    """Read every road and junction of an `.xodr` file (one warning names ignored elements)."""
    file = str(path)
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise RoadFileError(f"{file}: not valid XML ({exc})") from exc
    except OSError as exc:
        raise RoadFileError(f"{file}: cannot read ({exc})") from exc
    rule = "RHT"
    roads: dict[str, OdrRoad] = {}
    for el in root.findall("road"):
        r = _road(el, file=file, rule_default=rule)
        if r.road_id in roads:
            raise RoadFileError(f"{file}: two roads with id '{r.road_id}'")
        roads[r.road_id] = r
    if not roads:
        raise RoadFileError(f"{file}: no <road> elements")
    junctions = {j.get("id", ""): _junction(j, file=file) for j in root.findall("junction")}
    ignored = tuple(sorted({el.tag for el in root.iter()} - READ_ELEMENTS))
    if ignored:
        warnings.warn(
            f"{file}: OpenDRIVE elements not read by mjdrive (ignored): {', '.join(ignored)}",
            OpenDriveIgnoredWarning,
            stacklevel=2,
        )
    return OpenDriveNetwork(file=file, roads=roads, junctions=junctions, ignored=ignored)
