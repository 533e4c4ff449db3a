"""PyBullet adapter: the road of any SUMO net, the learner robots, kinematic proxies of SUMO's
vehicles, physics substeps and ground-truth collision queries. DIRECT mode, no window.

Coordinates here are Bullet's (body centres, yaw CCW from +x, relative to the Frame's origin);
``frames.Frame`` converts from and to SUMO.
"""

from __future__ import annotations

import contextlib
import math
import os
import tempfile

import cv2

from .frames import Frame
from .road import GRASS, RoadImage, draw_road
from .scenario import LaneGeometry
from .vehicle_dynamics import DiffDriveRobot, RobotSpec

PROXY_HEIGHT = 0.08


@contextlib.contextmanager
def _quiet_stdout(fds=(1,)):
    """Silence C-level writes to stdout/stderr for a moment (pybullet's banners)."""
    try:
        saved = [os.dup(fd) for fd in fds]
    except OSError:
        yield
        return
    try:
        with open(os.devnull, "w") as null:
            for fd in fds:
                os.dup2(null.fileno(), fd)
            yield
    finally:
        for fd, s in zip(fds, saved, strict=True):
            os.dup2(s, fd)
            os.close(s)


with _quiet_stdout((1, 2)):  # "pybullet build time: ..." on import
    import pybullet
    from pybullet_utils.bullet_client import BulletClient


class BulletWorld:
    def __init__(self, geometry: LaneGeometry, physics_hz: float = 60.0, road_ppm: float = 200.0):
        x0, y0, x1, y1 = geometry.bounds
        self.frame = Frame((x0 + x1) / 2, (y0 + y1) / 2)
        self.physics_dt = 1.0 / physics_hz
        with _quiet_stdout():  # pybullet prints its build banner on connect
            self.client = c = BulletClient(connection_mode=pybullet.DIRECT)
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

    # -- the road --------------------------------------------------------------------------
    def _build_ground(self) -> None:
        c = self.client
        plane = c.createCollisionShape(pybullet.GEOM_PLANE)
        grass = c.createVisualShape(pybullet.GEOM_BOX, halfExtents=[500, 500, 0.0005], rgbaColor=[*(v / 255 for v in GRASS), 1])
        self.ground = c.createMultiBody(0, plane, grass, basePosition=[0, 0, 0], baseOrientation=[0, 0, 0, 1])
        c.changeDynamics(self.ground, -1, lateralFriction=1.0, rollingFriction=0.0, spinningFriction=0.0)
        # one textured quad covering the net: cheap for TinyRenderer whatever the net's size
        w, h = self.road.size_m
        bx0, by0 = self.frame.to_bullet(self.road.x_min, self.road.y_max - h)
        obj = os.path.join(self._tmp.name, "road.obj")
        with open(obj, "w") as fh:
            fh.write(
                f"v {bx0} {by0} 0\nv {bx0 + w} {by0} 0\nv {bx0 + w} {by0 + h} 0\nv {bx0} {by0 + h} 0\n"
                "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\nf 1/1/1 2/2/1 3/3/1\nf 1/1/1 3/3/1 4/4/1\n"
            )
        png = os.path.join(self._tmp.name, "road.png")
        cv2.imwrite(png, cv2.cvtColor(self.road.image, cv2.COLOR_RGB2BGR))
        vis = c.createVisualShape(pybullet.GEOM_MESH, fileName=obj, meshScale=[1, 1, 1])
        self.road_body = c.createMultiBody(0, -1, vis, basePosition=[0, 0, 0.001])
        c.changeVisualShape(self.road_body, -1, textureUniqueId=c.loadTexture(png), rgbaColor=[1, 1, 1, 1])

    # -- robots ----------------------------------------------------------------------------
    def add_robot(self, name: str, spec: RobotSpec, color=(0.0, 0.6, 1.0)) -> DiffDriveRobot:
        robot = DiffDriveRobot(self.client, spec, self._tmp.name, name, color)
        self.robots[name] = robot
        return robot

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
        body = c.createMultiBody(0, col, vis, basePosition=[0, 0, h / 2 + 0.001])
        self.proxies[vid] = body

    def move_proxy(self, vid: str, x: float, y: float, yaw: float) -> None:
        c = self.client
        body = self.proxies[vid]
        z = c.getBasePositionAndOrientation(body)[0][2]
        c.resetBasePositionAndOrientation(body, [x, y, z], [0, 0, math.sin(yaw / 2), math.cos(yaw / 2)])

    def remove_proxy(self, vid: str) -> None:
        body = self.proxies.pop(vid, None)
        if body is not None:
            self.client.removeBody(body)

    def clear_proxies(self) -> None:
        for vid in list(self.proxies):
            self.remove_proxy(vid)
        self._touched = {}

    # -- time ------------------------------------------------------------------------------
    def step(self, dt: float) -> int:
        """Advance ``dt`` seconds in fixed physics substeps; returns the number of substeps.

        Contacts a robot makes during the substeps are remembered for :meth:`contacts`: a robot
        pressed against a SUMO car's proxy is in contact during physics, even when the proxy is
        then moved on by the sync.
        """
        n = max(1, int(round(dt / self.physics_dt)))
        c = self.client
        self._touched = {name: set() for name in self.robots}
        skip = (self.ground, self.road_body)
        for _ in range(n):
            c.stepSimulation()
            for name, robot in self.robots.items():
                for pt in c.getContactPoints(bodyA=robot.body):
                    if pt[2] not in skip and pt[8] <= self.contact_margin:
                        self._touched[name].add(pt[2])
        return n

    # -- ground truth collisions ------------------------------------------------------------
    def contacts(self) -> dict[str, list[str]]:
        """For every robot, the robots and SUMO vehicles it touched in the last step or touches
        now (within ``contact_margin``): physics contacts of the substeps, then an AABB overlap
        test confirmed by closest points at the step's end."""
        c = self.client
        margin = self.contact_margin
        names = {r.body: n for n, r in self.robots.items()}
        names.update({b: v for v, b in self.proxies.items()})
        hits: dict[str, list[str]] = {}
        for name, robot in self.robots.items():
            touched = {b for b in self._touched.get(name, ()) if b in names}
            lo, hi = c.getAABB(robot.body, -1)
            lo = [lo[0] - margin, lo[1] - margin, lo[2]]
            hi = [hi[0] + margin, hi[1] + margin, hi[2]]
            for other, _ in c.getOverlappingObjects(lo, hi) or ():
                if other != robot.body and other in names and other not in touched:
                    if c.getClosestPoints(robot.body, other, margin, linkIndexA=-1):
                        touched.add(other)
            hits[name] = sorted(names[b] for b in touched)
        return hits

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
