"""Option-level rollouts shared by every high-level learner, and how a learner and its env are made.

Below both the trainer and the rollout workers: a worker process runs :func:`run_episode` with a
recorder in place of the learner; the trainer runs it with the learner itself.
"""

from __future__ import annotations

import numpy as np

from hero_sumo.learn.buffers import SMDPAccumulator
from hero_sumo.learn.features import obs_dim_of, onehots
from hero_sumo.learn.registry import spec
from hero_sumo.learn.run.config import TrainConfig, learner_config
from hero_sumo.learn.run.curriculum import EpisodePlan
from hero_sumo.learn.skills import LearnedSkills
from hero_sumo.task.controllers import RulePolicy
from hero_sumo.task.rewards import aggregate

FAILED_EPISODE = {"reward": float("nan"), "collision": False, "success": False, "mean_speed": float("nan"), "length": 0,
                  "truncated": True, "worker_failed": True}  # what a lost worker's episode is logged as


def run_episode(env, learner, seed: int | None, explore: bool, train: bool, teacher=None,
                plan: EpisodePlan | None = None) -> tuple[dict, dict]:
    """One option-level episode. SMDP transitions go to ``learner.store`` when an agent's option
    ends (discounted by elapsed control steps, see SMDPAccumulator); the others' options seen at
    each decision go to ``learner.store_opponents``. With a ``teacher(env) -> {agent: option}`` the
    teacher acts and its choices go to ``learner.store_demo``.

    A transition also records, at s', which of the others' options still run (``next_running``)
    and which those are (``next_joint``, -1 for an agent deciding at s'): a centralised target
    keeps them instead of drawing new ones for agents that are not deciding; and every agent's
    option as last seen at s' (``last_joint``: for an agent deciding there, the one that just
    ended), what a learner without an opponent model knows of the others at s'.

    A ``plan`` (the run's curriculum, :func:`hero_sumo.learn.run.curriculum.episode_plan`) sets the
    exploration floor and may hand partners to the rule policy: their options are the rule's, seen
    by the merger as any partner's, and their own transitions are stored only if the plan says so
    (``store_scripted``). The episode's record counts them (``scripted``)."""
    obs, infos = env.reset(seed=seed)
    agents = list(env.possible_agents)
    plan = plan or EpisodePlan()
    learner.option_floor = plan.floor
    has_merger = any(infos[a]["merger"] for a in agents)  # a road without a blocker has no partners to script
    scripted = plan.scripted([a for a in agents if not infos[a]["merger"]]) if has_merger else set()
    rule = RulePolicy() if scripted else None
    kept = {a for a in agents if a not in scripted or plan.store_scripted}  # whose transitions are stored
    m = len(agents) - 1
    per_decision = learner.discount_unit == "decision"
    spo = 1 if per_decision else env.unwrapped.option_cfg.duration_steps
    acc = {a: SMDPAccumulator(learner.cfg.gamma, spo) for a in agents}
    flat = {a: learner.featurize(obs[a]) for a in agents}
    running = {a: -1 for a in agents}
    losses: dict[str, list[float]] = {}
    while env.agents:
        deciding = [a for a in env.agents if infos[a]["needs_decision"]]
        if teacher is not None:
            actions = {a: int(o) for a, o in env.outer_names(teacher(env)).items() if a in deciding}
            for a in deciding:
                learner.store_demo(a, flat[a], actions[a])
        else:
            learning = [a for a in deciding if a not in scripted]
            actions = learner.act(flat, learning, explore) if learning else {}
            if len(learning) < len(deciding):
                actions.update({a: int(o) for a, o in env.outer_names(rule(env)).items() if a in scripted and a in deciding})
        logp = learner.last_logp or {}  # the behaviour policy's, for on-policy learners
        running.update(actions)
        all_obs = np.concatenate([flat[b] for b in agents])  # centralised learners' state: everyone's latest view
        joint = np.array([running[b] for b in agents], np.int64)
        for a in deciding:
            others = [running[b] for b in agents if b != a]
            acc[a].begin(flat[a], actions[a], onehots(others, m),
                         {"all_obs": all_obs, "joint": joint, "logp": np.float32(logp.get(a, 0.0))})
            if train and a in kept:
                learner.store_opponents(a, flat[a], np.array(others, np.int64))
        obs, rew, term, trunc, infos = env.step(actions)
        ended = not env.agents
        terminated = any(term.values())
        for a in agents:
            acc[a].add(rew[a] if per_decision else infos[a]["step_rewards"])  # one step per decision, or per control step
            flat[a] = learner.featurize(obs[a])
        still = np.array([0.0 if infos[b]["needs_decision"] else 1.0 for b in agents], np.float32)
        after = {"all_next_obs": np.concatenate([flat[b] for b in agents]), "next_running": still,
                 "next_joint": np.array([running[b] if still[j] else -1 for j, b in enumerate(agents)], np.int64),
                 "last_joint": np.array([running[b] for b in agents], np.int64)}  # as last seen: an ended option too
        for a in agents:
            if ended or infos[a]["needs_decision"]:
                tr = acc[a].close(flat[a], terminated, after)
                if train and a in kept:
                    learner.store(a, tr)
        if train:
            if ended:
                learner.end_episode()
            for k, v in learner.update().items():
                losses.setdefault(k, []).append(v)
    episode = {**next(iter(infos.values()))["episode"], "scripted": len(scripted)}
    return episode, {k: float(np.mean(v)) for k, v in losses.items()}


def evaluate_policy(env, learner, seeds) -> tuple[dict, list[dict]]:
    episodes = [run_episode(env, learner, int(s), explore=False, train=False)[0] for s in seeds]
    return aggregate(episodes), episodes


def make_learner(cfg: TrainConfig, env):
    algo_cls = spec(cfg.algo).learner_class()
    lcfg = learner_config(cfg)
    obs_dim = obs_dim_of(env.observation_space(env.possible_agents[0]), lcfg.lidar_sectors)
    learner = algo_cls(env.possible_agents, obs_dim, lcfg, seed=cfg.seed)
    learner.budget_episodes = cfg.episodes  # what schedules over the run (IDQN's ε) are relative to
    if cfg.discount_unit not in ("option_duration", "decision"):
        raise ValueError(f"discount_unit must be 'option_duration' or 'decision', got {cfg.discount_unit!r}")
    learner.discount_unit = cfg.discount_unit
    return learner


def option_env(scenario, skills_agent, cfg: TrainConfig, seed: int, names: list[str] | None = None, **extra):
    """The option-level env on the learned skills: the run's scenario mix when ``scenario`` is None
    (cfg.scenario and cfg.mix, each episode drawing one), else that one scenario, its learners
    matched by role to ``names`` (the agents a policy was trained as) when given."""
    from hero_sumo.envs import parallel_env
    from hero_sumo.envs.wrappers import ScenarioMix, matched

    def make(sc):
        return parallel_env(sc, level="option", seed=seed, skills=LearnedSkills(skills_agent), **{**cfg.env, **extra})

    if scenario is None:
        return ScenarioMix([cfg.scenario, *cfg.mix], make, seed=seed) if cfg.mix else make(cfg.scenario)
    env = make(scenario)
    return matched(env, names) if names is not None else env
