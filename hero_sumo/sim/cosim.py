"""The co-simulation coordinator: SUMO and PyBullet in lockstep, one control step at a time.

SUMO owns the road and the vehicles it drives; Bullet owns the learner robots. Each ``step``:

1. (v, ω) -> wheel speeds (vehicle_dynamics) and Bullet physics for dt: the robots move;
2. their poses go to SUMO (moveToXY, centre -> front bumper) and SUMO steps: traffic reacts;
3. SUMO's vehicles are synced into Bullet as kinematic proxies (spawned on depart, removed on
   arrive); collisions are read from Bullet (ground truth) and SUMO (secondary).

Sensors are not part of the step: ``scan`` and ``images`` render them for the robots that ask.
Nothing here knows about RL.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hero_sumo.sim.bullet import BulletWorld
from hero_sumo.sim.frames import sumo_angle_to_yaw
from hero_sumo.sim.scenario import Scenario, load_scenario
from hero_sumo.sim.sensors import Camera, CameraConfig, Lidar, LidarConfig, RasterCamera
from hero_sumo.sim.sumo import SumoSimulation, SumoState
from hero_sumo.vehicle_dynamics import RobotSpec


@dataclass
class LearnerState:
    """One learner at one instant; x, y in network coordinates (body centre), yaw CCW from +x."""

    x: float
    y: float
    yaw: float
    speed: float
    yaw_rate: float
    lane_id: str  # "" when off every lane
    lane_index: int  # -1 when off every lane
    edge_id: str
    lane_offset: float  # lateral distance from the lane's centre line, + to the left
    lane_s: float  # distance along the lane
    lane_heading: float
    lane_width: float
    collision: bool
    collided_with: list[str] = field(default_factory=list)
    sumo_collision: bool = False

    @property
    def off_road(self) -> bool:
        return self.lane_index < 0


@dataclass
class VehicleState:
    """A SUMO-driven vehicle: centre in network coordinates, yaw CCW from +x."""

    x: float
    y: float
    yaw: float
    speed: float
    lane_id: str
    length: float
    width: float
    type_id: str
    color: tuple[float, float, float] = (1.0, 0.35, 0.1)


class CoSim:
    def __init__(
        self,
        scenario: Scenario | str,
        physics_hz: float = 60.0,
        lidar: LidarConfig = LidarConfig(),
        camera: CameraConfig = CameraConfig(),
        sumo_backend: str = "auto",
        sumo_warnings: bool = False,
        camera_renderer: str = "raster",
    ):
        self.scenario = load_scenario(scenario)
        self.dt = self.scenario.step_length
        self.geometry = self.scenario.geometry
        self.world = BulletWorld(self.geometry, physics_hz=physics_hz)
        self.frame = self.world.frame
        self.sumo = SumoSimulation(self.scenario, backend=sumo_backend, warnings=sumo_warnings)
        self.ids = self.scenario.learner_ids
        self.specs: dict[str, RobotSpec] = {}
        for spec in self.scenario.learners:
            robot_spec = RobotSpec(length=spec.vtype.length, width=spec.vtype.width)
            self.specs[spec.id] = robot_spec
            self.world.add_robot(spec.id, robot_spec, spec.vtype.color or (0.0, 0.6, 1.0))
        self.lidar = Lidar(self.world.client, lidar)
        if camera_renderer not in ("raster", "tiny"):
            raise ValueError(f"camera_renderer must be 'raster' or 'tiny', got {camera_renderer!r}")
        self.camera_renderer = camera_renderer
        self.camera = Camera(self.world.client, camera)  # TinyRenderer: the reference
        self.raster = RasterCamera(self.world.ground_view, camera)
        self.traffic: dict[str, VehicleState] = {}
        self._traffic_info: dict = {}
        # SUMO's cars farther than this from every robot, in SUMO and in Bullet, keep their Bullet
        # pose until one comes this near: beyond the camera's far plane and the lidar's range a body
        # is neither seen nor touched, so the step is the same (tests/sim/test_cosim_scale.py) and
        # costs what is near the robots, not the whole road's traffic. None: move every proxy.
        self.proxy_reach: float | None = max(camera.far + abs(camera.mount_x), lidar.range) + 1.0
        self.time = 0.0
        self.learners: dict[str, LearnerState] = {}
        self._bullet_poses: dict[str, tuple[float, float, float]] = {}
        self.sumo_state: SumoState | None = None  # the last state SUMO reported
        self.camera_offsets: dict[str, tuple[float, float, float]] = {}  # (ahead, left, yaw) of a camera off its mount

    # -- the loop ---------------------------------------------------------------------------
    def reset(self, seed: int | None = None, starts: dict[str, tuple[float, float, float, float]] | None = None):
        """Restart SUMO (re-seeded when ``seed`` is given) and place the robots.

        ``starts`` maps learners to (x, y, yaw, speed) in network coordinates; learners not in it
        start where the route file puts them, at rest.
        """
        state = self.sumo.reset(seed)
        self.sumo_state = state
        self.world.clear_proxies()
        self._traffic_info = {}
        self._sync_traffic(state)
        self.time = state.time
        return self.place(starts or {})

    def place(self, starts: dict[str, tuple[float, float, float, float]]) -> dict[str, LearnerState]:
        """Put learners at (x, y, yaw, speed) in network coordinates, the others where SUMO has them
        (at rest). SUMO learns the new poses at the next step."""
        state = self.sumo_state
        for vid in self.ids:
            if vid in starts:
                x, y, yaw, speed = starts[vid]
            else:
                fx, fy, angle, _ = state.learners[vid]
                yaw = sumo_angle_to_yaw(angle)
                L = self.specs[vid].length
                x, y, speed = fx - L / 2 * math.cos(yaw), fy - L / 2 * math.sin(yaw), 0.0
            bx, by = self.frame.to_bullet(x, y)
            self.world.robots[vid].place(bx, by, yaw, speed)
        self._observe_learners(state, initial=True)
        return self.learners

    def step(self, commands: dict[str, tuple[float, float]]) -> dict[str, LearnerState]:
        """Advance both simulators by dt under the given (v, ω) per learner."""
        for vid, (v, omega) in commands.items():
            self.world.robots[vid].set_command(v, omega)
        self._predict_traffic()
        self.world.step(self.dt)
        moves = {}
        for vid in self.ids:
            robot = self.world.robots[vid]
            x, y, yaw = robot.pose()
            speed, _ = robot.velocity(yaw)
            fx, fy, angle = self.frame.bullet_to_sumo(x, y, yaw, self.specs[vid].length)
            moves[vid] = (fx, fy, angle, speed)
        state = self.sumo.step(moves)
        self.sumo_state = state
        self.time = state.time
        self._sync_traffic(state)
        self._observe_learners(state)
        return self.learners

    # -- sensors on demand ------------------------------------------------------------------
    def scan(self, ids: list[str]) -> dict[str, np.ndarray]:
        """Normalised lidar readings for the given learners, all at once (``LidarConfig.cast``)."""
        if not ids:
            return {}
        poses = [self._bullet_poses[v] for v in ids]
        cast = self.lidar.config.cast
        if cast in ("boxes", "hybrid"):
            rows = self.lidar.scan_boxes(poses, self.world.lidar_boxes(self.lidar.config.height), [self.world.robots[v].body for v in ids],
                                         hybrid=cast == "hybrid")
        else:
            rows = self.lidar.scan(poses, self.world.obstacle_circles())
        return dict(zip(ids, rows, strict=True))

    def images(self, ids: list[str]) -> dict[str, np.ndarray]:
        """First-person RGB images of the given learners, all from one snapshot of the scene."""
        if not ids:
            return {}
        poses = [self._camera_pose(v) for v in ids]
        if self.camera_renderer == "tiny":
            return {v: self.camera.render(p) for v, p in zip(ids, poses, strict=True)}
        own = [self.world.robots[v].body for v in ids]
        images = self.raster.render_many(poses, self.world.visual_snapshot(), own)
        return dict(zip(ids, images, strict=True))

    def _camera_pose(self, vid: str) -> tuple[float, float, float]:
        x, y, yaw = self._bullet_poses[vid]
        off = self.camera_offsets.get(vid)
        if off is None:
            return x, y, yaw
        ahead, left, dyaw = off
        c, s = math.cos(yaw), math.sin(yaw)
        return x + ahead * c - left * s, y + ahead * s + left * c, yaw + dyaw

    def close(self) -> None:
        self.sumo.close()
        self.world.close()

    # -- helpers ----------------------------------------------------------------------------
    def _predict_traffic(self) -> None:
        """Move each proxy near a robot to where it will be at t+dt at constant velocity, so the
        robots' physics meets SUMO's cars where they are going; the sync after SUMO's step corrects
        the guess."""
        near = self._near_robots([(v.x - self.frame.origin_x, v.y - self.frame.origin_y) for v in self.traffic.values()],
                                 list(self.traffic))
        for (vid, veh), move in zip(self.traffic.items(), near, strict=True):
            if move:
                d = veh.speed * self.dt
                bx, by = self.frame.to_bullet(veh.x + d * math.cos(veh.yaw), veh.y + d * math.sin(veh.yaw))
                self.world.move_proxy(vid, bx, by, veh.yaw)

    def _near_robots(self, points: list[tuple[float, float]], vids: list[str]) -> np.ndarray:
        """Which proxies to move: those within ``proxy_reach`` of a robot at ``points`` (Bullet
        coordinates, where SUMO has them) or where Bullet has them now."""
        if self.proxy_reach is None or len(points) <= self.MOVE_ALL_BELOW:
            return np.ones(len(points), bool)
        robots = np.array([self.world.robots[v].pose()[:2] for v in self.ids]).reshape(-1, 1, 2)
        stale = self.world.proxy_xys(vids).reshape(1, -1, 2)
        true = np.asarray(points, float).reshape(1, -1, 2)
        reach2 = self.proxy_reach**2
        return ((((true - robots) ** 2).sum(-1) <= reach2) | (((stale - robots) ** 2).sum(-1) <= reach2)).any(0)

    def _sync_traffic(self, state: SumoState) -> None:
        world = self.world
        self._traffic_info.update(state.departed)
        for vid in state.arrived:
            world.remove_proxy(vid)
            self._traffic_info.pop(vid, None)
        fresh = set()
        for vid, info in state.departed.items():
            if vid not in world.proxies and vid in state.traffic:
                world.spawn_proxy(vid, info.length, info.width, info.height, info.color)
                fresh.add(vid)  # placed where SUMO has it, near a robot or not
        info_of, to_net = self._traffic_info, self.frame.to_net
        rows = state.traffic
        poses = self.frame.sumo_to_bullet_many((fx, fy, angle, info_of[vid].length) for vid, (fx, fy, angle, _, _) in rows.items())
        traffic = {}
        for (vid, (_, _, _, speed, lane)), (bx, by, yaw) in zip(rows.items(), poses, strict=True):
            info = info_of[vid]
            traffic[vid] = VehicleState(*to_net(bx, by), yaw, speed, lane, info.length, info.width, info.type_id, info.color)
        vids = list(rows)
        near = self._near_robots([p[:2] for p in poses], vids)
        for vid, (bx, by, yaw), move in zip(vids, poses, near, strict=True):
            if move or vid in fresh:
                world.move_proxy(vid, bx, by, yaw)
        self.traffic = traffic

    MOVE_ALL_BELOW = 16  # with this few SUMO vehicles moving them all costs less than finding the near ones

    SUMO_REPORT_MARGIN = 0.10  # m: a SUMO collision counts when the two are at most this much farther apart than touching

    def _footprints(self) -> dict[str, tuple[float, float, float]]:
        """(x, y, length) in network coordinates of every learner (Bullet's pose) and SUMO vehicle."""
        out = {}
        for vid in self.ids:
            bx, by, _ = self.world.robots[vid].pose()
            out[vid] = (*self.frame.to_net(bx, by), self.specs[vid].length)
        for vid, v in self.traffic.items():
            out[vid] = (v.x, v.y, v.length)
        return out

    def _sumo_report_holds(self, a: str, b: str, where: dict) -> bool:
        """SUMO's report of a and b colliding, checked against where the two are. SUMO reports a
        pair whose order along a lane flipped within a step (a robot moved to its start slot past
        the vehicles in between, e.g. with shuffled starts) even when they are a metre apart: 11 of
        30 shuffled starts of merge_traffic "collided" in the first steps, none unshuffled."""
        if a not in where or b not in where:
            return True  # a vehicle that left: nothing to check it against
        (xa, ya, la), (xb, yb, lb) = where[a], where[b]
        return math.hypot(xa - xb, ya - yb) <= (la + lb) / 2 + self.SUMO_REPORT_MARGIN

    def _observe_learners(self, state: SumoState, initial: bool = False) -> None:
        contacts = self.world.contacts()
        sumo_hits: dict[str, set[str]] = {}
        if not initial and state.collisions:
            where = self._footprints()
            for collider, victim, _ in state.collisions:
                if not self._sumo_report_holds(collider, victim, where):
                    continue
                sumo_hits.setdefault(collider, set()).add(victim)
                sumo_hits.setdefault(victim, set()).add(collider)
        learners = {}
        for vid in self.ids:
            robot = self.world.robots[vid]
            bx, by, yaw = robot.pose()
            self._bullet_poses[vid] = (bx, by, yaw)
            speed, yaw_rate = robot.velocity(yaw)
            x, y = self.frame.to_net(bx, by)
            lp = self.geometry.locate(x, y)
            others = contacts[vid]
            sumo_other = sorted(sumo_hits.get(vid, ()))
            learners[vid] = LearnerState(
                x=x, y=y, yaw=yaw, speed=speed, yaw_rate=yaw_rate,
                lane_id=lp.lane_id if lp else "", lane_index=lp.lane_index if lp else -1,
                edge_id=lp.edge_id if lp else "", lane_offset=lp.offset if lp else math.nan,
                lane_s=lp.s if lp else math.nan, lane_heading=lp.heading if lp else math.nan,
                lane_width=lp.width if lp else math.nan,
                collision=bool(others or sumo_other),
                collided_with=sorted(set(others) | set(sumo_other)),
                sumo_collision=bool(sumo_other),
            )  # fmt: skip
        self.learners = learners
