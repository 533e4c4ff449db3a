"""Option-level rollouts shared by every high-level learner, and how a learner and its env are made.

Below both the trainer and the rollout workers: a worker process runs :func:`run_episode` with a
recorder in place of the learner; the trainer runs it with the learner itself.
"""

from __future__ import annotations

import numpy as np

from ..rewards import aggregate
from .config import ALGOS, TrainConfig, learner_config
from .hero import SMDPAccumulator, obs_dim_of, onehots
from .sac import LearnedSkills

FAILED_EPISODE = {"reward": float("nan"), "collision": False, "success": False, "mean_speed": float("nan"), "length": 0,
                  "truncated": True, "worker_failed": True}  # what a lost worker's episode is logged as


def run_episode(env, learner, seed: int | None, explore: bool, train: bool, teacher=None) -> tuple[dict, dict]:
    """One option-level episode. SMDP transitions go to ``learner.store`` when an agent's option
    ends; the others' options seen at each decision go to ``learner.store_opponents``. With a
    ``teacher(env) -> {agent: option}`` the teacher acts and its choices go to ``learner.store_demo``."""
    obs, infos = env.reset(seed=seed)
    agents = list(env.possible_agents)
    m = len(agents) - 1
    gamma = learner.cfg.gamma
    acc = {a: SMDPAccumulator(gamma) for a in agents}
    flat = {a: learner.featurize(obs[a]) for a in agents}
    running = {a: -1 for a in agents}
    losses: dict[str, list[float]] = {}
    while env.agents:
        deciding = [a for a in env.agents if infos[a]["needs_decision"]]
        if teacher is not None:
            actions = {a: int(o) for a, o in teacher(env).items() if a in deciding}
            for a in deciding:
                learner.store_demo(a, flat[a], actions[a])
        else:
            actions = learner.act(flat, deciding, explore)
        running.update(actions)
        all_obs = np.concatenate([flat[b] for b in agents])  # centralised learners' state: everyone's latest view
        joint = np.array([running[b] for b in agents], np.int64)
        for a in deciding:
            others = [running[b] for b in agents if b != a]
            acc[a].begin(flat[a], actions[a], onehots(others, m), {"all_obs": all_obs, "joint": joint})
            if train:
                learner.store_opponents(a, flat[a], np.array(others, np.int64))
        obs, rew, term, trunc, infos = env.step(actions)
        ended = not env.agents
        terminated = any(term.values())
        for a in agents:
            acc[a].add(rew[a])
            flat[a] = learner.featurize(obs[a])
        all_next = {"all_next_obs": np.concatenate([flat[b] for b in agents])}
        for a in agents:
            if ended or infos[a]["needs_decision"]:
                tr = acc[a].close(flat[a], terminated, all_next)
                if train:
                    learner.store(a, tr)
        if train:
            if ended and hasattr(learner, "end_episode"):
                learner.end_episode()
            for k, v in learner.update().items():
                losses.setdefault(k, []).append(v)
    episode = next(iter(infos.values()))["episode"]
    return episode, {k: float(np.mean(v)) for k, v in losses.items()}


def evaluate_policy(env, learner, seeds) -> tuple[dict, list[dict]]:
    episodes = [run_episode(env, learner, int(s), explore=False, train=False)[0] for s in seeds]
    return aggregate(episodes), episodes


def make_learner(cfg: TrainConfig, env):
    algo_cls = ALGOS[cfg.algo][0]
    lcfg = learner_config(cfg)
    obs_dim = obs_dim_of(env.observation_space(env.possible_agents[0]), lcfg.lidar_sectors)
    return algo_cls(env.possible_agents, obs_dim, lcfg, seed=cfg.seed)


def option_env(scenario, skills_agent, cfg: TrainConfig, seed: int, **extra):
    from ..env import parallel_env

    return parallel_env(scenario, level="option", seed=seed, skills=LearnedSkills(skills_agent), **{**cfg.env, **extra})
