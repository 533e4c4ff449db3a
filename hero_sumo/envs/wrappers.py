"""Environments made of the HERO env: several scenarios in one (each episode draws one), the
same learners under other names (a policy trained on one scenario, run on another), and flat
Box observations for the MARL tools that need them (SuperSuit, vector-env adapters).

Both are ``pettingzoo.ParallelEnv``s; ``unwrapped`` is the HERO env running the current episode.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from hero_sumo.sim.scenario import Scenario, ScenarioError, load_scenario


def role_order(sc: Scenario) -> list[str]:
    """The learners, the merger first (the one behind a blocker), then the others by where they
    start along their route: how learners of two scenarios are matched."""
    from hero_sumo.task.roles import roles

    rs = roles(sc)
    return sorted(sc.learner_ids, key=lambda a: (rs[a] != "merger", [s.depart_pos for s in sc.learners if s.id == a][0],
                                                 sc.learner_ids.index(a)))


class _Wrapper(ParallelEnv):
    """One env seen through a wrapper: everything is the inner env's unless a subclass changes it."""

    def __init__(self, env):
        self.env = env
        self.metadata, self.render_mode = env.metadata, env.render_mode
        self.possible_agents = list(env.possible_agents)

    @property
    def agents(self):
        return self.env.agents

    @property
    def unwrapped(self):
        return self.env.unwrapped

    def observation_space(self, agent):
        return self.env.observation_space(agent)

    def action_space(self, agent):
        return self.env.action_space(agent)

    def outer_names(self, d: dict) -> dict:
        """``d`` keyed by the unwrapped env's agent ids, keyed by this env's names (what a controller
        that reads ``unwrapped``, the rule policy, returns)."""
        return self.env.outer_names(d)

    def reset(self, seed=None, options=None):
        return self.env.reset(seed=seed, options=options)

    def step(self, actions):
        return self.env.step(actions)

    def render(self):
        return self.env.render()

    def close(self):
        self.env.close()


class RenameAgents(_Wrapper):
    """The env with its learners known by other names: ``names`` maps the env's ids to them."""

    def __init__(self, env, names: dict[str, str]):
        super().__init__(env)
        self.names = dict(names)
        self.back = {v: k for k, v in self.names.items()}
        self.possible_agents = [self.names[a] for a in env.possible_agents]

    @property
    def agents(self):
        return [self.names[a] for a in self.env.agents]

    def observation_space(self, agent):
        return self.env.observation_space(self.back[agent])

    def action_space(self, agent):
        return self.env.action_space(self.back[agent])

    def _out(self, d: dict) -> dict:
        return {self.names.get(k, k): v for k, v in d.items()}

    def outer_names(self, d: dict) -> dict:
        return self._out(super().outer_names(d))

    def reset(self, seed=None, options=None):
        obs, infos = self.env.reset(seed=seed, options=options)
        return self._out(obs), self._out(infos)

    def step(self, actions):
        inner = {self.back.get(a, a): v for a, v in actions.items()}  # the env's own ids pass too
        return tuple(self._out(d) for d in self.env.step(inner))


def matched(env, names: list[str]):
    """``env`` with its learners renamed to ``names`` (another scenario's, in role order), or refused
    with a ScenarioError when the learner counts differ."""
    sc = env.unwrapped.scenario
    if len(names) != len(sc.learner_ids):
        raise ScenarioError(sc.path, f"{len(sc.learner_ids)} learners, the policy was trained for {len(names)}; "
                                     "evaluate it on a scenario with as many learners")
    if list(names) == sc.learner_ids:
        return env
    return RenameAgents(env, dict(zip(role_order(sc), names, strict=True)))


