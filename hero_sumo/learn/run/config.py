"""A training run's configuration: the presets and the fixed seed ranges (the algorithms are
``hero_sumo.learn.registry``'s).

Everything that decides a run is in :class:`TrainConfig` and is written to the run's
``config.json``; ``config_from_json`` reads it back for ``--resume`` and for evaluation.
"""

from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hero_sumo._cli import did_you_mean, unknown_names
from hero_sumo.learn.registry import algos, spec
from hero_sumo.learn.skills import SACConfig
from hero_sumo.rundir import RunDir, with_legacy_defaults

VAL_SEED0 = 50_000  # validation episodes (checkpoint selection)
EVAL_SEED0 = 100_000  # evaluation episodes (eval.json): never used for training or selection
SELECT_SEED0 = 70_000  # the final selection's second validation of the best few (learn/run/selection.py)
SELECT_FROM = ("start", "handover")  # TrainConfig.select_from
SKILL_VAL_SEED0 = 20_000
DEFAULT_ENV = {"camera_size": 32}  # stage 2's env options unless given: the skills' input size, 4x cheaper renders


@dataclass
class TrainConfig:
    scenario: str
    mix: list[str] = field(default_factory=list)  # more scenarios (as many learners): each episode draws one
    algo: str = "hero"
    preset: str = "default"
    seed: int = 0
    episodes: int = 600  # stage-2 episodes
    skills_scenario: str | None = None  # None: skills.sumocfg beside the scenario, else the scenario
    skills_file: str | None = None  # given: stage 1 is skipped
    eval_episodes: int = 100
    eval_last: bool = True  # also evaluate the last checkpoint (eval_last.json)
    val_every: int = 50
    val_episodes: int = 20
    checkpoint_every: int = 25
    # the final selection (learn/run/selection.py): the select_top best checkpoints by validation and
    # the last one validated again on select_episodes fresh episodes; the best there is best.pt (0: off,
    # best.pt is the best periodic validation)
    select_top: int = 3
    select_episodes: int = 100
    # which checkpoints may become best.pt: "start" (any validated one) or "handover" (only those taken
    # after the curriculum's last episode with a scripted partner, once every learner has learned in
    # its role; learn/run/curriculum.py last_scripted_episode): without the curriculum, both are the same
    select_from: str = "handover"
    warm_start_episodes: int = 0  # episodes of the rule policy that warm-start stage 2 (0: from scratch)
    warm_start_updates: int = 500  # cross-entropy updates of the actors on them
    warm_start_critic_updates: int = 1000  # then critic-only updates on their transitions, before RL moves the actors
    # rollout worker processes for stage 2, stepping while the learner updates (0: everything in
    # this process, one step then one update); with workers, validation runs in a process of its own
    workers: int = 1
    ray: str | None = None  # run the workers as Ray actors: "auto", an address, or "local"
    worker_timeout: float = 300.0  # s without a word from a worker: it is restarted, its episode counted as failed
    # SMDP discount: "option_duration" (γ per option duration, by elapsed control steps, the same for
    # every learner) or "decision" (γ per option-level step of the joint process)
    discount_unit: str = "option_duration"
    env: dict = field(default_factory=lambda: dict(DEFAULT_ENV))
    # EnvConfig overrides of stage 1's training env only, e.g. domain randomisation; the skills'
    # validation and evaluation (skills_eval.json) stay on the nominal env so sets compare
    skills_env: dict = field(default_factory=dict)
    sac: SACConfig = field(default_factory=SACConfig)
    learner: dict = field(default_factory=dict)  # overrides of the algorithm's config dataclass
    # stage 2's curriculum (learn/run/curriculum.py): "none" (everyone learns from episode 1) or
    # "merger-first[:FRACTION]" (the rule policy drives the partners for that fraction of the run);
    # the default, with the floor below, is what an ablation on merge chose
    curriculum: str = "merger-first"
    # while the rule policy drives a partner, its transitions are stored in its own replay too, so
    # that it learns the partner's role off-policy before it is handed over (off-policy learners)
    learn_from_scripted: bool = False
    # the exploration floor ε of every learner that samples options: START, END, FRACTION (ε falls
    # from START to END over FRACTION of the episodes); 0, 0: none
    explore_floor: list = field(default_factory=lambda: [0.2, 0.05, 0.5])

    def __post_init__(self):
        from hero_sumo.learn.run.curriculum import check_floor, parse_curriculum

        parse_curriculum(self.curriculum)
        if self.learn_from_scripted and not spec(self.algo).off_policy:
            raise ValueError(f"learn_from_scripted needs an off-policy learner: {self.algo} learns from its own "
                             "episodes only (drop --learn-from-scripted)")
        if getattr(learner_config(self), "share", "none") == "roles" and self.env.get("observe_role") is not True:
            raise ValueError(f"{self.algo} reads each robot's role from its s_h: add --env observe_role=true")
        self.explore_floor = list(check_floor(self.explore_floor))
        if self.select_from not in SELECT_FROM:
            raise ValueError(f"select_from must be one of {', '.join(SELECT_FROM)}, got {self.select_from!r}")
        for name, n, room in (("val_episodes", self.val_episodes, SELECT_SEED0 - VAL_SEED0),
                              ("select_episodes", self.select_episodes, EVAL_SEED0 - SELECT_SEED0)):
            if not 0 <= n <= room:  # more would reuse the next range's seeds (selection's or evaluation's)
                raise ValueError(f"{name} must be between 0 and {room} (its own range of seeds), got {n}")


