"""Write `banked_network.xodr`: three roads joined by two road links, with grade, superelevation
and crossfall continuous across the links (run: `python data/roads/make_banked_network.py`).

Along the driving direction (route "1", "2", "3", 1100 m): 150 m straight, 150 m clothoid into
a left R = 600 m arc of 200 m, clothoid, 450 m straight. Road "1" (400 m) runs with the
traffic; road "2" (400 m) is written against it (its end meets road 1's end, contact point
"end"), so the route drives it backwards in its left lane 1 (RHT); road "3" (300 m) starts at
road 2's start. Vertical: flat, a 200 m vertical curve to +3 % (s = 100-300 m), +3 % to
s = 800 m, a 200 m crest back to level. Bank (the route's, positive = left edge up): 0, ramped
linearly over each clothoid to -0.045 rad (2.6 deg, inward on the left arc). Crossfall: a
0.02 rad crown (both sides fall from the reference line) on the straights, removed over the
first 50 m of the entry clothoid and restored over the last 50 m of the exit one. Road type
speed: 100 km/h on road 1, 80 km/h on road 2, 90 km/h on road 3. Two 3.5 m lanes each way.

The file is written with xml.etree from mjdrive's own plan view (no scenariogeneration), so
the geometry records' start poses are exact.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from mjdrive.world.planview import PlanView, Segment

K = 1.0 / 600.0
BANK = -0.045
CROWN = 0.02
ROUTE = [  # (kind, length, k0, k1) in the driving direction
    ("line", 150.0, 0.0, 0.0),
    ("spiral", 150.0, 0.0, K),
    ("arc", 100.0, K, K),  # road 1 ends at 400 m
    ("arc", 100.0, K, K),
    ("spiral", 150.0, K, 0.0),
    ("line", 150.0, 0.0, 0.0),  # road 2 ends at 800 m
    ("line", 300.0, 0.0, 0.0),
]
ROADS = {"1": (0.0, 400.0, 1, 100.0), "2": (400.0, 800.0, -1, 80.0), "3": (800.0, 1100.0, 1, 90.0)}


def _route() -> PlanView:
    return PlanView([Segment(k, n, a, b) for k, n, a, b in ROUTE])


def _geometry(plan: ET.Element, pv: PlanView, s0: float, s1: float, direction: int) -> None:
    segs = []
    start = 0.0
    for kind, length, k0, k1 in ROUTE:
        lo, hi = start, start + length
        start = hi
        if lo >= s0 - 1e-9 and hi <= s1 + 1e-9:
            segs.append((kind, lo, hi, k0, k1))
    if direction < 0:
        segs = [(kind, hi, lo, -k1, -k0) for kind, lo, hi, k0, k1 in reversed(segs)]
    s = 0.0
    for kind, a, b, k0, k1 in segs:
        x, y, h, _ = pv.pose(a)
        h = h if direction > 0 else h + math.pi
        g = ET.SubElement(
            plan,
            "geometry",
            s=f"{s!r}",
            x=f"{x!r}",
            y=f"{y!r}",
            hdg=f"{h!r}",
            length=f"{abs(b - a)!r}",
        )
        if kind == "line":
            ET.SubElement(g, "line")
        elif kind == "arc":
            ET.SubElement(g, "arc", curvature=f"{k0!r}")
        else:
            ET.SubElement(g, "spiral", curvStart=f"{k0!r}", curvEnd=f"{k1!r}")
        s += abs(b - a)


def _route_elevation(s: float) -> tuple[float, float]:
    """(z, dz/ds) of the route at station s."""
    g = 0.03
    if s < 100.0:
        return 0.0, 0.0
    if s < 300.0:
        u = s - 100.0
        return 0.5 * g / 200.0 * u * u, g * u / 200.0
    if s < 800.0:
        return 3.0 + g * (s - 300.0), g
    if s < 1000.0:
        u = s - 800.0
        return 18.0 + g * u - 0.5 * g / 200.0 * u * u, g - g * u / 200.0
    return 21.0, 0.0


def _elevation_records(s0: float, s1: float, direction: int):
    """Exact cubic records of the route's parabolic profile in a road's own station."""
    knots = [k for k in (0.0, 100.0, 300.0, 800.0, 1000.0, 1100.0) if s0 - 1e-9 <= k <= s1]
    knots = sorted({s0, *knots, s1})
    rows = []
    for a, b in zip(knots[:-1], knots[1:], strict=True):
        start = a if direction > 0 else b
        z, dz = _route_elevation(start + (1e-9 if direction > 0 else -1e-9))
        z, _ = _route_elevation(start)
        curv = 0.0
        if 100.0 <= min(a, b) < 300.0:
            curv = 0.5 * 0.03 / 200.0
        elif 800.0 <= min(a, b) < 1000.0:
            curv = -0.5 * 0.03 / 200.0
        s_road = (start - s0) if direction > 0 else (s1 - start)
        rows.append((s_road, z, direction * dz, curv, 0.0))
    return sorted(rows)


def _linear_records(stations, values, s0, s1, direction, sign):
    """Records of a route function linear between knots, in a road's frame (times sign)."""

    def f(s):
        return float(np.interp(s, stations, values))

    knots = sorted({s0, s1, *[k for k in stations if s0 < k < s1]})
    rows = []
    for a, b in zip(knots[:-1], knots[1:], strict=True):
        start, end = (a, b) if direction > 0 else (b, a)
        s_road = (start - s0) if direction > 0 else (s1 - start)
        rows.append((s_road, sign * f(start), sign * (f(end) - f(start)) / abs(b - a), 0.0, 0.0))
    return sorted(rows)


