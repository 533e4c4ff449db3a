"""What ``hero-sumo scenario check`` warns about: a scenario SUMO runs and hero_sumo loads, but that
is likely not what its author meant at robot scale. Each warning names the file, the element and
the fix; none stops a run.

- lanes of a car's width (netconvert's default 3.2 m) on a road for 0.15 m robots;
- SUMO vehicles of a car's size or speed beside the robots;
- two vehicles departing overlapping, or closer than the minGap SUMO keeps, in one lane;
- SUMO traffic entering behind the robots faster than their fastest option can drive: it closes in
  and ends episodes by collisions from behind that no policy can avoid;
- curves tighter than a robot keeping its lane can follow at the options' speeds.
"""

from __future__ import annotations

import numpy as np
from defusedxml import ElementTree as SafeET

from hero_sumo.sim.scenario import MAX_ROBOT_LENGTH, Scenario
from hero_sumo.task.options import BOUNDS, Option

CAR_LANE_WIDTH = 1.0  # m: a lane wider than this was drawn for cars (robots are 0.15 m wide)
CAR_SPEED = 1.0  # m/s: a SUMO vehicle faster than this drives at a car's speed, not a robot's
DRIVE_V_MAX = max(BOUNDS[o].v[1] for o in (Option.KEEP_LANE, Option.ACCELERATE))  # the fastest a robot drives on
KEEP_OMEGA = BOUNDS[Option.KEEP_LANE].omega[1]  # keep lane's steering bound
MIN_RADIUS = DRIVE_V_MAX / KEEP_OMEGA  # m: the tightest curve keep lane follows at that speed


def lint(sc: Scenario) -> list[str]:
    """Every warning for ``sc``, in the order of the list above."""
    roots = [(f, SafeET.parse(f, forbid_dtd=True).getroot()) for f in sc.route_files]  # each file read once
    routes = {r.get("id"): tuple(r.get("edges", "").split()) for _, root in roots for r in root.iter("route") if r.get("id")}
    traffic = [(f, el, vt, _route_edges(routes, el)) for f, el, vt in _traffic(sc, roots)]
    return [*_car_lanes(sc), *_car_vehicles(sc, traffic), *_close_starts(sc, traffic), *_fast_behind(sc, traffic),
            *_curves(sc)]


def _traffic(sc: Scenario, roots):
    """(file, element, vType) of every <vehicle>/<flow>/<trip> of the route files that is not a learner."""
    for f, root in roots:
        for el in (e for tag in ("vehicle", "flow", "trip") for e in root.iter(tag)):
            vt = sc.vtypes.get(el.get("type", "DEFAULT_VEHTYPE"))
            if vt is None or vt.role != "learner":
                yield f, el, vt


def _car_lanes(sc: Scenario) -> list[str]:
    wide = sorted({(lane.edge_id, lane.width) for lane in sc.geometry.lanes.values()
                   if not lane.internal and lane.width > CAR_LANE_WIDTH})
    if not wide:
        return []
    edges = ", ".join(f"{e} ({w:g} m)" for e, w in wide[:5])
    return [f"{sc.net_file}: lanes of a car's width on edge(s) {edges}, for robots 0.15 m wide: a robot wanders "
            f"within a lane and never reaches the next; build the net with netconvert --default.lanewidth 0.3 (or width "
            f"on each <edge>/<lane>)"]


def _car_vehicles(sc: Scenario, traffic) -> list[str]:
    out, seen = [], set()
    for f, el, vt, _ in traffic:
        if vt is None:  # SUMO's DEFAULT_VEHTYPE: a 5 m passenger car
            out.append(f"{f}: {el.tag} '{el.get('id')}' has no vType hero_sumo knows (SUMO's default: a 5 m car at up to "
                       f"55 m/s); give it a robot-scale vType, e.g. length=\"0.20\" width=\"0.15\" maxSpeed=\"0.06\"")
        elif vt.id not in seen and (vt.length > MAX_ROBOT_LENGTH or vt.max_speed > CAR_SPEED):
            seen.add(vt.id)
            out.append(f"{f}: vType '{vt.id}' is {vt.length:g} m long with maxSpeed {vt.max_speed:g} m/s, a car's, beside "
                       f"robots of 0.2 m at up to {DRIVE_V_MAX:g} m/s: set length, width, minGap, accel and maxSpeed at "
                       f"robot scale (e.g. length=\"0.20\" minGap=\"0.05\" accel=\"0.1\" maxSpeed=\"0.06\")")
    return out


def _number(value: str | None, default: float = 0.0) -> float | None:
    """A departPos/departSpeed as a number; SUMO's words (base, random, max, ...) as ``default``."""
    if value is None:
        return default
    try:
        return float(value)
    except ValueError:
        return default if value == "base" else None


