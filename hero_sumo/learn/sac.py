"""Stage 1: the low-level skills, learned by soft actor-critic from the robot's camera (paper §IV-C).

One option-conditioned policy serves all four options. Its input is the camera image (grayscale,
32x32), speed, lane one-hot, option one-hot and the lane change's direction; its action a in
[-1, 1]^2 is mapped onto the running option's bounds on (v, ω).

SAC (Haarnoja et al. 2018), as CleanRL writes it:
  critic:      y = r + γ (1 - d) [min_j Q'_j(s', a') - α log π(a'|s')],   a' ~ π(·|s')
  actor:       L_π = E[α log π(a|s) - min_j Q_j(s, a)],                  a ~ π(·|s) (reparameterised)
  temperature: L_α = -E[log α (log π(a|s) + H_target)],                   H_target = -|A|
  targets:     θ' <- τ θ + (1 - τ) θ'
d is 1 only where the skill's task really ended (a lane change succeeded or failed, a collision,
leaving the road); the end of a keep-lane option's duration or of the episode's time limit is a
truncation and is bootstrapped.

Tricks that make pixel SAC practical on a CPU (all documented in the README):
  small grayscale frames; DrQ's random-shift augmentation; one encoder shared by actor and critic,
  trained by the critic's loss only; a warm start from the scripted controller: its demonstrations
  (executed with noise, labelled with the clean command, as in DART) fill the replay buffer, the
  actor is first fitted to them (behaviour cloning), and a behaviour-cloning term that fades to
  zero is added to the actor's loss during SAC.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import cv2
import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from ..options import BOUNDS, N_OPTIONS, Option, clip_to_bounds
from .buffers import ReplayBuffer
from .networks import ConvEncoder, mlp, polyak_update, random_shift

MAX_LANES = 4  # lane one-hots are padded to this, so one skill serves nets with up to 4 lanes
EXTRAS = 1 + MAX_LANES + N_OPTIONS + 1  # speed, lane, option, direction
LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0


@dataclass
class SACConfig:
    """Stage-1 hyperparameters. Defaults follow CleanRL's SAC except where the comment says why."""

    image_size: int = 32  # grayscale frames of this size; stage 1 renders the camera at this size
    features: int = 64  # encoder output
    hidden: int = 128  # CleanRL: 256; smaller runs at CPU speed and suffices for 2-D actions
    gamma: float = 0.98  # CleanRL: 0.99; a lane change lasts about 33 steps
    tau: float = 0.01  # CleanRL: 0.005
    batch_size: int = 128  # CleanRL: 256
    policy_lr: float = 3e-4
    q_lr: float = 1e-3
    alpha_lr: float = 1e-3
    init_alpha: float = 0.05
    target_entropy: float | None = None  # None: -|A| = -2
    buffer_size: int = 60_000
    augment_pad: int = 2
    demo_steps: int = 3000  # robot-steps of noisy scripted demonstrations (DART)
    demo_noise: float = 0.3  # std of the noise on the demonstrator's normalised action
    bc_updates: int = 1500  # behaviour-cloning updates before SAC starts
    sac_steps: int = 6000  # robot-steps of SAC interaction
    updates_per_step: float = 0.5
    bc_weight: float = 2.0  # weight of the behaviour-cloning term in the actor loss ...
    bc_floor: float = 0.25  # ... which fades to this fraction of it (TD3+BC keeps such a term) ...
    bc_fade: float = 0.5  # ... over this fraction of the SAC phase
    critic_warmup: float = 0.25  # fraction of the SAC phase with critic-only updates (the actor waits)
    episode_time: float = 20.0  # s per stage-1 episode
    lateral_jitter: float = 0.05  # m, start poses off the lane centre, to learn recoveries
    yaw_jitter: float = 0.15  # rad
    eval_episodes: int = 50


# ------------------------------------------------------------------------------------------------
# observations and actions


