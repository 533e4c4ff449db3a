"""Independent DQN (baseline, paper §V-A): each agent learns Q_i(s_i, o_i) on its own observation
and the shared team reward, ε-greedy with ε annealed linearly, a target network, double-Q:

    y = R + γ^k (1 - d) Q'(s', argmax_o Q(s', o))      (SMDP: R summed over the option, k its length)

Same option interface, transitions and frozen skills as HERO; no model of the other agents.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from ..options import N_OPTIONS
from .buffers import ReplayBuffer
from .common import LearnerBase
from .networks import mlp, polyak_update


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
    eps_decay_steps: int = 6000  # option-level steps over which ε falls (CleanRL: 50% of the run)
    learning_starts: int = 256
    update_every: int = 1
    grad_clip: float = 10.0
    lidar_sectors: int = 36


class IDQN(LearnerBase):
    name = "idqn"
    config_class = IDQNConfig

    def __init__(self, agents: list[str], obs_dim: int, cfg: IDQNConfig, seed: int = 0):
        super().__init__(agents, obs_dim, cfg, seed)
        self.q = {a: mlp([obs_dim, cfg.hidden, cfg.hidden, N_OPTIONS]) for a in agents}
        self.q_target = {a: copy.deepcopy(self.q[a]).requires_grad_(False) for a in agents}
        self.opt = {a: torch.optim.Adam(self.q[a].parameters(), lr=cfg.lr) for a in agents}
        spec = {"obs": ((obs_dim,), np.float32), "option": ((), np.int64), "ret": ((), np.float32),
                "next_obs": ((obs_dim,), np.float32), "k": ((), np.float32), "done": ((), np.float32)}
        self.buffers = {a: ReplayBuffer(cfg.buffer_size, spec) for a in agents}

    @property
    def epsilon(self) -> float:
        c = self.cfg
        return c.eps_end + (c.eps_start - c.eps_end) * max(0.0, 1.0 - self.steps / c.eps_decay_steps)

    @torch.no_grad()
    def act(self, obs, deciding, explore: bool) -> dict[str, int]:
        out = {}
        for a in deciding:
            if explore and self.rng.random() < self.epsilon:
                out[a] = int(self.rng.integers(N_OPTIONS))
            else:
                out[a] = int(self.q[a](torch.as_tensor(obs[a])[None]).argmax())
        return out

    def store(self, agent: str, tr: dict) -> None:
        self.buffers[agent].add(**{k: tr[k] for k in ("obs", "option", "ret", "next_obs", "k", "done")})

    def update(self) -> dict[str, float]:
        self.steps += 1
        c = self.cfg
        if self.steps % c.update_every:
            return {}
        losses = []
        for a in self.agents:
            if len(self.buffers[a]) < c.learning_starts:
                continue
            b = {k: torch.as_tensor(v) for k, v in self.buffers[a].sample(c.batch_size, self.rng).items()}
            with torch.no_grad():
                best = self.q[a](b["next_obs"]).argmax(-1, keepdim=True)  # double-Q: online picks ...
                q_next = self.q_target[a](b["next_obs"]).gather(-1, best).squeeze(-1)  # ... target evaluates
                y = b["ret"] + c.gamma ** b["k"] * (1.0 - b["done"]) * q_next
            q = self.q[a](b["obs"]).gather(-1, b["option"].long()[:, None]).squeeze(-1)
            loss = F.smooth_l1_loss(q, y)
            self.opt[a].zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(self.q[a].parameters(), c.grad_clip)
            self.opt[a].step()
            polyak_update(self.q[a], self.q_target[a], c.tau)
            losses.append(loss.item())
        return {"critic_loss": float(np.mean(losses)), "epsilon": self.epsilon} if losses else {}

    def state_dict(self, with_buffers: bool = False) -> dict:
        state = {"agents": {a: {"q": self.q[a].state_dict(), "q_target": self.q_target[a].state_dict(),
                                "opt": self.opt[a].state_dict()} for a in self.agents},
                 "steps": self.steps, "rng": self.rng.bit_generator.state}
        if with_buffers:
            state["buffers"] = {a: b.state_dict() for a, b in self.buffers.items()}
        return state

    def load_state_dict(self, state: dict) -> None:
        for a, s in state["agents"].items():
            self.q[a].load_state_dict(s["q"])
            self.q_target[a].load_state_dict(s["q_target"])
            self.opt[a].load_state_dict(s["opt"])
        self.steps = state["steps"]
        self.rng.bit_generator.state = state["rng"]
        for a, b in state.get("buffers", {}).items():
            self.buffers[a].load_state_dict(b)
