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

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from hero_sumo.learn.buffers import ReplayBuffer
from hero_sumo.learn.checkpoints import CorruptCheckpoint, atomic_save, safe_load
from hero_sumo.learn.networks import ConvEncoder, mlp, polyak_update, random_shift
from hero_sumo.learn.skills.mapping import (
    EXTRAS,
)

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
    # the lane one-hot a skill reads: "current", the lane the robot is on; "target", the lane its option
    # follows (a lane change's target lane from its first step). On a road of three lanes or more the
    # current lane is ambiguous once a lane change crosses the line: "lane 1, change left" then reads
    # as the start of a change into lane 2; "both": the lane it is on
    # at 1 and, until a lane change crosses, its target lane at 0.5 (the same ten extras)
    lane_cue: str = "current"

    def __post_init__(self):
        if self.lane_cue not in ("current", "target", "both"):
            raise ValueError(f"sac option lane_cue takes current, target or both, got {self.lane_cue!r}")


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


def save_skills(agent: SkillAgent, path, extra: dict | None = None) -> None:
    """The frozen skills for stage 2: config and weights only (a few hundred KB)."""
    state = {"sac_config": vars(agent.cfg).copy(), "encoder": agent.encoder.state_dict(), "actor": agent.actor.state_dict(),
             **(extra or {})}
    atomic_save(state, path)


def load_skills(path) -> SkillAgent:
    """The frozen skills of a skills file (a run's skills.pt); anything else is a
    :class:`CorruptCheckpoint` naming the file and what it holds instead."""
    state = safe_load(path)
    missing = [k for k in ("sac_config", "encoder", "actor") if not isinstance(state, dict) or k not in state]
    if missing:
        what = ("a policy checkpoint" if isinstance(state, dict) and "learner" in state else
                f"keys {', '.join(sorted(map(str, state))[:6])}" if isinstance(state, dict) else type(state).__name__)
        raise CorruptCheckpoint(f"{path}: not a skills file (no {', '.join(missing)}; it holds {what}); "
                                "pass a run's skills.pt")
    try:
        cfg = SACConfig(**state["sac_config"])
        agent = SkillAgent(cfg)
        agent.encoder.load_state_dict(state["encoder"])
        agent.actor.load_state_dict(state["actor"])
    except (TypeError, ValueError, RuntimeError, KeyError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise CorruptCheckpoint(f"{path}: a skills file this version cannot read ({first}); train the skills again "
                                "or pass another skills.pt") from None
    return agent.eval()