class ScenarioMix(ParallelEnv):
    """Several scenarios with the same learners (count, lanes, names after matching) as one env:
    each reset draws one, with the reset's seed. The first scenario's learner names are the
    agents'; the others' learners are matched to them in their declared order."""

    def __init__(self, scenarios, make_env, seed: int | None = None):
        self.scenarios = [load_scenario(s) for s in scenarios]
        first = self.scenarios[0]
        for sc in self.scenarios[1:]:
            if len(sc.learner_ids) != len(first.learner_ids):
                raise ScenarioError(sc.path, f"{len(sc.learner_ids)} learners where {first.path} has "
                                             f"{len(first.learner_ids)}: a mix needs the same number in every scenario")
        self.make_env = make_env
        self.envs: list = [None] * len(self.scenarios)
        self.possible_agents = list(first.learner_ids)
        self.rng = np.random.default_rng(seed)
        self.current = self._env(0)
        self.metadata, self.render_mode = self.current.metadata, self.current.render_mode
        lanes = {self._env(k).unwrapped.n_lanes for k in range(len(self.scenarios))}
        if len(lanes) > 1:
            raise ScenarioError(first.path, f"the mixed scenarios have {sorted(lanes)} lanes: their observations differ; "
                                            "mix scenarios with the same number of lanes")

    def _env(self, k: int):
        if self.envs[k] is None:
            env = self.make_env(self.scenarios[k])
            if self.scenarios[k].learner_ids != self.possible_agents:
                env = RenameAgents(env, dict(zip(self.scenarios[k].learner_ids, self.possible_agents, strict=True)))
            self.envs[k] = env
        return self.envs[k]

    @property
    def agents(self):
        return self.current.agents

    @property
    def unwrapped(self):
        return self.current.unwrapped

    def outer_names(self, d: dict) -> dict:
        return self.current.outer_names(d)

    def observation_space(self, agent):
        return self.current.observation_space(agent)

    def action_space(self, agent):
        return self.current.action_space(agent)

    def reset(self, seed=None, options=None):
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        k = int(self.rng.integers(len(self.scenarios)))
        self.current = self._env(k)
        return self.current.reset(seed=None if seed is None else int(self.rng.integers(2**31 - 1)), options=options)

    def step(self, actions):
        return self.current.step(actions)

    def render(self):
        return self.current.render()

    def close(self):
        for env in self.envs:
            if env is not None:
                env.close()


class FlattenObservations(_Wrapper):
    """Each agent's Dict observation as one flat float32 Box (the keys in sorted order), for tools
    that take Box spaces only (SuperSuit's wrappers, vector-env adapters). ``keys`` gives the
    layout: ``[(key, start, stop), ...]``."""

    def __init__(self, env):
        super().__init__(env)
        self._spaces = {}
        for a in env.possible_agents:
            sp = env.observation_space(a)
            lo = np.concatenate([np.broadcast_to(sp[k].low, sp[k].shape).ravel() for k in sorted(sp.spaces)])
            hi = np.concatenate([np.broadcast_to(sp[k].high, sp[k].shape).ravel() for k in sorted(sp.spaces)])
            self._spaces[a] = spaces.Box(lo.astype(np.float32), hi.astype(np.float32), dtype=np.float32)
        first = env.observation_space(env.possible_agents[0])
        self.keys, start = [], 0
        for k in sorted(first.spaces):
            n = int(np.prod(first[k].shape))
            self.keys.append((k, start, start + n))
            start += n

    def observation_space(self, agent):
        return self._spaces[agent]

    @staticmethod
    def _flat(obs):
        return {a: np.concatenate([np.asarray(o[k], np.float32).ravel() for k in sorted(o)]) for a, o in obs.items()}

    def reset(self, seed=None, options=None):
        obs, infos = self.env.reset(seed=seed, options=options)
        return self._flat(obs), infos

    def step(self, actions):
        obs, rew, term, trunc, infos = self.env.step(actions)
        return self._flat(obs), rew, term, trunc, infos


class NumericInfos(_Wrapper):
    """Each agent's infos reduced to a fixed set of numbers (``KEYS``), the same at reset and at
    every step: what TorchRL's PettingZooWrapper turns into tensor specs. The episode's summary,
    when the episode ends, goes to ``last_episode``."""

    KEYS = ("x", "y", "yaw", "speed", "lane_index", "lane_offset", "collision", "off_road", "option", "needs_decision",
            "steps", "time", "merger")

    def __init__(self, env):
        super().__init__(env)
        self.last_episode: dict | None = None

    def _numbers(self, infos):
        for i in infos.values():
            if "episode" in i:
                self.last_episode = i["episode"]
        return {a: {k: np.float32(i.get(k, 0.0)) for k in self.KEYS} for a, i in infos.items()}

    def reset(self, seed=None, options=None):
        obs, infos = self.env.reset(seed=seed, options=options)
        return obs, self._numbers(infos)

    def step(self, actions):
        obs, rew, term, trunc, infos = self.env.step(actions)
        return obs, rew, term, trunc, self._numbers(infos)
