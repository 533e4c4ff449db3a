"""Evaluating a run directory: its checkpoints and the rule policy's reference row on the same skills
and evaluation seeds. Used by training (after stage 2), ``evaluate``, ``export``, the series and the
analysis scripts; none of them needs the training loop.
"""

from __future__ import annotations

import functools
from pathlib import Path

from hero_sumo import rundir
from hero_sumo.learn.checkpoints import atomic_save, checkpoint_file, safe_load
from hero_sumo.learn.run.config import EVAL_SEED0, TrainConfig, find_path, load_run_config, portable_path
from hero_sumo.learn.run.rollout import evaluate_policy, make_learner, option_env
from hero_sumo.learn.run.threads import beside
from hero_sumo.learn.skills import load_skills
from hero_sumo.rundir import RunDir


def _seeds(episodes: int) -> range:
    return range(EVAL_SEED0, EVAL_SEED0 + episodes)


def rule_row(scenario: str, skills_agent, cfg: TrainConfig, episodes: int, names: list[str] | None = None) -> dict:
    """The rule policy on ``skills_agent`` in ``scenario`` (the env of ``cfg``) over ``episodes`` of the
    evaluation seeds: the reference row every comparison reports beside the learners."""
    from hero_sumo.envs.policies import run_episodes
    from hero_sumo.task.controllers import RulePolicy, rule_settings

    env = option_env(scenario, skills_agent, cfg, seed=EVAL_SEED0, names=names)
    try:
        metrics, _ = run_episodes(env, RulePolicy(), _seeds(episodes))
    finally:
        env.close()
    return {"algo": "rule", "eval_seeds": [EVAL_SEED0, EVAL_SEED0 + episodes - 1], "rule": rule_settings(), **metrics}


def evaluate_rule_policy(run_dir, episodes: int = 100, scenario: str | None = None, cfg: TrainConfig | None = None,
                         skills_agent=None) -> dict:
    """:func:`rule_row` on a run's skills, its scenario (or ``scenario``) and its learners."""
    run_dir = Path(run_dir)
    cfg = cfg or load_run_config(run_dir)
    skills = skills_agent or load_skills(run_skills(run_dir, cfg))
    row = rule_row(scenario or cfg.scenario, skills, cfg, episodes, names=trained_agents(cfg, scenario))
    return {"algo": row.pop("algo"), "task": task_id(scenario or cfg.scenario),
            "scenario": portable_path(str(scenario or cfg.scenario), run_dir), **row}


def load_policy(run_dir, cfg: TrainConfig, skills_agent, checkpoint: str = "best", scenario: str | None = None,
                **env_extra):
    """A run's checkpoint in an option env on its scenario (or ``scenario``), the learners matched to
    the agents it was trained as: (env, learner, checkpoint file, checkpoint state). The caller
    closes the env."""
    ckpt = checkpoint_file(run_dir, checkpoint)
    state = safe_load(ckpt)
    check_algo(state, cfg, ckpt)
    env = option_env(scenario or cfg.scenario, skills_agent, cfg, seed=EVAL_SEED0, names=trained_agents(cfg, scenario),
                     **env_extra)
    try:
        learner = make_learner(cfg, env)
        learner.load_state_dict(state["learner"])
    except BaseException:
        env.close()
        raise
    return env, learner, ckpt, state


def check_algo(state: dict, cfg: TrainConfig, ckpt: Path) -> None:
    """A checkpoint is read only as the method that wrote it (a hero-noom checkpoint in a hero run
    would load, the networks having the same shapes, and be labelled hero)."""
    algo = state.get("algo")
    if algo is not None and algo != cfg.algo:
        raise ValueError(f"{ckpt}: a checkpoint of {algo}, where the run's config.json says {cfg.algo}; "
                         "it belongs to another run")


