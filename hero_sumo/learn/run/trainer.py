"""The two-stage loop (paper §III, Fig. 2): skills first (SAC, single-robot scenario), then the
high level on the frozen skills, into a run directory (its layout: ``hero_sumo.rundir``), with
checkpoints and resume; the evaluation at the end is ``hero_sumo.learn.run.evaluation``'s.

Stage 2 runs its episodes in ``cfg.workers`` rollout processes that step while the learner updates
(workers.RolloutCollector), or with ``workers=0`` all in this process; episode e's environment
seed is ``episode_seed(cfg.seed, e)`` either way.
"""

from __future__ import annotations

import io
import math
import shutil
import time
from pathlib import Path

import torch

from hero_sumo import rundir
from hero_sumo.learn.checkpoints import NonFiniteLoss, atomic_save, check_finite, safe_load
from hero_sumo.learn.run.config import (
    EVAL_SEED0,
    PRESETS,
    SKILL_VAL_SEED0,
    VAL_SEED0,
    TrainConfig,
    config_to_json,
    episode_seed,
    load_run_config,
    make_config,
    portable_config,
    skills_scenario_for,
)
from hero_sumo.learn.run.curriculum import episode_plan
from hero_sumo.learn.run.evaluation import evaluate_checkpoints, save_policy
from hero_sumo.learn.run.rollout import evaluate_policy, make_learner, option_env, run_episode
from hero_sumo.learn.run.runlog import RunLog, plot_curves, truncate_rows, validation_row
from hero_sumo.learn.run.selection import Candidates, first_candidate_episode, select_best
from hero_sumo.learn.run.selection import checkpoint_score as _score
from hero_sumo.learn.run.threads import one_thread
from hero_sumo.learn.run.validation import InlineValidation, ValidationWorker
from hero_sumo.learn.run.workers import RayCollector, RolloutCollector, snapshot
from hero_sumo.learn.skills import evaluate_skills, load_skills, save_skills, train_skills
from hero_sumo.rundir import RunDir, atomic_json


def _close(*closables) -> None:
    for closable in closables:
        if closable is not None:
            closable.close()


def _prepare(cfg: TrainConfig, run: RunDir, resume: bool) -> TrainConfig:
    """The run's config: the saved one when resuming (a new ``episodes`` extends it), else ``cfg``,
    written to config.json."""
    if resume:
        if not run.has_config():
            raise FileNotFoundError(f"{run.path}: nothing to resume (no {rundir.CONFIG}); start the run without --resume")
        saved = load_run_config(run.path)
        if saved.algo != cfg.algo:
            raise ValueError(f"{run.config}: the run trains {saved.algo}; resume it with --algo {saved.algo} or "
                             "choose another --run-dir")
        saved.episodes = cfg.episodes
        return saved
    if run.is_started():
        raise FileExistsError(f"{run.path} already holds a run; pass --resume to continue it or choose another --run-dir")
    atomic_json(portable_config(config_to_json(cfg), run.path), run.config)
    return cfg