PRESETS = {
    # a few minutes end to end, for tests
    "smoke": dict(episodes=4, eval_episodes=3, val_every=2, val_episodes=2, checkpoint_every=2, select_episodes=2,
                  warm_start_episodes=1, warm_start_updates=20, warm_start_critic_updates=10,
                  sac=dict(demo_steps=300, bc_updates=60, sac_steps=100, eval_episodes=2, episode_time=8.0),
                  learner=dict(learning_starts=8, batch_size=32, batch_episodes=1)),
    # both stages within minutes on 2 cores (the README gives the measured times)
    "default": dict(),
    # the paper's budget (Table I: 14,000 episodes)
    "paper": dict(episodes=14_000, val_every=500, checkpoint_every=250, sac=dict(sac_steps=30_000)),
}


def make_config(scenario: str, preset: str = "default", **overrides) -> TrainConfig:
    """A TrainConfig: the task's training values (its task file's ``[train]`` table), then the
    preset's, then ``overrides`` (``sac`` and ``learner`` merged key by key). A preset's learner
    options are shared by every algorithm and apply where it has them; an override the algorithm
    does not have is refused."""
    if preset not in PRESETS:
        raise ValueError(f"preset must be one of {', '.join(PRESETS)}, got {preset!r}{did_you_mean(preset, PRESETS)}")
    p = {**task_training(scenario), **PRESETS[preset]}
    algo = overrides.get("algo", "hero")
    spec(algo)  # an unknown name: a ValueError with the nearest one
    known = learner_fields(algo)
    sac = SACConfig(**{**p.pop("sac", {}), **overrides.pop("sac", {})})
    learner = {**{k: v for k, v in p.pop("learner", {}).items() if k in known}, **overrides.pop("learner", {})}
    if "env" in overrides:  # given options over the default ones (the skills' input size)
        overrides["env"] = {**DEFAULT_ENV, **overrides["env"]}
    return TrainConfig(scenario=scenario, preset=preset, sac=sac, learner=learner, **{**p, **overrides})


def task_training(scenario: str) -> dict:
    """What the scenario's task file says its training needs (``hero_sumo.sim.task_file``): the
    stage-2 budget and the scenario its skills are learned on; {} for a scenario without one."""
    from hero_sumo.sim.scenario import ScenarioError, resolve_scenario
    from hero_sumo.sim.task_file import training_defaults

    path = resolve_scenario(scenario)
    return training_defaults(path.with_name(f"{path.stem}.task.toml"), ScenarioError) if path.is_file() else {}


def learner_fields(algo: str) -> set[str]:
    return spec(algo).config_fields()


def learner_config(cfg: TrainConfig):
    """The algorithm's config dataclass with the run's overrides; a key it does not have is a
    ValueError naming it, the nearest valid one and the valid ones."""
    method = spec(cfg.algo)
    names = method.config_fields()
    unknown = set(cfg.learner) - names
    if unknown:
        raise ValueError(unknown_names(unknown, names, f"{cfg.algo} learner option(s)"))
    return method.config(cfg.learner)


def config_to_json(cfg: TrainConfig) -> dict:
    d = dataclasses.asdict(cfg)
    d["learner_resolved"] = dataclasses.asdict(learner_config(cfg))
    d["env_resolved"] = env_resolved(cfg)
    return d


def env_resolved(cfg: TrainConfig) -> dict:
    """Every option of the stage-2 env (EnvConfig with the run's overrides), for the record."""
    from hero_sumo.envs import env_config as make_env_config

    return dataclasses.asdict(make_env_config(**cfg.env))


def config_from_json(d: dict) -> TrainConfig:
    """A run's config.json as a TrainConfig (the fields older runs lack as they trained them,
    ``hero_sumo.rundir.LEGACY_DEFAULTS``; the resolved records it also holds are not read back)."""
    names = {f.name for f in dataclasses.fields(TrainConfig)}
    d = with_legacy_defaults({k: v for k, v in d.items() if k in names})
    d["sac"] = SACConfig(**d["sac"])
    if d.get("algo", "hero") in algos():  # older runs kept a preset's learner options their algorithm lacks
        known = learner_fields(d.get("algo", "hero"))
        d["learner"] = {k: v for k, v in d.get("learner", {}).items() if k in known}
    return TrainConfig(**d)


