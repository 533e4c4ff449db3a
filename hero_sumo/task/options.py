"""The four high-level options of HERO (paper §IV-B, §IV-C): keep lane, slow down, accelerate,
lane change. Each has bounds on the low-level (v, ω) and a termination condition β; options
terminate asynchronously, per agent (paper §III-B)."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from hero_sumo.sim.frames import wrap_angle
from hero_sumo.sim.geometry import LaneGeometry


class Option(enum.IntEnum):
    KEEP_LANE = 0
    SLOW_DOWN = 1
    ACCELERATE = 2
    LANE_CHANGE = 3


N_OPTIONS = len(Option)
OPTION_NAMES = [o.name.lower() for o in Option]


@dataclass(frozen=True)
class Bounds:
    v: tuple[float, float]  # m/s
    omega: tuple[float, float]  # rad/s; for a lane change, in the direction of the change


# The paper's bounds (§IV-C). Lane change: the paper gives |ω| in 0.12..0.25 toward the target
# lane; a robot that may only turn one way cannot straighten up in the new lane, so the skill may
# use -0.25..0.25, mirrored by the direction of the change (ω > 0 turns toward the target).
# Keep lane holds the speed it inherits (clipped to the slow..accelerate range) and steers gently.
BOUNDS = {
    Option.KEEP_LANE: Bounds((0.04, 0.14), (-0.1, 0.1)),
    Option.SLOW_DOWN: Bounds((0.04, 0.08), (-0.1, 0.1)),
    Option.ACCELERATE: Bounds((0.08, 0.14), (-0.1, 0.1)),
    Option.LANE_CHANGE: Bounds((0.10, 0.20), (-0.25, 0.25)),
}
V_MAX = max(b.v[1] for b in BOUNDS.values())
OMEGA_MAX = max(b.omega[1] for b in BOUNDS.values())


@dataclass
class OptionState:
    """One agent's running option."""

    option: Option
    lane_index: int  # the lane to follow: the current one, or the target of a lane change
    direction: int = 0  # +1 left, -1 right (lane change only)
    v_hold: float = 0.08  # the speed keep lane holds
    omega_hold: float = 0.0  # the paper's literal keep lane holds ω too
    steps: int = 0
    outcome: str | None = None  # None while running; "done", "success" or "fail" when it ended

    @property
    def ended(self) -> bool:
        return self.outcome is not None

    @property
    def terminal(self) -> bool:
        """A true end of the option's task (the intrinsic return stops); "done" is a time limit."""
        return self.outcome in ("success", "fail")


@dataclass(frozen=True)
class OptionConfig:
    duration_steps: int = 5  # keep lane / slow down / accelerate last this many control steps
    lane_change_max_steps: int = 50  # a lane change not finished by then fails
    arrive_offset: float = 0.05  # m from the target lane's centre ...
    arrive_heading: float = 0.15  # ... and rad from its direction: the lane change succeeded


def begin(option: Option, lane_id: str, speed: float, omega: float, geometry: LaneGeometry,
          occupancy: dict[str, list[float]], s: float) -> OptionState:
    """Start ``option`` for a robot on ``lane_id`` at distance ``s``.

    A lane change goes toward the neighbouring lane with the most room around ``s`` (occupancy:
    lane id -> the s of the vehicles on it); with no neighbouring lane it fails at once.
    """
    lane = geometry.lanes.get(lane_id)
    index = lane.index if lane else -1
    lo, hi = BOUNDS[Option.KEEP_LANE].v
    state = OptionState(option, index, v_hold=min(max(speed, lo), hi), omega_hold=omega)
    if option == Option.LANE_CHANGE:
        best = None
        for direction in (+1, -1):
            nb = geometry.neighbour(lane_id, direction) if lane else None
            if nb is None:
                continue
            room = min((abs(o - s) for o in occupancy.get(nb.id, ())), default=math.inf)
            if best is None or room > best[0]:
                best = (room, direction, nb.index)
        if best is None:
            state.outcome = "fail"
        else:
            state.direction, state.lane_index = best[1], best[2]
    return state


def update(state: OptionState, lane_index: int, lane_offset: float, heading_error: float,
           cfg: OptionConfig) -> OptionState:
    """Advance one control step and apply the termination condition β."""
    state.steps += 1
    if state.ended:
        return state
    if state.option == Option.LANE_CHANGE:
        if lane_index == state.lane_index and abs(lane_offset) < cfg.arrive_offset and abs(heading_error) < cfg.arrive_heading:
            state.outcome = "success"
        elif lane_index < 0 or state.steps >= cfg.lane_change_max_steps:
            state.outcome = "fail"
    elif state.steps >= cfg.duration_steps:
        state.outcome = "done"
    return state


def clip_to_bounds(option_state: OptionState, v: float, omega: float) -> tuple[float, float]:
    """Clip a command to the running option's bounds (ω mirrored for a rightward lane change).
    Keep lane holds the speed it inherited: its v is always ``v_hold``."""
    b = BOUNDS[option_state.option]
    v = option_state.v_hold if option_state.option == Option.KEEP_LANE else min(max(v, b.v[0]), b.v[1])
    sign = option_state.direction if option_state.option == Option.LANE_CHANGE and option_state.direction else 1
    omega = sign * min(max(sign * omega, b.omega[0]), b.omega[1])
    return v, omega


def heading_error(yaw: float, lane_heading: float) -> float:
    return wrap_angle(yaw - lane_heading) if math.isfinite(lane_heading) else math.pi
