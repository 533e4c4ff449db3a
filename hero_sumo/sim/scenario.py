"""Load and validate a SUMO scenario (.sumocfg) before SUMO ever starts.

SUMO's own files are the source of truth: the network gives the lane geometry (read with
sumolib), the route files give the vehicles. A learner is any vehicle whose vType carries
``<param key="hero_sumo.role" value="learner"/>``; a vType with ``value="blocker"`` marks the slow
car whose overtaking defines merge success. Every mistake a user can make in these files raises
:class:`ScenarioError` naming the file and the fix, so the process stays usable.
"""

from __future__ import annotations

import dataclasses
import os
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import defusedxml.ElementTree as SafeET
import numpy as np
from defusedxml import DefusedXmlException, DTDForbidden

from hero_sumo.sim import scenario_guard
from hero_sumo.sim.geometry import Lane, LaneGeometry
from hero_sumo.sim.sumo_options import known_sumo_options
from hero_sumo.sim.task_file import read_task_file

ROLE_PARAM = "hero_sumo.role"
DEFAULT_STEP_LENGTH = 0.2
MAX_ROBOT_LENGTH = 1.0  # metres; a learner longer than this is almost surely SUMO's 5 m default
MAX_LEARNERS = 64  # robots in one scenario: beyond this, building the env takes minutes and gigabytes

# SUMO's defaults for vType attributes we read (passenger class).
_VTYPE_DEFAULTS = {"length": 5.0, "width": 1.8, "maxSpeed": 55.55, "minGap": 2.5, "height": 1.5}


MIN_CENTRE_S = 0.005  # m: a learner's centre is at least this far along its first lane (on the road)


class ScenarioWarning(UserWarning):
    """A scenario SUMO accepts but that may not do what its author meant."""


class ScenarioError(ValueError):
    """A scenario file is missing, malformed or inconsistent. ``path`` names the file."""

    def __init__(self, path: str | os.PathLike, reason: str):
        self.path = str(path)
        self.reason = reason
        super().__init__(f"{self.path}: {reason}")

    def __reduce__(self):  # picklable across worker pipes
        return (ScenarioError, (self.path, self.reason))

# --------------------------------------------------------------------------------------------
# Vehicles


@dataclass(frozen=True)
class VType:
    id: str
    length: float
    width: float
    max_speed: float
    min_gap: float
    role: str | None
    color: tuple[float, float, float] | None


@dataclass(frozen=True)
class LearnerSpec:
    """A learner as declared in the route file; the env randomises its position around this."""

    id: str
    vtype: VType
    route_edges: tuple[str, ...]
    depart_lane: int
    depart_pos: float
    source: str  # the route file that declares it


@dataclass
class Scenario:
    """A validated SUMO scenario: files, step length, lane geometry, learners and blockers."""

    path: Path
    net_file: Path
    route_files: list[Path]
    additional_files: list[Path]
    step_length: float
    begin: float
    geometry: LaneGeometry
    vtypes: dict[str, VType]
    learners: list[LearnerSpec]
    blocker_ids: list[str] = field(default_factory=list)

    @property
    def learner_ids(self) -> list[str]:
        return [spec.id for spec in self.learners]

    @property
    def task_file(self) -> Path:
        """``<name>.task.toml`` beside the .sumocfg: what the task is, and its version."""
        return self.path.with_name(f"{self.path.stem}.task.toml")

    @property
    def task(self) -> dict:
        """The task file's contents (``version``, ``description``); {} where there is none."""
        return read_task_file(self.task_file, ScenarioError)

    @property
    def task_id(self) -> str:
        """``<name>-v<version>`` (highway-env's form): the env's metadata name and what every
        evaluation records, so a result names the task it was measured on. A scenario without a
        task file is version 0."""
        return f"{self.path.stem}-v{self.task.get('version', 0)}"

    def sumo_args(self, seed: int, warnings: bool = False) -> list[str]:
        """Command line for libsumo.start/load; the settings robot-scale traffic needs are forced
        (the step length, collision checks and lane-change resolution below)."""
        return [
            "-c", str(self.path),
            "--seed", str(int(seed)),
            "--step-length", repr(self.step_length),
            "--time-to-teleport", "-1",
            "--collision.action", "warn",
            "--collision.mingap-factor", "0",
            "--no-step-log", "true",
            "--no-warnings", "false" if warnings else "true",
        ]  # fmt: skip

    @classmethod
    def load(cls, path: str | os.PathLike) -> Scenario:
        """A .sumocfg by path, or one of the shipped scenarios by name ("merge", see
        :func:`shipped_scenarios`)."""
        return _load(resolve_scenario(path))


