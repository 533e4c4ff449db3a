"""The rule policy on three_lane with a set of skills: outcomes, who collides running which option,
how lane changes end, each option's speed, and the first lane changes step by step (lane, offset, heading error).

    python results/three_lane_skills/diagnose.py SKILLS.pt|scripted [EPISODES] [SCENARIO]   (from the repository root;
    SCENARIO default scenarios/three_lane.sumocfg)
"""

import collections
import sys

from hero_sumo.envs import parallel_env
from hero_sumo.learn.run.threads import one_thread
from hero_sumo.learn.skills import LearnedSkills, load_skills
from hero_sumo.task.controllers import RulePolicy
from hero_sumo.task.options import Option, heading_error

NAMES = ["keep", "slow", "accelerate", "lane change"]


def main(which: str, episodes: int, scenario: str = "scenarios/three_lane.sumocfg") -> None:
    one_thread()
    kw = {} if which == "scripted" else {"skills": LearnedSkills(load_skills(which))}
    env = parallel_env(scenario, level="option", seed=0, shuffle_starts=True, camera_size=32, **kw)
    rule, outcomes, hits, ends, traces = RulePolicy(), collections.Counter(), collections.Counter(), collections.Counter(), []
    speeds = collections.defaultdict(list)  # option -> the robot's speed from its 3rd step on
    for ep in range(episodes):
        env.reset(seed=100_000 + ep)
        u, infos, running = env.unwrapped, {}, {}
        while env.agents:
            _, _, _, _, infos = env.step(rule(env))
            for a in u.agents:
                o, me = u.option_states.get(a), u.cosim.learners[a]
                if o is not None and o.outcome is None and o.steps >= 3:
                    speeds[NAMES[o.option]].append(me.speed)
                if o is not None and o.option == Option.LANE_CHANGE:
                    trace = running.setdefault(id(o), [])
                    trace.append((o.steps, me.lane_index, o.lane_index, round(me.lane_offset, 3),
                                  round(heading_error(me.yaw, me.lane_heading), 2), o.outcome))
                    if o.outcome is not None and len(trace) == 1 or (o.outcome is not None and trace[-2][-1] is None):
                        ends[o.outcome] += 1
                        if len(traces) < 3:
                            traces.append(trace)
        e = next(iter(infos.values()))["episode"]
        outcomes["success" if e["success"] else "collision" if e["collision"] else "off road" if e["off_road"] else "time out"] += 1
        for i in infos.values():
            role = "merger" if i["merger"] else "partner"
            if i["collision"]:
                other = "robot" if any(w in u.possible_agents for w in i["collided_with"]) else "SUMO car"
                hits[(role, NAMES[i["option"]] if i["option"] >= 0 else "-", f"hit a {other}")] += 1
            if i["off_road"]:
                hits[(role, NAMES[i["option"]] if i["option"] >= 0 else "-", "left the road")] += 1
    env.close()
    print(f"{which}: {dict(outcomes)}")
    print("lane changes that ended:", dict(ends))
    print("speed by option, m/s (mean [10th, 90th percentile]):", {
        k: f"{sum(v) / len(v):.3f} [{sorted(v)[len(v) // 10]:.3f}, {sorted(v)[9 * len(v) // 10]:.3f}]" for k, v in sorted(speeds.items())})
    for key, n in hits.most_common():
        print(f"  {n:3d}  {' / '.join(key)}")
    for trace in traces:
        print("a lane change (steps, lane, target lane, offset m, heading error rad, outcome):", trace[::3] + trace[-1:])


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 20, *sys.argv[3:4])
