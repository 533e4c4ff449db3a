"""The option level (paper §III-B): one step runs the low-level skills until at least one agent's
option ends (asynchronous termination).

Action: Discrete(4) options, read only from agents whose ``infos[a]["needs_decision"]`` is True;
observation: the paper's s_h, lidar, speed and lane one-hot (``observe_others=True`` adds the
others' last options, ``observe_motion=True`` the lidar of the agent's previous decision, ``observe_role=True`` the
robot's role, one-hot (merger, partner), which the task assigns at the start: variants); reward: the team reward r_h summed over the elapsed control steps
(each step's in ``infos[a]["step_rewards"]``).
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
from gymnasium import spaces

from hero_sumo.envs.actions import check_options
from hero_sumo.envs.base import HeroParallelEnv
from hero_sumo.task.options import N_OPTIONS, Option


class OptionLevelEnv(HeroParallelEnv):
    level = "option"

    @functools.cache  # noqa: B019 - one space object per agent, as PettingZoo asks
    def observation_space(self, agent: str) -> spaces.Dict:
        sp = {"lidar": spaces.Box(0.0, 1.0, (self.cfg.lidar_rays,), np.float32),
              "speed": spaces.Box(-1.0, 1.0, (1,), np.float32), "lane": self._lane_space()}
        if self.cfg.observe_others:
            sp["others"] = spaces.Box(0.0, 1.0, ((len(self.possible_agents) - 1) * N_OPTIONS,), np.float32)
        if self.cfg.observe_motion:
            sp["lidar_prev"] = spaces.Box(0.0, 1.0, (self.cfg.lidar_rays,), np.float32)
        if self.cfg.observe_role:
            sp["role"] = spaces.Box(0.0, 1.0, (2,), np.float32)
        return spaces.Dict(sp)

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> spaces.Discrete:
        return spaces.Discrete(N_OPTIONS)

    def needs_decision(self, agent: str) -> bool:
        return self._decide.get(agent, False)

    def step(self, actions: dict[str, Any]):
        if not self.agents:
            raise RuntimeError("step() called on an episode that has ended; call reset()")
        chosen = check_options(actions, [a for a in self.agents if self._decide[a]], self.possible_agents)
        for a, o in chosen.items():  # the whole joint action was checked: now it is applied
            self.option_states[a] = self._begin(a, Option(o))
            self.stats.add_decision(self.role(a), Option(o))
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

    def _observe(self, fresh: list[str]) -> dict[str, dict]:
        """Observations of all live agents; the lidar is cast only for ``fresh`` ones (the others
        keep the reading of their last decision)."""
        scans = self.cosim.scan(fresh)
        if self.randomiser is not None:
            scans = {a: self.randomiser.scan(sc, self.cfg.lidar_range) for a, sc in scans.items()}
        learners = self.cosim.learners
        obs = {}
        for a in self.agents:
            cached = self._obs_cache.get(a)
            lidar = scans[a] if a in scans else cached["lidar"]
            obs[a] = {"lidar": lidar, "speed": np.array([np.clip(learners[a].speed, -1, 1)], np.float32),
                      "lane": self._lane_onehot(learners[a])}
            if self.cfg.observe_motion:  # the reading of the agent's previous decision (its first: this one)
                obs[a]["lidar_prev"] = (lidar if cached is None else cached["lidar"] if a in scans
                                        else cached["lidar_prev"])
            if self.cfg.observe_role:
                obs[a]["role"] = np.array([1.0, 0.0] if self.role(a) == "merger" else [0.0, 1.0], np.float32)
            if self.cfg.observe_others:
                others = [self._option_onehot(b) for b in self.possible_agents if b != a]
                obs[a]["others"] = np.concatenate(others) if others else np.zeros(0, np.float32)
        self._obs_cache.update(obs)
        return obs
