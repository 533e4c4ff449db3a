"""A skill's inputs and outputs: the camera image and extras it reads, and its normalised action
mapped onto the running option's bounds on (v, ω)."""

from __future__ import annotations

import math

import cv2
import numpy as np

from hero_sumo.task.options import BOUNDS, N_OPTIONS, Option

MAX_LANES = 4  # lane one-hots are padded to this, so one skill serves nets with up to 4 lanes
EXTRAS = 1 + MAX_LANES + N_OPTIONS + 1  # speed, lane, option, direction


def preprocess_image(rgb: np.ndarray, size: int = 32) -> np.ndarray:
    """Camera RGB (H, W, 3) -> grayscale (1, size, size) uint8."""
    gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    if gray.shape[0] != size:
        gray = cv2.resize(gray, (size, size), interpolation=cv2.INTER_AREA)
    return gray[None]


def skill_extras(obs: dict, option: int | None = None, direction: float | None = None, lane_cue: str = "current",
                 target: int | None = None) -> np.ndarray:
    """The non-image inputs; ``option``/``direction`` override the observation's (for s'), and so
    does ``target``, the lane index the option follows (``SACConfig.lane_cue``): with "current" the
    lane one-hot is the observation's ``lane``; with "target", its ``target_lane``; with "both", the
    lane the robot is on at 1 and, while the option follows another lane (a lane change that has not
    crossed), that lane at 0.5."""
    lane = np.zeros(MAX_LANES, np.float32)
    k = min(len(obs["lane"]), MAX_LANES)
    lane[:k] = obs["lane"][:k]
    if lane_cue != "current":
        follows = obs["target_lane"]
        t = target if target is not None else (int(np.argmax(follows)) if np.any(follows) else -1)
        if lane_cue == "target":
            lane[:] = 0.0
        if 0 <= t < MAX_LANES and lane[t] == 0.0:
            lane[t] = 1.0 if lane_cue == "target" else 0.5
    onehot = np.asarray(obs["option"], np.float32)
    if option is not None:
        onehot = np.eye(N_OPTIONS, dtype=np.float32)[option]
    d = obs["direction"][0] if direction is None else direction
    return np.concatenate([[obs["speed"][0] * 5.0], lane, onehot, [d]]).astype(np.float32)


def to_command(a: np.ndarray, option: int, direction: float) -> tuple[float, float]:
    """Normalised action in [-1, 1]^2 -> (v, ω) inside the option's bounds."""
    b = BOUNDS[Option(option)]
    v = b.v[0] + (a[0] + 1) / 2 * (b.v[1] - b.v[0])
    omega = b.omega[0] + (a[1] + 1) / 2 * (b.omega[1] - b.omega[0])
    if option == Option.LANE_CHANGE and direction:
        omega *= math.copysign(1.0, direction)
    return float(v), float(omega)


def from_command(v: float, omega: float, option: int, direction: float) -> np.ndarray:
    """(v, ω) -> normalised action; the inverse of :func:`to_command` (keep lane's v is free)."""
    b = BOUNDS[Option(option)]
    if option == Option.LANE_CHANGE and direction:
        omega *= math.copysign(1.0, direction)
    a0 = 0.0 if option == Option.KEEP_LANE else 2 * (v - b.v[0]) / (b.v[1] - b.v[0]) - 1
    a1 = 2 * (omega - b.omega[0]) / (b.omega[1] - b.omega[0]) - 1
    return np.clip(np.array([a0, a1], np.float32), -0.999, 0.999)