# -- paths in a run directory ---------------------------------------------------------------------------
# config.json names the scenario(s) and the skills relative to the run directory, so a run directory
# (or a whole series) moved or cloned elsewhere still finds them; older runs named them relative to
# the working directory of training or absolute, and are found by the same search.

PATH_FIELDS = ("scenario", "skills_scenario", "skills_file")


def _posix(path: str) -> str:
    return Path(path).as_posix()


def portable_path(path: str | None, run_dir: Path) -> str | None:
    """``path`` as config.json keeps it: a shipped scenario by its name; else relative to the run
    directory where the two share a folder below the filesystem's root; else absolute (a file with
    nothing in common with the run directory's place); a path that is not a file, as given."""
    if not path:
        return path
    from hero_sumo.sim.scenario import shipped_scenarios

    p = Path(path)
    if not p.exists():
        return path
    p, run_dir = p.resolve(), Path(run_dir).resolve()
    for name, shipped in shipped_scenarios().items():
        if shipped.resolve() == p:
            return name
    if os.path.commonpath([p, run_dir]) == p.anchor:
        return _posix(str(p))
    return _posix(os.path.relpath(p, run_dir))


def find_path(stored: str | None, run_dir: Path) -> str | None:
    """Where a path config.json names is now: relative to the run directory, to the working
    directory (older runs), absolute; else the same trailing path parts (two at least) under the
    run directory or one of its ancestors (a series cloned to another path); else, for a scenario,
    the shipped one of that name. Unfound, it is returned as stored, and loading it names it."""
    if not stored:
        return stored
    from hero_sumo.sim.scenario import shipped_scenarios

    run_dir = Path(run_dir).resolve()
    p = Path(stored)
    for c in ([p] if p.is_absolute() else [run_dir / p, Path.cwd() / p]):
        if c.exists():
            return str(c.resolve())
    parts = [x for x in p.parts if x not in (p.anchor, "..", ".")]
    for base in (run_dir, *run_dir.parents):
        for i in range(0, len(parts) - 1):
            c = base.joinpath(*parts[i:])
            if c.is_file():
                return str(c)
    name = p.name[: -len(".sumocfg")] if p.name.endswith(".sumocfg") else p.name
    shipped = shipped_scenarios().get(name)
    return str(shipped) if shipped is not None and (p.suffix in ("", ".sumocfg")) else stored


def portable_config(d: dict, run_dir: Path) -> dict:
    """config.json's dict with its paths relative to ``run_dir``."""
    out = {**d, **{k: portable_path(d.get(k), run_dir) for k in PATH_FIELDS}}
    out["mix"] = [portable_path(m, run_dir) for m in d.get("mix", [])]
    return out


def load_run_config(run_dir) -> TrainConfig:
    """A run directory's config.json, its paths found for where the run directory is now."""
    run_dir = Path(run_dir)
    f = RunDir(run_dir).config
    if not f.is_file():
        raise FileNotFoundError(f"{f}: not a run directory (no config.json)")
    try:
        d = json.loads(f.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{f}: not readable as JSON ({exc}); it was cut short or edited by hand") from None
    d = {**d, **{k: find_path(d.get(k), run_dir) for k in PATH_FIELDS}}
    d["mix"] = [find_path(m, run_dir) for m in d.get("mix", [])]
    return config_from_json(d)


def skills_scenario_for(cfg: TrainConfig) -> str:
    """Stage 1's scenario: ``skills_scenario`` when given; else ``skills_<stem>.sumocfg`` beside the
    scenario; else ``skills.sumocfg`` beside it when that one is on the same network (skills learned
    on another road, e.g. two lanes for a three-lane task, cannot drive this one); else the
    scenario itself."""
    from hero_sumo.sim.scenario import Scenario

    if cfg.skills_scenario:
        return cfg.skills_scenario
    here = Path(Scenario.load(cfg.scenario).path)
    own = here.with_name(f"skills_{here.stem}.sumocfg")
    if own.exists():
        return str(own)
    beside = here.with_name("skills.sumocfg")
    if beside.exists() and beside != here and Scenario.load(beside).net_file == Scenario.load(here).net_file:
        return str(beside)
    return str(here)


def episode_seed(run_seed: int, episode: int, stream: int = 0) -> int:
    """The environment seed of a run's stage-2 episode: a function of the episode's number alone,
    so the serial loop, any number of workers and a resumed run all play the same episodes
    (``stream`` 1: the warm start's teacher episodes)."""
    return int(np.random.SeedSequence([int(run_seed), int(stream), int(episode)]).generate_state(1)[0] % (2**31 - 1))
