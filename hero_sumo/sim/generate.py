"""Roads built with SUMO's own netconvert, as plain SUMO XML: straight multi-lane roads with any
number of robots and SUMO vehicles (the workloads of ``bench --robots N --vehicles M``), and a
task from a few choices (``hero-sumo scenario new``: lanes, length, a curve, learners, the blocker,
traffic)."""

from __future__ import annotations

import math
import subprocess
from pathlib import Path

from hero_sumo.sim.sumo_options import sumo_binary

LANE_WIDTH = 0.3  # m, as the shipped networks
ROBOT_GAP = 0.6  # m between robots' departPos on a lane
CAR_GAP = 0.45  # m between SUMO vehicles' departPos on a lane
ROBOT_VTYPE = ('<vType id="robot" length="0.20" width="0.15" minGap="0.05" maxSpeed="0.20" accel="0.1" decel="0.2" '
               'emergencyDecel="0.4" sigma="0" color="0,0.6,1">\n        <param key="hero_sumo.role" value="learner"/>\n    </vType>')
BLOCKER_VTYPE = ('<vType id="plodder" length="0.20" width="0.15" minGap="0.05" maxSpeed="0.03" accel="0.1" decel="0.2" '
                 'emergencyDecel="0.4" sigma="0" color="1,0.3,0.1">\n        <param key="hero_sumo.role" value="blocker"/>\n    </vType>')

SUMOCFG = """<?xml version="1.0" encoding="UTF-8"?>
<!-- {comment} -->
<configuration>
    <input>
        <net-file value="{net}"/>
        <route-files value="{routes}"/>
    </input>
    <time>
        <step-length value="0.2"/>
    </time>
    <processing>
        <!-- robot scale: SUMO counts < 0.1 m/s as halted, so never teleport; report collisions -->
        <time-to-teleport value="-1"/>
        <collision.action value="warn"/>
        <collision.mingap-factor value="0"/>
    </processing>
    <report>
        <no-step-log value="true"/>
    </report>
</configuration>
"""


def straight_road(folder, robots: int = 3, vehicles: int = 0, lanes: int = 4, name: str | None = None) -> Path:
    """A .sumocfg in ``folder``: one straight edge of ``lanes`` lanes, ``robots`` learners dealt to
    the lanes in turn from 1 m on and, ahead of them, ``vehicles`` SUMO cars (Krauss with driver
    imperfection, SUMO's lane changes) dealt the same way, all departing at time 0. The road is as
    long as they need plus 20 m to drive."""
    if robots < 1 or vehicles < 0 or lanes < 1:
        raise ValueError(f"a road needs robots >= 1, vehicles >= 0 and lanes >= 1, got {robots}, {vehicles}, {lanes}")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    name = name or f"straight_{robots}r_{vehicles}v"
    robot_rows = math.ceil(robots / lanes)
    first_car = 1.0 + robot_rows * ROBOT_GAP + 0.5
    length = first_car + math.ceil(vehicles / lanes) * CAR_GAP + 20.0
    (folder / f"{name}.nod.xml").write_text(f'<nodes><node id="a" x="0" y="0"/><node id="b" x="{length:.2f}" y="0"/></nodes>')
    (folder / f"{name}.edg.xml").write_text(f'<edges><edge id="road" from="a" to="b" numLanes="{lanes}" '
                                            f'width="{LANE_WIDTH}" speed="0.2" spreadType="center"/></edges>')
    res = subprocess.run([sumo_binary("netconvert"), "-n", f"{name}.nod.xml", "-e", f"{name}.edg.xml", "-o",
                          f"{name}.net.xml", "--offset.disable-normalization", "true", "--no-warnings", "true"],
                         cwd=folder, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"netconvert failed in {folder}: {res.stderr.strip()[-500:]}")
    rows = [f'<vehicle id="learner_{i}" type="robot" route="road" depart="0" departLane="{i % lanes}" '
            f'departPos="{1.0 + (i // lanes) * ROBOT_GAP:.2f}" departSpeed="0"/>' for i in range(robots)]
    rows += [f'<vehicle id="car_{j}" type="car" route="road" depart="0" departLane="{j % lanes}" '
             f'departPos="{first_car + (j // lanes) * CAR_GAP:.2f}" departSpeed="0.05"/>' for j in range(vehicles)]
    (folder / f"{name}.rou.xml").write_text(
        '<routes>\n  ' + ROBOT_VTYPE + '\n'
        '  <vType id="car" length="0.20" width="0.15" minGap="0.05" maxSpeed="0.06" accel="0.1" decel="0.2" '
        'emergencyDecel="0.4" sigma="0.3" color="1,0.8,0.1"/>\n'
        '  <route id="road" edges="road"/>\n  ' + "\n  ".join(rows) + "\n</routes>\n")
    cfg = folder / f"{name}.sumocfg"
    cfg.write_text(SUMOCFG.format(comment=f"bench workload: {robots} robots, {vehicles} SUMO vehicles", net=f"{name}.net.xml",
                                  routes=f"{name}.rou.xml"))
    return cfg


