"""Whose policy fails: a run's greedy policy for every robot, against the same policy for the
merger with the rule policy driving the partners (the curriculum's first stage, greedy); and, in
episodes the rule policy drives alone, how often the merger's greedy policy would choose the
rule's option at the rule's states (a confusion matrix by option).

    python results/three_lane_handover/roles.py RUN_DIR [--episodes 40] [--checkpoint best]

Prints one row per setting (success, collision, off road) on the evaluation seeds (100,000+) and
the matrix, and writes RUN_DIR/roles.json.
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from hero_sumo.learn.run.config import EVAL_SEED0, load_run_config  # noqa: E402
from hero_sumo.learn.run.curriculum import EpisodePlan  # noqa: E402
from hero_sumo.learn.run.evaluation import load_policy, run_skills  # noqa: E402
from hero_sumo.learn.run.rollout import run_episode  # noqa: E402
from hero_sumo.learn.run.threads import one_thread  # noqa: E402
from hero_sumo.learn.skills import load_skills  # noqa: E402
from hero_sumo.task.controllers import RulePolicy  # noqa: E402
from hero_sumo.task.options import N_OPTIONS, Option  # noqa: E402
from hero_sumo.task.rewards import aggregate  # noqa: E402

OPTION_NAMES = [o.name.lower() for o in Option]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run_dir")
    p.add_argument("--episodes", type=int, default=40)
    p.add_argument("--checkpoint", default="best")
    args = p.parse_args()
    one_thread()
    run_dir = Path(args.run_dir)
    cfg = load_run_config(run_dir)
    env, learner, _, state = load_policy(run_dir, cfg, load_skills(run_skills(run_dir, cfg)), args.checkpoint)
    seeds = range(EVAL_SEED0, EVAL_SEED0 + args.episodes)
    out = {"checkpoint": args.checkpoint, "checkpoint_episode": state.get("episode"), "episodes": args.episodes}
    try:
        for name, plan in (("learned", EpisodePlan()), ("merger learned, partners rule", EpisodePlan(scripted_share=1.0))):
            eps = [run_episode(env, learner, s, explore=False, train=False, plan=plan)[0] for s in seeds]
            m = aggregate(eps)
            out[name] = {k: m[k] for k in ("success_rate", "collision_rate", "off_road_rate")}
            print(f"{name:32s} success {m['success_rate']:.2f}  collision {m['collision_rate']:.2f}  "
                  f"off road {m['off_road_rate']:.2f}", flush=True)
        rule, confusion = RulePolicy(), np.zeros((N_OPTIONS, N_OPTIONS), int)  # rows: the rule's, columns: the merger's
        for s in seeds:
            obs, infos = env.reset(seed=s)
            while env.agents:
                deciding = [a for a in env.agents if infos[a]["needs_decision"]]
                actions = {a: int(o) for a, o in env.outer_names(rule(env)).items() if a in deciding}
                for a in deciding:
                    if infos[a]["merger"]:
                        mine = learner.act({a: learner.featurize(obs[a])}, [a], explore=False)[a]
                        confusion[actions[a], mine] += 1
                obs, _, _, _, infos = env.step(actions)
        out["merger_confusion_rule_rows"] = confusion.tolist()
        print("the merger's decisions in the rule policy's episodes (rows: the rule's option, columns: the learner's):")
        for i, name in enumerate(OPTION_NAMES):
            print(f"  {name:12s} " + " ".join(f"{c:5d}" for c in confusion[i]))
    finally:
        env.close()
    (run_dir / "roles.json").write_text(json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
