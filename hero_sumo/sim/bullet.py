"""PyBullet adapter: the road of any SUMO net, the learner robots, kinematic proxies of SUMO's
vehicles, physics substeps and ground-truth collision queries. DIRECT mode, no window.

Coordinates here are Bullet's (body centres, yaw CCW from +x, relative to the Frame's origin);
``frames.Frame`` converts from and to SUMO.
"""

from __future__ import annotations

import math
import os
import tempfile

import cv2
import numpy as np

from hero_sumo._bullet import BulletClient, pybullet, quiet_stdout
from hero_sumo.sim.frames import Frame
from hero_sumo.sim.geometry import LaneGeometry
from hero_sumo.sim.road_image import GRASS, RoadImage, draw_road
from hero_sumo.sim.sensors import GroundView, LidarBoxes, SceneParts
from hero_sumo.sim.sensors.lidar import BOUND, BOX, HULL
from hero_sumo.vehicle_dynamics import DiffDriveRobot, RobotSpec

PROXY_HEIGHT = 0.08
MAX_SPEED = 0.5  # m/s: no robot (top wheel speed 0.3 m/s) or proxy moves faster during the substeps
GRASS_HALF = 500.0  # m: the grass box around the origin
ROAD_Z = 0.001  # m: the road quad lies just above the grass
_GEOMS = {pybullet.GEOM_BOX: 0, pybullet.GEOM_CYLINDER: 1, pybullet.GEOM_SPHERE: 2}  # SceneParts.kind


