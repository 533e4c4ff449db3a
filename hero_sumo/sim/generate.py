"""Straight multi-lane roads with any number of robots and SUMO vehicles, built with SUMO's own
netconvert: the workloads of ``bench --robots N --vehicles M`` (and a starting point for a scenario
of one's own: the files are plain SUMO XML)."""

from __future__ import annotations

import math
import subprocess
from pathlib import Path

from hero_sumo.sim.sumo_options import sumo_binary

LANE_WIDTH = 0.3  # m, as the shipped networks
ROBOT_GAP = 0.6  # m between robots' departPos on a lane
CAR_GAP = 0.45  # m between SUMO vehicles' departPos on a lane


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
        '<routes>\n'
        '  <vType id="robot" length="0.20" width="0.15" minGap="0.05" maxSpeed="0.20" accel="0.1" decel="0.2" '
        'emergencyDecel="0.4" sigma="0"><param key="hero_sumo.role" value="learner"/></vType>\n'
        '  <vType id="car" length="0.20" width="0.15" minGap="0.05" maxSpeed="0.06" accel="0.1" decel="0.2" '
        'emergencyDecel="0.4" sigma="0.3" color="1,0.8,0.1"/>\n'
        '  <route id="road" edges="road"/>\n  ' + "\n  ".join(rows) + "\n</routes>\n")
    cfg = folder / f"{name}.sumocfg"
    cfg.write_text(f"""<configuration>
    <input><net-file value="{name}.net.xml"/><route-files value="{name}.rou.xml"/></input>
    <time><step-length value="0.2"/></time>
</configuration>
""")
    return cfg
