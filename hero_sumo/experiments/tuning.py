"""The equal tuning of every method: a coordinate search on tuning seeds that are never reported."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from hero_sumo.analysis.runs import algo_order, tuning_family, tuning_name
from hero_sumo.analysis.tables import tuning_table
from hero_sumo.experiments import series
from hero_sumo.rundir import RunDir, atomic_text

TUNING_SEED0 = 1000

# The same grid for every method (coordinate search): the learning rate(s) over LR_GRID with the
# method's knob at its default, then the knob's alternative at the best learning rate. What each
# method tunes is its learner's ``tuning`` (hero_sumo.learn.registry.Tuning): the knob is the one
# its reference tunes. HERO's ablations and variants take HERO's values; HERO's opponent-model lr
# (0.01, the paper's) is not tuned.
LR_GRID = [3e-4, 1e-3, 3e-3]


def _tuning(family: str):
    from hero_sumo.learn.registry import spec

    found = spec(family).tuning
    if found is None:
        raise ValueError(f"{family} declares no tuning grid (its learner's ``tuning``); leave it out of --tune")
    return found


def tuning_score(run_dir: Path) -> float:
    """Mean greedy validation success over the second half of the run's validations (-inf for a
    run that did not finish)."""
    run = RunDir(run_dir)
    if not run.eval.exists():  # eval.json is written last: the run finished
        return -float("inf")
    with open(run.validation, newline="") as fh:
        vals = [float(r["val_success"]) for r in csv.DictReader(fh) if r["stage"] == "option"]
    return float(np.mean(vals[len(vals) // 2:])) if vals else float("nan")


def tune(scenario: str, out: Path, algos: list[str], parallel: int, episodes: int | None, tuning_seeds: int = 1,
         extra: list[str] | None = None) -> dict:
    """The coordinate search of ``TUNING`` for each method family, on skills set 0 and tuning seeds;
    writes OUT/tuning.json with the grid, every run's score and the chosen values."""
    skills_root = series.ensure_skills(scenario, out, 1, parallel, 0, extra)
    order = algo_order()
    families = sorted({tuning_family(a) for a in algos}, key=lambda f: order.index(f) if f in order else len(order))
    grids = {f: _tuning(f) for f in families}
    root = out / "tuning"
    root.mkdir(parents=True, exist_ok=True)
    record = {"lr_grid": LR_GRID, "knobs": {f: {"key": g.key, "default": g.default, "alternative": g.alternative}
                                            for f, g in grids.items()},
              "lr_keys": {f: list(g.lr) for f, g in grids.items()}, "seeds": list(range(TUNING_SEED0, TUNING_SEED0 + tuning_seeds)),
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

    lr_grid = {f: [{k: lr for k in grids[f].lr} for lr in LR_GRID] for f in families}
    series._run_jobs([j for f in families for j in jobs_for(f, lr_grid[f])], parallel)  # phase 1: every family's lr
    best_lr = {f: max(lr_grid[f], key=lambda v, f=f: score(f, v)) for f in families}
    knob = {f: {**best_lr[f], grids[f].key: grids[f].alternative} for f in families}
    series._run_jobs([j for f in families for j in jobs_for(f, [knob[f]])], parallel)  # phase 2: the knob at that lr
    for f in families:
        base, alt = score(f, best_lr[f]), score(f, knob[f])
        record["chosen"][f] = knob[f] if alt > base else {**best_lr[f], grids[f].key: grids[f].default}
    atomic_text(out / "tuning.json", json.dumps(record, indent=2))
    atomic_text(out / "tuning.md", tuning_table(record) + "\n")
    return record
