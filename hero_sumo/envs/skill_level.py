"""The skill level (paper §IV-C): one step is one control step.

Action: (v, ω) per agent, clipped to the running option's bounds; observation: camera image
(and/or lidar), speed, lane one-hot, the option's lane one-hot (a lane change's target), option
one-hot and the lane change's direction; reward: the
intrinsic reward r_l of the agent's option. When an agent's option ends a new one is drawn.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
from gymnasium import spaces

from hero_sumo.envs.actions import check_commands
from hero_sumo.envs.base import HeroParallelEnv
from hero_sumo.task import options as opt
from hero_sumo.task.options import N_OPTIONS, Option


class SkillLevelEnv(HeroParallelEnv):
    level = "skill"

    @functools.cache  # noqa: B019 - one space object per agent, as PettingZoo asks
    def observation_space(self, agent: str) -> spaces.Dict:
        s = self.cfg.camera_size
        sp = {"speed": spaces.Box(-1.0, 1.0, (1,), np.float32), "lane": self._lane_space(),
              "target_lane": self._lane_space(),  # the lane the option follows (a lane change's target)
              "option": spaces.Box(0.0, 1.0, (N_OPTIONS,), np.float32),
              "direction": spaces.Box(-1.0, 1.0, (1,), np.float32)}  # lane change: +1 left, -1 right
        if "camera" in self.cfg.skill_sensors:
            sp["image"] = spaces.Box(0, 255, (s, s, 3), np.uint8)
        if "lidar" in self.cfg.skill_sensors:
            sp["lidar"] = spaces.Box(0.0, 1.0, (self.cfg.lidar_rays,), np.float32)
        return spaces.Dict(sp)

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> spaces.Box:
        return spaces.Box(np.array([0.0, -opt.OMEGA_MAX], np.float32), np.array([opt.V_MAX, opt.OMEGA_MAX], np.float32))

    def _begin_episode(self, options: dict | None) -> None:
        given = (options or {}).get("option")  # an option for every agent, or {agent: option}
        for a in self.agents:
            o = given.get(a) if isinstance(given, dict) else given
            o = self.rng.choice(self.cfg.skill_options) if o is None else o
            self.option_states[a] = self._begin(a, Option(int(o)))

    def step(self, actions: dict[str, Any]):
        if not self.agents:
            raise RuntimeError("step() called on an episode that has ended; call reset()")
        cmds = check_commands(actions, self.agents, self.possible_agents)  # the whole joint action, before any of it
        if self.cfg.clip_commands:
            cmds = {a: opt.clip_to_bounds(self.option_states[a], v, omega) for a, (v, omega) in cmds.items()}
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

    def _observe(self, fresh: list[str]) -> dict[str, dict]:
        return self._skill_observations(self.agents, self.cfg.skill_sensors)