class BulletWorld:
    def __init__(self, geometry: LaneGeometry, physics_hz: float = 60.0, road_ppm: float = 200.0):
        x0, y0, x1, y1 = geometry.bounds
        self.frame = Frame((x0 + x1) / 2, (y0 + y1) / 2)
        self.physics_dt = 1.0 / physics_hz
        with quiet_stdout():  # pybullet prints its build banner on connect
            self.client = c = BulletClient(connection_mode=pybullet.DIRECT)
        self._cid = c._client  # the hot loops call pybullet directly (BulletClient wraps every call)
        c.setGravity(0, 0, -9.81)
        c.setPhysicsEngineParameter(fixedTimeStep=self.physics_dt, numSolverIterations=20, deterministicOverlappingPairs=1)
        self._tmp = tempfile.TemporaryDirectory(prefix="hero_bullet_")
        self.road: RoadImage = draw_road(geometry, ppm=road_ppm)
        self._build_ground()
        self.robots: dict[str, DiffDriveRobot] = {}
        self.proxies: dict[str, int] = {}
        self._proxy_shapes: dict[tuple, tuple[int, int]] = {}
        self._touched: dict[str, set[int]] = {}
        self.contact_margin = 0.002  # metres: closer than this counts as touching
        # body -> (links, each part's link, kinds, dims, local positions, rotations, rgba) of what the
        # cameras see; its static columns laid out once per set of bodies
        self._visuals: dict[int, tuple] = {}
        self._layout: tuple | None = None
        self._layout_id = 0
        self._radius: dict[int, float] = {}  # body -> bounding radius in the ground plane
        self._proxy_pose: dict[int, tuple[float, float, float]] = {}  # where each proxy was last put: x, y, yaw
        self._proxy_box: dict[int, tuple[float, float, float, float]] = {}  # its centre's height and half extents (constant)
        self._frames: tuple = ()  # the bodies' frames as of the last snapshot (see visual_snapshot)
        self._unread: set[int] = set()  # the bodies moved since
        # the collision boxes the lidar casts against: body -> (centre offsets (k, 3) and rotations
        # (k, 3, 3) in the base's frame, half extents (k, 3)); and each robot's parts that are not
        # boxes (wheels, casters, a base of other shapes): body -> [(link, low, high)], their heights
        # above the ground as loaded, whose rays the lidar leaves to Bullet (Lidar.scan_boxes)
        self._boxes: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._axles: dict[int, list[np.ndarray]] = {}  # body -> each wheel's axle centre in the base's frame
        self._other_parts: dict[int, list[tuple[int, float, float]]] = {}
        self._sections: dict[tuple[int, float], tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}  # (body, height) -> boxes

    # -- the road --------------------------------------------------------------------------
    def _build_ground(self) -> None:
        c = self.client
        plane = c.createCollisionShape(pybullet.GEOM_PLANE)
        self._grass_rgba = (*(v / 255 for v in GRASS), 1.0)
        grass = c.createVisualShape(pybullet.GEOM_BOX, halfExtents=[GRASS_HALF, GRASS_HALF, 0.0005], rgbaColor=self._grass_rgba)
        self.ground = c.createMultiBody(0, plane, grass, basePosition=[0, 0, 0], baseOrientation=[0, 0, 0, 1], useMaximalCoordinates=True)
        c.changeDynamics(self.ground, -1, lateralFriction=1.0, rollingFriction=0.0, spinningFriction=0.0)
        # one textured quad covering the net: cheap for TinyRenderer whatever the net's size
        w, h = self.road.size_m
        bx0, by0 = self.frame.to_bullet(self.road.x_min, self.road.y_max - h)
        self.ground_view = GroundView(self.road.image, float(bx0), float(by0), self.road.ppm, ROAD_Z, self._grass_rgba, GRASS_HALF)
        obj = os.path.join(self._tmp.name, "road.obj")
        with open(obj, "w") as fh:
            fh.write(
                f"v {bx0} {by0} 0\nv {bx0 + w} {by0} 0\nv {bx0 + w} {by0 + h} 0\nv {bx0} {by0 + h} 0\n"
                "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\nf 1/1/1 2/2/1 3/3/1\nf 1/1/1 3/3/1 4/4/1\n"
            )
        png = os.path.join(self._tmp.name, "road.png")
        cv2.imwrite(png, cv2.cvtColor(self.road.image, cv2.COLOR_RGB2BGR))
        vis = c.createVisualShape(pybullet.GEOM_MESH, fileName=obj, meshScale=[1, 1, 1])
        self.road_body = c.createMultiBody(0, -1, vis, basePosition=[0, 0, ROAD_Z], useMaximalCoordinates=True)
        c.changeVisualShape(self.road_body, -1, textureUniqueId=c.loadTexture(png), rgbaColor=[1, 1, 1, 1])

    # -- robots ----------------------------------------------------------------------------
    def add_robot(self, name: str, spec: RobotSpec, color=(0.0, 0.6, 1.0)) -> DiffDriveRobot:
        robot = DiffDriveRobot(self.client, spec, self._tmp.name, name, color)
        self.robots[name] = robot
        self._read_visuals(robot.body)
        self._radius[robot.body] = self._bounding_radius(robot.body)
        self._read_collision_boxes(robot)
        return robot

    def _read_collision_boxes(self, robot: DiffDriveRobot) -> None:
        """The base's collision boxes, its wheels (cylinders about their axles, so their section at
        any height stays put in the base's frame as they turn), and the heights of every other part
        that is not one of the boxes (read in the pose the body was loaded in: level, at its spawn
        height)."""
        c, body = self.client, robot.body
        offs, rots, halves = [], [], []
        base_has_others = False  # a base shape that is not a box: the whole base is then a bound
        for shape in c.getCollisionShapeData(body, -1):
            if shape[2] != pybullet.GEOM_BOX:
                base_has_others = True
                continue
            offs.append(shape[5])
            rots.append(np.reshape(c.getMatrixFromQuaternion(shape[6]), (3, 3)))
            halves.append(np.asarray(shape[3][:3], float) / 2)
        self._boxes[body] = (np.array(offs, float).reshape(-1, 3), np.array(rots).reshape(-1, 3, 3), np.array(halves).reshape(-1, 3))
        wheels = (robot.left, robot.right)
        self._axles[body] = [np.asarray(c.getJointInfo(body, j)[14], float) for j in wheels]
        parts = []
        for link in [-1] * base_has_others + [j for j in range(c.getNumJoints(body)) if j not in wheels]:
            lo, hi = c.getAABB(body, link)
            parts.append((link, lo[2], hi[2]))
        self._other_parts[body] = parts

    # pybullet loads a URDF cylinder as a convex hull with this collision margin around it: the
    # wheel's face that Bullet's rays meet (tests/sim/test_lidar_boxes.py measures it)
    HULL_MARGIN = 0.001
    # a part's heights as loaded are widened by this much before they are compared with the
    # lidar's: the robot pitches and rolls a little as it drives
    PART_HEIGHT_SLACK = 0.01

    def _section(self, robot: DiffDriveRobot, height: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The boxes a level robot meets a horizontal ray at ``height`` with, in its base's frame,
        and their kinds: its collision boxes, and each wheel's section there as Bullet has it (the
        hull's margin included) in a slab 2 cm thick about that height."""
        key = (robot.body, height)
        if key not in self._sections:
            offs, rots, halves = self._boxes[robot.body]
            kind = np.full(len(halves), BOX)
            m, base_z = self.HULL_MARGIN, robot.spec.centre_height
            radius, width = robot.spec.wheel_radius, robot.spec.wheel_width
            for axle in self._axles[robot.body]:
                dz = height - (base_z + axle[2])
                if abs(dz) < radius + m:
                    chord = math.sqrt((radius + m) ** 2 - dz**2)
                    offs = np.vstack([offs, [axle[0], axle[1], height - base_z]])
                    rots = np.concatenate([rots, np.eye(3)[None]])
                    halves = np.vstack([halves, [chord, width / 2 + m, 0.01]])
                    kind = np.append(kind, HULL)
            self._sections[key] = (offs, rots, halves, kind)
        return self._sections[key]

    def lidar_boxes(self, height: float) -> LidarBoxes:
        """What a horizontal ray at ``height`` can meet, where Bullet has it now: the robots'
        collision boxes and SUMO's cars' proxies (``BOX``), the robots' wheels' sections there
        (``HULL``), and Bullet's bounding box now of any other part of a robot that reaches that
        height (``BOUND``: the lidar casts the rays that come near one with Bullet's own test)."""
        cid = self._cid
        centres, rots, halves, bodies, kinds = [], [], [], [], []
        slack = self.PART_HEIGHT_SLACK
        for robot in self.robots.values():
            p, q = pybullet.getBasePositionAndOrientation(robot.body, physicsClientId=cid)
            r = np.reshape(pybullet.getMatrixFromQuaternion(q, physicsClientId=cid), (3, 3))
            off, rot, half, kind = self._section(robot, height)
            centres.append(np.asarray(p) + off @ r.T)
            rots.append(r @ rot)
            halves.append(half)
            bodies.append(np.full(len(half), robot.body))
            kinds.append(kind)
            for link, lo_z, hi_z in self._other_parts[robot.body]:
                if lo_z - slack <= height <= hi_z + slack:
                    lo, hi = pybullet.getAABB(robot.body, link, physicsClientId=cid)
                    lo, hi = np.asarray(lo), np.asarray(hi)
                    centres.append(((lo + hi) / 2)[None])
                    rots.append(np.eye(3)[None])
                    halves.append(((hi - lo) / 2)[None])
                    bodies.append(np.array([robot.body]))
                    kinds.append(np.array([BOUND]))
        if self.proxies:
            ids = list(self.proxies.values())
            pose, box = np.array([self._proxy_pose[b] for b in ids]), np.array([self._proxy_box[b] for b in ids])
            cy, sy = np.cos(pose[:, 2]), np.sin(pose[:, 2])
            r = np.zeros((len(ids), 3, 3))
            r[:, 0, 0], r[:, 0, 1], r[:, 1, 0], r[:, 1, 1], r[:, 2, 2] = cy, -sy, sy, cy, 1.0
            centres.append(np.c_[pose[:, :2], box[:, 0]])
            rots.append(r)
            halves.append(box[:, 1:])
            bodies.append(np.array(ids))
            kinds.append(np.full(len(ids), BOX))
        if not centres:
            return LidarBoxes(np.zeros((0, 3)), np.zeros((0, 3, 3)), np.zeros((0, 3)), np.zeros(0, int), np.zeros(0, int))
        return LidarBoxes(np.concatenate(centres), np.concatenate(rots), np.concatenate(halves), np.concatenate(bodies),
                          np.concatenate(kinds))

    def _bounding_radius(self, body: int) -> float:
        """A radius around the base's origin that holds every link of the body in the ground plane,
        whatever its pose (links only turn about their joints), plus 1 cm: Bullet's ray-convex test
        reports hits a fraction of a millimetre outside the shapes."""
        c = self.client
        (x, y, _), _ = c.getBasePositionAndOrientation(body)
        r = 0.0
        for link in range(-1, c.getNumJoints(body)):
            lo, hi = c.getAABB(body, link)
            r = max(r, *(math.hypot(cx - x, cy - y) for cx in (lo[0], hi[0]) for cy in (lo[1], hi[1])))
        return r + 0.01

    # -- SUMO's vehicles as kinematic boxes --------------------------------------------------
    def spawn_proxy(self, vid: str, length: float, width: float, height: float, color) -> None:
        c = self.client
        h = min(height, PROXY_HEIGHT) if height > 0 else PROXY_HEIGHT
        key = (round(length, 4), round(width, 4), round(h, 4), tuple(round(v, 3) for v in color))
        if key not in self._proxy_shapes:
            half = [length / 2, width / 2, h / 2]
            self._proxy_shapes[key] = (
                c.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half),
                c.createVisualShape(pybullet.GEOM_BOX, halfExtents=half, rgbaColor=[*color, 1]),
            )
        col, vis = self._proxy_shapes[key]
        # a static rigid body, not a fixed-base multibody: Bullet's multibody world runs every
        # multibody through its dynamics each substep, fixed or not (200 parked proxies cost 8x
        # the physics of 3 robots); a static rigid body costs it only its bounding box
        body = c.createMultiBody(0, col, vis, basePosition=[0, 0, h / 2 + 0.001], useMaximalCoordinates=True)
        self.proxies[vid] = body
        self._proxy_box[body] = (h / 2 + 0.001, length / 2, width / 2, h / 2)
        self._read_visuals(body)
        self._radius[body] = math.hypot(length, width) / 2 + 0.01
        self._proxy_pose[body] = (0.0, 0.0, 0.0)

    def move_proxy(self, vid: str, x: float, y: float, yaw: float) -> None:
        body = self.proxies[vid]
        pybullet.resetBasePositionAndOrientation(body, [x, y, self._proxy_box[body][0]], [0, 0, math.sin(yaw / 2), math.cos(yaw / 2)],
                                                 physicsClientId=self._cid)
        self._proxy_pose[body] = (x, y, yaw)
        self._unread.add(body)

    def proxy_xys(self, vids: list[str]) -> np.ndarray:
        """(len(vids), 2): where Bullet has each SUMO vehicle's proxy (x, y)."""
        pose, body = self._proxy_pose, self.proxies
        return np.array([pose[body[v]][:2] for v in vids], float).reshape(-1, 2)

    def remove_proxy(self, vid: str) -> None:
        body = self.proxies.pop(vid, None)
        if body is not None:
            self.client.removeBody(body)
            self._visuals.pop(body, None)
            self._radius.pop(body, None)
            self._proxy_pose.pop(body, None)
            self._proxy_box.pop(body, None)
            self._layout = None

    def clear_proxies(self) -> None:
        for vid in list(self.proxies):
            self.remove_proxy(vid)
        self._touched = {}

    # -- what the cameras see ------------------------------------------------------------------
    def _read_visuals(self, body: int) -> None:
        """Record the body's visual shapes, for the raster camera."""
        visuals = [(v[1], _GEOMS.get(v[2]), v[3], v[5], v[6], v[7]) for v in self.client.getVisualShapeData(body)]
        self._visuals[body] = self._table_rows([v for v in visuals if v[1] is not None])
        self._layout = None

    def _table_rows(self, parts) -> tuple:
        """(links, each part's link, kinds, dims, local positions, local rotations, rgba) of one body."""
        def dims(kind, d):
            return (*d[:3],) if kind == 0 else (d[0], d[1], 0.0) if kind == 1 else (d[0], 0.0, 0.0)

        links = sorted({p[0] for p in parts if p[0] >= 0})
        local = np.array([self.client.getMatrixFromQuaternion(p[4]) for p in parts]).reshape(-1, 3, 3)
        return (links, [p[0] for p in parts], np.array([p[1] for p in parts], int),
                np.array([dims(p[1], p[2]) for p in parts]).reshape(-1, 3), np.array([p[3] for p in parts]).reshape(-1, 3),
                local, np.array([p[5] for p in parts]).reshape(-1, 4))

    def visual_snapshot(self) -> SceneParts:
        """Every visual shape of the robots and SUMO's cars, placed where Bullet has it now."""
        table = self._visuals
        if self._layout is None:  # the static columns, laid out again when a body comes or goes
            self._layout_id += 1
            v = list(table.values())
            columns = tuple(np.concatenate([t[i] for t in v]) if v else np.zeros((0, *shape)) for i, shape in
                            ((2, ()), (3, (3,)), (4, (3,)), (5, (3, 3)), (6, (4,))))
            frame_of, n, first = [], 0, {}  # each part's link frame, as an index into the frames read below
            for b, (links, link_of, *_) in table.items():
                index = {-1: n, **{ln: n + 1 + k for k, ln in enumerate(links)}}
                frame_of.extend(index[ln] for ln in link_of)
                first[b] = n
                n += 1 + len(links)
            body = np.array([b for b, t in table.items() for _ in t[1]], int)
            self._layout = (body, columns, np.array(frame_of, int))
            # every body's frames (its base, then its links), kept between snapshots: a proxy's are
            # read again only after it was moved, the robots' every time
            self._frames = (np.zeros((n, 3)), np.zeros((n, 3, 3)), first)
            self._unread = set(table)
        body, (kind, dims, lpos, lrot, rgba), frame_of = self._layout
        frames_p, frames_r, first = self._frames
        cid = self._cid
        robots = [r.body for r in self.robots.values()]
        rows, ps, rs = [], [], []  # the frames read now, written into the kept ones at once
        matrix = pybullet.getMatrixFromQuaternion
        for b in (*robots, *(self._unread - set(robots))):
            if b not in first:
                continue
            links, i = table[b][0], first[b]
            p, q = pybullet.getBasePositionAndOrientation(b, physicsClientId=cid)
            rows.append(i)
            ps.append(p)
            rs.append(matrix(q))
            if links:
                for k, st in enumerate(pybullet.getLinkStates(b, links, physicsClientId=cid), start=i + 1):
                    rows.append(k)
                    ps.append(st[4])
                    rs.append(matrix(st[5]))
        if rows:
            frames_p[rows] = ps
            frames_r[rows] = np.reshape(rs, (-1, 3, 3))
        self._unread = set()
        if not len(frames_p):
            return SceneParts(self._layout_id, body, kind, lrot, lpos, dims, rgba)
        fr = frames_r[frame_of]
        fp = frames_p[frame_of]
        return SceneParts(self._layout_id, body, kind, fr @ lrot, fp + (fr @ lpos[:, :, None])[..., 0], dims, rgba)

    def obstacle_circles(self) -> np.ndarray:
        """(M, 3) circles (x, y, radius) enclosing each robot and SUMO car in the ground plane."""
        return self._circles()[0]

    def _circles(self) -> tuple[np.ndarray, list[int]]:
        """The circles of :meth:`obstacle_circles`, the robots' first (in ``robots``' order), and
        their bodies."""
        cid, get = self._cid, pybullet.getBasePositionAndOrientation
        bodies = [r.body for r in self.robots.values()]
        xy = [get(b, physicsClientId=cid)[0][:2] for b in bodies]
        if self.proxies:  # _proxy_pose is kept in the proxies' order
            bodies += self.proxies.values()
            xy += [p[:2] for p in self._proxy_pose.values()]
        radius = self._radius
        circles = np.empty((len(bodies), 3))
        circles[:, :2] = xy
        circles[:, 2] = [radius[b] for b in bodies]
        return circles, bodies

    # -- time ------------------------------------------------------------------------------
    def step(self, dt: float) -> int:
        """Advance ``dt`` seconds in fixed physics substeps; returns the number of substeps.

        Contacts a robot makes during the substeps are remembered for :meth:`contacts`: a robot
        pressed against a SUMO car's proxy is in contact during physics, even when the proxy is
        then moved on by the sync. Only pairs that can meet within ``dt`` are asked (bounding
        circles closer than both can travel at ``MAX_SPEED``): the others cannot touch.
        """
        n = max(1, int(round(dt / self.physics_dt)))
        cid = self._cid
        self._touched = {name: set() for name in self.robots}
        pairs = self._pairs_that_can_meet(dt)
        get_contacts, step = pybullet.getContactPoints, pybullet.stepSimulation
        margin = self.contact_margin
        for _ in range(n):
            step(physicsClientId=cid)
            for name, a, b in pairs:
                for pt in get_contacts(bodyA=a, bodyB=b, physicsClientId=cid):
                    if pt[8] <= margin:
                        self._touched[name].add(b)
        return n

    def _pairs_that_can_meet(self, dt: float, slack: float = 0.05) -> list[tuple[str, int, int]]:
        """(robot name, its body, other body) for every robot and robot/proxy that may touch in dt,
        robot by robot, the others in :meth:`_circles`' order."""
        circles, bodies = self._circles()
        n = len(self.robots)
        d = circles[None, :, :2] - circles[:n, None, :2]  # (robots, bodies, 2)
        r = circles[:, 2]
        near = np.hypot(d[..., 0], d[..., 1]) <= r[:n, None] + r + (2 * MAX_SPEED * dt + slack)
        near[np.arange(n), np.arange(n)] = False  # a robot and itself (the robots come first)
        names = list(self.robots)
        robot, other = np.nonzero(near)
        return [(names[i], bodies[i], bodies[j]) for i, j in zip(robot.tolist(), other.tolist(), strict=True)]

    # -- ground truth collisions ------------------------------------------------------------
    def contacts(self) -> dict[str, list[str]]:
        """For every robot, the robots and SUMO vehicles it touched in the last step or touches
        now (within ``contact_margin``): physics contacts of the substeps, then closest points at
        the step's end for the pairs whose bounding circles overlap."""
        margin = self.contact_margin
        names = {r.body: n for n, r in self.robots.items()}
        names.update({b: v for v, b in self.proxies.items()})
        touched = {name: {b for b in self._touched.get(name, ()) if b in names} for name in self.robots}
        for name, a, b in self._pairs_that_can_meet(0.0, slack=margin):
            if b not in touched[name] and pybullet.getClosestPoints(a, b, margin, linkIndexA=-1, physicsClientId=self._cid):
                touched[name].add(b)
        return {name: sorted(names[b] for b in bodies) for name, bodies in touched.items()}

    def close(self) -> None:
        if self.client is not None:
            try:
                self.client.disconnect()
            except Exception:  # noqa: BLE001 - already disconnected
                pass
            self.client = None
        self._tmp.cleanup()

    def __del__(self):
        try:
            self.close()
        except Exception:  # noqa: BLE001
            pass
