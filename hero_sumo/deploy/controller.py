"""The robot-side loop of an exported run (``python -m hero_sumo.export``), with numpy and
onnxruntime only (``pip install hero_sumo[deploy]``; no torch, SUMO or Bullet).

    from hero_sumo.deploy import Controller, Reading
    ctl = Controller("exported/", "learner_0")      # role="merger"|"partner" for a policy with the role as input
    every 0.2 s:  v, omega = ctl.step(Reading(lidar=..., speed=..., lane_index=..., lane_offset=...,
                                              heading_error=..., image=...))

``step`` runs the options' timing and termination as training did: the running option ends after
its duration (keep lane, slow down, accelerate) or, for a lane change, when the robot is in the
target lane within the arrival offset and heading (or after its time limit, or off the road);
then the high-level actor picks the next option from the current lidar, speed and lane, and the
skills turn the camera image into (v, ω) inside the option's bounds.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

KEEP_LANE, SLOW_DOWN, ACCELERATE, LANE_CHANGE = range(4)


@dataclass
class Reading:
    """One control step's sensors and localisation of one robot.

    lidar: (rays,) normalised ranges (controller.json: inputs.lidar); speed: m/s forward;
    lane_index: the lane it is in (0 the rightmost), -1 off the road; lane_offset: metres left of
    that lane's centre; heading_error: rad, its yaw minus the lane's direction; image: (S, S, 3)
    uint8 RGB; room_left / room_right: metres to the nearest vehicle in the lane to that side
    (inf: free), used to choose a lane change's side where both exist."""

    lidar: np.ndarray
    speed: float
    lane_index: int
    lane_offset: float
    heading_error: float
    image: np.ndarray
    room_left: float = math.inf
    room_right: float = math.inf


@dataclass
class _Running:
    option: int
    target: int  # the lane to follow
    direction: int = 0
    v_hold: float = 0.08
    steps: int = 0
    ended: bool = False


