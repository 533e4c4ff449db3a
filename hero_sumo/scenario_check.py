"""python -m hero_sumo.scenario check SCENARIO [--preview out.png]

For scenario authors: validates a .sumocfg the way training does, prints what hero_sumo reads from
it (the learners and their roles, lanes and routes, SUMO's own vehicles and flows, the SUMO
settings forced on the command line) and, with --preview, writes a bird's-eye picture of the
initial state. Bad input: one line on stderr and exit status 2, as the train CLI.
"""

from __future__ import annotations

import argparse
import sys
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

from .scenario import Scenario, ScenarioError, ScenarioWarning


def roles(sc: Scenario) -> dict[str, str]:
    """learner id -> "merger" (it starts behind a blocker in its lane) or "partner"."""
    out = {spec.id: "partner" for spec in sc.learners}
    blockers = _declared(sc, set(sc.blocker_ids))
    for b_edge, b_sumo_lane, b_pos in blockers.values():
        lane = sc.geometry.from_sumo_index(b_edge, b_sumo_lane)
        b_lane = lane.index if lane is not None else -1
        behind = [s for s in sc.learners if s.route_edges[0] == b_edge and s.depart_lane == b_lane and s.depart_pos < b_pos]
        if behind:
            out[max(behind, key=lambda s: s.depart_pos).id] = "merger"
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
        lines.append("  no learner starts behind a blocker: success is reaching the time limit with no collision")
    lines.append("SUMO's vehicles, flows and trips:")
    lines.extend(traffic(sc) or ["  none"])
    forced = sc.sumo_args(seed=0)[2:]  # after "-c FILE"
    forced[1] = "<each reset's seed>"
    lines.append("forced on SUMO's command line: " + " ".join(forced))
    return "\n".join(lines)


def preview(sc: Scenario, out: Path) -> Path:
    """A bird's-eye picture of the initial state (the env's renderer, reset with seed 0)."""
    import cv2

    from .env import parallel_env

    env = parallel_env(sc, level="option", seed=0, render_mode="rgb_array", render_cameras=True)
    try:
        env.reset(seed=0)
        frame = env.render()
    finally:
        env.close()
    out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(out), cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m hero_sumo.scenario", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True)
    check = sub.add_parser("check", help="validate a scenario and show what hero_sumo reads from it")
    check.add_argument("scenario", help="a .sumocfg, or a shipped scenario's name")
    check.add_argument("--preview", help="also write a bird's-eye picture of the initial state (.png)")
    args = p.parse_args(argv)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", ScenarioWarning)
            sc = Scenario.load(args.scenario)
        print(report(sc))
        for w in caught:
            print(f"warning: {w.message}")
        if args.preview:
            print(f"preview: {preview(sc, Path(args.preview))}")
    except ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0
