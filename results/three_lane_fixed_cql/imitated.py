"""The imitated policy of a warm-started run on the 100 evaluation episodes: the run's warm start
replayed from its config.json (the rule policy's episodes, the actors' imitation, the critics'
fit), its 20-episode validation checked against the run's validation.csv (the same policy, or
this says not), then the greedy evaluation that eval.json reports for the learned checkpoints.

    python results/three_lane_fixed_cql/imitated.py RUN_DIR

Writes RUN_DIR/imitated.json.
"""

import csv
import json
import sys
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from hero_sumo.learn.run.config import EVAL_SEED0, load_run_config  # noqa: E402
from hero_sumo.learn.run.evaluation import run_skills, trained_agents  # noqa: E402
from hero_sumo.learn.run.rollout import evaluate_policy, make_learner, option_env  # noqa: E402
from hero_sumo.learn.run.threads import one_thread  # noqa: E402
from hero_sumo.learn.run.trainer import _warm_start  # noqa: E402
from hero_sumo.learn.skills import load_skills  # noqa: E402


class _Rows:
    """What _warm_start logs, kept here instead of the run's files."""

    def __init__(self):
        self.val = None

    def row(self, row):
        pass

    def val_row(self, row):
        self.val = row


def main() -> int:
    run_dir = Path(sys.argv[1])
    one_thread()
    cfg = load_run_config(run_dir)
    torch.manual_seed(cfg.seed)  # as train() does before stage 2
    skills = load_skills(run_skills(run_dir, cfg))
    env = option_env(None, skills, cfg, seed=cfg.seed)
    try:
        learner = make_learner(cfg, env)
        rows = _Rows()
        _warm_start(cfg, env, learner, skills, rows, 0.0)
    finally:
        env.close()
    with open(run_dir / "validation.csv") as fh:
        logged = next(r for r in csv.DictReader(fh) if r["stage"] == "warm_start")
    same = abs(float(logged["val_reward"]) - rows.val["val_reward"]) < 1e-3
    env = option_env(cfg.scenario, skills, cfg, seed=EVAL_SEED0, names=trained_agents(cfg))
    try:
        metrics, _ = evaluate_policy(env, learner, range(EVAL_SEED0, EVAL_SEED0 + 100))
    finally:
        env.close()
    out = {"validation_as_logged": same, "val_success": rows.val["val_success"],
           "eval_seeds": [EVAL_SEED0, EVAL_SEED0 + 99], **metrics}
    (run_dir / "imitated.json").write_text(json.dumps(out, indent=2) + "\n")
    print(run_dir, {k: out[k] for k in ("validation_as_logged", "val_success", "success_rate", "collision_rate", "mean_speed")})
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
