"""The option-level observation as the learners read it, and option choice: shared by every learner."""

from __future__ import annotations

import numpy as np

from hero_sumo.task.options import N_OPTIONS


def flatten_obs(o: dict, sectors: int = 0) -> np.ndarray:
    """[lidar (min-pooled into ``sectors``), speed x5, lane one-hot (, the others' options when the
    env observes them) (, the pooled lidar's change since the agent's previous decision, negative
    where something closes in, when the env observes motion) (, the role one-hot (merger, partner),
    when the env observes it)]."""

    def pooled(lidar):
        return lidar.reshape(sectors, -1).min(axis=1) if sectors and len(lidar) % sectors == 0 else lidar

    lidar = pooled(o["lidar"])
    parts = [lidar, o["speed"] * 5.0, o["lane"]] + ([o["others"]] if "others" in o else [])
    if "lidar_prev" in o:
        parts.append(lidar - pooled(o["lidar_prev"]))
    if "role" in o:
        parts.append(o["role"])
    return np.concatenate(parts).astype(np.float32)


def choose_option(rng: np.random.Generator, probs: np.ndarray, explore: bool) -> int:
    """An option from a policy's probabilities: sampled with ``rng`` when exploring, else the argmax."""
    return int(rng.choice(N_OPTIONS, p=probs / probs.sum())) if explore else int(probs.argmax())


def obs_dim_of(space, sectors: int = 0) -> int:
    """Length of ``flatten_obs`` for an option-level observation space."""
    sp = space.spaces
    lidar = sp["lidar"].shape[0]
    lidar = sectors if sectors and lidar % sectors == 0 else lidar
    return (lidar * (2 if "lidar_prev" in sp else 1) + 1 + sp["lane"].shape[0] + (sp["others"].shape[0] if "others" in sp else 0)
            + (sp["role"].shape[0] if "role" in sp else 0))


def onehots(options, n_others: int) -> np.ndarray:
    v = np.zeros(n_others * N_OPTIONS, np.float32)
    for j, o in enumerate(options):
        if o >= 0:
            v[j * N_OPTIONS + int(o)] = 1.0
    return v
