"""The equal tuning of every method: a coordinate search on tuning seeds that are never reported."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from hero_sumo.analysis.report import atomic_text
from hero_sumo.analysis.runs import ALGO_ORDER, tuning_family, tuning_name
from hero_sumo.analysis.tables import tuning_table
from hero_sumo.experiments import series

TUNING_SEED0 = 1000

# The same grid for every method (coordinate search): the learning rate(s) over LR_GRID with the
# method's knob at its default, then the knob's alternative at the best learning rate. The knob is
# the one its reference tunes. HERO's ablations take HERO's values. HERO's opponent-model lr (0.01,
# the paper's) is not tuned.
LR_GRID = [3e-4, 1e-3, 3e-3]
TUNING = {
    "hero": {"lr": ["actor_lr", "critic_lr"], "knob": ("entropy_coef", 0.3, 0.1)},
    "idqn": {"lr": ["lr"], "knob": ("eps_decay_fraction", 0.5, 0.25)},
    "coma": {"lr": ["lr"], "knob": ("td_lambda", 0.8, 0.95)},
    "maddpg": {"lr": ["lr"], "knob": ("gumbel_temperature", 1.0, 0.5)},
    "maac": {"lr": ["critic_lr", "pi_lr"], "knob": ("reward_scale", 100.0, 10.0)},
    "mappo": {"lr": ["lr"], "knob": ("entropy_coef", 0.01, 0.05)},
}


def tuning_score(run_dir: Path) -> float:
    """Mean greedy validation success over the second half of the run's validations (-inf for a
    run that did not finish)."""
    if not (run_dir / "eval.json").exists():
        return -float("inf")
    with open(run_dir / "validation.csv", newline="") as fh:
        vals = [float(r["val_success"]) for r in csv.DictReader(fh) if r["stage"] == "option"]
    return float(np.mean(vals[len(vals) // 2:])) if vals else float("nan")


def tune(scenario: str, out: Path, algos: list[str], parallel: int, episodes: int | None, tuning_seeds: int = 1,
         extra: list[str] | None = None) -> dict:
    """The coordinate search of ``TUNING`` for each method family, on skills set 0 and tuning seeds;
    writes OUT/tuning.json with the grid, every run's score and the chosen values."""
    skills_root = series.ensure_skills(scenario, out, 1, parallel, 0, extra)
    families = sorted({tuning_family(a) for a in algos}, key=ALGO_ORDER.index)
    root = out / "tuning"
    root.mkdir(parents=True, exist_ok=True)
    record = {"lr_grid": LR_GRID, "knobs": {f: dict(zip(("key", "default", "alternative"), TUNING[f]["knob"], strict=True))
                                            for f in families},
              "lr_keys": {f: TUNING[f]["lr"] for f in families}, "seeds": list(range(TUNING_SEED0, TUNING_SEED0 + tuning_seeds)),
              "score": "mean greedy validation success over the second half of a run's validations (validation seeds)",
              "skills": str(series.skills_file(skills_root, 0)), "runs": {}, "chosen": {}}

    def run_dir(fam, values, seed):
        return root / f"{tuning_name(fam, values)}-s{seed}"

    def jobs_for(fam, grid):
        jobs = []
        for values in grid:
            for seed in record["seeds"]:
                args = [scenario, "--algo", fam, "--seed", str(seed), "--skills", record["skills"], "--eval-episodes", "0",
                        *series._assign(values), *(extra or [])]
                if episodes is not None:
                    args += ["--episodes", str(episodes)]
                jobs.append((args, run_dir(fam, values, seed)))
        return jobs

    def score(fam, values):
        s = [tuning_score(run_dir(fam, values, seed)) for seed in record["seeds"]]
        record["runs"][tuning_name(fam, values)] = s
        return float(np.mean(s))

    lr_grid = {f: [{k: lr for k in TUNING[f]["lr"]} for lr in LR_GRID] for f in families}
    series._run_jobs([j for f in families for j in jobs_for(f, lr_grid[f])], parallel)  # phase 1: every family's lr
    best_lr = {f: max(lr_grid[f], key=lambda v, f=f: score(f, v)) for f in families}
    knob = {f: {**best_lr[f], TUNING[f]["knob"][0]: TUNING[f]["knob"][2]} for f in families}
    series._run_jobs([j for f in families for j in jobs_for(f, [knob[f]])], parallel)  # phase 2: the knob at that lr
    for f in families:
        base, alt = score(f, best_lr[f]), score(f, knob[f])
        record["chosen"][f] = knob[f] if alt > base else {**best_lr[f], TUNING[f]["knob"][0]: TUNING[f]["knob"][1]}
    atomic_text(out / "tuning.json", json.dumps(record, indent=2))
    atomic_text(out / "tuning.md", tuning_table(record) + "\n")
    return record