def scenarios_dir() -> Path:
    """The example scenarios: in an installed package they ship inside it (hero_sumo/scenarios,
    with their networks in hero_sumo/networks), in a source checkout they are the repository's."""
    here = Path(__file__).resolve().parents[1]  # the package: hero_sumo/sim/scenario.py -> hero_sumo
    for candidate in (here / "scenarios", here.parent / "scenarios"):
        if candidate.is_dir() and any(candidate.glob("*.sumocfg")):
            return candidate
    return here / "scenarios"


def shipped_scenarios() -> dict[str, Path]:
    """name -> path of every example scenario (``merge``: the paper's, ...)."""
    return {p.stem: p for p in sorted(scenarios_dir().glob("*.sumocfg"))}


def resolve_scenario(path: str | os.PathLike) -> Path:
    """A path as given when it exists; else a bare name (``merge`` or ``merge.sumocfg``) of a shipped
    scenario; else the path (loading it then says it is missing)."""
    p = Path(path).expanduser()
    if (p.exists() and not p.is_dir()) or len(p.parts) != 1:  # a folder named merge is no scenario: the shipped merge
        return p
    name = p.name[: -len(".sumocfg")] if p.name.endswith(".sumocfg") else p.name
    return shipped_scenarios().get(name, p)


def load_scenario(path: str | os.PathLike | Scenario) -> Scenario:
    """Accept a path or an already loaded Scenario."""
    return path if isinstance(path, Scenario) else Scenario.load(path)


# --------------------------------------------------------------------------------------------
# Parsing and validation


def _parse(path: Path, what: str) -> ET.Element:
    if not path.exists():
        hint = "relative paths resolve from the .sumocfg's folder"
        if what == "SUMO configuration":
            hint = f"or name a shipped scenario: {', '.join(shipped_scenarios()) or 'none found'}"
        raise ScenarioError(path, f"{what} not found; check the path ({hint})")
    if not path.is_file():
        raise ScenarioError(path, f"{what} is not a file")
    try:
        return SafeET.parse(path, forbid_dtd=True).getroot()
    except ET.ParseError as exc:
        raise ScenarioError(path, f"malformed XML in {what}: {exc}; fix the file (e.g. open it in netedit)") from None
    except DTDForbidden:  # SUMO would open a DOCTYPE's SYSTEM file as it reads the scenario
        raise ScenarioError(path, f"{what} has a <!DOCTYPE>, which a scenario may not use (SUMO would open the file it "
                                  "names); remove the DOCTYPE line") from None
    except DefusedXmlException as exc:  # entity expansion, external entities: never expanded, whatever the expat
        raise ScenarioError(path, f"{what} declares XML entities or external references ({type(exc).__name__}), which a "
                                  "scenario may not use; write the values out") from None
    except OSError as exc:
        raise ScenarioError(path, f"cannot read {what}: {exc.strerror}") from None


def _file_list(value: str) -> list[str]:
    return [v for v in value.replace(",", " ").split() if v]


