"""python -m hero_sumo.render SCENARIO [--policy rule|keep-lane|random] [--out episode.mp4]

Writes a video of one option-level episode with the bird's-eye view.
"""

from __future__ import annotations

import argparse
import sys

from hero_sumo._cli import HelpFormatter
from hero_sumo.envs.render import check_video_path, record_episode, write_video


def main(argv=None) -> int:
    from hero_sumo.envs import parallel_env
    from hero_sumo.envs.policies import RandomPolicy, keep_lane_policy
    from hero_sumo.sim.scenario import ScenarioError
    from hero_sumo.task.controllers import RulePolicy

    p = argparse.ArgumentParser(prog="hero-sumo render", description=__doc__, formatter_class=HelpFormatter)
    p.add_argument("scenario", help="a .sumocfg, or a shipped scenario's name (e.g. merge)")
    p.add_argument("--policy", choices=["rule", "keep-lane", "random"], default="rule",
                   type=lambda s: "rule" if s == "scripted" else s,  # the name of earlier versions
                   help="rule: the rule policy on the scripted skills; keep-lane: never change lane; random: uniform "
                        "options (default: %(default)s)")
    p.add_argument("--out", default="episode.mp4", help=".mp4 or .gif (default: %(default)s)")
    p.add_argument("--seed", type=int, default=0, help="the episode's seed (default: %(default)s)")
    p.add_argument("--fps", type=int, default=0, help="frames per second (default: real time x4)")
    p.add_argument("--every", type=int, default=1, help="keep every n-th control step (default: %(default)s)")
    args = p.parse_args(argv)
    try:
        check_video_path(args.out)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    try:
        env = parallel_env(args.scenario, level="option", seed=args.seed, render_mode="rgb_array")
    except ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    policies = {"rule": RulePolicy(), "keep-lane": keep_lane_policy, "random": RandomPolicy(args.seed)}
    try:
        frames, episode = record_episode(env, policies[args.policy], args.seed, args.every)
    except ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    finally:
        env.close()
    fps = args.fps or max(1, round(4 / (env.dt * args.every)))
    out = write_video(frames, args.out, fps)
    print(f"{out}: {len(frames)} frames, episode {episode}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
