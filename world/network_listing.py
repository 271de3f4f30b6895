"""`mjdrive road FILE.xodr`: what a network holds (roads, links, lanes, junctions)."""

from __future__ import annotations

from mjdrive.world.opendrive_model import LinkRef, OdrRoad, OpenDriveNetwork


def _link(ref: LinkRef | None) -> str:
    if ref is None:
        return "-"
    if ref.element_type == "junction":
        return f"junction {ref.element_id}"
    return f"road {ref.element_id} ({ref.contact_point})"


def _lanes(road: OdrRoad) -> list[dict]:
    out = []
    for k, sec in enumerate(road.sections):
        out.append(
            {
                "s_m": sec.s_m,
                "end_m": road.section_end_m(k),
                "lanes": {str(i): ln.kind for i, ln in sorted(sec.lanes.items())},
            }
        )
    return out


def network_dict(net: OpenDriveNetwork) -> dict:
    """Roads (length, junction, rule, links, lane sections), junction connections, ignored."""
    return {
        "roads": [
            {
                "id": r.road_id,
                "name": r.name,
                "length_m": r.length_m,
                "junction": r.junction,
                "rule": r.rule,
                "predecessor": _link(r.predecessor),
                "successor": _link(r.successor),
                "speed_mps": [list(v) for v in r.speeds],
                "sections": _lanes(r),
            }
            for r in net.roads.values()
        ],
        "junctions": [
            {
                "id": j.junction_id,
                "name": j.name,
                "connections": [
                    {
                        "incoming": c.incoming,
                        "connecting": c.connecting,
                        "contact_point": c.contact_point,
                        "lane_links": {str(a): b for a, b in c.lane_links.items()},
                    }
                    for c in j.connections
                ],
            }
            for j in net.junctions.values()
        ],
        "ignored_elements": list(net.ignored),
    }


def format_network(net: OpenDriveNetwork) -> str:
    """A text listing of `network_dict`."""
    d = network_dict(net)
    lines = [f"{net.file}: {len(d['roads'])} roads, {len(d['junctions'])} junctions"]
    for r in d["roads"]:
        where = "" if r["junction"] == "-1" else f" in junction {r['junction']}"
        lines.append(
            f"road {r['id']}{' ' + repr(r['name']) if r['name'] else ''}: {r['length_m']:.2f} m"
            f"{where}, {r['rule']}, predecessor {r['predecessor']}, successor {r['successor']}"
        )
        for sec in r["sections"]:
            lanes = ", ".join(f"{i} {kind}" for i, kind in sec["lanes"].items())
            lines.append(f"    s {sec['s_m']:8.2f} .. {sec['end_m']:8.2f} m: {lanes}")
    for j in d["junctions"]:
        lines.append(f"junction {j['id']}{' ' + repr(j['name']) if j['name'] else ''}:")
        for c in j["connections"]:
            links = ", ".join(f"{a}->{b}" for a, b in c["lane_links"].items())
            lines.append(
                f"    from road {c['incoming']} via road {c['connecting']} "
                f"({c['contact_point']}), lanes {links}"
            )
    if d["ignored_elements"]:
        lines.append("not read (ignored): " + ", ".join(d["ignored_elements"]))
    return "\n".join(lines)
