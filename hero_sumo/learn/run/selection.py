"""Checkpoint selection: the periodic greedy validations keep the few best checkpoints
(``checkpoints/candidates/``), and when training ends those and the last checkpoint are validated
again on ``cfg.select_episodes`` fresh episodes; the best there becomes ``best.pt``.

Why a second look: the periodic validation's ``cfg.val_episodes`` (20) episodes give a checkpoint's
success a standard error of about 0.1, and the highest of a run's 12-30 such scores is biased up
by its own noise: 20 episodes can rank a checkpoint that scores 0.56 on the 100 evaluation
episodes above one that scores 0.83. The candidates' second
scores come from seeds of their own (``SELECT_SEED0``), never the evaluation's, and are the only
scores the choice uses, so the chosen one's score is not inflated by the first round's luck.
"""

from __future__ import annotations

import functools
from pathlib import Path

from hero_sumo import rundir
from hero_sumo.learn.checkpoints import atomic_save, safe_load
from hero_sumo.learn.run.config import SELECT_SEED0, TrainConfig
from hero_sumo.learn.run.curriculum import last_scripted_episode
from hero_sumo.learn.run.rollout import evaluate_policy, make_learner, option_env
from hero_sumo.learn.run.runlog import validation_row
from hero_sumo.learn.run.threads import beside
from hero_sumo.rundir import RunDir, atomic_json


def first_candidate_episode(cfg: TrainConfig) -> int:
    """The first episode whose checkpoint may become best.pt. ``select_from="handover"``: the first
    after the curriculum's scripted partners, so that the chosen policy is one that every learner has
    trained in its role (otherwise the handover's own checkpoint, whose partners' networks have not
    yet learned, is often the best validated); ``"start"``: any."""
    return last_scripted_episode(cfg) + 1 if cfg.select_from == "handover" else 1


def checkpoint_score(val: dict) -> float:
    """What selection maximises: success, minus the failures (collisions and leaving the road alike:
    counting collisions alone, a policy driving off the road in 90% of the episodes could be chosen
    as best), the reward breaking ties."""
    return (val["success_rate"] - val["collision_rate"] - val.get("off_road_rate", 0.0)
            + 1e-3 * val["mean_episode_reward"])


class Candidates:
    """The ``keep`` best validated checkpoints of a run by their periodic validation score (the
    earlier first among equal scores, as the periodic ``best.pt`` is chosen: the first is that one),
    one file each in ``checkpoints/candidates/``."""

    def __init__(self, run_dir, keep: int):
        self.run, self.keep = RunDir(run_dir), int(keep)
        self.index: dict[int, float] = {}  # episode -> score
        folder = self.run.candidates
        for f in sorted(folder.glob("ep-*.pt")) if folder.is_dir() else []:
            state = safe_load(f)
            self.index[int(state["episode"])] = float(state["score"])

    def _file(self, episode: int) -> Path:
        return self.run.candidate(episode)

    def ranked(self) -> list[int]:
        return sorted(self.index, key=lambda e: (-self.index[e], e))

    def offer(self, episode: int, score: float, checkpoint: dict) -> None:
        if self.keep <= 0:
            return
        self.index[episode] = score
        if episode not in self.ranked()[: self.keep]:
            del self.index[episode]
            return
        atomic_save({**checkpoint, "score": score}, self._file(episode))
        for dropped in self.ranked()[self.keep:]:
            del self.index[dropped]
            rundir.remove(self._file(dropped))

    def retain(self, validated: set[int]) -> None:
        """On resume: forget the candidates of validations the resumed run will repeat."""
        for episode in [e for e in self.index if e not in validated]:
            del self.index[episode]
            rundir.remove(self._file(episode))

    def files(self) -> list[Path]:
        return [self._file(e) for e in self.ranked()]


def _validate_files(cfg: TrainConfig, skills_path: str, files: list[str]) -> list[dict]:
    """Greedy metrics of each checkpoint file on the selection seeds, one env for all of them."""
    from hero_sumo.learn.skills import load_skills

    env = option_env(None, load_skills(skills_path), cfg, seed=SELECT_SEED0)
    try:
        learner = make_learner(cfg, env)
        out = []
        for f in files:
            learner.load_state_dict(safe_load(f)["learner"])
            metrics, _ = evaluate_policy(env, learner, range(SELECT_SEED0, SELECT_SEED0 + cfg.select_episodes))
            out.append(metrics)
        return out
    finally:
        env.close()


def _validate_in_two(cfg: TrainConfig, skills_path: str, files: list[str]) -> list[dict]:
    """``_validate_files`` with the second half of the files in a second process where there is a
    core for it (the learner's processes have ended by now)."""
    if len(files) < 2 or cfg.select_episodes < 10:
        return _validate_files(cfg, skills_path, files)
    half = len(files) // 2
    first, second = beside(functools.partial(_validate_files, cfg, skills_path, files[:half]),
                           functools.partial(_validate_files, cfg, skills_path, files[half:]))
    return first + second


def select_best(run_dir: Path, cfg: TrainConfig, skills_path: Path, log=None) -> dict | None:
    """Validate the candidates and the last checkpoint again on ``cfg.select_episodes`` episodes
    (seeds ``SELECT_SEED0``+); write the best of them as ``best.pt`` and the record as
    ``selection.json``. Nothing to choose between (selection off, or one checkpoint): None."""
    run = RunDir(run_dir)
    ckpts = run.checkpoints
    if cfg.select_top <= 0 or cfg.select_episodes <= 0 or not run.last.exists():
        return None
    candidates = Candidates(run, cfg.select_top)
    files = candidates.files()
    last_episode = int(safe_load(run.last)["episode"])
    if last_episode not in candidates.index:
        files.append(run.last)
    if len(files) < 2:
        return None
    results = _validate_in_two(cfg, str(skills_path), [str(f) for f in files])
    states = [safe_load(f) for f in files]
    rows = [{"checkpoint": str(f.relative_to(ckpts)), "episode": int(state["episode"]), "val_score": state.get("score"),
             "score": checkpoint_score(metrics), **metrics} for f, state, metrics in zip(files, states, results, strict=True)]
    i = max(range(len(rows)), key=lambda k: (rows[k]["score"], rows[k]["episode"]))
    chosen = rows[i]
    atomic_save({"algo": states[i]["algo"], "episode": chosen["episode"], "best": chosen["score"],
                 "selected_from": chosen["checkpoint"], "learner": states[i]["learner"]}, run.best)
    record = {"episodes": cfg.select_episodes, "seeds": [SELECT_SEED0, SELECT_SEED0 + cfg.select_episodes - 1],
              "select_from": cfg.select_from, "first_candidate_episode": first_candidate_episode(cfg),
              "chosen_episode": chosen["episode"], "candidates": rows}
    atomic_json(record, run.selection)
    if log is not None:
        for r in rows:
            log.val_row(validation_row("select", r["episode"], r, r["score"], chosen["score"]))
    return record


__all__ = ["Candidates", "checkpoint_score", "first_candidate_episode", "select_best"]
