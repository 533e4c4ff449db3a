"""python -m hero_sumo.evaluate RUN_DIR [--episodes N] [--scenario S] [--video out.mp4]

Greedy evaluation of a run's best (or ``--checkpoint last``, or any of its checkpoint files)
checkpoint on fixed evaluation seeds; prints the paper's metrics and writes eval.json
(eval_last.json for the last checkpoint, eval_<file>.json for a file;
eval_<scenario>.json, eval_last_<scenario>.json when evaluated on another scenario). An evaluation
over another number of episodes than the file already holds goes to eval_<N>ep.json (and so on)
instead, so a quick look never replaces the run's 100-episode evaluation; ``--episodes 0 --video``
only records the video."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from hero_sumo._cli import HelpFormatter
from hero_sumo.rundir import atomic_json, eval_name
from hero_sumo.sim.scenario import Scenario, ScenarioError


def format_table(rows: dict[str, dict]) -> str:
    head = "| policy | episodes | success rate | collision rate | off-road rate | mean speed (m/s) | mean episode reward |"
    lines = [head, "|---|---|---|---|---|---|---|"]
    for name, m in rows.items():
        lines.append(f"| {name} | {m['episodes']} | {m['success_rate']:.3f} | {m['collision_rate']:.3f} | "
                     f"{m.get('off_road_rate', 0.0):.3f} | {m['mean_speed']:.4f} | {m['mean_episode_reward']:.2f} |")
    return "\n".join(lines)


def _write_result(run_dir: Path, result: dict, args) -> Path:
    """eval.json (or its variant) atomically; an existing file over another number of episodes
    is kept and the result goes to <name>_<N>ep.json."""
    name = eval_name(args.checkpoint, args.scenario)
    path = run_dir / name
    if path.exists():
        prev = json.loads(path.read_text())
        if prev.get("episodes") not in (None, result["episodes"]):
            path = run_dir / eval_name(args.checkpoint, args.scenario, result["episodes"])
            print(f"{run_dir / name} holds {prev['episodes']} episodes and is kept", file=sys.stderr)
        elif "timings" in prev:
            result["timings"] = prev["timings"]  # the training's wall times stay with the run
    atomic_json(result, path)
    print(f"written: {path}")
    return path


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="hero-sumo evaluate", description=__doc__, formatter_class=HelpFormatter)
    p.add_argument("run_dir", help="a run directory (config.json, checkpoints/)")
    p.add_argument("--episodes", type=int, default=100, help="evaluation episodes (0: none, with --video: only the video)")
    p.add_argument("--scenario", help="evaluate on another scenario than the one trained on")
    p.add_argument("--checkpoint", default="best",
                   help="best, last, or a checkpoint file of the run (e.g. checkpoints/candidates/ep-001250.pt, one "
                        "the final selection considered: eval_ep-001250.json)")
    p.add_argument("--video", help="also write one greedy episode as .mp4 or .gif")
    p.add_argument("--rule", action="store_true", help="also evaluate the rule policy on the run's skills (eval_rule.json)")
    p.add_argument("--skills", help="the skills.pt to use where the run directory's own cannot be found (a copied run)")
    args = p.parse_args(argv)
    from hero_sumo.envs.render import check_video_path
    from hero_sumo.learn.checkpoints import CorruptCheckpoint, checkpoint_file, safe_load
    from hero_sumo.learn.run.config import EVAL_SEED0, load_run_config
    from hero_sumo.learn.run.evaluation import evaluate_run, load_policy, run_skills, trained_agents
    from hero_sumo.learn.run.threads import one_thread
    from hero_sumo.learn.skills import load_skills

    one_thread()

    run_dir = Path(args.run_dir)
    if args.episodes < 0 or (args.episodes == 0 and not args.video):
        print("error: --episodes must be >= 1 (or 0 with --video: only the video)", file=sys.stderr)
        return 2
    try:  # everything a user can get wrong, before anything runs or is written
        if args.video:
            check_video_path(args.video)
        cfg = load_run_config(run_dir)
        if args.skills:
            if not Path(args.skills).is_file():
                raise FileNotFoundError(f"{args.skills}: skills file not found (it is a run's skills.pt)")
            cfg.skills_file = str(Path(args.skills).resolve())
        if args.scenario:
            Scenario.load(args.scenario)
        trained_agents(cfg, args.scenario)  # the training scenario, or the one evaluated on
        skills = load_skills(run_skills(run_dir, cfg) if not args.skills else cfg.skills_file)
        safe_load(checkpoint_file(run_dir, args.checkpoint))  # found and readable, before anything runs
        result = (evaluate_run(run_dir, episodes=args.episodes, scenario=args.scenario, checkpoint=args.checkpoint,
                               cfg=cfg, skills_agent=skills) if args.episodes else None)
    except (ScenarioError, FileNotFoundError, CorruptCheckpoint, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if result is not None:
        _write_result(run_dir, result, args)
    rows = {f"{result['algo']} ({result['checkpoint']})": result} if result is not None else {}
    if args.rule and result is not None:
        from hero_sumo.learn.run.evaluation import evaluate_rule_policy

        rule = evaluate_rule_policy(run_dir, episodes=args.episodes, scenario=args.scenario, cfg=cfg, skills_agent=skills)
        atomic_json(rule, run_dir / eval_name("rule", args.scenario))
        rows["rule policy (same skills)"] = rule
    if rows:
        print(format_table(rows))
    if args.video:
        from hero_sumo.envs.render import record_episode, write_video

        env, learner, _, _ = load_policy(run_dir, cfg, skills, args.checkpoint, args.scenario, render_mode="rgb_array")

        inner = getattr(env, "back", {})  # the env's own ids, when its learners were renamed to the policy's

        def policy(e):
            obs = e.unwrapped._obs_cache
            deciding = [a for a in e.agents if e.unwrapped.needs_decision(inner.get(a, a))]
            return learner.act({a: learner.featurize(obs[inner.get(a, a)]) for a in deciding}, deciding, explore=False)

        frames, episode = record_episode(env, policy, EVAL_SEED0)
        env.close()
        out = write_video(frames, args.video, fps=max(1, round(4 / env.dt)))
        print(f"video: {out} ({len(frames)} frames, success={episode['success']}, collision={episode['collision']}, "
              f"off_road={episode['off_road']})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