def _load(path: Path) -> Scenario:
    path = path.expanduser()
    if path.suffix not in (".sumocfg", ".xml", ".cfg"):
        hint = ""
        if not path.exists():
            from hero_sumo._cli import did_you_mean

            hint = (f"{did_you_mean(path.name, shipped_scenarios())}, or name a shipped scenario: "
                    f"{', '.join(shipped_scenarios()) or 'none found'}")
        raise ScenarioError(path, f"expected a SUMO configuration file (.sumocfg){hint}")
    root = _parse(path, "SUMO configuration")
    if root.tag not in ("configuration", "sumoConfiguration"):
        raise ScenarioError(path, f"root element is <{root.tag}>, expected <configuration> (is this a .sumocfg?)")

    options: dict[str, str] = {}
    for node in root:
        items = [node] if "value" in node.attrib else list(node)
        for opt in items:
            if "value" not in opt.attrib:
                raise ScenarioError(path, f"option <{opt.tag}> has no value attribute")
            options[opt.tag] = opt.get("value", "")
    options.update(scenario_guard.options_of(root))  # an option nested inside another's element counts too
    known = known_sumo_options()
    unknown = sorted(k for k in options if k not in known)
    if unknown:
        raise ScenarioError(path, f"SUMO does not know the option(s) {', '.join(unknown)}; check the spelling (sumo --help)")
    writers = scenario_guard.writing_options(options)
    if writers:
        raise ScenarioError(path, f"the option(s) {', '.join(writers)} would make SUMO write files; a scenario here only "
                                  "reads its inputs (a run records what it needs in its run directory): remove them")

    base = path.parent
    net_value = options.get("net-file") or options.get("n") or options.get("net")
    if not net_value:
        raise ScenarioError(path, "no <net-file> given; add <input><net-file value=\"your.net.xml\"/></input>")
    net_file = (base / net_value).resolve()
    route_files = [(base / f).resolve() for f in _file_list(options.get("route-files", options.get("r", "")))]
    additional = [(base / f).resolve() for f in _file_list(options.get("additional-files", options.get("a", "")))]

    try:
        step_length = float(options.get("step-length", DEFAULT_STEP_LENGTH))
        begin = float(options.get("begin", options.get("b", 0.0)))
    except ValueError:
        raise ScenarioError(path, "step-length and begin must be numbers of seconds") from None
    if not step_length > 0:
        raise ScenarioError(path, f"step-length must be > 0 s, got {step_length}")

    geometry = _read_net(net_file)

    vtypes: dict[str, VType] = {}
    distributions: set[str] = set()
    routes: dict[str, tuple[str, ...]] = {}
    vehicles: list[tuple[ET.Element, Path]] = []
    for f in additional + route_files:
        what = "route file" if f in route_files else "additional file"
        r = _parse(f, what)
        scenario_guard.check(f, r, what, ScenarioError)
        for el in r.iter("vType"):
            vt = _read_vtype(el, f)
            vtypes[vt.id] = vt
        for el in r.iter("vTypeDistribution"):
            distributions.add(el.get("id", ""))
        for el in r.iter("route"):
            if el.get("id"):
                routes[el.get("id")] = tuple(el.get("edges", "").split())
        for tag in ("vehicle", "flow", "trip"):
            vehicles.extend((el, f) for el in r.iter(tag))

    learners: list[LearnerSpec] = []
    blockers: list[str] = []
    for el, f in vehicles:
        vid = el.get("id")
        if not vid:
            raise ScenarioError(f, f"a <{el.tag}> has no id")
        type_id = el.get("type", "DEFAULT_VEHTYPE")
        vt = vtypes.get(type_id)
        if vt is None and type_id not in distributions and type_id != "DEFAULT_VEHTYPE":
            raise ScenarioError(f, f"{el.tag} '{vid}' uses vType '{type_id}', which no route or additional file defines")
        if vt is not None and vt.role == "blocker" and el.tag == "vehicle":
            blockers.append(vid)
        if vt is None or vt.role != "learner":
            continue
        learners.append(_read_learner(el, f, vt, routes, geometry, begin))

    if len(learners) > MAX_LEARNERS:
        raise ScenarioError(path, f"{len(learners)} learners; hero_sumo trains at most {MAX_LEARNERS} robots in one scenario "
                                  "(each is a network, a Bullet body and its sensors): use fewer, or SUMO traffic for the rest")
    if not learners:
        raise ScenarioError(
            path,
            f"no learner vehicle: give a vType <param key=\"{ROLE_PARAM}\" value=\"learner\"/> and at least one <vehicle> of that type",
        )
    read_task_file(path.with_name(f"{path.stem}.task.toml"), ScenarioError)  # a broken one fails here, naming it
    return Scenario(
        path=path.resolve(),
        net_file=net_file,
        route_files=route_files,
        additional_files=additional,
        step_length=step_length,
        begin=begin,
        geometry=geometry,
        vtypes=vtypes,
        learners=learners,
        blocker_ids=blockers,
    )


