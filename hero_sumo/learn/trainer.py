"""The two-stage loop (paper §III, Fig. 2): skills first (SAC, single-robot scenario), then the
high level on the frozen skills. Run directories, metrics, checkpoints, resume, evaluation.

A run directory holds:
  config.json     the whole configuration
  metrics.csv     one row per episode (stage, episode, reward, collision, success, mean_speed, losses, ...)
  tb/             TensorBoard events
  skills.pt       the stage-1 skills (small)
  checkpoints/    last.pt and best.pt (small: networks and counters), resume.pt (+ replay buffers)
  eval.json       greedy evaluation on fixed evaluation seeds
  curves.png      learning curves
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from ..rewards import aggregate
from .checkpoints import NonFiniteLoss, atomic_save, check_finite, safe_load
from .coma import COMA, COMAConfig
from .hero import Hero, HeroConfig, SMDPAccumulator, obs_dim_of, onehots
from .idqn import IDQN, IDQNConfig
from .maac import MAAC, MAACConfig
from .maddpg import MADDPG, MADDPGConfig
from .sac import LearnedSkills, SACConfig, evaluate_skills, load_skills, save_skills, train_skills

ALGOS = {"hero": (Hero, HeroConfig, {}), "hero-noom": (Hero, HeroConfig, {"opponent_model": False}),
         "idqn": (IDQN, IDQNConfig, {}), "coma": (COMA, COMAConfig, {}), "maddpg": (MADDPG, MADDPGConfig, {}),
         "maac": (MAAC, MAACConfig, {})}
VAL_SEED0 = 50_000  # validation episodes (checkpoint selection)
EVAL_SEED0 = 100_000  # evaluation episodes (eval.json): never used for training or selection
SKILL_VAL_SEED0 = 20_000
METRIC_FIELDS = ["stage", "episode", "reward", "collision", "success", "mean_speed", "length", "time_s", "worker_failed",
                 "critic_loss", "actor_loss", "opp_loss", "opp_acc", "policy_entropy", "bc_loss", "alpha",
                 "mean_abs_deviation", "lane_change_success", "lane_change_fail", "val_success", "val_collision"]


@dataclass
class TrainConfig:
    scenario: str
    algo: str = "hero"
    preset: str = "default"
    seed: int = 0
    episodes: int = 600  # stage-2 episodes
    skills_scenario: str | None = None  # None: skills.sumocfg beside the scenario, else the scenario
    skills_file: str | None = None  # given: stage 1 is skipped
    eval_episodes: int = 100
    val_every: int = 50
    val_episodes: int = 20
    checkpoint_every: int = 25
    warm_start_episodes: int = 0  # episodes of the rule policy that warm-start stage 2 (0: from scratch)
    warm_start_updates: int = 500  # cross-entropy updates of the actors on them
    workers: int = 1  # rollout worker processes for stage 2 (1: in the main process)
    ray: str | None = None  # run the workers as Ray actors: "auto", an address, or "local"
    env: dict = field(default_factory=lambda: {"camera_size": 32})  # the skills' input size: 4x cheaper renders
    sac: SACConfig = field(default_factory=SACConfig)
    learner: dict = field(default_factory=dict)  # overrides of the algorithm's config dataclass


PRESETS = {
    # a few minutes end to end, for tests
    "smoke": dict(episodes=4, eval_episodes=3, val_every=2, val_episodes=2, checkpoint_every=2, warm_start_episodes=1,
                  warm_start_updates=20,
                  sac=dict(demo_steps=300, bc_updates=60, sac_steps=100, eval_episodes=2, episode_time=8.0),
                  learner=dict(learning_starts=8, batch_size=32, batch_episodes=1)),
    # within about 45 minutes on 2 cores; stage 2 alone within about 10 minutes
    "default": dict(),
    # the paper's budget (Table I: 14,000 episodes)
    "paper": dict(episodes=14_000, val_every=500, checkpoint_every=250, sac=dict(sac_steps=30_000)),
}


def make_config(scenario: str, preset: str = "default", **overrides) -> TrainConfig:
    if preset not in PRESETS:
        raise ValueError(f"preset must be one of {sorted(PRESETS)}, got {preset!r}")
    p = {**PRESETS[preset]}
    sac = SACConfig(**{**p.pop("sac", {}), **overrides.pop("sac", {})})
    learner = {**p.pop("learner", {}), **overrides.pop("learner", {})}
    return TrainConfig(scenario=scenario, preset=preset, sac=sac, learner=learner, **{**p, **overrides})


def learner_config(cfg: TrainConfig):
    """The algorithm's config dataclass with the run's overrides (keys it does not have are ignored:
    presets are shared by all algorithms)."""
    _, cfg_cls, fixed = ALGOS[cfg.algo]
    names = {f.name for f in dataclasses.fields(cfg_cls)}
    return cfg_cls(**{k: v for k, v in {**fixed, **cfg.learner}.items() if k in names})


def config_to_json(cfg: TrainConfig) -> dict:
    d = dataclasses.asdict(cfg)
    d["learner_resolved"] = dataclasses.asdict(learner_config(cfg))
    return d


def config_from_json(d: dict) -> TrainConfig:
    d = {k: v for k, v in d.items() if k != "learner_resolved"}
    d["sac"] = SACConfig(**d["sac"])
    return TrainConfig(**d)


def skills_scenario_for(cfg: TrainConfig) -> str:
    if cfg.skills_scenario:
        return cfg.skills_scenario
    beside = Path(cfg.scenario).with_name("skills.sumocfg")
    return str(beside) if beside.exists() else cfg.scenario


# ------------------------------------------------------------------------------------------------
# option-level rollouts, shared by every high-level learner


def run_episode(env, learner, seed: int | None, explore: bool, train: bool, teacher=None) -> tuple[dict, dict]:
    """One option-level episode. SMDP transitions go to ``learner.store`` when an agent's option
    ends; the others' options seen at each decision go to ``learner.store_opponents``. With a
    ``teacher(env) -> {agent: option}`` the teacher acts and its choices go to ``learner.store_demo``."""
    obs, infos = env.reset(seed=seed)
    agents = list(env.possible_agents)
    m = len(agents) - 1
    gamma = learner.cfg.gamma
    acc = {a: SMDPAccumulator(gamma) for a in agents}
    flat = {a: learner.featurize(obs[a]) for a in agents}
    running = {a: -1 for a in agents}
    losses: dict[str, list[float]] = {}
    while env.agents:
        deciding = [a for a in env.agents if infos[a]["needs_decision"]]
        if teacher is not None:
            actions = {a: int(o) for a, o in teacher(env).items() if a in deciding}
            for a in deciding:
                learner.store_demo(a, flat[a], actions[a])
        else:
            actions = learner.act(flat, deciding, explore)
        running.update(actions)
        all_obs = np.concatenate([flat[b] for b in agents])  # centralised learners' state: everyone's latest view
        joint = np.array([running[b] for b in agents], np.int64)
        for a in deciding:
            others = [running[b] for b in agents if b != a]
            acc[a].begin(flat[a], actions[a], onehots(others, m), {"all_obs": all_obs, "joint": joint})
            if train:
                learner.store_opponents(a, flat[a], np.array(others, np.int64))
        obs, rew, term, trunc, infos = env.step(actions)
        ended = not env.agents
        terminated = any(term.values())
        for a in agents:
            acc[a].add(rew[a])
            flat[a] = learner.featurize(obs[a])
        all_next = {"all_next_obs": np.concatenate([flat[b] for b in agents])}
        for a in agents:
            if ended or infos[a]["needs_decision"]:
                tr = acc[a].close(flat[a], terminated, all_next)
                if train:
                    learner.store(a, tr)
        if train:
            if ended and hasattr(learner, "end_episode"):
                learner.end_episode()
            for k, v in learner.update().items():
                losses.setdefault(k, []).append(v)
    episode = next(iter(infos.values()))["episode"]
    return episode, {k: float(np.mean(v)) for k, v in losses.items()}


def evaluate_policy(env, learner, seeds) -> tuple[dict, list[dict]]:
    episodes = [run_episode(env, learner, int(s), explore=False, train=False)[0] for s in seeds]
    return aggregate(episodes), episodes


def make_learner(cfg: TrainConfig, env):
    algo_cls = ALGOS[cfg.algo][0]
    lcfg = learner_config(cfg)
    obs_dim = obs_dim_of(env.observation_space(env.possible_agents[0]), lcfg.lidar_sectors)
    return algo_cls(env.possible_agents, obs_dim, lcfg, seed=cfg.seed)


def option_env(scenario, skills_agent, cfg: TrainConfig, seed: int, **extra):
    from ..env import parallel_env

    return parallel_env(scenario, level="option", seed=seed, skills=LearnedSkills(skills_agent), **{**cfg.env, **extra})


# ------------------------------------------------------------------------------------------------
# the run directory


class RunLog:
    """metrics.csv (append-only, flushed per row) and TensorBoard."""

    def __init__(self, run_dir: Path):
        self.path = run_dir / "metrics.csv"
        new = not self.path.exists()
        self.fh = open(self.path, "a", newline="")
        self.writer = csv.DictWriter(self.fh, fieldnames=METRIC_FIELDS, extrasaction="ignore")
        if new:
            self.writer.writeheader()
        from torch.utils.tensorboard import SummaryWriter

        self.tb = SummaryWriter(str(run_dir / "tb"))

    def row(self, row: dict) -> None:
        self.writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})
        self.fh.flush()
        step = row.get("episode", 0)
        for k, v in row.items():
            if isinstance(v, (int, float, bool)) and k not in ("episode",):
                self.tb.add_scalar(f"{row.get('stage', 'train')}/{k}", float(v), step)

    def close(self):
        self.fh.close()
        self.tb.close()


def truncate_metrics(path: Path, keep: dict[str, int]) -> None:
    """Drop rows written after the last checkpoint, so a resumed run has no duplicates."""
    if not path.exists():
        return
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    kept = [r for r in rows if r["stage"] in keep and int(r["episode"]) <= keep[r["stage"]]]
    tmp = path.with_suffix(".csv.tmp")
    with open(tmp, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=METRIC_FIELDS)
        w.writeheader()
        w.writerows(kept)
    os.replace(tmp, path)


def train(cfg: TrainConfig, run_dir: str | Path, resume: bool = False, progress: bool = True) -> dict:
    """Both stages (or stage 2 with ``cfg.skills_file``); returns the evaluation metrics."""
    from tqdm import tqdm

    torch.set_num_threads(1)
    run_dir = Path(run_dir)
    ckpt_dir = run_dir / "checkpoints"
    run_dir.mkdir(parents=True, exist_ok=True)
    if resume:
        if not (run_dir / "config.json").exists():
            raise FileNotFoundError(f"{run_dir}: nothing to resume (no config.json); start the run without --resume")
        saved = config_from_json(json.loads((run_dir / "config.json").read_text()))
        saved.episodes = cfg.episodes if cfg.episodes != saved.episodes else saved.episodes
        cfg = saved
    else:
        if (run_dir / "metrics.csv").exists():
            raise FileExistsError(f"{run_dir} already holds a run; pass --resume to continue it or choose another --run-dir")
        tmp = run_dir / "config.json.tmp"
        tmp.write_text(json.dumps(config_to_json(cfg), indent=2))
        os.replace(tmp, run_dir / "config.json")
    torch.manual_seed(cfg.seed)

    resume_state = safe_load(ckpt_dir / "resume.pt") if resume and (ckpt_dir / "resume.pt").exists() else None
    skills_path = run_dir / "skills.pt"
    if cfg.skills_file and not skills_path.exists():  # a run directory carries the skills it used
        import shutil

        shutil.copyfile(cfg.skills_file, skills_path.with_suffix(".pt.tmp"))
        os.replace(skills_path.with_suffix(".pt.tmp"), skills_path)
    done2 = resume_state["episode"] if resume_state else 0
    keep = {"skills": 10**9 if skills_path.exists() else 0, "option": done2, "warm_start": 10**9 if done2 else 0}
    truncate_metrics(run_dir / "metrics.csv", keep)
    log = RunLog(run_dir)
    t0 = time.perf_counter()
    timings = {}
    try:
        # ---- stage 1: skills -------------------------------------------------------------------
        if not skills_path.exists():
            sc = skills_scenario_for(cfg)
            total = cfg.sac.demo_steps + cfg.sac.sac_steps
            bar = tqdm(total=total, desc="stage 1 skills", unit="step", disable=not progress, dynamic_ncols=True)

            def validate(agent):
                r = evaluate_skills(sc, agent, episodes=max(2, cfg.sac.eval_episodes // 5), seed=SKILL_VAL_SEED0)
                return r["lane_change_success_rate"] - r["lane_keep_mean_abs_deviation"] / (r["lane_width"] / 4)

            def log_skill(row):
                log.row({**row, "time_s": time.perf_counter() - t0})
                bar.set_postfix(dev=f"{row.get('mean_abs_deviation', 0):.3f}", lc=row.get("lane_change_success", 0))

            agent = train_skills(sc, cfg.sac, seed=cfg.seed, log=log_skill, progress=bar.update, validate=validate)
            bar.close()
            skill_eval = evaluate_skills(sc, agent, episodes=cfg.sac.eval_episodes)
            save_skills(agent, skills_path, {"eval": skill_eval, "scenario": sc})
            (run_dir / "skills_eval.json").write_text(json.dumps(skill_eval, indent=2))
            timings["stage1_s"] = time.perf_counter() - t0
        skills_agent = load_skills(skills_path)

        # ---- stage 2: the high level -----------------------------------------------------------
        t1 = time.perf_counter()
        env = option_env(cfg.scenario, skills_agent, cfg, seed=cfg.seed)
        learner = make_learner(cfg, env)
        start, best = 0, -math.inf
        rng = np.random.default_rng(cfg.seed)
        if resume_state is not None:
            learner.load_state_dict(resume_state["learner"])
            start, best = resume_state["episode"], resume_state["best"]
            rng.bit_generator.state = resume_state["rng"]
            torch.set_rng_state(resume_state["torch_rng"])
        val_env = None
        if start == 0 and cfg.warm_start_episodes:
            from ..controllers import RulePolicy

            teacher = RulePolicy()
            for w in range(cfg.warm_start_episodes):
                episode, _ = run_episode(env, learner, int(rng.integers(2**31 - 1)), explore=False, train=True, teacher=teacher)
                log.row({"stage": "warm_start", "episode": w + 1, **episode, "time_s": time.perf_counter() - t0})
            imitation = learner.imitate(cfg.warm_start_updates)
            check_finite({"imitation": imitation}, "warm start")
            val_env = option_env(cfg.scenario, skills_agent, cfg, seed=VAL_SEED0, sumo_backend="process")
            val, _ = evaluate_policy(val_env, learner, range(VAL_SEED0, VAL_SEED0 + cfg.val_episodes))
            best = val["success_rate"] - val["collision_rate"] + 1e-3 * val["mean_episode_reward"]
            atomic_save(_checkpoint(cfg, learner, 0, best), ckpt_dir / "best.pt")
            log.row({"stage": "warm_start", "episode": cfg.warm_start_episodes + 1, "val_success": val["success_rate"],
                     "val_collision": val["collision_rate"], "time_s": time.perf_counter() - t0})
        collector = None
        if cfg.workers > 1 or cfg.ray:
            from .workers import ParallelCollector, RayCollector

            if cfg.ray:
                collector = RayCollector(cfg, skills_path, max(cfg.workers, 1), seed=cfg.seed + start,
                                         address=None if cfg.ray == "local" else cfg.ray)
            else:
                collector = ParallelCollector(cfg, skills_path, cfg.workers, seed=cfg.seed + start)
        bar = tqdm(total=cfg.episodes, initial=start, desc=f"stage 2 {cfg.algo}", unit="ep", disable=not progress,
                   dynamic_ncols=True)
        recent: list[dict] = []
        for ep in range(start + 1, cfg.episodes + 1):
            seed = int(rng.integers(2**31 - 1))
            if collector is not None:
                episode, losses = collector.next_episode(learner)
            else:
                episode, losses = run_episode(env, learner, seed, explore=True, train=True)
            check_finite(losses, f"{cfg.algo} update (episode {ep})")
            row = {"stage": "option", "episode": ep, **episode, **losses, "time_s": time.perf_counter() - t0}
            recent = (recent + [episode])[-20:]
            if ep % cfg.val_every == 0 or ep == cfg.episodes:
                val_env = val_env or option_env(cfg.scenario, skills_agent, cfg, seed=VAL_SEED0, sumo_backend="process")
                val, _ = evaluate_policy(val_env, learner, range(VAL_SEED0, VAL_SEED0 + cfg.val_episodes))
                row.update(val_success=val["success_rate"], val_collision=val["collision_rate"])
                score = val["success_rate"] - val["collision_rate"] + 1e-3 * val["mean_episode_reward"]
                if score > best:
                    best = score
                    atomic_save(_checkpoint(cfg, learner, ep, best), ckpt_dir / "best.pt")
            log.row(row)
            bar.update(1)
            bar.set_postfix(succ=f"{np.mean([e['success'] for e in recent]):.2f}",
                            coll=f"{np.mean([e['collision'] for e in recent]):.2f}")
            if ep % cfg.checkpoint_every == 0 or ep == cfg.episodes:
                atomic_save(_checkpoint(cfg, learner, ep, best), ckpt_dir / "last.pt")
                atomic_save({"learner": learner.state_dict(with_buffers=True), "episode": ep, "best": best,
                             "rng": rng.bit_generator.state, "torch_rng": torch.get_rng_state()}, ckpt_dir / "resume.pt")
        bar.close()
        timings["stage2_s"] = time.perf_counter() - t1
        if collector is not None:
            collector.close()
        env.close()
        if val_env is not None:
            val_env.close()

        # ---- evaluation -----------------------------------------------------------------------
        result = evaluate_run(run_dir, episodes=cfg.eval_episodes, cfg=cfg, skills_agent=skills_agent)
        result["timings"] = timings
        tmp = run_dir / "eval.json.tmp"
        tmp.write_text(json.dumps(result, indent=2))
        os.replace(tmp, run_dir / "eval.json")
        plot_curves(run_dir)
        return result
    finally:
        log.close()


def _checkpoint(cfg: TrainConfig, learner, episode: int, best: float) -> dict:
    return {"algo": cfg.algo, "episode": episode, "best": best, "learner": learner.state_dict(with_buffers=False)}


def evaluate_rule_policy(run_dir, episodes: int = 100, scenario: str | None = None) -> dict:
    """The rule policy on the run's learned skills and the same evaluation seeds: the reference row."""
    from ..controllers import RulePolicy
    from ..policies import run_episodes

    run_dir = Path(run_dir)
    cfg = config_from_json(json.loads((run_dir / "config.json").read_text()))
    skills = load_skills(run_skills(run_dir, cfg))
    env = option_env(scenario or cfg.scenario, skills, cfg, seed=EVAL_SEED0)
    try:
        metrics, _ = run_episodes(env, RulePolicy(), range(EVAL_SEED0, EVAL_SEED0 + episodes))
    finally:
        env.close()
    return {"algo": "rule", "scenario": str(scenario or cfg.scenario), "eval_seeds": [EVAL_SEED0, EVAL_SEED0 + episodes - 1],
            **metrics}


