"""Rewards as named terms and the paper's episode metrics, defined once.

High level, per agent and control step (paper §IV-B):  r_h = α·(r_col + r_goal) + (1-α)·r_travel
Low level, the intrinsic reward of the running option (paper §IV-C):
  keep lane / slow down / accelerate:  r_l = β·r_deviate + (1-β)·r_travel
  lane change:                         r_l = +20 on success, -20 on failure, r_travel otherwise

r_goal (a bonus when the whole task succeeds) is not in the paper: here success ends the episode
(every merge done, every robot past the blocker), and without it reaching the goal would cut the travel reward short.

Leaving the road ends the episode and costs what a collision costs (r_off = -20, beside r_col): the
paper's robots run on a track with no way off it; without the penalty, driving off the road was a
way out of the episode that costs nothing, and learners found it (HERO left the road in 27% of its
evaluation episodes). Metrics report it on its own (off-road rate), never inside the collision rate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hero_sumo.task.options import Option


@dataclass(frozen=True)
class RewardConfig:
    alpha: float = 0.5  # weight of collision (and goal) against travel in r_h
    beta: float = 0.5  # weight of lane deviation against travel in r_l
    collision_penalty: float = 20.0  # the paper's -20
    off_road_penalty: float = 20.0  # not in the paper (its track has no way off): as a collision
    goal_reward: float = 20.0
    lane_change_reward: float = 20.0  # the paper's ±20
    travel_per_m: float = 10.0  # r_travel per metre of progress along the lane (0.2 per step at 0.1 m/s)


def travel(progress: float, dt: float, cfg: RewardConfig) -> float:
    """Progress along the lane in one step. It stays small beside the ±20 terms: with larger
    scales, driving fast and straight outscores finishing a lane change."""
    return progress * cfg.travel_per_m


def team_reward_terms(progress: float, collided: bool, succeeded: bool, dt: float, cfg: RewardConfig,
                      off_road: bool = False) -> dict[str, float]:
    return {
        "collision": -cfg.collision_penalty if collided else 0.0,
        "off_road": -cfg.off_road_penalty if off_road and not collided else 0.0,
        "goal": cfg.goal_reward if succeeded else 0.0,
        "travel": travel(progress, dt, cfg),
    }


def team_reward(terms: dict[str, float], cfg: RewardConfig) -> float:
    return cfg.alpha * (terms["collision"] + terms.get("off_road", 0.0) + terms["goal"]) + (1 - cfg.alpha) * terms["travel"]


def intrinsic_reward_terms(option: Option, outcome: str | None, progress: float, lane_offset: float,
                           lane_width: float, dt: float, cfg: RewardConfig) -> dict[str, float]:
    """Named terms of r_l; ``lane_offset`` is NaN off the road (deviation then counts as -1)."""
    r_travel = travel(progress, dt, cfg)
    if option == Option.LANE_CHANGE:
        bonus = {"success": cfg.lane_change_reward, "fail": -cfg.lane_change_reward}.get(outcome, 0.0)
        return {"lane_change": bonus, "travel": 0.0 if bonus else r_travel}
    deviate = -min(abs(lane_offset) / (lane_width / 2), 1.0) if np.isfinite(lane_offset) else -1.0
    return {"deviate": deviate, "travel": r_travel}


def intrinsic_reward(option: Option, terms: dict[str, float], cfg: RewardConfig) -> float:
    if option == Option.LANE_CHANGE:
        return terms["lane_change"] + terms["travel"]
    return cfg.beta * terms["deviate"] + (1 - cfg.beta) * terms["travel"]


class EpisodeStats:
    """Accumulates one episode; ``summary()`` is what the env reports as ``infos[a]["episode"]`` at its end.

    reward: team reward summed over the episode's control steps, averaged over agents;
    collision: any learner collided; off_road: a learner left the road and none collided;
    success: the task succeeded with no collision and nobody off the road (see env); mean_speed:
    mean learner speed over all steps (m/s); length: control steps. An episode ends in at most one
    of collision, off road and success (a collision outranks leaving the road on the same step, as
    in r_h), so the three rates add up to at most 1.
    """

    ROLES = ("merger", "partner")

    def __init__(self):
        self.reward = 0.0
        self.collision = False
        self.off_road = False
        self.success = False
        self._speed_sum = 0.0
        self._speed_n = 0
        self.length = 0
        # per role, the options chosen and the lane changes' outcomes: whether a run's merger still
        # tries the lane change shows in metrics.csv without loading a checkpoint
        self.choices = {r: [0] * len(Option) for r in self.ROLES}
        self.lane_changes = {r: {"success": 0, "fail": 0} for r in self.ROLES}

    def add_decision(self, role: str, option: Option) -> None:
        self.choices[role][int(option)] += 1

    def add_lane_change_outcome(self, role: str, outcome: str) -> None:
        self.lane_changes[role][outcome] += 1

    def role_summary(self) -> dict:
        """``{role}_{option}`` counts of the options chosen and ``{role}_lc_success`` / ``_lc_fail``
        (a lane change cut short by the episode's end has neither)."""
        out = {}
        for r in self.ROLES:
            out.update({f"{r}_{o.name.lower()}": self.choices[r][int(o)] for o in Option})
            out.update({f"{r}_lc_{k}": v for k, v in self.lane_changes[r].items()})
        return out

    def add_step(self, rewards: dict[str, float], speeds: list[float], collided: bool, off_road: bool) -> None:
        self.reward += float(np.mean(list(rewards.values()))) if rewards else 0.0
        self._speed_sum += float(np.sum(speeds))
        self._speed_n += len(speeds)
        self.collision |= collided
        self.off_road |= off_road
        self.length += 1

    def summary(self) -> dict:
        return {
            "reward": self.reward,
            "collision": self.collision,
            "success": self.success and not self.collision and not self.off_road,
            "mean_speed": self._speed_sum / max(self._speed_n, 1),
            "length": self.length,
            "off_road": self.off_road and not self.collision,
            **self.role_summary(),
        }


def aggregate(episodes: list[dict]) -> dict[str, float]:
    """The paper's metrics over episodes: collision rate, merge success rate, mean speed, mean reward."""
    n = max(len(episodes), 1)
    return {
        "episodes": len(episodes),
        "collision_rate": sum(bool(e["collision"]) for e in episodes) / n,
        "success_rate": sum(bool(e["success"]) for e in episodes) / n,
        "mean_speed": float(np.mean([e["mean_speed"] for e in episodes])) if episodes else 0.0,
        "mean_episode_reward": float(np.mean([e["reward"] for e in episodes])) if episodes else 0.0,
        "off_road_rate": sum(bool(e.get("off_road", False)) for e in episodes) / n,
    }