STRAIGHT_BEFORE = 1.5  # m of straight road before a curve: the robots start on it


def centre_line(length: float, radius: float | None = None, angle: float = 60.0, step_deg: float = 5.0) -> list[tuple[float, float]]:
    """The road's centre line: straight, or STRAIGHT_BEFORE m straight, an arc of ``radius`` and
    ``angle`` degrees (positive: to the left) and straight again to ``length`` m in all."""
    if radius is None:
        return [(0.0, 0.0), (length, 0.0)]
    turn = math.radians(angle)
    arc = radius * abs(turn)
    if STRAIGHT_BEFORE + arc + 0.5 > length:
        raise ValueError(f"a {length:g} m road has no room for {STRAIGHT_BEFORE:g} m of straight and a {abs(angle):g} degree "
                         f"curve of {radius:g} m radius ({arc:.1f} m); make it at least {STRAIGHT_BEFORE + arc + 0.5:.1f} m long")
    side = 1.0 if turn > 0 else -1.0
    cx, cy = STRAIGHT_BEFORE, side * radius  # the arc's centre
    n = max(2, math.ceil(abs(angle) / step_deg))
    pts = [(0.0, 0.0)]
    for k in range(n + 1):
        a = turn * k / n
        pts.append((cx + radius * math.sin(abs(a)), cy - side * radius * math.cos(a)))
    end = length - STRAIGHT_BEFORE - arc
    (x, y), heading = pts[-1], turn
    pts.append((x + end * math.cos(heading), y + end * math.sin(heading)))
    return pts