def evaluate_run(run_dir, episodes: int = 100, scenario: str | None = None, cfg: TrainConfig | None = None,
                 skills_agent=None, checkpoint: str = "best") -> dict:
    """Greedy evaluation of a run's best (else last) checkpoint on the fixed evaluation seeds."""
    run_dir = Path(run_dir)
    cfg = cfg or config_from_json(json.loads((run_dir / "config.json").read_text()))
    skills_agent = skills_agent or load_skills(run_skills(run_dir, cfg))
    ckpt = run_dir / "checkpoints" / f"{checkpoint}.pt"
    if not ckpt.exists():
        ckpt = run_dir / "checkpoints" / "last.pt"
    env = option_env(scenario or cfg.scenario, skills_agent, cfg, seed=EVAL_SEED0)
    try:
        learner = make_learner(cfg, env)
        state = safe_load(ckpt)
        learner.load_state_dict(state["learner"])
        metrics, _ = evaluate_policy(env, learner, range(EVAL_SEED0, EVAL_SEED0 + episodes))
    finally:
        env.close()
    return {"algo": cfg.algo, "checkpoint": ckpt.name, "checkpoint_episode": state["episode"],
            "scenario": str(scenario or cfg.scenario), "eval_seeds": [EVAL_SEED0, EVAL_SEED0 + episodes - 1], **metrics}


