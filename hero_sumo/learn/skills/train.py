"""Stage 1's loop: demonstrations of the scripted skills, behaviour cloning, then SAC on the skill-level
env; and the greedy skills' evaluation on fixed seeds."""

from __future__ import annotations

import copy

import numpy as np
import torch

from hero_sumo.learn.checkpoints import check_finite
from hero_sumo.learn.skills.frozen import LearnedSkills
from hero_sumo.learn.skills.mapping import from_command, preprocess_image, skill_extras, to_command
from hero_sumo.learn.skills.sac import SACConfig, SkillAgent, replay_buffer
from hero_sumo.task.options import Option


def skill_env(scenario, cfg: SACConfig, seed: int, options=(0, 1, 2, 3), time_limit: float | None = None, **env_kw):
    from hero_sumo.envs import parallel_env

    env_kw.setdefault("camera_size", cfg.image_size)  # render at the skill's input size
    return parallel_env(scenario, level="skill", seed=seed, skill_options=options,
                        time_limit=time_limit or cfg.episode_time, lateral_jitter=cfg.lateral_jitter,
                        yaw_jitter=cfg.yaw_jitter, **env_kw)  # fmt: skip


def train_skills(scenario, cfg: SACConfig, seed: int = 0, log=None, progress=None, agent: SkillAgent | None = None,
                 validate=None, env_kw: dict | None = None):
    """Demonstrations -> behaviour cloning -> SAC. ``log(row)`` gets one dict per episode;
    ``progress(n)`` is told of robot-steps; ``validate(agent) -> score`` (higher is better), when
    given, scores the cloned skills and the final ones, and the better are returned. ``env_kw``:
    EnvConfig overrides of the training env (e.g. domain randomisation)."""
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    agent = agent or SkillAgent(cfg)
    buf = replay_buffer(cfg)
    env = skill_env(scenario, cfg, seed, **(env_kw or {}))
    size = cfg.image_size
    total = cfg.demo_steps + cfg.sac_steps
    robot_steps, sac_steps_done, updates, episode = 0, 0, 0, 0
    last_losses: dict[str, float] = {}
    try:
        obs, infos = env.reset(seed=seed)
        expert = env.unwrapped.expert_actions()
        ep_reward, ep_dev, ep_n, lc = 0.0, 0.0, 0, {"success": 0, "fail": 0}
        while robot_steps < total:
            demo = robot_steps < cfg.demo_steps
            agents = list(env.agents)
            imgs = np.stack([preprocess_image(obs[a]["image"], size) for a in agents])
            extras = np.stack([skill_extras(obs[a], lane_cue=cfg.lane_cue) for a in agents])
            states = {a: env.unwrapped.option_states[a] for a in agents}
            labels = {a: from_command(*expert[a], int(states[a].option), states[a].direction) for a in agents}
            if demo:  # DART: execute the teacher's command plus noise, label with the clean one
                norm = np.stack([np.clip(labels[a] + rng.normal(0, cfg.demo_noise, 2), -0.999, 0.999) for a in agents])
            else:
                norm = agent.act(imgs, extras, deterministic=False)
            actions = {a: np.array(to_command(norm[i], int(states[a].option), states[a].direction), np.float32)
                       for i, a in enumerate(agents)}
            next_obs, rew, term, trunc, infos = env.step(actions)
            for i, a in enumerate(agents):
                o = states[a]
                done = float(term[a] or infos[a]["option_terminal"])
                if a in next_obs:  # s' as the option that ran sees it (a new one may have begun)
                    n_img = preprocess_image(next_obs[a]["image"], size)
                    n_extras = skill_extras(next_obs[a], int(o.option), o.direction, cfg.lane_cue, o.lane_index)
                else:
                    n_img, n_extras = imgs[i], extras[i]
                buf.add(img=imgs[i], extras=extras[i], action=norm[i], reward=rew[a], next_img=n_img, next_extras=n_extras,
                        done=done, expert=labels[a], has_expert=1.0)
                ep_reward += rew[a]
                if o.option != Option.LANE_CHANGE:
                    ep_dev += abs(infos[a]["lane_offset"])
                    ep_n += 1
                if infos[a]["option_ended"] and o.option == Option.LANE_CHANGE:
                    lc[infos[a]["option_outcome"]] = lc.get(infos[a]["option_outcome"], 0) + 1
            robot_steps += len(agents)
            if progress:
                progress(len(agents))
            if robot_steps >= cfg.demo_steps and updates == 0 and cfg.bc_updates:
                for _ in range(cfg.bc_updates):  # warm start: behaviour cloning on the demonstrations
                    last_losses = {"bc_loss": agent.bc_update(buf.sample(cfg.batch_size, rng))}
                    check_finite(last_losses, "behaviour cloning")
                updates = 1
                if validate is not None:
                    cloned = (validate(agent), copy.deepcopy(agent.state_dict()))
            if not demo:
                sac_steps_done += len(agents)
                frac = sac_steps_done / max(1.0, cfg.sac_steps)
                fade = max(cfg.bc_floor, 1.0 - frac / max(cfg.bc_fade, 1e-9))
                n_updates = int(cfg.updates_per_step * len(agents) + rng.random())
                for _ in range(n_updates):
                    last_losses = agent.update(buf.sample(cfg.batch_size, rng), bc_weight=cfg.bc_weight * fade,
                                               train_actor=frac >= cfg.critic_warmup)
                    check_finite(last_losses, "SAC update")
                    updates += 1
            obs = next_obs
            if not env.agents:
                episode += 1
                if log:
                    log({"stage": "skills", "episode": episode, "reward": ep_reward, "robot_steps": robot_steps,
                         "phase": "demo" if demo else "sac", "mean_abs_deviation": ep_dev / max(ep_n, 1),
                         "lane_change_success": lc["success"], "lane_change_fail": lc.get("fail", 0), **last_losses})
                obs, infos = env.reset()
                ep_reward, ep_dev, ep_n, lc = 0.0, 0.0, 0, {"success": 0, "fail": 0}
            expert = env.unwrapped.expert_actions()
    finally:
        env.close()
    if validate is not None and cfg.bc_updates and robot_steps >= cfg.demo_steps:
        final = validate(agent)
        if log:
            log({"stage": "skills", "episode": episode, "phase": "select", "score_cloned": cloned[0], "score_final": final})
        if cloned[0] > final:
            agent.load_state_dict(cloned[1])
    return agent