def task_road(folder, name: str, lanes: int = 2, length: float = 8.0, radius: float | None = None, angle: float = 60.0,
              learners: int = 3, blocker: bool = True, traffic_period: float | None = None,
              traffic_speed: float = 0.05) -> Path:
    """A robot-scale task in ``folder`` as plain SUMO files: NAME.nod.xml and NAME.edg.xml (built
    into NAME.net.xml by netconvert, NAME.netccfg says how), NAME.rou.xml and NAME.sumocfg, and
    stage 1's road (skills_NAME: the robots alone, one per lane). The merger (learner_0) starts
    behind the blocker in lane 0, its partners in the lanes beside it; ``traffic_period`` adds SUMO
    cars entering the partners' lane behind the robots every that many seconds, at
    ``traffic_speed``, kept in their lane. Returns the .sumocfg."""
    if lanes < 2 or learners < 1 or length <= 0:
        raise ValueError(f"a task road needs lanes >= 2, learners >= 1 and a positive length, got {lanes}, {learners}, {length:g}")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    shape = centre_line(length, radius, angle)
    start, end = shape[0], shape[-1]
    (folder / f"{name}.nod.xml").write_text(
        f'<?xml version="1.0" encoding="UTF-8"?>\n<nodes>\n    <node id="start" x="{start[0]:.4f}" y="{start[1]:.4f}"/>\n'
        f'    <node id="end" x="{end[0]:.4f}" y="{end[1]:.4f}"/>\n</nodes>\n')
    shape_attr = "" if radius is None else ' shape="' + " ".join(f"{x:.4f},{y:.4f}" for x, y in shape) + '"'
    (folder / f"{name}.edg.xml").write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n<!-- lanes 0.30 m wide, speed limit 0.2 m/s; spreadType="center" puts the road '
        f'on the shape -->\n<edges>\n    <edge id="road" from="start" to="end" numLanes="{lanes}" width="{LANE_WIDTH}" '
        f'speed="0.2" spreadType="center"{shape_attr}/>\n</edges>\n')
    (folder / f"{name}.netccfg").write_text(
        f'<?xml version="1.0" encoding="UTF-8"?>\n<configuration>\n    <input>\n        <node-files value="{name}.nod.xml"/>\n'
        f'        <edge-files value="{name}.edg.xml"/>\n    </input>\n    <output>\n        <output-file value="{name}.net.xml"/>\n'
        '    </output>\n    <processing>\n        <offset.disable-normalization value="true"/>\n    </processing>\n</configuration>\n')
    res = subprocess.run([sumo_binary("netconvert"), "-c", f"{name}.netccfg", "--no-warnings", "true"], cwd=folder,
                         capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"netconvert failed in {folder}: {res.stderr.strip()[-500:]}")

    rows = []
    if blocker:
        rows.append('<vehicle id="blocker" type="plodder" route="road" depart="0" departLane="0" departPos="2.2" departSpeed="0.03"/>')
    places = [(0, 1.2)] if blocker else []  # the merger, behind the blocker
    per_lane = {lane: 0 for lane in range(lanes)}
    while len(places) < learners:  # the others in the lanes beside lane 0, 0.9 m apart from 1.0 m on
        lane = 1 + (len(places) - 1) % (lanes - 1) if blocker else len(places) % lanes
        places.append((lane, 1.0 + 0.9 * per_lane[lane]))
        per_lane[lane] += 1
    rows += [f'<vehicle id="learner_{i}" type="robot" route="road" depart="0" departLane="{lane}" departPos="{pos:.2f}" '
             'departSpeed="0"/>' for i, (lane, pos) in enumerate(places)]
    car = ""
    if traffic_period:
        car = (f'\n    <!-- SUMO\'s traffic at robot scale: Krauss with driver imperfection; lcKeepRight and lcSpeedGain 0 keep it in\n'
               f'         its lane (SUMO\'s lane-change model would otherwise move it to lane 0, behind the blocker) -->\n'
               f'    <vType id="car" length="0.20" width="0.15" minGap="0.05" maxSpeed="{traffic_speed:g}" accel="0.1" decel="0.2" '
               'emergencyDecel="0.4" sigma="0.3" lcKeepRight="0" lcSpeedGain="0" color="1,0.8,0.1"/>')
        rows.append(f'<flow id="traffic" type="car" route="road" begin="5" end="3600" period="{traffic_period:g}" departLane="1" '
                    f'departPos="0" departSpeed="{traffic_speed:g}"/>')
    (folder / f"{name}.rou.xml").write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n<!-- learners are the vType with hero_sumo.role=learner; the env jitters their '
        'starts at every reset (seeded) -->\n<routes>\n    ' + ROBOT_VTYPE + ("\n    " + BLOCKER_VTYPE if blocker else "") + car
        + '\n    <route id="road" edges="road"/>\n    ' + "\n    ".join(rows) + "\n</routes>\n")
    (folder / f"skills_{name}.rou.xml").write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n<!-- stage 1: the robots alone, one per lane, far apart -->\n<routes>\n    '
        + ROBOT_VTYPE + '\n    <route id="road" edges="road"/>\n    '
        + "\n    ".join(f'<vehicle id="skill_{k}" type="robot" route="road" depart="0" departLane="{k}" '
                        f'departPos="{1.0 + k * length / 2:.2f}"/>' for k in range(2)) + "\n</routes>\n")
    (folder / f"skills_{name}.sumocfg").write_text(SUMOCFG.format(
        comment=f"stage 1 of {name}: hero-sumo train {name}.sumocfg finds it beside the task", net=f"{name}.net.xml",
        routes=f"skills_{name}.rou.xml"))
    road = f"{lanes} lanes, {length:g} m" + (f", a {angle:g} degree curve of {radius:g} m radius" if radius else ", straight")
    (folder / f"{name}.task.toml").write_text(
        f'# The task {name}: its id is "{name}-v<version>". Raise the version whenever a change to its files changes outcomes.\n'
        f'version = 1\ndescription = "{learners} robots on a road of {road}'
        + (", a slow blocker ahead of the merger" if blocker else "")
        + (f", SUMO cars entering the partners' lane every {traffic_period:g} s" if traffic_period else "") + '."\n\n'
        '# `hero-sumo train` with no other option trains it so (stage 1 on skills_' + name + '.sumocfg, found beside it)\n'
        f'[train]\nepisodes = {1500 if radius or traffic_period else 600}  # stage-2 episodes\n')
    cfg = folder / f"{name}.sumocfg"
    cfg.write_text(SUMOCFG.format(comment=f"hero-sumo train {name}.sumocfg", net=f"{name}.net.xml", routes=f"{name}.rou.xml"))
    return cfg