def preprocess_image(rgb: np.ndarray, size: int = 32) -> np.ndarray:
    """Camera RGB (H, W, 3) -> grayscale (1, size, size) uint8."""
    gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    if gray.shape[0] != size:
        gray = cv2.resize(gray, (size, size), interpolation=cv2.INTER_AREA)
    return gray[None]


def skill_extras(obs: dict, option: int | None = None, direction: float | None = None) -> np.ndarray:
    """The non-image inputs; ``option``/``direction`` override the observation's (for s')."""
    lane = np.zeros(MAX_LANES, np.float32)
    k = min(len(obs["lane"]), MAX_LANES)
    lane[:k] = obs["lane"][:k]
    onehot = np.asarray(obs["option"], np.float32)
    if option is not None:
        onehot = np.eye(N_OPTIONS, dtype=np.float32)[option]
    d = obs["direction"][0] if direction is None else direction
    return np.concatenate([[obs["speed"][0] * 5.0], lane, onehot, [d]]).astype(np.float32)


def to_command(a: np.ndarray, option: int, direction: float) -> tuple[float, float]:
    """Normalised action in [-1, 1]^2 -> (v, ω) inside the option's bounds."""
    b = BOUNDS[Option(option)]
    v = b.v[0] + (a[0] + 1) / 2 * (b.v[1] - b.v[0])
    omega = b.omega[0] + (a[1] + 1) / 2 * (b.omega[1] - b.omega[0])
    if option == Option.LANE_CHANGE and direction:
        omega *= math.copysign(1.0, direction)
    return float(v), float(omega)


def from_command(v: float, omega: float, option: int, direction: float) -> np.ndarray:
    """(v, ω) -> normalised action; the inverse of :func:`to_command` (keep lane's v is free)."""
    b = BOUNDS[Option(option)]
    if option == Option.LANE_CHANGE and direction:
        omega *= math.copysign(1.0, direction)
    a0 = 0.0 if option == Option.KEEP_LANE else 2 * (v - b.v[0]) / (b.v[1] - b.v[0]) - 1
    a1 = 2 * (omega - b.omega[0]) / (b.omega[1] - b.omega[0]) - 1
    return np.clip(np.array([a0, a1], np.float32), -0.999, 0.999)


# ------------------------------------------------------------------------------------------------
# networks


class Actor(nn.Module):
    def __init__(self, features: int, hidden: int, act_dim: int = 2):
        super().__init__()
        self.net = mlp([features + EXTRAS, hidden, hidden, 2 * act_dim])

    def forward(self, feat, extras):
        mean, log_std = self.net(torch.cat([feat, extras], -1)).chunk(2, -1)
        log_std = LOG_STD_MIN + 0.5 * (LOG_STD_MAX - LOG_STD_MIN) * (torch.tanh(log_std) + 1)
        return mean, log_std

    def sample(self, feat, extras):
        """a = tanh(u), u ~ N(mean, std); log π(a) = log N(u) - Σ log(1 - tanh(u)^2)."""
        mean, log_std = self(feat, extras)
        u = mean + log_std.exp() * torch.randn_like(mean)
        a = torch.tanh(u)
        log_pi = tanh_gaussian_log_prob(u, mean, log_std)
        return a, log_pi, torch.tanh(mean)


def tanh_gaussian_log_prob(u: torch.Tensor, mean: torch.Tensor, log_std: torch.Tensor) -> torch.Tensor:
    """log density of a = tanh(u) for u ~ N(mean, exp(log_std)^2), summed over action dims."""
    normal = torch.distributions.Normal(mean, log_std.exp())
    # log(1 - tanh(u)^2) computed stably: 2 (log 2 - u - softplus(-2u))
    log_det = 2.0 * (math.log(2.0) - u - F.softplus(-2.0 * u))
    return (normal.log_prob(u) - log_det).sum(-1)