def _starts(sc: Scenario, traffic) -> list[tuple[str, str, int, float, float, float]]:
    """(id, first edge, lane, depart position, length, minGap) of the vehicles whose start is known:
    the learners, and SUMO vehicles with a numeric departLane and departPos departing at 0."""
    starts = [(s.id, s.route_edges[0], s.depart_lane, s.depart_pos, s.vtype.length, s.vtype.min_gap) for s in sc.learners]
    for _, el, vt, edges in traffic:
        lane, pos = el.get("departLane"), _number(el.get("departPos"), default=None)
        if vt is None or el.tag != "vehicle" or not edges or pos is None or not (lane or "").isdigit():
            continue
        if (_number(el.get("depart"), default=None) or 0.0) <= sc.begin:
            starts.append((el.get("id"), edges[0], int(lane), pos, vt.length, vt.min_gap))
    return starts


def _close_starts(sc: Scenario, traffic) -> list[str]:
    out = []
    starts = sorted(_starts(sc, traffic), key=lambda s: (s[1], s[2], s[3]))
    for a, b in zip(starts, starts[1:], strict=False):
        if (a[1], a[2]) != (b[1], b[2]):
            continue
        gap = (b[3] - b[4]) - a[3]  # SUMO's departPos is a vehicle's front: b's back less a's front
        if gap < a[5]:
            what = "overlap" if gap < 0 else f"are {gap:g} m apart, less than the minGap {a[5]:g} m SUMO keeps"
            out.append(f"{sc.path}: '{a[0]}' (departPos {a[3]:g}) and '{b[0]}' (departPos {b[3]:g}) start in lane {a[2]} of "
                       f"edge '{a[1]}' and {what}: SUMO delays or teleports one, or they collide at once; space them by "
                       f"at least length + minGap ({b[4] + a[5]:g} m)")
    return out


def _route_edges(routes: dict, el) -> tuple[str, ...]:
    """The edges a vehicle or flow drives: its route by id, its own <route>, or its trip's start."""
    if el.get("route"):
        return routes.get(el.get("route"), ())
    if el.get("from"):
        return (el.get("from"),)
    inner = el.find("route")
    return tuple(inner.get("edges", "").split()) if inner is not None else ()


def _fast_behind(sc: Scenario, traffic) -> list[str]:
    out = []
    for f, el, vt, edges in traffic:
        if vt is None or vt.role == "blocker" or vt.max_speed <= DRIVE_V_MAX:
            continue
        lane = el.get("departLane", "")
        behind = [s for s in sc.learners if edges and edges[0] == s.route_edges[0]
                  and (not lane.isdigit() or int(lane) == s.depart_lane)
                  and (_number(el.get("departPos")) or 0.0) < s.depart_pos]
        if behind or el.tag == "flow":
            out.append(f"{f}: {el.tag} '{el.get('id')}' (vType '{vt.id}', maxSpeed {vt.max_speed:g} m/s) enters behind the "
                       f"robots faster than their fastest option drives ({DRIVE_V_MAX:g} m/s): it closes in and hits them "
                       f"from behind whatever they choose; set the vType's maxSpeed at most {DRIVE_V_MAX:g}, or let it "
                       f"depart ahead of them")
    return out


def _curves(sc: Scenario) -> list[str]:
    tight = []
    for lane in sc.geometry.lanes.values():
        if lane.internal:
            continue
        r = min_radius(lane.shape)
        if r < MIN_RADIUS:
            tight.append((r, lane.id))
    if not tight:
        return []
    tight.sort()
    lanes = ", ".join(f"{i} ({r:.2f} m)" for r, i in tight[:5])
    return [f"{sc.net_file}: lane(s) {lanes} curve tighter than a robot keeping its lane follows: it steers at most "
            f"{KEEP_OMEGA:g} rad/s, so at {DRIVE_V_MAX:g} m/s it needs a radius of at least {MIN_RADIUS:.1f} m; widen the "
            f"curve (more shape points on a larger arc), or expect robots to leave the road there"]


def min_radius(shape: np.ndarray, step: float = 0.5) -> float:
    """The smallest radius of the circles through three points ``step`` apart along a polyline (inf
    for a straight one): resampled by arc length, so that a net's shape points, rounded to the
    centimetre, do not read as kinks (0.5 m: what a robot drives in about 4 s)."""
    pts = np.asarray(shape, float)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    if s[-1] < 2 * step:
        return float("inf")
    at = np.arange(0.0, s[-1] + 1e-9, step)
    q = np.stack([np.interp(at, s, pts[:, 0]), np.interp(at, s, pts[:, 1])], axis=1)
    a, b, c = q[:-2], q[1:-1], q[2:]
    cross = np.abs((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])
    sides = np.linalg.norm(b - a, axis=1) * np.linalg.norm(c - b, axis=1) * np.linalg.norm(a - c, axis=1)
    bent = cross > 1e-9
    return float(np.min(sides[bent] / (2.0 * cross[bent]))) if bent.any() else float("inf")
