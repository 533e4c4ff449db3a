"""Build small SUMO scenarios for the tests with SUMO's own netconvert."""

from __future__ import annotations

import math
import subprocess
from pathlib import Path

from hero_sumo.sim.sumo_options import sumo_binary

ROBOT_VTYPES = """
    <vType id="robot" length="0.20" width="0.15" minGap="0.05" maxSpeed="0.20" accel="0.1" decel="0.2" emergencyDecel="0.4" sigma="0">
        <param key="hero_sumo.role" value="learner"/>
    </vType>
    <vType id="plodder" length="0.20" width="0.15" minGap="0.05" maxSpeed="0.03" accel="0.1" decel="0.2" emergencyDecel="0.4" sigma="0">
        <param key="hero_sumo.role" value="blocker"/>
    </vType>
    <vType id="car" length="0.20" width="0.15" minGap="0.05" maxSpeed="0.10" accel="0.1" decel="0.2" emergencyDecel="0.4" sigma="0"/>
"""


def build_net(folder: Path, name: str, edges_xml: str, nodes_xml: str, extra: tuple[str, ...] = ()) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{name}.nod.xml").write_text(f"<nodes>{nodes_xml}</nodes>")
    (folder / f"{name}.edg.xml").write_text(f"<edges>{edges_xml}</edges>")
    out = folder / f"{name}.net.xml"
    subprocess.run(
        [sumo_binary("netconvert"), "-n", f"{name}.nod.xml", "-e", f"{name}.edg.xml", "-o", out.name,
         "--offset.disable-normalization", "true", "--no-warnings", "true", *extra],
        cwd=folder, check=True, capture_output=True,
    )  # fmt: skip
    return out


def straight_net(folder: Path, lanes: int = 2, length: float = 10.0) -> Path:
    return build_net(
        folder, f"straight{lanes}",
        f'<edge id="road" from="a" to="b" numLanes="{lanes}" width="0.3" speed="0.2" spreadType="center"/>',
        f'<node id="a" x="0" y="0"/><node id="b" x="{length}" y="0"/>',
    )  # fmt: skip


def curved_net(folder: Path, radius: float = 3.0, sweep_deg: float = 120.0) -> Path:
    """A two-lane road along a circular arc turning left."""
    pts = []
    for k in range(1, 40):
        a = math.radians(sweep_deg) * k / 40 - math.pi / 2
        pts.append(f"{radius * math.cos(a):.4f},{radius + radius * math.sin(a):.4f}")
    a_end = math.radians(sweep_deg) - math.pi / 2
    end = (radius * math.cos(a_end), radius + radius * math.sin(a_end))
    return build_net(
        folder, "curved",
        f'<edge id="arc" from="a" to="b" numLanes="2" width="0.3" speed="0.2" spreadType="center" shape="0,0 {" ".join(pts)} {end[0]:.4f},{end[1]:.4f}"/>',
        f'<node id="a" x="0" y="0"/><node id="b" x="{end[0]:.4f}" y="{end[1]:.4f}"/>',
    )  # fmt: skip


def write_scenario(folder: Path, net: Path, vehicles_xml: str, name: str = "s", step_length: float = 0.2,
                   vtypes: str = ROBOT_VTYPES, route_edges: str | None = None) -> Path:
    """A .sumocfg + .rou.xml next to each other; ``vehicles_xml`` may use route id "r"."""
    import xml.etree.ElementTree as ET

    if route_edges is None:
        route_edges = " ".join(
            e.get("id") for e in ET.parse(net).getroot().iter("edge") if e.get("function", "normal") == "normal"
        )
    (folder / f"{name}.rou.xml").write_text(
        f'<routes>{vtypes}<route id="r" edges="{route_edges}"/>{vehicles_xml}</routes>'
    )
    cfg = folder / f"{name}.sumocfg"
    cfg.write_text(
        f'<configuration><input><net-file value="{net.resolve()}"/><route-files value="{name}.rou.xml"/></input>'
        f'<time><step-length value="{step_length}"/></time></configuration>'
    )
    return cfg