class TwinQ(nn.Module):
    def __init__(self, features: int, hidden: int, act_dim: int = 2):
        super().__init__()
        self.q1 = mlp([features + EXTRAS + act_dim, hidden, hidden, 1])
        self.q2 = mlp([features + EXTRAS + act_dim, hidden, hidden, 1])

    def forward(self, feat, extras, a):
        x = torch.cat([feat, extras, a], -1)
        return self.q1(x).squeeze(-1), self.q2(x).squeeze(-1)


class SkillAgent(nn.Module):
    """Encoder (shared), actor, twin critic with Polyak targets, and the temperature α."""

    def __init__(self, cfg: SACConfig):
        super().__init__()
        self.cfg = cfg
        self.encoder = ConvEncoder(1, cfg.image_size, cfg.features)
        self.actor = Actor(cfg.features, cfg.hidden)
        self.critic = TwinQ(cfg.features, cfg.hidden)
        self.encoder_target = copy.deepcopy(self.encoder).requires_grad_(False)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.log_alpha = nn.Parameter(torch.tensor(math.log(cfg.init_alpha)))
        self.target_entropy = -2.0 if cfg.target_entropy is None else cfg.target_entropy
        self.critic_opt = torch.optim.Adam([*self.encoder.parameters(), *self.critic.parameters()], lr=cfg.q_lr)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.policy_lr)
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=cfg.alpha_lr)
        self.bc_opt = torch.optim.Adam([*self.encoder.parameters(), *self.actor.parameters()], lr=cfg.policy_lr)

    @property
    def alpha(self) -> torch.Tensor:
        return self.log_alpha.exp()

    @torch.no_grad()
    def act(self, images: np.ndarray, extras: np.ndarray, deterministic: bool) -> np.ndarray:
        feat = self.encoder(torch.as_tensor(images))
        ex = torch.as_tensor(extras)
        if deterministic:
            return torch.tanh(self.actor(feat, ex)[0]).numpy()
        return self.actor.sample(feat, ex)[0].numpy()

    def _batch(self, b: dict):
        t = {k: torch.as_tensor(v) for k, v in b.items()}
        pad = self.cfg.augment_pad
        t["img"] = random_shift(t["img"], pad) if pad else t["img"].float()
        t["next_img"] = random_shift(t["next_img"], pad) if pad else t["next_img"].float()
        return t

    def update(self, batch: dict, bc_weight: float = 0.0, train_actor: bool = True) -> dict[str, float]:
        b = self._batch(batch)
        alpha = self.alpha.detach()
        # critic: soft TD target from the target networks
        with torch.no_grad():
            next_feat = self.encoder_target(b["next_img"])
            a_next, log_pi_next, _ = self.actor.sample(next_feat, b["next_extras"])
            q1_t, q2_t = self.critic_target(next_feat, b["next_extras"], a_next)
            q_target = b["reward"] + self.cfg.gamma * (1.0 - b["done"]) * (torch.min(q1_t, q2_t) - alpha * log_pi_next)
        feat = self.encoder(b["img"])
        q1, q2 = self.critic(feat, b["extras"], b["action"])
        critic_loss = F.mse_loss(q1, q_target) + F.mse_loss(q2, q_target)
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()
        polyak_update(self.critic, self.critic_target, self.cfg.tau)
        polyak_update(self.encoder, self.encoder_target, self.cfg.tau)
        if not train_actor:
            return {"critic_loss": critic_loss.item()}
        # actor: on detached features (the encoder learns from the critic)
        feat = feat.detach()
        a, log_pi, mean_a = self.actor.sample(feat, b["extras"])
        q_pi = torch.min(*self.critic(feat, b["extras"], a))
        actor_loss = (alpha * log_pi - q_pi).mean()
        bc_loss = torch.zeros(())
        if bc_weight > 0:
            mask = b["has_expert"]
            bc_loss = (((mean_a - b["expert"]) ** 2).sum(-1) * mask).sum() / mask.sum().clamp(min=1.0)
        self.actor_opt.zero_grad(set_to_none=True)
        (actor_loss + bc_weight * bc_loss).backward()
        self.actor_opt.step()
        # temperature
        alpha_loss = -(self.log_alpha * (log_pi.detach() + self.target_entropy)).mean()
        self.alpha_opt.zero_grad(set_to_none=True)
        alpha_loss.backward()
        self.alpha_opt.step()
        return {"critic_loss": critic_loss.item(), "actor_loss": actor_loss.item(), "alpha": self.alpha.item(),
                "bc_loss": bc_loss.item(), "entropy": -log_pi.mean().item()}

    def bc_update(self, batch: dict) -> float:
        """Behaviour cloning of the scripted teacher: fit tanh(mean) to its normalised commands."""
        b = self._batch(batch)
        mean, _ = self.actor(self.encoder(b["img"]), b["extras"])
        mask = b["has_expert"]
        loss = (((torch.tanh(mean) - b["expert"]) ** 2).sum(-1) * mask).sum() / mask.sum().clamp(min=1.0)
        self.bc_opt.zero_grad(set_to_none=True)
        loss.backward()
        self.bc_opt.step()
        return loss.item()


