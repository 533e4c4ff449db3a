"""PettingZoo environments on the co-simulation, at two levels (DESIGN §5, paper §III-B, §IV).

``level="skill"``: one step is one control step. Action (v, ω) per agent, clipped to the running
option's bounds; observation: camera image, speed, lane one-hot, option one-hot; reward: the
intrinsic reward of the agent's option. When an agent's option ends a new one is drawn.

``level="option"``: one step runs the low-level skills until at least one agent's option ends
(asynchronous termination). Action: Discrete(4) options, read only from agents whose
``infos[a]["needs_decision"]`` is True; observation: the paper's s_h, lidar, speed and lane
one-hot (``observe_others=True`` adds the others' last options, a variant); reward: the team
reward r_h summed over the elapsed control steps (each step's in ``infos[a]["step_rewards"]``).

Both levels: an episode terminates on a collision, on leaving the road, or when the task
succeeds; it is truncated at the time limit. Agent names are the SUMO ids of the learners.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec

from . import options as opt
from .controllers import ScriptedSkills
from .cosim import CoSim
from .options import N_OPTIONS, Option, OptionConfig, OptionState
from .randomisation import Randomisation, Randomiser
from .rewards import (
    EpisodeStats,
    RewardConfig,
    intrinsic_reward,
    intrinsic_reward_terms,
    team_reward,
    team_reward_terms,
)
from .scenario import MIN_CENTRE_S, load_scenario
from .sensors import CameraConfig, LidarConfig

LEVELS = ("skill", "option")


@dataclass(frozen=True)
class EnvConfig:
    """Every knob of the environment; ``parallel_env(..., name=value)`` sets any of them."""

    time_limit: float = 40.0  # s of simulated time, then the episode is truncated
    option_duration: float = 1.0  # s that keep lane / slow down / accelerate last
    lane_change_max: float = 10.0  # s after which an unfinished lane change fails
    initial_speed: float = 0.08  # m/s, the same for every learner (as in the paper)
    start_jitter: float = 0.15  # m: learners start uniformly this far around their departPos
    shuffle_starts: bool = False  # deal the learners the start slots in a seeded random order (varied roles)
    lateral_jitter: float = 0.0  # m: ... and this far off the lane centre
    yaw_jitter: float = 0.0  # rad: ... turned up to this much from the lane direction
    keep_lane_literal: bool = False  # the paper's keep lane: hold v and ω of the last step
    skill_options: tuple[int, ...] = (0, 1, 2, 3)  # skill level: options drawn for the agents
    skill_sensors: tuple[str, ...] = ("camera",)  # skill level: what the observation carries ("camera", "lidar")
    physics_hz: float = 60.0
    camera_size: int = 64
    camera_renderer: str = "raster"  # "raster": numpy/OpenCV, TinyRenderer's image at a fraction of its cost; "tiny": TinyRenderer
    lidar_rays: int = 360
    lidar_range: float = 1.5
    lidar_threads: int = 0
    observe_others: bool = False  # option level: add the others' last options to s_h (a variant; not the paper's)
    alpha: float = 0.5
    beta: float = 0.5
    collision_penalty: float = 20.0
    off_road_penalty: float = 20.0
    goal_reward: float = 20.0
    lane_change_reward: float = 20.0
    travel_per_m: float = 10.0
    sumo_backend: str = "auto"
    sumo_warnings: bool = False
    render_width: int = 960
    render_lidar: bool = True
    render_cameras: bool = True
    clip_commands: bool = True  # skill level: clip (v, ω) to the running option's bounds (False: pass through,
    #                             for a controller that runs its own options, e.g. hero_sumo.deploy)
    # domain randomisation (hero_sumo.randomisation), all off by default
    camera_noise: float = 0.0  # std of per-pixel Gaussian noise, 0..255 levels
    camera_brightness: float = 0.0  # per episode and robot, images scaled by 1 + U(-b, b)
    camera_pose_offset: float = 0.0  # per episode and robot: camera yaw off by U(-a, a) rad, mount by U(-a/5, a/5) m
    lidar_noise: float = 0.0  # std of range noise on what a ray hits, metres
    lidar_dropout: float = 0.0  # probability that a ray returns nothing
    actuation_latency: int = 0  # control steps between a command and its effect
    wheel_speed_noise: float = 0.0  # std of multiplicative noise on each wheel's speed, every step
    mass_scale: tuple[float, float] = (1.0, 1.0)  # chassis mass x U(lo, hi), per episode and robot
    wheel_friction: tuple[float, float] = (1.0, 1.0)  # wheels' lateral friction U(lo, hi), per episode and robot
    wheel_radius_scale: tuple[float, float] = (1.0, 1.0)  # each wheel's effective radius x U(lo, hi), per episode

    @property
    def reward(self) -> RewardConfig:
        return RewardConfig(self.alpha, self.beta, self.collision_penalty, self.off_road_penalty, self.goal_reward,
                            self.lane_change_reward, self.travel_per_m)


def make_config(**kwargs) -> EnvConfig:
    names = {f.name for f in dataclasses.fields(EnvConfig)}
    unknown = sorted(set(kwargs) - names)
    if unknown:
        raise TypeError(f"unknown env option(s) {', '.join(unknown)}; valid: {', '.join(sorted(names))}")
    if "skill_options" in kwargs:
        kwargs["skill_options"] = tuple(int(o) for o in kwargs["skill_options"])
    for key in ("mass_scale", "wheel_friction", "wheel_radius_scale"):
        if key in kwargs:
            kwargs[key] = tuple(float(v) for v in kwargs[key])
    if "skill_sensors" in kwargs:
        sensors = kwargs["skill_sensors"]
        kwargs["skill_sensors"] = tuple([sensors] if isinstance(sensors, str) else sensors)
        bad = sorted(set(kwargs["skill_sensors"]) - {"camera", "lidar"})
        if bad:
            raise ValueError(f"skill_sensors may hold 'camera' and 'lidar', got {', '.join(map(repr, bad))}")
    cfg = EnvConfig(**kwargs)
    Randomisation.from_config(cfg)  # validates the randomisation knobs
    return cfg


@dataclass
class VehicleView:
    """Any vehicle (learner or SUMO's) on the lanes, for the scripted policies."""

    id: str
    lane_id: str
    s: float
    speed: float
    length: float
    neighbours: list[str] = field(default_factory=list)
    target_lane_id: str = ""  # a learner changing lane: the lane it is heading for
    learner: bool = False


class HeroParallelEnv(ParallelEnv):
    metadata = {"name": "hero_sumo_v0", "render_modes": ["rgb_array"], "render_fps": 5, "is_parallelizable": True}

    def __init__(self, scenario, level: str = "option", seed: int | None = None, render_mode: str | None = None,
                 skills=None, **config):
        if level not in LEVELS:
            raise ValueError(f"level must be one of {LEVELS}, got {level!r}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.cfg = make_config(**config)
        self.scenario = load_scenario(scenario)
        self.level = level
        self.render_mode = render_mode
        self.geometry = self.scenario.geometry
        self.dt = self.scenario.step_length
        self.possible_agents = list(self.scenario.learner_ids)
        self.agents: list[str] = []
        self._init_seed = seed
        self.rng = np.random.default_rng(seed)
        self.option_cfg = OptionConfig(
            duration_steps=max(1, round(self.cfg.option_duration / self.dt)),
            lane_change_max_steps=max(1, round(self.cfg.lane_change_max / self.dt)),
        )
        self.max_steps = max(1, round(self.cfg.time_limit / self.dt))
        self.n_lanes = max(len(v) for e, v in self.geometry.edges.items() if not v[0].internal)
        self.skills = skills if skills is not None else ScriptedSkills(self.geometry, keep_lane_literal=self.cfg.keep_lane_literal)
        dr = Randomisation.from_config(self.cfg)
        self.randomiser = Randomiser(dr, self.possible_agents) if dr.enabled else None
        self.cosim: CoSim | None = None
        self.frame_callback = None  # called with the env after every control step (videos)
        self._renderer = None
        self._teacher = None
        self._reset_state()

    # -- spaces -------------------------------------------------------------------------------
    @functools.cache  # noqa: B019 - one space object per agent, as PettingZoo asks
    def observation_space(self, agent: str) -> spaces.Dict:
        lane = spaces.Box(0.0, 1.0, (self.n_lanes,), np.float32)
        speed = spaces.Box(-1.0, 1.0, (1,), np.float32)
        if self.level == "skill":
            s = self.cfg.camera_size
            sp = {"speed": speed, "lane": lane, "option": spaces.Box(0.0, 1.0, (N_OPTIONS,), np.float32),
                  "direction": spaces.Box(-1.0, 1.0, (1,), np.float32)}  # lane change: +1 left, -1 right
            if "camera" in self.cfg.skill_sensors:
                sp["image"] = spaces.Box(0, 255, (s, s, 3), np.uint8)
            if "lidar" in self.cfg.skill_sensors:
                sp["lidar"] = spaces.Box(0.0, 1.0, (self.cfg.lidar_rays,), np.float32)
            return spaces.Dict(sp)
        sp = {"lidar": spaces.Box(0.0, 1.0, (self.cfg.lidar_rays,), np.float32), "speed": speed, "lane": lane}
        if self.cfg.observe_others:
            sp["others"] = spaces.Box(0.0, 1.0, ((len(self.possible_agents) - 1) * N_OPTIONS,), np.float32)
        return spaces.Dict(sp)

    @functools.cache  # noqa: B019
    def action_space(self, agent: str):
        if self.level == "skill":
            return spaces.Box(np.array([0.0, -opt.OMEGA_MAX], np.float32), np.array([opt.V_MAX, opt.OMEGA_MAX], np.float32))
        return spaces.Discrete(N_OPTIONS)

    # -- episode ------------------------------------------------------------------------------
    def _reset_state(self):
        self.option_states: dict[str, OptionState | None] = {a: None for a in self.possible_agents}
        self._decide: dict[str, bool] = {a: True for a in self.possible_agents}
        self._last_lane: dict[str, str] = {}
        self._obs_cache: dict[str, dict] = {}
        self.steps = 0
        self.stats = EpisodeStats()
        self.merger: str | None = None
        self.blocker: str | None = None

    def _make_cosim(self):
        c = self.cfg
        self.cosim = CoSim(
            self.scenario, physics_hz=c.physics_hz,
            lidar=LidarConfig(rays=c.lidar_rays, range=c.lidar_range, threads=c.lidar_threads),
            camera=CameraConfig(width=c.camera_size, height=c.camera_size),
            sumo_backend=c.sumo_backend, sumo_warnings=c.sumo_warnings, camera_renderer=c.camera_renderer,
        )  # fmt: skip

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is None and self.cosim is None:
            seed = self._init_seed if self._init_seed is not None else int(np.random.SeedSequence().entropy % (2**31))
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        sumo_seed = int(self.rng.integers(2**31 - 1)) if seed is not None else None
        if self.cosim is None:
            self._make_cosim()
        self._reset_state()
        self.cosim.reset(sumo_seed)
        self.cosim.place(self._sample_starts())
        self.agents = list(self.possible_agents)
        learners = self.cosim.learners
        for a in self.agents:
            self._last_lane[a] = learners[a].lane_id
        self._pick_merger()
        if self.level == "skill":
            given = (options or {}).get("option")  # an option for every agent, or {agent: option}
            for a in self.agents:
                o = given.get(a) if isinstance(given, dict) else given
                o = self.rng.choice(self.cfg.skill_options) if o is None else o
                self.option_states[a] = self._begin(a, Option(int(o)))
        if self.randomiser is not None:  # drawn last: the starts are those of the same seed without it
            self.randomiser.reset(int(self.rng.integers(2**63 - 1)), self.cosim.world)
            self.cosim.camera_offsets = self.randomiser.camera_offsets
        infos = {a: self._info(a, 0, {}) for a in self.agents}
        return self._observe(self.agents), infos

    def step(self, actions: dict[str, Any]):
        if not self.agents:
            raise RuntimeError("step() called on an episode that has ended; call reset()")
        return self._step_skill(actions) if self.level == "skill" else self._step_option(actions)

    def _step_option(self, actions):
        for a in self.agents:
            if self._decide[a]:
                if a not in actions:
                    raise KeyError(f"agent {a!r} must choose an option this step (infos[{a!r}]['needs_decision'] is True)")
                self.option_states[a] = self._begin(a, Option(int(actions[a])))
        total = {a: 0.0 for a in self.agents}
        per_step = {a: [] for a in self.agents}  # r_h of every elapsed control step (for SMDP discounting)
        terms_sum = {a: {} for a in self.agents}
        k = 0
        while True:
            lanes = {a: self._last_lane[a] for a in self.agents}
            observations = self._skill_observations() if getattr(self.skills, "needs_camera", False) else None
            cmds = self.skills.act(self.agents, self.cosim.learners, self.option_states, lanes, observations)
            r_h, _, terms, terminated, truncated = self._control_step(cmds)
            k += 1
            for a in self.agents:
                total[a] += r_h[a]
                per_step[a].append(r_h[a])
                for name, v in terms[a]["team"].items():
                    terms_sum[a][name] = terms_sum[a].get(name, 0.0) + v
            if terminated or truncated or any(self.option_states[a].ended for a in self.agents):
                break
        for a in self.agents:
            self._decide[a] = self.option_states[a].ended
        ids = self.agents
        deciding = [a for a in ids if self._decide[a]] if not (terminated or truncated) else list(ids)
        obs = self._observe(deciding)
        infos = {a: self._info(a, k, terms_sum[a]) for a in ids}
        for a in ids:
            infos[a]["step_rewards"] = per_step[a]
        return self._finish(obs, total, infos, terminated, truncated)

    def _step_skill(self, actions):
        cmds = {}
        for a in self.agents:
            v, omega = np.asarray(actions[a], dtype=float).reshape(2)
            cmds[a] = opt.clip_to_bounds(self.option_states[a], float(v), float(omega)) if self.cfg.clip_commands else (float(v), float(omega))
        _, r_l, terms, terminated, truncated = self._control_step(cmds)
        infos = {}
        for a in self.agents:
            o = self.option_states[a]
            infos[a] = self._info(a, 1, terms[a]["skill"])
            infos[a]["option_ended"] = o.ended
            infos[a]["option_terminal"] = o.terminal
            infos[a]["option_steps"] = o.steps
            if o.ended and not (terminated or truncated):  # next option for this agent
                self.option_states[a] = self._begin(a, Option(int(self.rng.choice(self.cfg.skill_options))))
        obs = self._observe(self.agents)
        return self._finish(obs, r_l, infos, terminated, truncated)

    def _finish(self, obs, rewards, infos, terminated, truncated):
        ids = list(self.agents)
        if terminated or truncated:
            self.stats.success = bool(self._task_success(truncated))
            episode = self.stats.summary()
            for a in ids:
                infos[a]["episode"] = episode
            self.agents = []
        terms = {a: bool(terminated) for a in ids}
        truncs = {a: bool(truncated and not terminated) for a in ids}
        return obs, {a: float(rewards[a]) for a in ids}, terms, truncs, infos

    # -- one control step -----------------------------------------------------------------------
    def _control_step(self, cmds):
        before = {a: (s.x, s.y) for a, s in self.cosim.learners.items()}
        if self.randomiser is not None:
            world = self.cosim.world
            cmds = self.randomiser.delay(cmds, {a: world.robots[a].command for a in cmds})
            for a in cmds:
                world.robots[a].wheel_gain = self.randomiser.wheel_gains(a)
        learners = self.cosim.step(cmds)
        self.steps += 1
        collided = any(learners[a].collision for a in self.agents)
        off_road = any(learners[a].off_road for a in self.agents)
        succeeded = self._task_success(False) and not collided
        terminated = collided or off_road or succeeded
        truncated = self.steps >= self.max_steps and not terminated
        r_h, r_l, terms = {}, {}, {}
        rc = self.cfg.reward
        for a in self.agents:
            me = learners[a]
            if me.lane_id:
                self._last_lane[a] = me.lane_id
            heading = me.lane_heading if math.isfinite(me.lane_heading) else me.yaw
            progress = (me.x - before[a][0]) * math.cos(heading) + (me.y - before[a][1]) * math.sin(heading)
            o = opt.update(self.option_states[a], me.lane_index, me.lane_offset, opt.heading_error(me.yaw, me.lane_heading), self.option_cfg)
            team = team_reward_terms(progress, collided, succeeded, self.dt, rc, off_road=off_road)
            skill = intrinsic_reward_terms(o.option, o.outcome, progress, me.lane_offset, me.lane_width, self.dt, rc)
            r_h[a], r_l[a] = team_reward(team, rc), intrinsic_reward(o.option, skill, rc)
            terms[a] = {"team": team, "skill": skill}
        self.stats.add_step(r_h, [learners[a].speed for a in self.agents], collided, off_road)
        if self.frame_callback is not None:
            self.frame_callback(self)
        return r_h, r_l, terms, terminated, truncated

    # -- helpers ------------------------------------------------------------------------------------
    def expert_actions(self) -> dict[str, tuple[float, float]]:
        """What the scripted skills would command now, for every live agent's running option
        (the teacher of stage 1's warm start; computed only when asked)."""
        teacher = self._teacher
        if teacher is None:
            teacher = self._teacher = ScriptedSkills(self.geometry, keep_lane_literal=self.cfg.keep_lane_literal)
        return teacher.act(self.agents, self.cosim.learners, self.option_states, {a: self._last_lane[a] for a in self.agents})

    def needs_decision(self, agent: str) -> bool:
        return self.level == "option" and self._decide.get(agent, False)

    def _begin(self, agent: str, option: Option) -> OptionState:
        me = self.cosim.learners[agent]
        lane_id = self._last_lane.get(agent) or me.lane_id
        occupancy: dict[str, list[float]] = {}
        if option == Option.LANE_CHANGE:
            for v in self.traffic_view().values():
                if v.id != agent and v.lane_id:
                    occupancy.setdefault(v.lane_id, []).append(v.s)
        s = self.geometry.project(lane_id, me.x, me.y)[0] if lane_id else 0.0
        v_cmd, omega_cmd = self.cosim.world.robots[agent].command  # keep lane holds what was commanded
        return opt.begin(option, lane_id, v_cmd, omega_cmd, self.geometry, occupancy, s)

    def traffic_view(self) -> dict[str, VehicleView]:
        """Every vehicle on the lanes: learners (with their option's target lane) and SUMO's."""
        view = {}
        geo = self.geometry
        for a, me in self.cosim.learners.items():
            lane = me.lane_id
            target = ""
            o = self.option_states.get(a)
            if lane and o is not None and o.option == Option.LANE_CHANGE and not o.ended:
                t = geo.lane_on_edge(geo.lanes[lane].edge_id, o.lane_index)
                target = t.id if t else ""
            view[a] = VehicleView(a, lane, me.lane_s if lane else math.nan, me.speed, self.cosim.specs[a].length,
                                  self._neighbours(lane), target, learner=True)
        for vid, veh in self.cosim.traffic.items():
            lp = geo.locate(veh.x, veh.y)
            view[vid] = VehicleView(vid, lp.lane_id if lp else "", lp.s if lp else math.nan, veh.speed, veh.length,
                                    self._neighbours(lp.lane_id) if lp else [])
        return view

    def _neighbours(self, lane_id: str) -> list[str]:
        if not lane_id:
            return []
        return [n.id for d in (+1, -1) if (n := self.geometry.neighbour(lane_id, d)) is not None]

    def _sample_starts(self):
        """Learner start poses: uniform around each start slot's departPos, never overlapping anyone.
        With ``shuffle_starts`` the learners are dealt the scenario's start slots in a seeded
        random order, so which robot is the merger changes from episode to episode."""
        geo, cfg = self.geometry, self.cfg
        placed = []  # (lane_id, s, length)
        for veh in self.cosim.traffic.values():
            lp = geo.locate(veh.x, veh.y)
            if lp:
                placed.append((lp.lane_id, lp.s, veh.length))
        specs = self.scenario.learners
        slots = [specs[i] for i in self.rng.permutation(len(specs))] if cfg.shuffle_starts else specs
        self.start_slots = {spec.id: slot.id for spec, slot in zip(specs, slots, strict=True)}
        starts = {}
        for spec, slot in zip(specs, slots, strict=True):
            lane = geo.edges[slot.route_edges[0]][slot.depart_lane]
            L = spec.vtype.length
            nominal = max(slot.depart_pos - L / 2, MIN_CENTRE_S)  # SUMO's departPos is the front bumper
            low = min(L / 2, nominal)  # a learner declared partly before the lane's start may stay so
            s = nominal
            for _ in range(50):
                s = float(np.clip(nominal + self.rng.uniform(-cfg.start_jitter, cfg.start_jitter), low, lane.length - L / 2))
                if all(ln != lane.id or abs(s - ps) >= (L + pl) / 2 + 0.05 for ln, ps, pl in placed):
                    break
            else:
                s = nominal
            placed.append((lane.id, s, L))
            offset = self.rng.uniform(-cfg.lateral_jitter, cfg.lateral_jitter) if cfg.lateral_jitter else 0.0
            x, y, yaw = geo.pose_at(lane.id, s, offset)
            if cfg.yaw_jitter:
                yaw += self.rng.uniform(-cfg.yaw_jitter, cfg.yaw_jitter)
            starts[spec.id] = (x, y, yaw, cfg.initial_speed)
        return starts

    def _pick_merger(self):
        """The learner that starts behind a blocker in its lane: the one that must change lanes."""
        view = self.traffic_view()
        for b in self.scenario.blocker_ids:
            if b not in view or not view[b].lane_id:
                continue
            behind = [v for v in view.values() if v.learner and v.lane_id == view[b].lane_id and v.s < view[b].s]
            if behind:
                self.blocker, self.merger = b, max(behind, key=lambda v: v.s).id
                return

    def _task_success(self, at_time_limit: bool) -> bool:
        """With a blocker: the merger is in another lane and wholly ahead of it. Without one: every
        learner reached the time limit without a collision or leaving the road."""
        learners = self.cosim.learners
        if self.merger is None:
            return at_time_limit and not (self.stats.collision or self.stats.off_road)
        b = self.cosim.traffic.get(self.blocker)
        m = learners[self.merger]
        if b is None or m.off_road:
            return False
        b_lane = self.geometry.locate(b.x, b.y)
        if b_lane is None or b_lane.lane_id == m.lane_id:
            return False
        ahead = (m.x - b.x) * math.cos(b.yaw) + (m.y - b.y) * math.sin(b.yaw)
        return bool(ahead > (b.length + self.cosim.specs[self.merger].length) / 2)

    def _lane_onehot(self, me) -> np.ndarray:
        v = np.zeros(self.n_lanes, np.float32)
        if 0 <= me.lane_index < self.n_lanes:
            v[me.lane_index] = 1.0
        return v

    def _option_onehot(self, agent) -> np.ndarray:
        v = np.zeros(N_OPTIONS, np.float32)
        o = self.option_states.get(agent)
        if o is not None:
            v[int(o.option)] = 1.0
        return v

    def _skill_observations(self, ids=None, sensors=("camera",)) -> dict[str, dict]:
        ids = self.agents if ids is None else ids
        images = self.cosim.images(ids) if "camera" in sensors else {}
        scans = self.cosim.scan(ids) if "lidar" in sensors else {}
        if self.randomiser is not None:
            images = {a: self.randomiser.image(a, im) for a, im in images.items()}
            scans = {a: self.randomiser.scan(sc, self.cfg.lidar_range) for a, sc in scans.items()}
        learners = self.cosim.learners
        obs = {}
        for a in ids:
            o = {"speed": np.array([learners[a].speed], np.float32), "lane": self._lane_onehot(learners[a]),
                 "option": self._option_onehot(a),
                 "direction": np.array([self.option_states[a].direction if self.option_states.get(a) else 0], np.float32)}
            if a in images:
                o["image"] = images[a]
            if a in scans:
                o["lidar"] = scans[a]
            obs[a] = o
        return obs

    def _observe(self, fresh: list[str]) -> dict[str, dict]:
        """Observations of all live agents; sensors are rendered only for ``fresh`` ones."""
        if self.level == "skill":
            return self._skill_observations(self.agents, self.cfg.skill_sensors)
        scans = self.cosim.scan(fresh)
        if self.randomiser is not None:
            scans = {a: self.randomiser.scan(sc, self.cfg.lidar_range) for a, sc in scans.items()}
        learners = self.cosim.learners
        obs = {}
        for a in self.agents:
            lidar = scans[a] if a in scans else self._obs_cache[a]["lidar"]
            obs[a] = {"lidar": lidar, "speed": np.array([np.clip(learners[a].speed, -1, 1)], np.float32),
                      "lane": self._lane_onehot(learners[a])}
            if self.cfg.observe_others:
                others = [self._option_onehot(b) for b in self.possible_agents if b != a]
                obs[a]["others"] = np.concatenate(others) if others else np.zeros(0, np.float32)
        self._obs_cache.update(obs)
        return obs

    def _info(self, agent: str, k: int, terms: dict) -> dict:
        me = self.cosim.learners[agent]
        o = self.option_states.get(agent)
        return {
            "x": me.x, "y": me.y, "yaw": me.yaw, "speed": me.speed, "lane_index": me.lane_index,
            "edge_id": me.edge_id, "lane_offset": me.lane_offset if math.isfinite(me.lane_offset) else 0.0,
            "collision": me.collision, "collided_with": list(me.collided_with), "off_road": me.off_road,
            "option": int(o.option) if o is not None else -1, "option_outcome": o.outcome if o is not None else None,
            "needs_decision": self.needs_decision(agent), "steps": k, "time": self.cosim.time,
            "reward_terms": dict(terms), "merger": agent == self.merger,
        }  # fmt: skip

    # -- rendering and closing -------------------------------------------------------------------------
    def render(self):
        if self.render_mode != "rgb_array" or self.cosim is None:
            return None
        if self._renderer is None:
            from .render import BirdsEye

            self._renderer = BirdsEye(self)
        return self._renderer.frame()

    def close(self):
        if self.cosim is not None:
            self.cosim.close()
            self.cosim = None
        self.agents = []


def parallel_env(scenario, level: str = "option", seed: int | None = None, render_mode: str | None = None, **config) -> HeroParallelEnv:
    """The HERO environment as a ``pettingzoo.ParallelEnv`` (see the module docstring)."""
    return HeroParallelEnv(scenario, level=level, seed=seed, render_mode=render_mode, **config)


def env(scenario, level: str = "option", seed: int | None = None, render_mode: str | None = None, **config):
    """The AEC form, through PettingZoo's own converter."""
    return parallel_to_aec(parallel_env(scenario, level=level, seed=seed, render_mode=render_mode, **config))