def evaluate_run(run_dir, episodes: int = 100, scenario: str | None = None, cfg: TrainConfig | None = None,
                 skills_agent=None, checkpoint: str = "best") -> dict:
    """Greedy evaluation of a run's best (else last) checkpoint on the fixed evaluation seeds."""
    run_dir = Path(run_dir)
    cfg = cfg or load_run_config(run_dir)
    skills_agent = skills_agent or load_skills(run_skills(run_dir, cfg))
    env, learner, ckpt, state = load_policy(run_dir, cfg, skills_agent, checkpoint, scenario)
    try:
        metrics, _ = evaluate_policy(env, learner, _seeds(episodes))
    finally:
        env.close()
    return {"algo": cfg.algo, "checkpoint": ckpt.name, "checkpoint_episode": state["episode"],
            "task": task_id(scenario or cfg.scenario), "scenario": portable_path(str(scenario or cfg.scenario), run_dir),
            "eval_seeds": [EVAL_SEED0, EVAL_SEED0 + episodes - 1], **metrics}


def evaluate_checkpoints(run_dir: Path, cfg: TrainConfig, skills_agent) -> tuple[dict, dict | None]:
    """``evaluate_run`` of best.pt and, with ``cfg.eval_last``, of last.pt. When both are of the same
    episode they hold the same weights (the last validation's snapshot and the checkpoint are taken
    after the same updates), and one evaluation serves both; otherwise last.pt is
    evaluated in a second process while this one evaluates best.pt, so the evaluation does not leave
    a core idle. Each evaluation is its own env on the fixed evaluation seeds, wherever it runs."""
    if not cfg.eval_last:
        return evaluate_run(run_dir, episodes=cfg.eval_episodes, cfg=cfg, skills_agent=skills_agent), None
    run = RunDir(run_dir)
    best_file = run.best if run.best.exists() else run.last
    last_state = safe_load(run.last)
    if safe_load(best_file)["episode"] == last_state["episode"]:
        best = evaluate_run(run_dir, episodes=cfg.eval_episodes, cfg=cfg, skills_agent=skills_agent)
        return best, {**best, "checkpoint": rundir.LAST, "checkpoint_episode": last_state["episode"]}
    return beside(functools.partial(evaluate_run, run_dir, episodes=cfg.eval_episodes, cfg=cfg, skills_agent=skills_agent),
                  functools.partial(evaluate_run, run_dir, cfg.eval_episodes, None, cfg, None, "last"))


def save_policy(learner, run_dir) -> Path:
    """checkpoints/policy.pt: the evaluated checkpoint's greedy policy alone (tens of KB, committed with
    a series so that every run can be evaluated again from a clone)."""
    run = RunDir(run_dir)
    best = checkpoint_file(run.path, "best")
    state = safe_load(best)
    learner.load_state_dict(state["learner"])
    return atomic_save({"algo": state["algo"], "episode": state["episode"], "best": state.get("best"), "from": best.name,
                        "learner": learner.policy_state()}, run.policy)


def task_id(scenario) -> str:
    """The versioned id of the task a scenario is (``merge-v1``)."""
    from hero_sumo.sim.scenario import load_scenario

    return load_scenario(scenario).task_id


def trained_agents(cfg: TrainConfig, instead: str | None = None) -> list[str]:
    """The agents a run's policy was trained as: its first scenario's learners. Where that scenario
    is no longer to be found and the run is evaluated on ``instead``, that one's learners (in order)."""
    from hero_sumo.sim.scenario import ScenarioError, load_scenario

    try:
        return list(load_scenario(cfg.scenario).learner_ids)
    except ScenarioError:
        if instead is None:
            raise
        return list(load_scenario(instead).learner_ids)


def run_skills(run_dir, cfg: TrainConfig) -> Path:
    """The skills a run used: its own copy (every run trained since runs became self-contained has
    one), else the file config.json names, found as ``find_path`` finds it (a committed series read
    from a clone at another path: results/merge/skills/set-0/skills.pt)."""
    run = RunDir(Path(run_dir).resolve())
    if run.skills.exists():
        return run.skills
    if not cfg.skills_file:
        raise FileNotFoundError(f"{run.skills}: the run has no skills file and its config.json names no skills_file")
    found = Path(find_path(cfg.skills_file, run.path))
    if found.is_file():
        return found
    raise FileNotFoundError(f"{cfg.skills_file}: the skills this run used (config.json skills_file) are not here and no "
                            f"file with its trailing path exists above {run.path}; copy them to {run.skills} "
                            "(or pass --skills)")
