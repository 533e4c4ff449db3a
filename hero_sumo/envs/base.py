"""The PettingZoo environment's shared part: one episode of the merge task on the co-simulation.

The two levels (paper §III-B, §IV) are the two subclasses: ``OptionLevelEnv``
(``hero_sumo.envs.option_level``) and ``SkillLevelEnv`` (``hero_sumo.envs.skill_level``). This
base owns what they share: the reset (start poses, roles, randomisation), the control step
(co-simulation, option updates, rewards as named terms, the metrics), the traffic view the scripted
policies read, infos, rendering and closing.

Both levels: an episode terminates on a collision, on leaving the road, or when the task
succeeds; it is truncated at the time limit. Agent names are the SUMO ids of the learners.
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from hero_sumo.envs.config import env_config
from hero_sumo.sim.cosim import CoSim
from hero_sumo.sim.scenario import MIN_CENTRE_S, load_scenario
from hero_sumo.sim.sensors import CameraConfig, LidarConfig
from hero_sumo.task import options as opt
from hero_sumo.task.controllers import ScriptedSkills
from hero_sumo.task.options import N_OPTIONS, Option, OptionConfig, OptionState
from hero_sumo.task.randomisation import Randomiser
from hero_sumo.task.rewards import (
    EpisodeStats,
    intrinsic_reward,
    intrinsic_reward_terms,
    team_reward,
    team_reward_terms,
)
from hero_sumo.task.roles import merger_behind

RENDER_MODES = (None, "rgb_array", "human")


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


class HeroParallelEnv(ParallelEnv, abc.ABC):
    """The merge task as a ``pettingzoo.ParallelEnv``; build one with ``hero_sumo.parallel_env``."""

    metadata = {"name": "hero_sumo_v0", "render_modes": ["rgb_array", "human"], "render_fps": 5, "is_parallelizable": True}
    level: str = ""

    def __init__(self, scenario, seed: int | None = None, render_mode: str | None = None, skills=None, **config):
        if render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode must be None, 'rgb_array' or 'human', got {render_mode!r}")
        self.cfg = env_config(**config)
        self.scenario = load_scenario(scenario)
        self.metadata = {**type(self).metadata, "name": self.scenario.task_id}  # e.g. merge-v1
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
        dr = self.cfg.randomisation
        self.randomiser = Randomiser(dr, self.possible_agents) if dr.enabled else None
        self.cosim: CoSim | None = None
        self.frame_callback = None  # called with the env after every control step (videos)
        self._renderer = None
        self._window = None
        self._teacher = None
        self._reset_state()

    # -- what each level defines ------------------------------------------------------------------
    @abc.abstractmethod
    def observation_space(self, agent: str) -> spaces.Dict: ...

    @abc.abstractmethod
    def action_space(self, agent: str) -> spaces.Space: ...

    @abc.abstractmethod
    def step(self, actions: dict[str, Any]): ...

    @abc.abstractmethod
    def _observe(self, fresh: list[str]) -> dict[str, dict]:
        """Observations of all live agents; sensors are rendered only for ``fresh`` ones."""

    def _begin_episode(self, options: dict | None) -> None:
        """What a level does at reset once the robots are placed (the skill level draws options)."""

    def needs_decision(self, agent: str) -> bool:
        """Whether ``agent`` chooses an option this step (only ever at the option level)."""
        return False

    def outer_names(self, d: dict) -> dict:
        """``d`` keyed by this env's agent ids, under the names the caller's env knows them by: the
        same here; a wrapper that renames the agents maps them (``hero_sumo.envs.wrappers``)."""
        return d

    def role(self, agent: str) -> str:
        """"merger" (it starts behind the blocker and must change lanes) or "partner"."""
        return "merger" if agent == self.merger else "partner"

    def _lane_space(self) -> spaces.Box:
        return spaces.Box(0.0, 1.0, (self.n_lanes,), np.float32)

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
            lidar=LidarConfig(rays=c.lidar_rays, range=c.lidar_range, threads=c.lidar_threads, cast=c.lidar_cast),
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
        self._begin_episode(options)
        if self.randomiser is not None:  # drawn last: the starts are those of the same seed without it
            self.randomiser.reset(int(self.rng.integers(2**63 - 1)), self.cosim.world)
            self.cosim.camera_offsets = self.randomiser.camera_offsets
        infos = {a: self._info(a, 0, {}) for a in self.agents}
        return self._observe(self.agents), infos

    def _finish(self, obs, rewards, infos, terminated, truncated):
        ids = list(self.agents)
        if terminated or truncated:
            self.stats.success = bool(self._task_success(truncated))  # EpisodeStats keeps it exclusive of the others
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
        succeeded = self._task_success(False) and not collided and not off_road  # the outcomes are exclusive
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
            if o.option == Option.LANE_CHANGE and o.outcome in ("success", "fail"):
                self.stats.add_lane_change_outcome(self.role(a), o.outcome)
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
        """The learner that starts behind a blocker in its lane: the one that must change lanes
        (``hero_sumo.task.roles.merger_behind``, the one definition of the roles)."""
        view = self.traffic_view()
        learners = [(v.id, v.lane_id, v.s) for v in view.values() if v.learner]
        for b in self.scenario.blocker_ids:
            if b not in view or not view[b].lane_id:
                continue
            merger = merger_behind(view[b].lane_id, view[b].s, learners)
            if merger is not None:
                self.blocker, self.merger = b, merger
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

    def _lane_onehot(self, me, index: int | None = None) -> np.ndarray:
        """One-hot of ``me``'s lane (or of lane ``index``); zeros off every lane."""
        index = me.lane_index if index is None else index
        v = np.zeros(self.n_lanes, np.float32)
        if 0 <= index < self.n_lanes:
            v[index] = 1.0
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
            state = self.option_states.get(a)
            o = {"speed": np.array([learners[a].speed], np.float32), "lane": self._lane_onehot(learners[a]),
                 "target_lane": self._lane_onehot(None, state.lane_index if state else -1),
                 "option": self._option_onehot(a),
                 "direction": np.array([self.option_states[a].direction if self.option_states.get(a) else 0], np.float32)}
            if a in images:
                o["image"] = images[a]
            if a in scans:
                o["lidar"] = scans[a]
            obs[a] = o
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
        """``rgb_array``: the bird's-eye frame; ``human``: the same frame in a window where a display and
        a GUI backend exist (otherwise one warning, and nothing is shown)."""
        if self.render_mode is None or self.cosim is None:
            return None
        if self._renderer is None:
            from hero_sumo.envs.render import BirdsEye

            self._renderer = BirdsEye(self)
        frame = self._renderer.frame()
        if self.render_mode == "rgb_array":
            return frame
        if self._window is None:
            from hero_sumo.envs.render import Window

            self._window = Window(self.metadata["name"])
        self._window.show(frame)
        return None

    def close(self):
        if self.cosim is not None:
            self.cosim.close()
            self.cosim = None
        if self._window is not None:
            self._window.close()
            self._window = None
        self.agents = []
