"""python -m hero_sumo.train SCENARIO [--algo hero] [--preset smoke|default|paper] ...

Runs both stages (skills, then the high level), or stage 2 only when --skills is given."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .scenario import Scenario, ScenarioError


def build_parser() -> argparse.ArgumentParser:
    from .learn.config import ALGOS, PRESETS

    p = argparse.ArgumentParser(prog="python -m hero_sumo.train", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scenario", help="a SUMO .sumocfg (e.g. scenarios/merge.sumocfg)")
    p.add_argument("--algo", default="hero", choices=sorted(ALGOS))
    p.add_argument("--preset", default="default", choices=list(PRESETS),
                   help="smoke: under a minute, for tests; default: about 17 min on 2 cores; paper: 14,000 episodes as in the paper")
    p.add_argument("--episodes", type=int, help="stage-2 episodes (overrides the preset)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--run-dir", help="default: runs/<scenario>-<algo>-<preset>-s<seed>")
    p.add_argument("--skills", help="a skills.pt from an earlier run: skip stage 1")
    p.add_argument("--skills-scenario", help="scenario for stage 1 (default: skills.sumocfg beside SCENARIO)")
    p.add_argument("--warm-start", type=int, help="episodes of the rule policy that warm-start stage 2 (0: from scratch)")
    p.add_argument("--resume", action="store_true", help="continue the run in --run-dir from its last checkpoint")
    p.add_argument("--workers", type=int, default=1, help="rollout worker processes for stage 2 (each its own SUMO + Bullet)")
    p.add_argument("--ray", help="run the workers as Ray actors: auto, a cluster address, or local (needs .[ray])")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    from .learn.checkpoints import NonFiniteLoss
    from .learn.config import make_config
    from .learn.trainer import train

    try:
        Scenario.load(args.scenario)  # bad input fails here, before anything is written
        if args.skills_scenario:
            Scenario.load(args.skills_scenario)
        if args.skills and not Path(args.skills).is_file():
            raise FileNotFoundError(f"{args.skills}: skills file not found (it is a run's skills.pt)")
        overrides = {"algo": args.algo, "seed": args.seed, "workers": args.workers, "ray": args.ray}
        if args.episodes is not None:
            overrides["episodes"] = args.episodes
        if args.warm_start is not None:
            overrides["warm_start_episodes"] = args.warm_start
        if args.skills:
            overrides["skills_file"] = str(Path(args.skills).resolve())
        if args.skills_scenario:
            overrides["skills_scenario"] = args.skills_scenario
        cfg = make_config(args.scenario, args.preset, **overrides)
        run_dir = args.run_dir or f"runs/{Path(args.scenario).stem}-{args.algo}-{args.preset}-s{args.seed}"
        result = train(cfg, run_dir, resume=args.resume, progress=not args.no_progress)
    except ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except (FileNotFoundError, FileExistsError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except NonFiniteLoss as exc:
        print(f"error: {exc}; the run stopped, its last good checkpoint is kept in {run_dir}/checkpoints", file=sys.stderr)
        return 3
    keys = ["success_rate", "collision_rate", "mean_speed", "mean_episode_reward"]
    print(f"{run_dir}: " + ", ".join(f"{k}={result[k]:.3f}" for k in keys) + f" over {result['episodes']} episodes")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
