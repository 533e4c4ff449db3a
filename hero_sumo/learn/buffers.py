"""Replay buffers, preallocated as tensors and saved with checkpoints for exact resumes.

``ReplayBuffer`` is one ring of named arrays; ``AgentReplay`` holds one ring per agent in stacked
tensors (agent, capacity, ...), so the agents' batches come out as one (agent, batch, ...) tensor
for the batched networks, with no per-step numpy-to-torch copies on the way.
"""

from __future__ import annotations

import numpy as np
import torch

_TORCH = {np.float32: torch.float32, np.int64: torch.int64, np.uint8: torch.uint8}


def _dtype(dtype) -> torch.dtype:
    return _TORCH[np.dtype(dtype).type]


class ReplayBuffer:
    def __init__(self, capacity: int, spec: dict[str, tuple[tuple[int, ...], np.dtype]]):
        self.capacity = int(capacity)
        self.data = {k: torch.zeros((self.capacity, *shape), dtype=_dtype(dtype)) for k, (shape, dtype) in spec.items()}
        self.size = 0
        self.pos = 0

    def add(self, **items) -> None:
        for k, arr in self.data.items():
            arr[self.pos] = torch.as_tensor(np.asarray(items[k]), dtype=arr.dtype)
        self.pos = (self.pos + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, batch: int, rng: np.random.Generator) -> dict[str, torch.Tensor]:
        idx = torch.from_numpy(rng.integers(0, self.size, size=batch))
        return {k: v[idx] for k, v in self.data.items()}

    def __len__(self) -> int:
        return self.size

    def state_dict(self) -> dict:
        return {"size": self.size, "pos": self.pos, **{k: v[: self.size].clone() for k, v in self.data.items()}}

    def load_state_dict(self, state: dict) -> None:
        self.size, self.pos = int(state["size"]), int(state["pos"])
        for k, v in self.data.items():
            v[: self.size] = torch.as_tensor(np.asarray(state[k]), dtype=v.dtype)


class AgentReplay:
    """One ring buffer per agent, stored together: ``sample`` draws ``batch`` transitions from
    each agent's own ring (uniformly over what it holds) and returns (agents, batch, ...) tensors."""

    def __init__(self, agents: list[str], capacity: int, spec: dict[str, tuple[tuple[int, ...], np.dtype]]):
        self.agents = list(agents)
        self.index = {a: i for i, a in enumerate(self.agents)}
        n = len(self.agents)
        self.capacity = int(capacity)
        self.data = {k: torch.zeros((n, self.capacity, *shape), dtype=_dtype(dtype)) for k, (shape, dtype) in spec.items()}
        self.size = np.zeros(n, np.int64)
        self.pos = np.zeros(n, np.int64)

    def add(self, agent: str, **items) -> None:
        i = self.index[agent]
        p = int(self.pos[i])
        for k, arr in self.data.items():
            arr[i, p] = torch.as_tensor(np.require(items[k], requirements="W"), dtype=arr.dtype)  # Ray's arrays are read-only
        self.pos[i] = (p + 1) % self.capacity
        self.size[i] = min(self.size[i] + 1, self.capacity)

    def sample(self, batch: int, rng: np.random.Generator) -> dict[str, torch.Tensor]:
        """(agents, batch, ...) per field; agent i's rows are uniform over its ``size[i]`` entries."""
        idx = np.stack([rng.integers(0, max(int(s), 1), size=batch) for s in self.size])
        n = len(self.agents)
        flat = torch.from_numpy((idx + self.capacity * np.arange(n)[:, None]).reshape(-1))  # rows of the flattened rings
        return {k: v.view(n * self.capacity, *v.shape[2:]).index_select(0, flat).view(n, batch, *v.shape[2:])
                for k, v in self.data.items()}

    def min_size(self) -> int:
        return int(self.size.min()) if len(self.size) else 0

    def __len__(self) -> int:
        return int(self.size.sum())

    def state_dict(self) -> dict:
        return {"size": self.size.tolist(), "pos": self.pos.tolist(),
                **{k: [v[i, : int(s)].clone() for i, s in enumerate(self.size)] for k, v in self.data.items()}}

    def load_state_dict(self, state: dict) -> None:
        self.size, self.pos = np.asarray(state["size"], np.int64).copy(), np.asarray(state["pos"], np.int64).copy()
        for k, v in self.data.items():
            for i, s in enumerate(self.size):
                v[i, : int(s)] = torch.as_tensor(np.asarray(state[k][i]), dtype=v.dtype)


class SMDPAccumulator:
    """One agent's running option as an SMDP transition, discounted by elapsed control steps:
    R = Σ_j γ^(j / steps_per_option) r_j over the option's control steps j, and k = elapsed steps /
    steps_per_option, so the bootstrap γ^k discounts by the time the option took, in units of an
    option's duration (1 s), whoever decided in between (the same unit for every learner)."""

    def __init__(self, gamma: float, steps_per_option: int = 1):
        self.gamma, self.spo = gamma, max(1, int(steps_per_option))
        self.start = None

    def begin(self, obs: np.ndarray, option: int, others: np.ndarray, extra: dict | None = None) -> None:
        """``extra``: what centralised learners also keep (every agent's observation, joint options)."""
        self.start = (obs, option, others, extra or {})
        self.ret, self.steps = 0.0, 0

    def add(self, rewards) -> None:
        """The team rewards of the control steps that just elapsed (a number counts as one step)."""
        for r in np.atleast_1d(np.asarray(rewards, dtype=float)):
            self.ret += self.gamma ** (self.steps / self.spo) * float(r)
            self.steps += 1

    @property
    def k(self) -> float:
        return self.steps / self.spo

    def close(self, next_obs: np.ndarray, terminated: bool, next_extra: dict | None = None) -> dict:
        """The transition; ``terminated`` False for a time limit (bootstrapped with γ^k)."""
        obs, option, others, extra = self.start
        self.start = None
        return {"obs": obs, "option": option, "others": others, "ret": self.ret, "next_obs": next_obs,
                "k": self.k, "done": float(terminated), **extra, **(next_extra or {})}