def evaluate_skills(scenario, agent: SkillAgent, episodes: int = 50, seed: int = 10_000,
                    env_kw: dict | None = None) -> dict[str, float]:
    """Greedy skills on fixed seeds: lane keeping's mean |deviation| and lane change success.

    ``episodes`` episodes of each kind: 10 s of keep lane / slow down / accelerate, and 12 s of
    lane changes (every lane change's outcome counts). ``env_kw``: EnvConfig overrides of the
    evaluation env (e.g. domain randomisation, drawn from the episode's seed)."""
    skills = LearnedSkills(agent)
    cfg = agent.cfg
    results = {}
    for kind, options, time_limit in (("keep", (0, 1, 2), 10.0), ("change", (3,), 12.0)):
        env = skill_env(scenario, cfg, seed, options=options, time_limit=time_limit, **(env_kw or {}))
        devs, outcomes, lane_width = [], {"success": 0, "fail": 0}, None
        try:
            for ep in range(episodes):
                obs, _ = env.reset(seed=seed + ep)
                while env.agents:
                    u = env.unwrapped
                    cmds = skills.act(env.agents, u.cosim.learners, u.option_states, None, obs)
                    states = {a: u.option_states[a] for a in env.agents}
                    obs, _, _, _, infos = env.step({a: np.array(c, np.float32) for a, c in cmds.items()})
                    for a, info in infos.items():
                        lane_width = lane_width or u.cosim.learners[a].lane_width
                        if kind == "keep":
                            devs.append(abs(info["lane_offset"]) if not info["off_road"] else 1.0)
                        elif info["option_ended"] and states[a].option == Option.LANE_CHANGE:
                            outcomes[info["option_outcome"]] += 1
                        elif info["off_road"] or info["collision"]:
                            outcomes["fail"] += 1
        finally:
            env.close()
        if kind == "keep":
            results.update(lane_keep_mean_abs_deviation=float(np.mean(devs)), lane_width=float(lane_width or 0.3))
        else:
            n = max(1, outcomes["success"] + outcomes["fail"])
            results.update(lane_change_success_rate=outcomes["success"] / n, lane_changes=n)
    return results
