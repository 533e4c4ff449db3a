"""Domain randomisation for the gap between the co-simulation and the robots (``EnvConfig.randomisation``,
every knob settable by its own name, all off by default).

Sensors, per control step: Gaussian pixel noise and a per-episode brightness gain on the camera,
a per-episode offset of the camera's pose on its mount; Gaussian range noise and dropped rays on
the lidar. Actuation: commands applied a number of control steps late, multiplicative noise on
each wheel's speed every step. Dynamics, per episode and robot: chassis mass, wheel friction and
each wheel's effective radius drawn from ranges (the commanded wheel speeds are computed with the
nominal radius, as a robot's firmware does; the body keeps its shape).

One seed gives one trajectory: the draws come from a generator seeded from the env's own at
every reset, after everything the env draws without randomisation, so the episodes' starts are
the same with and without it.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

NOMINAL_FRICTION = 1.0  # the wheels' lateral friction without randomisation (vehicle_dynamics.robot)


@dataclass(frozen=True)
class Randomisation:
    camera_noise: float = 0.0  # std of per-pixel Gaussian noise, in 0..255 levels
    camera_brightness: float = 0.0  # per episode and robot, the image is scaled by 1 + U(-b, b)
    camera_pose_offset: float = 0.0  # per episode and robot: the camera's yaw off by U(-a, a) rad, its mount by U(-a/5, a/5) m
    lidar_noise: float = 0.0  # std of Gaussian range noise, metres
    lidar_dropout: float = 0.0  # probability that a ray returns nothing (reads the maximum range)
    actuation_latency: int = 0  # control steps between a command and its effect
    wheel_speed_noise: float = 0.0  # std of multiplicative noise on each wheel's speed, every control step
    mass_scale: tuple[float, float] = (1.0, 1.0)  # chassis mass x U(lo, hi), per episode
    wheel_friction: tuple[float, float] = (NOMINAL_FRICTION, NOMINAL_FRICTION)  # lateral friction U(lo, hi), per episode
    wheel_radius_scale: tuple[float, float] = (1.0, 1.0)  # each wheel's effective radius x U(lo, hi), per episode

    def __post_init__(self):
        for k in ("camera_noise", "camera_brightness", "camera_pose_offset", "lidar_noise", "wheel_speed_noise"):
            if getattr(self, k) < 0:
                raise ValueError(f"{k} must be >= 0, got {getattr(self, k)}")
        if not 0.0 <= self.lidar_dropout < 1.0:
            raise ValueError(f"lidar_dropout must be in [0, 1), got {self.lidar_dropout}")
        if int(self.actuation_latency) != self.actuation_latency or self.actuation_latency < 0:
            raise ValueError(f"actuation_latency is a whole number of control steps >= 0, got {self.actuation_latency}")
        for k in ("mass_scale", "wheel_friction", "wheel_radius_scale"):
            r = getattr(self, k)
            if len(r) != 2 or not 0 < r[0] <= r[1]:
                raise ValueError(f"{k} must be a range [lo, hi] with 0 < lo <= hi, got {list(r)}")

    @property
    def enabled(self) -> bool:
        return self != Randomisation()


class Randomiser:
    """The per-episode draws of one env and what they do to sensors and commands."""

    def __init__(self, config: Randomisation, agents: list[str]):
        self.cfg, self.agents = config, list(agents)
        self.rng = np.random.default_rng(0)
        self.brightness: dict[str, float] = {}
        self.camera_offsets: dict[str, tuple[float, float, float]] = {}
        self.radius: dict[str, tuple[float, float]] = {}
        self.queue: deque = deque()

    def reset(self, seed: int, world) -> None:
        """New draws for an episode; applies mass and friction to the robots of ``world``."""
        c, rng = self.cfg, np.random.default_rng(seed)
        self.rng = rng
        n = len(self.agents)
        gain = 1.0 + rng.uniform(-c.camera_brightness, c.camera_brightness, n) if c.camera_brightness else np.ones(n)
        self.brightness = dict(zip(self.agents, gain.tolist(), strict=True))
        a = c.camera_pose_offset
        offs = np.stack([rng.uniform(-a / 5, a / 5, n), rng.uniform(-a / 5, a / 5, n), rng.uniform(-a, a, n)], 1) if a else np.zeros((n, 3))
        self.camera_offsets = {ag: tuple(o) for ag, o in zip(self.agents, offs.tolist(), strict=True)}
        lo, hi = c.wheel_radius_scale
        radius = rng.uniform(lo, hi, (n, 2)) if hi > lo else np.full((n, 2), lo)
        self.radius = {ag: tuple(r) for ag, r in zip(self.agents, radius.tolist(), strict=True)}
        mass = rng.uniform(*c.mass_scale, n) if c.mass_scale[1] > c.mass_scale[0] else np.full(n, c.mass_scale[0])
        friction = rng.uniform(*c.wheel_friction, n) if c.wheel_friction[1] > c.wheel_friction[0] else np.full(n, c.wheel_friction[0])
        for ag, m, f in zip(self.agents, mass.tolist(), friction.tolist(), strict=True):
            world.robots[ag].set_dynamics(mass_scale=m, wheel_friction=f)
        self.queue = deque()

    # -- sensors -----------------------------------------------------------------------------------
    def image(self, agent: str, img: np.ndarray) -> np.ndarray:
        c = self.cfg
        if not (c.camera_noise or c.camera_brightness):
            return img
        x = img.astype(np.float32) * np.float32(self.brightness.get(agent, 1.0))
        if c.camera_noise:
            x += self.rng.normal(0.0, c.camera_noise, img.shape).astype(np.float32)
        return np.clip(np.rint(x), 0, 255).astype(np.uint8)

    def scan(self, scan: np.ndarray, lidar_range: float) -> np.ndarray:
        c = self.cfg
        if not (c.lidar_noise or c.lidar_dropout):
            return scan
        x = scan.astype(np.float32)
        hit = x < 1.0
        if c.lidar_noise:  # noise on what a ray hits; a ray that hits nothing still reads "nothing"
            x = np.where(hit, x + self.rng.normal(0.0, c.lidar_noise / lidar_range, x.shape).astype(np.float32), x)
        if c.lidar_dropout:
            x = np.where(self.rng.random(x.shape) < c.lidar_dropout, np.float32(1.0), x)
        return np.clip(x, 0.0, 1.0).astype(np.float32)

    # -- actuation ---------------------------------------------------------------------------------
    def delay(self, commands: dict[str, tuple[float, float]], current: dict[str, tuple[float, float]]):
        """The commands that take effect now: those given ``actuation_latency`` steps ago (before the
        first ones arrive, the robots keep doing what they did)."""
        k = int(self.cfg.actuation_latency)
        if k == 0:
            return commands
        self.queue.append(dict(commands))
        if len(self.queue) > k:
            return self.queue.popleft()
        return {a: current[a] for a in commands}

    def wheel_gains(self, agent: str) -> tuple[float, float]:
        """(left, right) factors on the commanded wheel speeds this step: radius x noise."""
        rl, rr = self.radius.get(agent, (1.0, 1.0))
        s = self.cfg.wheel_speed_noise
        if s:
            nl, nr = 1.0 + self.rng.normal(0.0, s, 2)
            return rl * nl, rr * nr
        return rl, rr
