"""python benchmarks/rule_policy.py SCENARIO [--skills SKILLS.pt] [--episodes 100] [--env KEY=VALUE ...]
                                   [--rule KEY=VALUE ...] [--out F.json]

The scripted rule policy on a scenario's evaluation seeds (100,000+, the env options of a run on
it, and those of ``--env`` as ``train --env`` takes them, e.g. ``--env shuffle_starts=true`` for
the suite's series, which train with shuffled starts): with the learned skills of
``--skills``, or without it on the scripted skills (privileged lane geometry). The scripted
skills' row is the ceiling of what the rule policy can do there; the learned skills' row is the
one the comparisons report. ``--rule`` sets a field of ``RuleConfig`` (e.g. ``--rule
lane_change_speed_max=null``: the rule before 0.3.3, which planned each lane change's gap for 0.12
m/s alone). Prints one JSON line with the rates; ``--out`` also writes it.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scenario")
    p.add_argument("--skills", help="a skills.pt (default: the scripted skills)")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--env", action="append", default=[], metavar="KEY=VALUE", help="an env option, as train --env")
    p.add_argument("--rule", action="append", default=[], metavar="KEY=VALUE", help="a RuleConfig field")
    p.add_argument("--out", help="also write the JSON here")
    args = p.parse_args(argv)
    if args.skills and not Path(args.skills).is_file():
        print(f"error: {args.skills}: skills file not found", file=sys.stderr)
        return 2
    from hero_sumo.envs import env_config as make_env_config
    from hero_sumo.task.controllers import RuleConfig, rule_settings
    from hero_sumo.train import parse_assignments

    try:
        env_options = parse_assignments(args.env, "env")
        make_env_config(**env_options)
        rule_options = parse_assignments(args.rule, "rule")
        rule_cfg = RuleConfig(**rule_options)
    except (TypeError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2

    from hero_sumo.envs import parallel_env
    from hero_sumo.envs.policies import run_episodes
    from hero_sumo.learn.run.config import EVAL_SEED0, make_config
    from hero_sumo.learn.run.rollout import option_env
    from hero_sumo.learn.run.threads import one_thread
    from hero_sumo.learn.skills import load_skills
    from hero_sumo.task.controllers import RulePolicy

    one_thread()
    cfg = make_config(args.scenario)
    cfg.env = {**cfg.env, **env_options}
    if args.skills:
        env = option_env(args.scenario, load_skills(args.skills), cfg, seed=EVAL_SEED0)
    else:
        env = parallel_env(args.scenario, level="option", seed=EVAL_SEED0, **cfg.env)
    try:
        metrics, _ = run_episodes(env, RulePolicy(rule_cfg), range(EVAL_SEED0, EVAL_SEED0 + args.episodes))
    finally:
        env.close()
    rec = {"algo": "rule", "scenario": args.scenario, "skills": args.skills or "scripted", "episodes": args.episodes,
           "env": env_options, "rule": rule_settings(rule_cfg), **{k: v for k, v in metrics.items() if k.endswith("_rate")}}
    line = json.dumps(rec)
    print(line)
    if args.out:
        Path(args.out).write_text(json.dumps(rec, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