def _lanes(road: ET.Element, rid: str, pred: str | None, succ: str | None) -> None:
    lanes = ET.SubElement(road, "lanes")
    sec = ET.SubElement(lanes, "laneSection", s="0")
    for side, ids in (("left", (2, 1)), ("center", (0,)), ("right", (-1, -2))):
        el = ET.SubElement(sec, side)
        for i in ids:
            lane = ET.SubElement(
                el, "lane", id=str(i), type="driving" if i else "none", level="false"
            )
            if i:
                link = ET.SubElement(lane, "link")
                # both links join roads running opposite ways (end to end, start to start):
                # lane i of one road continues as lane -i of the other
                for tag, other in (("predecessor", pred), ("successor", succ)):
                    if other is not None:
                        ET.SubElement(link, tag, id=str(-i))
                ET.SubElement(lane, "width", sOffset="0", a="3.5", b="0", c="0", d="0")


def build() -> ET.ElementTree:
    pv = _route()
    root = ET.Element("OpenDRIVE")
    ET.SubElement(
        root,
        "header",
        revMajor="1",
        revMinor="6",
        name="banked_network",
        version="1",
        date="",
        north="0",
        south="0",
        east="0",
        west="0",
    )
    links = {
        "1": (None, ("road", "2", "end")),
        "2": (("road", "3", "start"), ("road", "1", "end")),
        "3": (("road", "2", "start"), None),
    }
    bank_s = [0.0, 150.0, 300.0, 500.0, 650.0, 1100.0]
    bank_v = [0.0, 0.0, BANK, BANK, 0.0, 0.0]
    crown_s = [0.0, 150.0, 200.0, 600.0, 650.0, 1100.0]
    crown_v = [CROWN, CROWN, 0.0, 0.0, CROWN, CROWN]
    for rid, (s0, s1, direction, speed) in ROADS.items():
        road = ET.SubElement(
            root,
            "road",
            name=f"banked-{rid}",
            length=f"{s1 - s0!r}",
            id=rid,
            junction="-1",
            rule="RHT",
        )
        link = ET.SubElement(road, "link")
        pred, succ = links[rid]
        if pred:
            ET.SubElement(
                link, "predecessor", elementType=pred[0], elementId=pred[1], contactPoint=pred[2]
            )
        if succ:
            ET.SubElement(
                link, "successor", elementType=succ[0], elementId=succ[1], contactPoint=succ[2]
            )
        t = ET.SubElement(road, "type", s="0", type="motorway")
        ET.SubElement(t, "speed", max=f"{speed:g}", unit="km/h")
        _geometry(ET.SubElement(road, "planView"), pv, s0, s1, direction)
        elev = ET.SubElement(road, "elevationProfile")
        for s, a, b, c, d in _elevation_records(s0, s1, direction):
            ET.SubElement(
                elev, "elevation", s=f"{s!r}", a=f"{a!r}", b=f"{b!r}", c=f"{c!r}", d=f"{d!r}"
            )
        lateral = ET.SubElement(road, "lateralProfile")
        for s, a, b, c, d in _linear_records(bank_s, bank_v, s0, s1, direction, direction):
            ET.SubElement(
                lateral,
                "superelevation",
                s=f"{s!r}",
                a=f"{a!r}",
                b=f"{b!r}",
                c=f"{c!r}",
                d=f"{d!r}",
            )
        for s, a, b, c, d in _linear_records(crown_s, crown_v, s0, s1, direction, 1.0):
            ET.SubElement(
                lateral,
                "crossfall",
                side="both",
                s=f"{s!r}",
                a=f"{a!r}",
                b=f"{b!r}",
                c=f"{c!r}",
                d=f"{d!r}",
            )
        _lanes(road, rid, pred[1] if pred else None, succ[1] if succ else None)
    ET.indent(root)
    return ET.ElementTree(root)


if __name__ == "__main__":
    target = Path(__file__).with_name("banked_network.xodr")
    build().write(target, encoding="utf-8", xml_declaration=True)
    print(f"wrote {target}")