def run_skills(run_dir, cfg: TrainConfig) -> Path:
    """The skills a run used: its own copy, else the file it was given."""
    own = Path(run_dir) / "skills.pt"
    return own if own.exists() else Path(cfg.skills_file)


def plot_curves(run_dir) -> Path:
    """curves.png: success, collision and reward over stage-2 episodes (rolling mean of 25)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run_dir = Path(run_dir)
    with open(run_dir / "metrics.csv", newline="") as fh:
        rows = [r for r in csv.DictReader(fh) if r["stage"] == "option"]
    fig, axes = plt.subplots(1, 4, figsize=(16, 3.2))
    if rows:
        ep = np.array([int(r["episode"]) for r in rows])
        for ax, key, label in zip(axes, ["success", "collision", "reward", "opp_acc"],
                                  ["merge success", "collision", "episode reward", "opponent-model accuracy"], strict=True):
            if key in ("success", "collision"):
                vals = np.array([1.0 if r[key] in ("True", "1", "1.0") else 0.0 for r in rows])
            else:
                vals = np.array([float(r[key]) if r[key] not in ("", None) else np.nan for r in rows], dtype=float)
            w = min(25, len(vals))
            smooth = np.convolve(np.nan_to_num(vals), np.ones(w) / w, mode="valid")
            ax.plot(ep, vals, ".", alpha=0.2, color="gray")
            ax.plot(ep[w - 1:], smooth)
            ax.set_title(label)
            ax.set_xlabel("episode")
            val = [(int(r["episode"]), float(r["val_success"])) for r in rows if r.get("val_success")]
            if key == "success" and val:
                ax.plot(*zip(*val, strict=True), "o-", label="validation (greedy)")
                ax.legend(fontsize=7)
    fig.tight_layout()
    out = run_dir / "curves.png"
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


__all__ = ["ALGOS", "PRESETS", "NonFiniteLoss", "TrainConfig", "evaluate_run", "make_config", "run_episode", "train"]
