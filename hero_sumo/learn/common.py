"""What the baseline learners share: the trainer's interface around a set of named modules."""

from __future__ import annotations

import numpy as np
import torch

from ..options import N_OPTIONS
from .buffers import ReplayBuffer
from .hero import flatten_obs


class LearnerBase:
    """Subclasses set ``self.modules`` (name -> nn.Module or optimizer) and implement act/update."""

    def __init__(self, agents: list[str], obs_dim: int, cfg, seed: int):
        self.cfg, self.agents, self.obs_dim = cfg, list(agents), obs_dim
        self.n = len(self.agents)
        self.rng = np.random.default_rng(seed)
        torch.manual_seed(seed)
        self.steps = 0
        self.modules: dict = {}
        self.buffers: dict[str, ReplayBuffer] = {}

    def central_buffer(self, capacity: int) -> ReplayBuffer:
        """SMDP transitions with every agent's observation and the joint options."""
        n, d = self.n, self.obs_dim
        return ReplayBuffer(capacity, {
            "all_obs": ((n * d,), np.float32), "joint": ((n,), np.int64), "option": ((), np.int64),
            "ret": ((), np.float32), "all_next_obs": ((n * d,), np.float32), "k": ((), np.float32), "done": ((), np.float32),
        })  # fmt: skip

    def featurize(self, o: dict) -> np.ndarray:
        return flatten_obs(o, self.cfg.lidar_sectors)

    def store(self, agent: str, tr: dict) -> None:
        tr = {**tr, "joint": np.where(tr["joint"] < 0, 0, tr["joint"])}
        self.buffers[agent].add(**tr)

    def store_opponents(self, agent, obs, others) -> None:
        """No opponent model."""

    def store_demo(self, agent, obs, option) -> None:
        """No warm start."""

    def imitate(self, updates: int, batch: int = 256) -> float:
        return 0.0

    def onehot(self, idx: torch.Tensor) -> torch.Tensor:
        return torch.nn.functional.one_hot(idx.long(), N_OPTIONS).float()

    def state_dict(self, with_buffers: bool = False) -> dict:
        state = {"modules": {k: m.state_dict() for k, m in self.modules.items()}, "steps": self.steps,
                 "rng": self.rng.bit_generator.state}
        if with_buffers:
            state["buffers"] = {a: b.state_dict() for a, b in self.buffers.items()}
        return state

    def load_state_dict(self, state: dict) -> None:
        for k, m in self.modules.items():
            m.load_state_dict(state["modules"][k])
        self.steps = state["steps"]
        self.rng.bit_generator.state = state["rng"]
        for a, b in state.get("buffers", {}).items():
            self.buffers[a].load_state_dict(b)