def _stage_one(cfg: TrainConfig, run_dir: Path, log: RunLog, progress: bool, t0: float) -> None:
    from tqdm import tqdm

    sc = skills_scenario_for(cfg)
    bar = tqdm(total=cfg.sac.demo_steps + cfg.sac.sac_steps, desc="stage 1 skills", unit="step", disable=not progress,
               dynamic_ncols=True)

    def validate(agent):
        r = evaluate_skills(sc, agent, episodes=max(2, cfg.sac.eval_episodes // 5), seed=SKILL_VAL_SEED0)
        return r["lane_change_success_rate"] - r["lane_keep_mean_abs_deviation"] / (r["lane_width"] / 4)

    def log_skill(row):
        if row.get("phase") == "select":  # the choice between the cloned and the final skills
            atomic_json({k: v for k, v in row.items() if k not in ("stage", "phase")}, RunDir(run_dir).skills_selection)
            return
        log.row({**row, "time_s": time.perf_counter() - t0})
        bar.set_postfix(dev=f"{row.get('mean_abs_deviation', 0):.3f}", lc=row.get("lane_change_success", 0))

    agent = train_skills(sc, cfg.sac, seed=cfg.seed, log=log_skill, progress=bar.update, validate=validate,
                         env_kw=cfg.skills_env)
    bar.close()
    skill_eval = evaluate_skills(sc, agent, episodes=cfg.sac.eval_episodes)
    save_skills(agent, RunDir(run_dir).skills, {"eval": skill_eval, "scenario": sc})
    atomic_json(skill_eval, RunDir(run_dir).skills_eval)


def train(cfg: TrainConfig, run_dir: str | Path, resume: bool = False, progress: bool = True,
          skills_only: bool = False, new: bool | None = None) -> dict:
    """Both stages (or stage 2 with ``cfg.skills_file``, or stage 1 alone with ``skills_only``);
    returns the evaluation metrics (of the skills with ``skills_only``). One process at a time
    trains a run directory: a second is refused (:class:`hero_sumo.rundir.RunLocked`). A start
    that fails before its first episode removes the folder if it is ``new``: made for this run
    (by default, if it does not exist yet)."""
    one_thread()
    run = RunDir(run_dir)
    new = not run.path.exists() if new is None else new
    try:
        with run.lock():
            try:
                return _train(cfg, run, resume, progress, skills_only)
            finally:
                shutil.rmtree(run.scratch, ignore_errors=True)  # under the lock: no other trainer uses it
    except rundir.RunLocked:
        raise  # the folder is another trainer's
    except BaseException:
        if new and not run.is_started():  # a start that failed before its first episode leaves nothing behind
            shutil.rmtree(run.path, ignore_errors=True)
        raise


def _train(cfg: TrainConfig, run: RunDir, resume: bool, progress: bool, skills_only: bool) -> dict:
    from tqdm import tqdm

    run_dir = run.path
    cfg = _prepare(cfg, run, resume)
    torch.manual_seed(cfg.seed)

    resume_state = safe_load(run.resume) if resume and run.resume.exists() else None
    if resume_state is not None and resume_state.get("learner_algo", cfg.algo) != cfg.algo:
        raise ValueError(f"{run.resume}: a checkpoint of {resume_state['learner_algo']}, where {run.config} says {cfg.algo}")
    skills_path = run.skills
    if cfg.skills_file and not skills_path.exists():  # a run directory carries the skills it used
        rundir.write_with_digest(skills_path, rundir.verified_bytes(cfg.skills_file))
    done = resume_state["episode"] if resume_state else 0
    validated = set(resume_state.get("validated", [])) if resume_state else set()
    keep_stage = {"skills": 10**9 if skills_path.exists() else 0, "option": done, "warm_start": 10**9 if done else 0}
    truncate_rows(run.metrics, lambda r: r["stage"] in keep_stage and int(r["episode"]) <= keep_stage[r["stage"]])
    truncate_rows(run.validation, lambda r: (r["stage"] == "warm_start" and done > 0)
                  or (r["stage"] == "option" and int(r["episode"]) in validated))
    log = RunLog(run_dir)
    t0 = time.perf_counter()
    timings = {}
    env = collector = validator = None
    try:
        # ---- stage 1: skills -------------------------------------------------------------------
        if not skills_path.exists():
            _stage_one(cfg, run_dir, log, progress, t0)
            timings["stage1_s"] = time.perf_counter() - t0
        if skills_only:
            result = {**run.read_json(rundir.SKILLS_EVAL), "timings": timings}
            atomic_json({"skills": skills_path.name, **result}, run.skills_eval)  # named within the run: it moves with it
            return {"skills": str(skills_path), **result}
        skills_agent = load_skills(skills_path)

        # ---- stage 2: the high level -----------------------------------------------------------
        t1 = time.perf_counter()
        env = option_env(None, skills_agent, cfg, seed=cfg.seed)
        learner = make_learner(cfg, env)
        best, in_flight, pending_val = -math.inf, None, []
        if resume_state is not None:
            learner.load_state_dict(resume_state["learner"])
            best = resume_state["best"]
            torch.set_rng_state(resume_state["torch_rng"])
            in_flight = resume_state.get("in_flight")
            pending_val = resume_state.get("pending_val", [])
        if cfg.workers > 0 or cfg.ray:
            validator = ValidationWorker(cfg, skills_path)
        else:
            validator = InlineValidation(option_env(None, skills_agent, cfg, seed=VAL_SEED0, sumo_backend="process"),
                                         learner, cfg)

        candidates = Candidates(run, cfg.select_top)
        candidates.retain(validated)
        first_candidate = first_candidate_episode(cfg)

        def take_validations(results):
            nonlocal best
            for ep, val, weights in results:
                score = _score(val)
                state = safe_load(io.BytesIO(weights))
                if ep >= first_candidate:  # validated and logged either way
                    candidates.offer(ep, score, _checkpoint(cfg, state, ep, score))
                    if score > best:
                        best = score
                        atomic_save(_checkpoint(cfg, state, ep, best), run.best)
                validated.add(ep)
                log.val_row(validation_row("option", ep, val, score, best, time_s=time.perf_counter() - t0))

        for ep, weights in pending_val:
            validator.submit(ep, weights)
        if done == 0 and cfg.warm_start_episodes:
            _warm_start(cfg, env, learner, skills_agent, log, t0)
        if cfg.workers > 0 or cfg.ray:
            n = max(cfg.workers, 1)
            collector = (RayCollector(cfg, skills_path, n, address=None if cfg.ray == "local" else cfg.ray) if cfg.ray
                         else RolloutCollector(cfg, skills_path, n))
            collector.start(learner, done + 1, in_flight)
        bar = tqdm(total=cfg.episodes, initial=done, desc=f"stage 2 {cfg.algo}", unit="ep", disable=not progress,
                   dynamic_ncols=True)
        recent: list[dict] = []
        for ep in range(done + 1, cfg.episodes + 1):
            plan = episode_plan(cfg, ep)
            if collector is not None:
                episode, losses = collector.next_episode(learner, ep)
            else:
                episode, losses = run_episode(env, learner, episode_seed(cfg.seed, ep), explore=True, train=True, plan=plan)
            check_finite(losses, f"{cfg.algo} update (episode {ep})")
            log.row({"stage": "option", "episode": ep, **episode, **losses, "explore_floor": plan.floor,
                     "scripted_partners": plan.scripted_share, "time_s": time.perf_counter() - t0})
            recent = (recent + [episode])[-20:]
            if ep % cfg.val_every == 0 or ep == cfg.episodes:
                validator.submit(ep, snapshot(learner))
            take_validations(validator.poll())
            bar.update(1)
            bar.set_postfix(succ=f"{sum(e['success'] for e in recent) / len(recent):.2f}",
                            coll=f"{sum(e['collision'] for e in recent) / len(recent):.2f}")
            if ep % cfg.checkpoint_every == 0 or ep == cfg.episodes:
                state = learner.state_dict(with_buffers=False)
                atomic_save(_checkpoint(cfg, state, ep, best), run.last)
                atomic_save({"learner": learner.state_dict(with_buffers=True), "episode": ep, "best": best,
                             "torch_rng": torch.get_rng_state(), "validated": sorted(validated),
                             "in_flight": collector.in_flight() if collector is not None else None,
                             "pending_val": sorted(validator.pending.items())}, run.resume)
        take_validations(validator.drain())
        bar.close()
        timings["stage2_s"] = time.perf_counter() - t1
        _close(collector, validator, env)  # their cores are selection's now
        env = collector = validator = None
        if cfg.eval_episodes:  # a tuning run (no evaluation) is scored by its validations alone
            t2 = time.perf_counter()
            if select_best(run_dir, cfg, skills_path, log) is not None:
                timings["select_s"] = time.perf_counter() - t2
    finally:
        _close(collector, validator, env)
        log.close()

    # ---- evaluation -----------------------------------------------------------------------
    if cfg.eval_episodes == 0:  # a tuning run: its validations are what counts
        result = {"algo": cfg.algo, "episodes": 0, "timings": timings}
        atomic_json(result, run.eval)
        return result
    result, last = evaluate_checkpoints(run_dir, cfg, skills_agent)
    result["timings"] = timings
    save_policy(learner, run_dir)
    if last is not None:  # the last checkpoint too: a comparison reports both
        atomic_json(last, run.eval_last)
    atomic_json(result, run.eval)  # last: its presence marks the run complete
    plot_curves(run_dir)
    return result


def _warm_start(cfg: TrainConfig, env, learner, skills_agent, log: RunLog, t0: float) -> None:
    """Episodes of the rule policy (their transitions in the replay, the critics updated on them but
    not the actors), the actors fitted to its choices, then the critics fitted to the imitated
    actors (``warm_start_critic_updates``), and a validation of the imitated policy for the record
    (validation.csv, stage warm_start). It is not a checkpoint candidate: best.pt is chosen among
    the learner's own policies after RL, never the imitation of the teacher."""
    from hero_sumo.task.controllers import RulePolicy

    teacher = RulePolicy()
    learner.critic_only = True
    try:
        for w in range(cfg.warm_start_episodes):
            episode, _ = run_episode(env, learner, episode_seed(cfg.seed, w, stream=1), explore=False, train=True,
                                     teacher=teacher)
            log.row({"stage": "warm_start", "episode": w + 1, **episode, "time_s": time.perf_counter() - t0})
    finally:
        learner.critic_only = False
    check_finite({"imitation": learner.imitate(cfg.warm_start_updates)}, "warm start")
    check_finite({"critic": learner.fit_critic(cfg.warm_start_critic_updates)}, "warm start")
    learner.episodes = 0  # the run's schedules (ε, the teacher term's fade) count RL episodes
    val_env = option_env(None, skills_agent, cfg, seed=VAL_SEED0, sumo_backend="process")
    try:
        val, _ = evaluate_policy(val_env, learner, range(VAL_SEED0, VAL_SEED0 + cfg.val_episodes))
    finally:
        val_env.close()
    log.val_row({"stage": "warm_start", "episode": cfg.warm_start_episodes, "val_success": val["success_rate"],
                 "val_collision": val["collision_rate"], "val_off_road": val["off_road_rate"],
                 "val_reward": val["mean_episode_reward"], "score": _score(val), "best": float("nan"),
                 "time_s": time.perf_counter() - t0})


def _checkpoint(cfg: TrainConfig, learner_state: dict, episode: int, best: float) -> dict:
    return {"algo": cfg.algo, "episode": episode, "best": best, "learner": learner_state}



__all__ = ["EVAL_SEED0", "PRESETS", "NonFiniteLoss", "TrainConfig", "make_config", "plot_curves", "train"]
