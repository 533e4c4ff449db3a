"""A method defined outside the package and registered by this module alone (as ``HERO_SUMO_ALGOS``
names it): per-robot softmax policies that regress towards the options with the higher SMDP
return. Small, but a real learner on the option interface: it acts, stores, updates, checkpoints,
exports and declares a tuning grid."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from hero_sumo.learn.base import Learner
from hero_sumo.learn.buffers import AgentReplay
from hero_sumo.learn.heads import SoftmaxHead, plain_member
from hero_sumo.learn.networks import batched_mlp
from hero_sumo.learn.registry import AlgoSpec, Tuning, register
from hero_sumo.task.options import N_OPTIONS

NAME = "return-weighted"


@dataclass
class ReturnWeightedConfig:
    lr: float = 1e-3
    gamma: float = 0.99
    hidden: int = 16
    batch_size: int = 32
    learning_starts: int = 8
    temperature: float = 1.0
    lidar_sectors: int = 0


class ReturnWeighted(Learner):
    name = NAME
    config_class = ReturnWeightedConfig
    policy_keys = ("policy",)
    tuning = Tuning(lr=("lr",), key="temperature", default=1.0, alternative=0.5)

    def __init__(self, agents, obs_dim, cfg: ReturnWeightedConfig, seed: int = 0):
        super().__init__(agents, obs_dim, cfg, seed)
        self.policy = batched_mlp(self.n, [obs_dim, cfg.hidden, N_OPTIONS])
        self.opt = torch.optim.Adam(self.policy.parameters(), lr=cfg.lr)
        self._modules = {"policy": self.policy, "opt": self.opt}
        self.buffer = AgentReplay(agents, 2_000, {"obs": ((obs_dim,), np.float32), "option": ((), np.int64),
                                                  "ret": ((), np.float32)})

    def _probs(self, x: torch.Tensor) -> torch.Tensor:  # the temperature shapes exploration; the argmax is the same
        return torch.softmax(self.policy(x) / self.cfg.temperature, -1)

    @torch.no_grad()
    def act(self, obs, deciding, explore):
        if not deciding:
            return {}
        probs = self._probs(self.stacked(obs, deciding))[:, 0].numpy()
        return self.sample_options({a: probs[self.agents.index(a)] for a in deciding}, explore)

    def store(self, agent, tr):
        self.buffer.add(agent, obs=tr["obs"], option=tr["option"], ret=tr["ret"])

    def update(self):
        self.steps += 1
        if self.buffer.min_size() < self.cfg.learning_starts:
            return {}
        b = self.buffer.sample(self.cfg.batch_size, self.rng)
        logp = torch.log(self._probs(b["obs"]).gather(-1, b["option"][..., None]).squeeze(-1) + 1e-8)
        weight = b["ret"] - b["ret"].mean(1, keepdim=True)
        loss = -(weight * logp).mean()
        self.opt.zero_grad()
        loss.backward()
        self.opt.step()
        return {"actor_loss": loss.item()}

    def greedy_head(self, i):
        net = plain_member(self.policy, i, [self.obs_dim, self.cfg.hidden, N_OPTIONS])
        return SoftmaxHead(net), "probabilities"


register(AlgoSpec(NAME, f"{__name__}:ReturnWeighted", series=False, summary="a test suite's method"))