def _read_net(net_file: Path) -> LaneGeometry:
    root = _parse(net_file, "network file")
    if root.tag != "net":
        raise ScenarioError(net_file, f"root element is <{root.tag}>, expected <net>; build the network with netconvert")
    scenario_guard.check(net_file, root, "network file", ScenarioError)
    lanes: dict[str, Lane] = {}
    skipped = 0
    for edge in root.iter("edge"):
        func = edge.get("function", "normal")
        if func in ("walkingarea", "crossing"):
            continue
        for ln in edge.iter("lane"):
            if not _drivable(ln):
                skipped += 1
                continue
            try:
                pts = np.array(
                    [[float(v) for v in xy.split(",")[:2]] for xy in ln.get("shape", "").split()], dtype=float
                )
                width = float(ln.get("width", 3.2))
                index = int(ln.get("index", 0))
            except ValueError:
                raise ScenarioError(net_file, f"lane '{ln.get('id')}' has a malformed shape or width") from None
            if pts.ndim != 2 or len(pts) < 2:
                raise ScenarioError(net_file, f"lane '{ln.get('id')}' has fewer than two shape points")
            if not np.isfinite(pts).all() or not (np.isfinite(width) and width > 0):
                raise ScenarioError(net_file, f"lane '{ln.get('id')}' has a shape point or a width that is not a finite "
                                              f"positive number (width {width:g}); rebuild the net with netconvert")
            keep = np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9])
            pts = pts[keep]
            if len(pts) < 2:
                continue  # zero-length internal lane
            lanes[ln.get("id")] = Lane(
                id=ln.get("id"), edge_id=edge.get("id"), index=index, width=width, shape=pts,
                internal=(func == "internal"), sumo_index=index,
            )  # fmt: skip
    if not any(not ln.internal for ln in lanes.values()):
        what = f"no lane vehicles may use ({skipped} sidewalk, bike or rail lanes)" if skipped else "no lanes"
        raise ScenarioError(net_file, f"the network has {what}; the robots need a road (allow passenger or custom1)")
    by_edge: dict[str, list[Lane]] = {}
    for ln in lanes.values():
        by_edge.setdefault(ln.edge_id, []).append(ln)
    for siblings in by_edge.values():  # number the drivable lanes 0, 1, ... from the right
        for k, ln in enumerate(sorted(siblings, key=lambda x: x.sumo_index)):
            if ln.index != k:
                lanes[ln.id] = dataclasses.replace(ln, index=k)
    _warn_junction_eaten(root, by_edge, net_file)
    return LaneGeometry(lanes)


def _warn_junction_eaten(root, by_edge: dict[str, list[Lane]], net_file: Path) -> None:
    """A ScenarioWarning naming the edges whose lanes are less than half as long as their nodes are
    apart: netconvert's junction radius (4 m by default, the size of a whole road at robot scale)
    turned the rest into the junction."""
    nodes = {}
    for j in root.iter("junction"):
        try:
            nodes[j.get("id")] = (float(j.get("x")), float(j.get("y")))
        except (TypeError, ValueError):
            continue
    eaten = []
    for edge in root.iter("edge"):
        lanes_here = by_edge.get(edge.get("id"), [])
        a, b = nodes.get(edge.get("from")), nodes.get(edge.get("to"))
        if edge.get("function", "normal") != "normal" or not lanes_here or a is None or b is None:
            continue
        apart = float(np.hypot(b[0] - a[0], b[1] - a[1]))
        length = min(ln.length for ln in lanes_here)
        if apart > 0.5 and length < 0.5 * apart:
            eaten.append(f"'{edge.get('id')}' ({length:.2f} m of lane between nodes {apart:.2f} m apart)")
    if eaten:
        warnings.warn(f"{net_file}: edge(s) {', '.join(eaten)}: netconvert's junction radius (default 4 m, a whole road "
                      "at robot scale) took the rest of them; rebuild the net with --default.junctions.radius 0.1 "
                      "(README: scenario authoring)", ScenarioWarning, stacklevel=4)


# vehicle classes a robot may be (SUMO's defaults are passenger); a lane allowing none of them is
# a sidewalk, bike lane, track ...: not part of the road the robots see
_ROAD_CLASSES = {"passenger", "private", "custom1", "custom2", "taxi", "bus", "coach", "delivery", "truck", "trailer",
                 "emergency", "authority", "army", "vip", "hov", "evehicle", "motorcycle", "moped"}


def _drivable(ln: ET.Element) -> bool:
    allow, disallow = ln.get("allow"), ln.get("disallow")
    if allow is not None:
        classes = set(allow.split())
        return "all" in classes or bool(classes & _ROAD_CLASSES)
    if disallow is not None:
        classes = set(disallow.split())
        return "all" not in classes and not _ROAD_CLASSES <= classes
    return True


def _read_vtype(el: ET.Element, f: Path) -> VType:
    vid = el.get("id")
    if not vid:
        raise ScenarioError(f, "a <vType> has no id")
    vals = {}
    for key, default in _VTYPE_DEFAULTS.items():
        try:
            vals[key] = float(el.get(key, default))
        except ValueError:
            raise ScenarioError(f, f"vType '{vid}': {key} must be a number") from None
    role = None
    for p in el.iter("param"):
        if p.get("key") == ROLE_PARAM:
            role = p.get("value")
    if role not in (None, "learner", "blocker"):
        raise ScenarioError(f, f"vType '{vid}': {ROLE_PARAM} must be 'learner' or 'blocker', got '{role}'")
    color = None
    if el.get("color"):
        try:
            c = [float(v) for v in el.get("color").split(",")[:3]]
            color = tuple(v / 255 if max(c) > 1 else v for v in c)
        except ValueError:
            color = None  # a named colour; rendering picks its own
    if role == "learner" and not (0.05 <= vals["length"] <= MAX_ROBOT_LENGTH and 0.03 <= vals["width"] <= MAX_ROBOT_LENGTH):
        raise ScenarioError(
            f,
            f"learner vType '{vid}' is {vals['length']:g} x {vals['width']:g} m; learners are robots between 0.05 and "
            f"{MAX_ROBOT_LENGTH:g} m: set length and width, e.g. length=\"0.20\" width=\"0.15\"",
        )
    return VType(vid, vals["length"], vals["width"], vals["maxSpeed"], vals["minGap"], role, color)


