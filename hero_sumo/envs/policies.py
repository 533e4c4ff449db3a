"""Small high-level policies for references and tests (the rule policy is in hero_sumo.task.controllers)."""

from __future__ import annotations

import numpy as np

from hero_sumo.task.options import Option
from hero_sumo.task.rewards import aggregate


def keep_lane_policy(env) -> dict[str, int]:
    """Never change lane: the merge can never succeed."""
    u = env.unwrapped
    return {a: int(Option.KEEP_LANE) for a in u.agents if u.needs_decision(a)}


class RandomPolicy:
    def __init__(self, seed: int = 0):
        self.rng = np.random.default_rng(seed)

    def __call__(self, env) -> dict[str, int]:
        u = env.unwrapped
        return {a: int(self.rng.integers(4)) for a in u.agents if u.needs_decision(a)}


def run_episodes(env, policy, seeds) -> tuple[dict, list[dict]]:
    """Run one option-level episode per seed; returns the paper's metrics and the episodes."""
    episodes = []
    for seed in seeds:
        env.reset(seed=int(seed))
        infos = {}
        while env.agents:
            _, _, _, _, infos = env.step(policy(env))
        episodes.append(next(iter(infos.values()))["episode"])
    return aggregate(episodes), episodes