def replay_buffer(cfg: SACConfig) -> ReplayBuffer:
    s = cfg.image_size
    return ReplayBuffer(cfg.buffer_size, {
        "img": ((1, s, s), np.uint8), "extras": ((EXTRAS,), np.float32), "action": ((2,), np.float32),
        "reward": ((), np.float32), "next_img": ((1, s, s), np.uint8), "next_extras": ((EXTRAS,), np.float32),
        "done": ((), np.float32), "expert": ((2,), np.float32), "has_expert": ((), np.float32),
    })  # fmt: skip


# ------------------------------------------------------------------------------------------------
# the learned skills, as the option-level env's low-level controller


class GreedySkillsNumpy:
    """The frozen skills' greedy action tanh(mean), computed with numpy from the trained weights:
    the same function as ``SkillAgent.act(..., deterministic=True)`` (within 1e-5,
    tests/test_learners.py) at about half its cost per control step, where the network is small
    and the framework's per-call overhead is most of the time."""

    def __init__(self, agent: SkillAgent):
        def f32(t):
            return t.detach().numpy().astype(np.float32).copy()

        self.convs = []
        for m in agent.encoder.conv:
            if isinstance(m, nn.Conv2d):
                if m.padding != (0, 0) or m.dilation != (1, 1) or m.groups != 1:
                    raise ValueError("GreedySkillsNumpy handles unpadded, undilated, ungrouped convolutions")
                self.convs.append((f32(m.weight).reshape(m.out_channels, -1).T.copy(), f32(m.bias), m.kernel_size, m.stride))
        lin, norm = agent.encoder.head[0], agent.encoder.head[1]
        self.head = (f32(lin.weight).T.copy(), f32(lin.bias), f32(norm.weight), f32(norm.bias), norm.eps)
        self.mlp = [(f32(m.weight).T.copy(), f32(m.bias)) for m in agent.actor.net if isinstance(m, nn.Linear)]
        self.act_dim = self.mlp[-1][0].shape[1] // 2

    def __call__(self, images: np.ndarray, extras: np.ndarray) -> np.ndarray:
        """images (n, C, H, W) uint8, extras (n, EXTRAS) -> normalised actions (n, 2)."""
        from numpy.lib.stride_tricks import sliding_window_view

        x = (images.astype(np.float32) / np.float32(255.0) - np.float32(0.5)).transpose(0, 2, 3, 1)  # NHWC
        for w, b, (kh, kw), (sh, sw) in self.convs:
            win = sliding_window_view(x, (kh, kw), axis=(1, 2))[:, ::sh, ::sw]  # (n, Ho, Wo, C, kh, kw)
            n, ho, wo = win.shape[:3]
            x = np.maximum(win.reshape(n * ho * wo, -1) @ w + b, 0).reshape(n, ho, wo, -1)
        x = x.transpose(0, 3, 1, 2).reshape(len(x), -1)  # torch's flatten order (C, H, W)
        w, b, g, beta, eps = self.head
        h = x @ w + b
        h = np.tanh((h - h.mean(-1, keepdims=True)) / np.sqrt(h.var(-1, keepdims=True) + np.float32(eps)) * g + beta)
        z = np.concatenate([h, extras.astype(np.float32)], -1)
        for i, (w, b) in enumerate(self.mlp):
            z = z @ w + b
            if i < len(self.mlp) - 1:
                z = np.maximum(z, 0)
        return np.tanh(z[:, : self.act_dim])


