"""Replay buffers: a ring of named numpy arrays, saved with checkpoints for exact resumes."""

from __future__ import annotations

import numpy as np


class ReplayBuffer:
    def __init__(self, capacity: int, spec: dict[str, tuple[tuple[int, ...], np.dtype]]):
        self.capacity = int(capacity)
        self.data = {k: np.zeros((self.capacity, *shape), dtype) for k, (shape, dtype) in spec.items()}
        self.size = 0
        self.pos = 0

    def add(self, **items) -> None:
        for k, arr in self.data.items():
            arr[self.pos] = items[k]
        self.pos = (self.pos + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, batch: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
        idx = rng.integers(0, self.size, size=batch)
        return {k: v[idx] for k, v in self.data.items()}

    def __len__(self) -> int:
        return self.size

    def state_dict(self) -> dict:
        return {"size": self.size, "pos": self.pos, **{k: v[: self.size] for k, v in self.data.items()}}

    def load_state_dict(self, state: dict) -> None:
        self.size, self.pos = int(state["size"]), int(state["pos"])
        for k, v in self.data.items():
            v[: self.size] = state[k]
