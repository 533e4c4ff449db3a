"""The roles of the merge task, defined once: the blocker is a SUMO vehicle whose vType says so; the
merger is the learner closest behind a blocker in its lane (it must change lanes); every other
learner is a partner. ``merger_behind`` decides it, both from the route files' declarations
(``roles``, for ``scenario check``) and from the live state at each reset (the env).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Iterable

from hero_sumo.sim.scenario import Scenario


def merger_behind(blocker_lane: str, blocker_s: float, learners: Iterable[tuple[str, str, float]]) -> str | None:
    """The learner that must change lanes: of ``learners`` as (id, lane, s along it), the one
    closest behind the blocker in the blocker's lane; None if none is behind it."""
    behind = [(s, vid) for vid, lane, s in learners if lane == blocker_lane and s < blocker_s]
    return max(behind)[1] if behind else None


def roles(sc: Scenario) -> dict[str, str]:
    """learner id -> "merger" (it starts behind a blocker in its lane) or "partner"."""
    out = {spec.id: "partner" for spec in sc.learners}
    blockers = _declared(sc, set(sc.blocker_ids))
    for b_edge, b_sumo_lane, b_pos in blockers.values():
        lane = sc.geometry.from_sumo_index(b_edge, b_sumo_lane)
        if lane is None:
            continue
        declared = [(s.id, sc.geometry.edges[s.route_edges[0]][s.depart_lane].id, s.depart_pos) for s in sc.learners]
        merger = merger_behind(lane.id, b_pos, declared)
        if merger is not None:
            out[merger] = "merger"
    return out


def _declared(sc: Scenario, ids: set[str]) -> dict[str, tuple[str, int, float]]:
    """(first edge, SUMO lane index, departPos) of SUMO vehicles as their route files declare them."""
    routes, found = {}, {}
    for f in sc.route_files + sc.additional_files:
        root = ET.parse(f).getroot()
        routes.update({r.get("id"): r.get("edges", "").split() for r in root.iter("route") if r.get("id")})
        for v in root.iter("vehicle"):
            if v.get("id") in ids:
                inline = v.find("route")
                edges = inline.get("edges", "").split() if inline is not None else routes.get(v.get("route"), [])
                try:
                    found[v.get("id")] = (edges[0], int(v.get("departLane", "0")), float(v.get("departPos", "0")))
                except (ValueError, IndexError):
                    continue
    return found


def traffic(sc: Scenario) -> list[str]:
    """One line per SUMO-driven vehicle, flow or trip."""
    learners = set(sc.learner_ids)
    lines = []
    for f in sc.route_files + sc.additional_files:
        root = ET.parse(f).getroot()
        for el in root:
            if el.tag in ("vehicle", "flow", "trip") and el.get("id") not in learners:
                keys = ("type", "route", "begin", "end", "period", "number", "probability", "departLane", "departPos",
                        "departSpeed", "depart")
                attrs = ", ".join(f"{k}={el.get(k)}" for k in keys if el.get(k) is not None)
                role = " (blocker)" if el.get("id") in sc.blocker_ids else ""
                lines.append(f"  {el.tag} {el.get('id')}{role}: {attrs}")
    return lines


def report(sc: Scenario) -> str:
    geo = sc.geometry
    rs = roles(sc)
    lines = [f"scenario {sc.path}", f"  net {sc.net_file} ({sum(not ln.internal for ln in geo.lanes.values())} lanes, "
             f"{len([e for e, v in geo.edges.items() if not v[0].internal])} edges), step-length {sc.step_length:g} s, "
             f"begin {sc.begin:g} s", "learners (the agents; each a differential-drive robot):"]
    for spec in sc.learners:
        lane = geo.edges[spec.route_edges[0]][spec.depart_lane]
        route_len = sum(geo.edges[e][min(spec.depart_lane, len(geo.edges[e]) - 1)].length for e in spec.route_edges)
        lines.append(f"  {spec.id}: {rs[spec.id]}, vType {spec.vtype.id} ({spec.vtype.length:g} x {spec.vtype.width:g} m), "
                     f"lane {lane.id} (index {spec.depart_lane}), departPos {spec.depart_pos:g} m, "
                     f"route {' '.join(spec.route_edges)} ({route_len:.2f} m)")
    if "merger" not in rs.values():
        if sc.blocker_ids:
            lines.append(f"  warning: blocker {', '.join(sc.blocker_ids)} has no learner behind it in its lane, so no robot "
                         "has to change lanes: success is only reaching the time limit with no collision; put a learner "
                         "behind it (same edge and departLane, a smaller departPos)")
        else:
            lines.append("  no learner starts behind a blocker: success is reaching the time limit with no collision")
    lines.append("SUMO's vehicles, flows and trips:")
    lines.extend(traffic(sc) or ["  none"])
    forced = sc.sumo_args(seed=0)[2:]  # after "-c FILE"
    forced[1] = "<each reset's seed>"
    lines.append("forced on SUMO's command line: " + " ".join(forced))
    return "\n".join(lines)