class LearnedSkills:
    """Plug-in for ``parallel_env(..., skills=LearnedSkills(agent))``: acts from the camera, one
    forward pass for every robot that runs a skill this control step (greedy: with numpy)."""

    needs_camera = True

    def __init__(self, agent: SkillAgent, deterministic: bool = True):
        self.agent = agent.eval()
        self.deterministic = deterministic
        self.size = agent.cfg.image_size
        self._greedy = GreedySkillsNumpy(agent) if deterministic else None

    def act(self, agents, learners, option_states, lanes, observations) -> dict[str, tuple[float, float]]:
        if not agents:
            return {}
        imgs = np.stack([preprocess_image(observations[a]["image"], self.size) for a in agents])
        extras = np.stack([skill_extras(observations[a]) for a in agents])
        actions = self._greedy(imgs, extras) if self._greedy is not None else self.agent.act(imgs, extras, False)
        out = {}
        for a, act in zip(agents, actions, strict=True):
            o = option_states[a]
            out[a] = clip_to_bounds(o, *to_command(act, int(o.option), o.direction))  # keep lane holds its speed
        return out


def save_skills(agent: SkillAgent, path, extra: dict | None = None) -> None:
    """The frozen skills for stage 2: config and weights only (a few hundred KB)."""
    from .checkpoints import atomic_save

    state = {"sac_config": vars(agent.cfg).copy(), "encoder": agent.encoder.state_dict(), "actor": agent.actor.state_dict(),
             **(extra or {})}
    atomic_save(state, path)


def load_skills(path) -> SkillAgent:
    from .checkpoints import safe_load

    state = safe_load(path)
    cfg = SACConfig(**state["sac_config"])
    agent = SkillAgent(cfg)
    agent.encoder.load_state_dict(state["encoder"])
    agent.actor.load_state_dict(state["actor"])
    return agent.eval()


# ------------------------------------------------------------------------------------------------
# the stage-1 loop


def skill_env(scenario, cfg: SACConfig, seed: int, options=(0, 1, 2, 3), time_limit: float | None = None, **env_kw):
    from ..env import parallel_env

    env_kw.setdefault("camera_size", cfg.image_size)  # render at the skill's input size
    return parallel_env(scenario, level="skill", seed=seed, skill_options=options,
                        time_limit=time_limit or cfg.episode_time, lateral_jitter=cfg.lateral_jitter,
                        yaw_jitter=cfg.yaw_jitter, **env_kw)  # fmt: skip


def _transition_parts(obs_a: dict, info_a: dict, size: int):
    return preprocess_image(obs_a["image"], size), skill_extras(obs_a)


def train_skills(scenario, cfg: SACConfig, seed: int = 0, log=None, progress=None, agent: SkillAgent | None = None,
                 validate=None, env_kw: dict | None = None):
    """Demonstrations -> behaviour cloning -> SAC. ``log(row)`` gets one dict per episode;
    ``progress(n)`` is told of robot-steps; ``validate(agent) -> score`` (higher is better), when
    given, scores the cloned skills and the final ones, and the better are returned. ``env_kw``:
    EnvConfig overrides of the training env (e.g. domain randomisation)."""
    from .checkpoints import check_finite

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
            extras = np.stack([skill_extras(obs[a]) for a in agents])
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
                n_img, _ = _transition_parts(next_obs[a], infos[a], size) if a in next_obs else (imgs[i], None)
                n_extras = skill_extras(next_obs[a], int(o.option), o.direction) if a in next_obs else extras[i]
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