def _read_learner(el, f: Path, vt: VType, routes, geometry: LaneGeometry, begin: float) -> LearnerSpec:
    vid = el.get("id")
    if el.tag != "vehicle":
        raise ScenarioError(f, f"learner '{vid}' is a <{el.tag}>; declare each learner as one <vehicle> with a route")
    inline = el.find("route")
    if inline is not None:
        edges = tuple(inline.get("edges", "").split())
    elif el.get("route"):
        if el.get("route") not in routes:
            raise ScenarioError(f, f"learner '{vid}' uses route '{el.get('route')}', which no route file defines")
        edges = routes[el.get("route")]
    else:
        raise ScenarioError(f, f"learner '{vid}' has no route; add route=\"...\" or an inline <route edges=\"...\"/>")
    if not edges:
        raise ScenarioError(f, f"learner '{vid}' has an empty route")
    missing = [e for e in edges if e not in geometry.edges]
    if missing:
        raise ScenarioError(f, f"learner '{vid}': route edge(s) {', '.join(missing)} are not in the network")
    try:
        depart = float(el.get("depart", "0"))
    except ValueError:
        raise ScenarioError(f, f"learner '{vid}': depart must be a time in seconds, got '{el.get('depart')}'") from None
    if depart > begin + 1e-9:
        raise ScenarioError(f, f"learner '{vid}' departs at {depart:g} s; learners must depart at the begin time ({begin:g} s)")
    lanes = geometry.edges[edges[0]]
    try:
        sumo_lane = int(el.get("departLane", "0"))
    except ValueError:
        raise ScenarioError(f, f"learner '{vid}': departLane must be a lane index for learners, got '{el.get('departLane')}'") from None
    found = geometry.from_sumo_index(edges[0], sumo_lane)
    if found is None:
        valid = ", ".join(str(ln.sumo_index) for ln in lanes)
        raise ScenarioError(f, f"learner '{vid}': departLane {sumo_lane} is not a drivable lane of edge '{edges[0]}' "
                               f"(its lanes: {valid})")
    lane = found.index
    raw_pos = el.get("departPos", str(vt.length))
    try:
        pos = float(raw_pos)
    except ValueError:
        raise ScenarioError(f, f"learner '{vid}': departPos must be metres for learners, got '{raw_pos}'") from None
    lane_len = lanes[lane].length
    if pos < 0:
        pos += lane_len  # as SUMO: a negative departPos counts from the lane's end
        warnings.warn(f"{f}: learner '{vid}': departPos {raw_pos} counts from the end of lane '{lanes[lane].id}' "
                      f"(SUMO's rule): it departs at {pos:g} m of {lane_len:g} m; write the distance from the lane's start "
                      "if that is not what you meant", ScenarioWarning, stacklevel=4)
    if not 0.0 <= pos <= lane_len + 1e-9:
        hint = ""
        if lane_len < 2 * pos:  # the lane is far shorter than the place the author had in mind
            hint = ("; if the lane is shorter than you drew it, netconvert's junction took it: at robot scale build the net "
                    "with --default.junctions.radius 0.1 (README: scenario authoring)")
        raise ScenarioError(f, f"learner '{vid}': departPos {raw_pos} is outside lane '{lanes[lane].id}' (0..{lane_len:g} m)"
                               f"{hint}")
    if pos < vt.length:  # valid in SUMO: it departs with its back before the lane's start
        warnings.warn(f"{f}: learner '{vid}' departs at {pos:g} m, less than its length {vt.length:g} m: its back starts "
                      f"off the road before lane '{lanes[lane].id}' (its centre is placed at "
                      f"{max(pos - vt.length / 2, MIN_CENTRE_S):g} m)", ScenarioWarning, stacklevel=4)
    return LearnerSpec(vid, vt, edges, lane, pos, str(f))
