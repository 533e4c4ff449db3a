"""Scripted controllers: the low-level skills that implement every option until skills are learned
(and teach them), and the high-level rule policy that proves the task can be solved.

Both read privileged state (lane geometry, every vehicle's position): they are references, not
learners.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hero_sumo.task.options import Option, OptionState, clip_to_bounds


class ScriptedSkills:
    """Pure pursuit on the centre line of the option's lane, at the option's speed.

    slow down 0.05 m/s, accelerate 0.13 m/s, lane change 0.12 m/s, keep lane holds the speed it
    inherited; ω = v·2·sin(α)/L_d toward a point L_d ahead on the lane, clipped to the bounds.
    """

    needs_camera = False
    SPEED = {Option.SLOW_DOWN: 0.05, Option.ACCELERATE: 0.13, Option.LANE_CHANGE: 0.12}

    def __init__(self, geometry, lookahead: float = 0.35, keep_lane_literal: bool = False):
        self.geometry = geometry
        self.lookahead = lookahead
        self.keep_lane_literal = keep_lane_literal

    def command(self, opt: OptionState, me, lane_id: str) -> tuple[float, float]:
        """(v, ω) for one robot; ``lane_id`` is the lane it is on (or was last on)."""
        if opt.option == Option.KEEP_LANE and self.keep_lane_literal:
            return clip_to_bounds(opt, opt.v_hold, opt.omega_hold)  # the paper: hold v and ω
        v = opt.v_hold if opt.option == Option.KEEP_LANE else self.SPEED[opt.option]
        lane = self.geometry.lanes.get(lane_id)
        target = self.geometry.lane_on_edge(lane.edge_id, opt.lane_index) if lane else None
        target = target or lane
        if target is None:
            return clip_to_bounds(opt, v, 0.0)
        s, _, _ = self.geometry.project(target.id, me.x, me.y)
        px, py, _ = self.geometry.pose_at(target.id, s + self.lookahead)
        alpha = math.atan2(py - me.y, px - me.x) - me.yaw
        alpha = math.atan2(math.sin(alpha), math.cos(alpha))
        omega = v * 2.0 * math.sin(alpha) / self.lookahead
        return clip_to_bounds(opt, v, omega)

    def act(self, agents, learners, option_states, lanes, observations=None) -> dict[str, tuple[float, float]]:
        return {a: self.command(option_states[a], learners[a], lanes[a]) for a in agents}


@dataclass(frozen=True)
class RuleConfig:
    blocked_gap: float = 0.8  # m: a slow SUMO vehicle this close ahead blocks me
    slow_leader: float = 0.06  # m/s: a leader slower than this is a blocker
    follow_gap: float = 0.3  # m: slow down when anything in my lane is this close ahead
    body_gap: float = 0.27  # m between centres that must stay free beside me in the target lane
    lane_change_time: float = 6.5  # s a scripted lane change takes ...
    lane_change_speed: float = 0.12  # ... at this speed: what the gap must allow for ...
    # ... and up to this speed (None: that speed alone); see _clear. The scripted lane change drives
    # 0.12 m/s, the learned skills' lane changes 0.110-0.137 (10th-90th percentiles on three_lane):
    # planned for 0.12 alone, the rule sent learned lane changes into gaps that closed
    lane_change_speed_max: float | None = 0.14
    last_resort_gap: float = 0.1  # m to the blocker: change lane if only the body gap is free
    make_room: float = 0.9  # m: a blocked robot in the next lane up to this far ahead -> slow down

    def __post_init__(self):
        if self.lane_change_speed_max is not None and not self.lane_change_speed_max >= self.lane_change_speed:
            raise ValueError(f"RuleConfig: lane_change_speed_max ({self.lane_change_speed_max}) must be at least "
                             f"lane_change_speed ({self.lane_change_speed}), or null for that speed alone")


def rule_settings(cfg: RuleConfig | None = None) -> dict:
    """The fields of ``cfg`` a rule row records (the speed band its gaps are planned for)."""
    return {"lane_change_speed_max": (cfg or RuleConfig()).lane_change_speed_max}


class RulePolicy:
    """The paper's task by hand: the blocked robot changes lane when the gap is free, otherwise it
    accelerates past (or lets pass) the robot in the way; the others keep lane, follow at a safe
    gap and slow down to make room for a blocked neighbour."""

    def __init__(self, config: RuleConfig = RuleConfig()):
        self.cfg = config

    def __call__(self, env) -> dict[str, int]:
        return self.act(env)

    def act(self, env) -> dict[str, int]:
        u = env.unwrapped
        view = u.traffic_view()
        blocked = set()
        for v in view.values():
            leader, gap = _nearest(view, v, v.lane_id, ahead=True)
            if (v.lane_id and leader is not None and not leader.learner and gap < self.cfg.blocked_gap
                    and leader.speed < self.cfg.slow_leader):
                blocked.add(v.id)
        return {a: int(self._decide(a, view, blocked)) for a in u.agents if u.needs_decision(a)}

    def _decide(self, me_id: str, view, blocked: set[str]) -> Option:
        cfg = self.cfg
        me = view[me_id]
        if me.lane_id == "":
            return Option.SLOW_DOWN
        leader, gap = _nearest(view, me, me.lane_id, ahead=True)
        if me.id in blocked and me.neighbours:
            for target in me.neighbours:
                in_way = [o for o in view.values() if o.id != me.id and target in (o.lane_id, o.target_lane_id)
                          and not self._clear(me, o, gap < cfg.last_resort_gap)]
                if not in_way:
                    return Option.LANE_CHANGE
            if all(o.s < me.s for o in in_way) and gap > 0.35:
                return Option.ACCELERATE  # get ahead of the robot in the way
            return Option.SLOW_DOWN  # let it pass
        if gap is not None and gap < cfg.follow_gap:
            return Option.SLOW_DOWN
        for o in view.values():  # a blocked neighbour ahead of me wants my lane
            if o.id != me.id and o.id in blocked and me.lane_id in o.neighbours and 0.0 < o.s - me.s < cfg.make_room:
                return Option.SLOW_DOWN
        return Option.KEEP_LANE if me.speed > 0.07 else Option.ACCELERATE


    def _clear(self, me, o, last_resort: bool) -> bool:
        """Will ``o`` stay clear of me while I change into its lane (at constant speeds)? A lane change
        driven anywhere in [lane_change_speed, lane_change_speed_max] must stay clear: the fastest
        closes on a robot ahead, the slowest is closed on from behind."""
        cfg = self.cfg
        ds = o.s - me.s
        fastest = cfg.lane_change_speed if cfg.lane_change_speed_max is None else cfg.lane_change_speed_max
        closing = (fastest - o.speed) if ds > 0 else (o.speed - cfg.lane_change_speed)
        need = cfg.body_gap + (0.0 if last_resort else max(closing, 0.0) * cfg.lane_change_time)
        return abs(ds) > need


def _nearest(view, me, lane_id: str, ahead: bool):
    best, best_gap = None, None
    for o in view.values():
        if o.id == me.id or lane_id not in (o.lane_id, o.target_lane_id):
            continue
        ds = o.s - me.s
        if (ds > 0) == ahead:
            gap = abs(ds) - (o.length + me.length) / 2
            if best_gap is None or gap < best_gap:
                best, best_gap = o, gap
    return best, best_gap