class Controller:
    """One robot's options, high-level actor and skills (see the module's docstring)."""

    def __init__(self, directory, learner: str | None = None, providers=("CPUExecutionProvider",), role: str | None = None):
        """``role`` ("merger" or "partner"): the robot's role in the task, for a policy trained with
        its role as an input (controller.json's inputs.role; by default the role the learner had
        in the scenario it was trained on); any other policy takes none."""
        import onnxruntime as ort

        d = Path(directory)
        self.spec = json.loads((d / "controller.json").read_text())
        self.learner = learner or self.spec["learners"][0]
        if self.learner not in self.spec["high_level"]:
            raise KeyError(f"{d}: no high-level actor for {self.learner!r}; it has {', '.join(self.spec['high_level'])}")
        role_input = self.spec["inputs"].get("role")
        if role_input is None and role is not None:
            raise ValueError(f"{d}: this policy takes no role (it was trained without one); leave role out")
        self.role = None
        if role_input is not None:
            role = role or role_input["roles"][self.learner]
            if role not in ("merger", "partner"):
                raise ValueError(f"role must be 'merger' or 'partner', got {role!r}")
            self.role = np.array([[1.0, 0.0] if role == "merger" else [0.0, 1.0]], np.float32)
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = opts.inter_op_num_threads = 1
        self.high = ort.InferenceSession(str(d / self.spec["high_level"][self.learner]), opts, providers=list(providers))
        self.skills = ort.InferenceSession(str(d / self.spec["skills"]), opts, providers=list(providers))
        self.n_lanes = self.spec["inputs"]["lane"]["shape"][0]
        self.bounds = [(tuple(o["v"]), tuple(o["omega"])) for o in sorted(self.spec["options"].values(), key=lambda o: o["index"])]
        self.term = self.spec["termination"]
        self.running: _Running | None = None
        self.last_command: tuple[float, float] | None = None
        self.last_lane = -1
        self.decisions: list[int] = []  # every option chosen since the last reset

    def reset(self) -> None:
        self.running, self.last_command, self.last_lane, self.decisions = None, None, -1, []

    # -- the two networks ---------------------------------------------------------------------------
    def choose(self, r: Reading) -> int:
        lane = np.zeros((1, self.n_lanes), np.float32)
        if 0 <= r.lane_index < self.n_lanes:
            lane[0, r.lane_index] = 1.0
        speed = np.array([[np.clip(r.speed, -1.0, 1.0)]], np.float32)
        feed = {"lidar": np.asarray(r.lidar, np.float32)[None], "speed": speed, "lane": lane}
        if self.role is not None:
            feed["role"] = self.role
        scores = self.high.run(None, feed)[0]
        return int(np.argmax(scores[0]))

    def skill_action(self, r: Reading, option: int, direction: int, target: int | None = None) -> np.ndarray:
        """The skill's normalised action; ``target``: the lane the option follows, read instead of
        the robot's lane by skills trained with ``lane_cue`` "target", beside it (at 0.5) with "both"
        (the spec says which)."""
        lanes = self.spec["inputs"]["extras"]["shape"][0] - 1 - 4 - 1
        extras = np.zeros((1, 1 + lanes + 4 + 1), np.float32)
        extras[0, 0] = r.speed * 5.0
        cue = self.spec["inputs"]["extras"].get("lane_cue", "current")  # controllers exported before the cue: the lane it is on
        lane = target if cue == "target" and target is not None else r.lane_index
        if 0 <= lane < min(self.n_lanes, lanes):
            extras[0, 1 + lane] = 1.0
        if cue == "both" and target is not None and target != lane and 0 <= target < min(self.n_lanes, lanes):
            extras[0, 1 + target] = 0.5  # the lane a lane change goes to, until it crosses
        extras[0, 1 + lanes + option] = 1.0
        extras[0, -1] = direction
        return self.skills.run(None, {"image": np.asarray(r.image, np.uint8)[None], "extras": extras})[0][0]

    # -- the options ---------------------------------------------------------------------------------
    def _begin(self, option: int, r: Reading) -> _Running:
        lo, hi = self.bounds[KEEP_LANE][0]
        v = self.last_command[0] if self.last_command is not None else r.speed  # keep lane holds what was commanded
        lane = self.last_lane  # the lane it is on, or was on last
        run = _Running(option, lane, v_hold=min(max(v, lo), hi))
        if option == LANE_CHANGE:
            sides = [(room, d) for d, room in ((+1, r.room_left), (-1, r.room_right)) if 0 <= lane + d < self.n_lanes]
            if not sides or lane < 0:
                run.ended = True  # no neighbouring lane: the lane change fails at once
            else:
                _, run.direction = max(sides, key=lambda s: s[0])  # the side with more room (left on a tie)
                run.target = lane + run.direction
        return run

    def _update(self, run: _Running, r: Reading) -> None:
        """The termination condition, after one control step under the option."""
        run.steps += 1
        t = self.term
        if run.option == LANE_CHANGE:
            arrived = (r.lane_index == run.target and abs(r.lane_offset) < t["arrive_offset_m"]
                       and abs(r.heading_error) < t["arrive_heading_rad"])
            if arrived or r.lane_index < 0 or run.steps >= t["lane_change_max_steps"]:
                run.ended = True
        elif run.steps >= t["duration_steps"]:
            run.ended = True

    def _command(self, run: _Running, a: np.ndarray) -> tuple[float, float]:
        (vlo, vhi), (wlo, whi) = self.bounds[run.option]
        v = vlo + (float(a[0]) + 1) / 2 * (vhi - vlo)
        w = wlo + (float(a[1]) + 1) / 2 * (whi - wlo)
        if run.option == LANE_CHANGE and run.direction:
            w *= math.copysign(1.0, run.direction)
        if run.option == KEEP_LANE:
            v = run.v_hold  # keep lane holds its speed
        sign = run.direction if run.option == LANE_CHANGE and run.direction else 1
        w = sign * min(max(sign * w, wlo), whi)
        return min(max(v, vlo), vhi), w

    def step(self, r: Reading) -> tuple[float, float]:
        """(v, ω) for the next control period, from this step's reading."""
        if r.lane_index >= 0:
            self.last_lane = r.lane_index
        if self.running is not None and not self.running.ended:
            self._update(self.running, r)
        while self.running is None or self.running.ended:
            option = self.choose(r)
            self.decisions.append(option)
            self.running = self._begin(option, r)
            if self.running.ended:  # a lane change with no lane beside: it failed; the env steps once under it
                break
        run = self.running
        self.last_command = self._command(run, self.skill_action(r, run.option, run.direction, run.target))
        return self.last_command
