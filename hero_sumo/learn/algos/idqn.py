"""Independent DQN (baseline, paper §V-A): each agent learns Q_i(s_i, o_i) on its own observation
and the shared team reward, ε-greedy with ε annealed linearly over half the run's episodes, a
target network, double-Q:

    y = R + γ^k (1 - d) Q'(s', argmax_o Q(s', o))      (SMDP: R summed over the option, k its length)

Same option interface, transitions and frozen skills as HERO; no model of the other agents. The
agents' Q-networks are evaluated as one (stacked weights), each with its own gradient clipping.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from hero_sumo.learn.base import Learner
from hero_sumo.learn.buffers import AgentReplay
from hero_sumo.learn.heads import plain_member
from hero_sumo.learn.networks import MemberAdam, batched_mlp, clip_grad_norm_per_member_, polyak_update
from hero_sumo.learn.registry import Tuning
from hero_sumo.task.options import N_OPTIONS


@dataclass
class IDQNConfig:
    """Paper's Table I where it applies; DQN's own settings as in CleanRL's dqn.py otherwise."""

    buffer_size: int = 100_000  # paper
    batch_size: int = 1024  # paper
    lr: float = 0.01  # paper; CleanRL: 2.5e-4
    gamma: float = 0.95  # paper
    hidden: int = 32  # paper
    tau: float = 0.01  # paper (Polyak target update every update; CleanRL copies every 500 steps)
    eps_start: float = 1.0
    eps_end: float = 0.05
    eps_decay_fraction: float = 0.5  # ε falls linearly over this fraction of the run's episodes (CleanRL: 50%)
    learning_starts: int = 256
    update_every: int = 1
    grad_clip: float = 10.0
    lidar_sectors: int = 36


class IDQN(Learner):
    name = "idqn"
    policy_keys = ("q",)
    config_class = IDQNConfig
    tuning = Tuning(lr=("lr",), key="eps_decay_fraction", default=0.5, alternative=0.25)

    def greedy_head(self, i: int):
        h = self.cfg.hidden
        return plain_member(self.q, i, [self.obs_dim, h, h, N_OPTIONS]), "q_values"

    def __init__(self, agents: list[str], obs_dim: int, cfg: IDQNConfig, seed: int = 0):
        super().__init__(agents, obs_dim, cfg, seed)
        self.q = batched_mlp(self.n, [obs_dim, cfg.hidden, cfg.hidden, N_OPTIONS])  # every agent's own Q, as one
        self.q_target = copy.deepcopy(self.q).requires_grad_(False)
        self.opt = MemberAdam(self.q.parameters(), lr=cfg.lr)
        self._modules = {"q": self.q, "q_target": self.q_target, "opt": self.opt}
        spec = {"obs": ((obs_dim,), np.float32), "option": ((), np.int64), "ret": ((), np.float32),
                "next_obs": ((obs_dim,), np.float32), "k": ((), np.float32), "done": ((), np.float32)}
        self.buffer = AgentReplay(agents, cfg.buffer_size, spec)

    @property
    def epsilon(self) -> float:
        """ε after ``episodes`` of the run's ``budget_episodes``: it reaches its floor at the given fraction."""
        c = self.cfg
        return self.decayed(c.eps_start, c.eps_end, c.eps_decay_fraction)

    @torch.no_grad()
    def act(self, obs, deciding, explore: bool) -> dict[str, int]:
        if not deciding:
            return {}
        greedy = self.q(self.stacked(obs, deciding))[:, 0].argmax(-1).tolist()
        out = {}
        for a in deciding:  # ε-greedy is a uniform floor: the run's floor, where higher, replaces ε
            if explore and self.rng.random() < max(self.epsilon, self.option_floor):
                out[a] = int(self.rng.integers(N_OPTIONS))
            else:
                out[a] = greedy[self.agents.index(a)]
        return out

    def update(self) -> dict[str, float]:
        self.steps += 1
        c = self.cfg
        active = torch.from_numpy(self.buffer.size >= c.learning_starts)  # each agent starts when it holds enough
        if self.steps % c.update_every or not active.any():
            return {}
        b = self.buffer.sample(c.batch_size, self.rng)  # (n, B, ...)
        with torch.no_grad():
            best = self.q(b["next_obs"]).argmax(-1, keepdim=True)  # double-Q: online picks ...
            q_next = self.q_target(b["next_obs"]).gather(-1, best).squeeze(-1)  # ... target evaluates
            y = b["ret"] + c.gamma ** b["k"] * (1.0 - b["done"]) * q_next
        q = self.q(b["obs"]).gather(-1, b["option"][..., None]).squeeze(-1)
        loss = F.smooth_l1_loss(q, y, reduction="none").mean(1)  # (n,)
        self.opt.zero_grad(set_to_none=True)
        (loss * active.float()).sum().backward()
        clip_grad_norm_per_member_(self.q.parameters(), c.grad_clip)
        self.opt.step(active)
        polyak_update(self.q, self.q_target, c.tau, active)
        return {"critic_loss": loss[active].mean().item(), "epsilon": self.epsilon}
