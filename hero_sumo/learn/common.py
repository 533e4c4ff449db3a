"""What the baseline learners share: the trainer's interface around a set of named modules."""

from __future__ import annotations

import numpy as np
import torch

from ..options import N_OPTIONS
from .buffers import AgentReplay
from .hero import flatten_obs


class LearnerBase:
    """Subclasses set ``self.modules`` (name -> nn.Module or optimizer) and ``self.buffer`` and
    implement act/update."""

    def __init__(self, agents: list[str], obs_dim: int, cfg, seed: int):
        self.cfg, self.agents, self.obs_dim = cfg, list(agents), obs_dim
        self.n = len(self.agents)
        self.rng = np.random.default_rng(seed)
        torch.manual_seed(seed)
        self.steps = 0
        self.episodes = 0  # finished training episodes
        self.budget_episodes = 0  # the run's length, set by make_learner (schedules relative to it)
        self.modules: dict = {}
        self.buffer: AgentReplay | None = None

    def central_buffer(self, capacity: int) -> AgentReplay:
        """Per agent, its SMDP transitions with every agent's observation and the joint options."""
        n, d = self.n, self.obs_dim
        return AgentReplay(self.agents, capacity, {
            "all_obs": ((n * d,), np.float32), "joint": ((n,), np.int64), "option": ((), np.int64),
            "ret": ((), np.float32), "all_next_obs": ((n * d,), np.float32), "k": ((), np.float32), "done": ((), np.float32),
            "next_joint": ((n,), np.int64), "next_running": ((n,), np.float32),  # the options still running at s'
        })  # fmt: skip

    def featurize(self, o: dict) -> np.ndarray:
        return flatten_obs(o, self.cfg.lidar_sectors)

    def stacked(self, obs: dict[str, np.ndarray], deciding: list[str]) -> torch.Tensor:
        """(n, 1, d): the deciding agents' observations in their rows (the others' rows unused)."""
        x = np.zeros((self.n, 1, self.obs_dim), np.float32)
        for a in deciding:
            x[self.agents.index(a), 0] = obs[a]
        return torch.from_numpy(x)

    def store(self, agent: str, tr: dict) -> None:
        tr = {**tr, "joint": np.maximum(tr["joint"], 0), "next_joint": np.maximum(tr["next_joint"], 0)}  # -1: none yet
        self.buffer.add(agent, **{k: tr[k] for k in self.buffer.data})

    def end_episode(self) -> None:
        self.episodes += 1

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
                 "episodes": self.episodes, "rng": self.rng.bit_generator.state}
        if with_buffers and self.buffer is not None:
            state["buffer"] = self.buffer.state_dict()
        return state

    def load_state_dict(self, state: dict) -> None:
        for k, m in self.modules.items():
            m.load_state_dict(state["modules"][k])
        self.steps = state["steps"]
        self.episodes = state.get("episodes", 0)
        self.rng.bit_generator.state = state["rng"]
        if "buffer" in state and self.buffer is not None:
            self.buffer.load_state_dict(state["buffer"])
