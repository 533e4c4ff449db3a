"""hero-sumo train SCENARIO [--algo hero] [--preset smoke|default|paper] ...
hero-sumo train --config FILE [SCENARIO] [flags]

Runs both stages (skills, then the high level), or stage 2 only when --skills is given. A config
file (TOML, or a run's config.json, which trains that run again bit for bit) gives any option; the
flags given beside it override it."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hero_sumo._cli import HelpFormatter
from hero_sumo.envs.config import parse_assignments, typed_options
from hero_sumo.sim.scenario import Scenario, ScenarioError


def build_parser() -> argparse.ArgumentParser:
    from hero_sumo.learn.registry import algos
    from hero_sumo.learn.run.config import PRESETS, SELECT_FROM

    p = argparse.ArgumentParser(prog="hero-sumo train", description=__doc__,
                                formatter_class=HelpFormatter)
    p.add_argument("scenario", nargs="?",
                   help="a SUMO .sumocfg (e.g. scenarios/merge.sumocfg), or a shipped scenario's name (e.g. merge); "
                        "optional with --config")
    p.add_argument("--config", metavar="FILE",
                   help="a config file: TOML (TrainConfig's fields; tables [learner], [env], [sac], [skills_env]) or a "
                        "run's config.json; the other flags override it")
    p.add_argument("--algo", metavar="{" + ",".join(algos()) + "}", help="the stage-2 learner (default: hero)")
    values = "; ".join(f"{name}: " + (", ".join(f"{k}={v}" for k, v in preset.items()) or "the task's and TrainConfig's")
                       for name, preset in PRESETS.items())
    p.add_argument("--preset", choices=list(PRESETS),
                   help="smoke: under a minute, for tests; default: the task file's budget (merge: 10-15 min on 2 cores); "
                        f"paper: 14,000 episodes as in the paper (default: default). Their values: {values}")
    p.add_argument("--episodes", type=int, help="stage-2 episodes (default: the task file's [train] table, else 600; "
                                                "a preset's over it)")
    p.add_argument("--seed", type=int, help="the run's seed: one seed, one trajectory (default: 0)")
    p.add_argument("--eval-episodes", type=int, help="greedy evaluation episodes after training (0: none, e.g. tuning runs)")
    p.add_argument("--run-dir", help="default: runs/<scenario>-<algo>-<preset>-s<seed>")
    p.add_argument("--skills", help="a skills.pt from an earlier run: skip stage 1")
    p.add_argument("--skills-only", action="store_true", help="stage 1 only: train and evaluate the skills, then stop")
    p.add_argument("--mix", action="append", default=[], metavar="SCENARIO",
                   help="train on more scenarios with as many learners: each episode draws one of them (repeatable)")
    p.add_argument("--skills-scenario", help="scenario for stage 1 (default: skills.sumocfg beside SCENARIO)")
    p.add_argument("--warm-start", type=int, help="episodes of the rule policy that warm-start stage 2 (0: from scratch)")
    p.add_argument("--curriculum", help="stage 2's curriculum: none, or merger-first[:FRACTION[:HANDOVER]] (the rule "
                                        "policy drives the partners for that fraction of the episodes, default 0.25, "
                                        "then each with a probability falling to 0 over HANDOVER of them, default 0)")
    p.add_argument("--learn-from-scripted", action="store_true",
                   help="store a scripted partner's transitions in its own replay too (off-policy learners)")
    p.add_argument("--explore-floor", metavar="START,END,FRACTION",
                   help="the exploration floor ε of every learner that samples options: from START to END over "
                        "FRACTION of the episodes (START alone: constant; START,END: over half the run; 0: none)")
    p.add_argument("--select", metavar="TOP,EPISODES",
                   help="the final selection: the TOP best checkpoints by validation and the last one validated "
                        "again on EPISODES fresh episodes, the best there evaluated as best (default 3,100; 0: off)")
    p.add_argument("--select-from", choices=list(SELECT_FROM),
                   help="which checkpoints may be chosen as best: any validated one (start), or only those after the "
                        "curriculum's last scripted partner, once every learner has learned in its role (default: handover)")
    p.add_argument("--resume", action="store_true", help="continue the run in --run-dir from its last checkpoint")
    p.add_argument("--workers", type=int, help="rollout worker processes for stage 2 (each its own SUMO + Bullet; default: 1)")
    p.add_argument("--ray", help="run the workers as Ray actors: auto, a cluster address, or local (needs .[ray])")
    p.add_argument("--env", action="append", default=[], metavar="KEY=VALUE",
                   help="an env option (EnvConfig), e.g. --env observe_others=true; repeatable")
    p.add_argument("--skills-env", action="append", default=[], metavar="KEY=VALUE",
                   help="an env option of stage 1's training env only, e.g. --skills-env camera_noise=8 (domain "
                        "randomisation); repeatable")
    p.add_argument("--sac", action="append", default=[], metavar="KEY=VALUE",
                   help="stage 1's SAC option (hero_sumo.learn.skills.SACConfig), e.g. lane_cue=target; repeatable")
    p.add_argument("--learner", action="append", default=[], metavar="KEY=VALUE",
                   help="a learner option (the algorithm's config), e.g. --learner critic_lr=3e-4; repeatable")
    p.add_argument("--discount-unit", choices=["option_duration", "decision"],
                   help="SMDP discount per option duration (default: option_duration) or per decision of the joint process")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    return p


def config_from_args(args):
    """The run's TrainConfig from the command line; every mistake a user can make here raises
    ScenarioError, FileNotFoundError or ValueError with the fix, before anything is written."""
    from hero_sumo.envs import env_config
    from hero_sumo.learn.run.config import learner_config, make_config
    from hero_sumo.learn.run.config_file import read_config_file

    base = read_config_file(args.config, algo=args.algo) if args.config else {}
    if args.scenario is None:
        if "scenario" not in base:
            raise ValueError("name a SCENARIO (a .sumocfg or a shipped scenario's name), or a --config file that names one")
        args.scenario = base["scenario"]
    base.pop("scenario", None)
    preset = args.preset or base.pop("preset", "default")
    base.pop("preset", None)
    args.mix = args.mix or base.pop("mix", [])
    base.pop("mix", None)
    if args.skills is None and base.get("skills_file"):
        args.skills = base.pop("skills_file")
    base.pop("skills_file", None)
    first = Scenario.load(args.scenario)
    for other in args.mix:
        sc = Scenario.load(other)
        if len(sc.learner_ids) != len(first.learner_ids):
            raise ScenarioError(sc.path, f"{len(sc.learner_ids)} learners where {first.path} has {len(first.learner_ids)}: "
                                         "--mix needs scenarios with as many learners")
    if args.skills_scenario:
        Scenario.load(args.skills_scenario)
    if args.skills and args.skills_only:
        raise ValueError("--skills-only trains new skills; it takes no --skills")
    if args.skills and not Path(args.skills).is_file():
        raise FileNotFoundError(f"{args.skills}: skills file not found (it is a run's skills.pt)")
    overrides = {**base, "mix": list(args.mix)}
    for key in ("algo", "seed", "workers", "ray"):
        if getattr(args, key) is not None:
            overrides[key] = getattr(args, key)
    if args.episodes is not None:
        overrides["episodes"] = args.episodes
    if args.eval_episodes is not None:
        if args.eval_episodes < 0:
            raise ValueError(f"--eval-episodes must be >= 0, got {args.eval_episodes}")
        overrides["eval_episodes"] = args.eval_episodes
    if args.warm_start is not None:
        overrides["warm_start_episodes"] = args.warm_start
    if args.curriculum is not None:
        overrides["curriculum"] = args.curriculum
    if args.learn_from_scripted:
        overrides["learn_from_scripted"] = True
    if args.explore_floor is not None:
        try:
            floor = [float(x) for x in args.explore_floor.split(",")]
        except ValueError:
            floor = []
        if not 1 <= len(floor) <= 3:
            raise ValueError(f"--explore-floor takes START[,END[,FRACTION]] (e.g. 0.2,0.05,0.5), got {args.explore_floor!r}")
        if len(floor) == 1:  # START alone: a constant floor
            floor = [floor[0], floor[0], 1.0]
        overrides["explore_floor"] = floor if len(floor) == 3 else [*floor, 0.5]  # START,END: over half the run
    if args.select is not None:
        try:
            select = [int(x) for x in args.select.split(",")]
        except ValueError:
            select = []
        if select == [0]:
            select = [0, 0]
        if len(select) != 2 or min(select) < 0:
            raise ValueError(f"--select takes TOP,EPISODES (e.g. 3,100) or 0 (off), got {args.select!r}")
        overrides["select_top"], overrides["select_episodes"] = select
    if args.select_from is not None:
        overrides["select_from"] = args.select_from
    if args.skills:
        overrides["skills_file"] = str(Path(args.skills).resolve())
    if args.skills_scenario:
        overrides["skills_scenario"] = args.skills_scenario
    if args.discount_unit:
        overrides["discount_unit"] = args.discount_unit
    env_opts, learner_opts = parse_assignments(args.env, "env"), parse_assignments(args.learner, "learner")
    skills_env = parse_assignments(args.skills_env, "skills-env")
    for opts in (env_opts, skills_env):
        try:
            env_config(**opts)
        except TypeError as exc:  # an unknown env option
            raise ValueError(str(exc)) from None
    if env_opts:
        overrides["env"] = {**base.get("env", {}), **env_opts}
    if skills_env:
        if args.skills:
            raise ValueError("--skills-env shapes stage 1, which --skills skips; drop one of them")
        overrides["skills_env"] = {**base.get("skills_env", {}), **skills_env}
    if learner_opts:
        overrides["learner"] = {**base.get("learner", {}), **learner_opts}
    if args.sac:
        from hero_sumo.learn.skills import SACConfig

        if args.skills:
            raise ValueError("--sac shapes stage 1, which --skills skips; drop one of them")
        overrides["sac"] = {**base.get("sac", {}), **typed_options("sac", parse_assignments(args.sac, "sac"), SACConfig)}
        SACConfig(**overrides["sac"])  # its own checks (lane_cue)
    cfg = make_config(args.scenario, preset, **overrides)
    learner_config(cfg)  # an option the algorithm does not have: a ValueError with the nearest one
    if args.skills:
        from hero_sumo.learn.skills import load_skills

        load_skills(args.skills)  # a damaged file, or another kind of file: refused before anything is written
    return cfg


def describe(cfg, resume: bool = False) -> str:
    """One line on what the run will train: the task, stage 1's scenario or the skills given, and
    what the smoke preset is for."""
    from hero_sumo.learn.run.config import skills_scenario_for

    stage_one = (f"skills from {cfg.skills_file}" if cfg.skills_file else
                 f"stage 1 (skills) on {Path(skills_scenario_for(cfg)).name}")
    line = f"{'resuming' if resume else 'training'} {cfg.algo} on {Path(cfg.scenario).name}, seed {cfg.seed}: {stage_one}, " \
           f"then {cfg.episodes} stage-2 episodes"
    if cfg.preset == "smoke":
        line += " (smoke preset: seconds of training that check the pipeline; expect its policy to fail)"
    return line


def _confine(cfg, run_dir: str) -> str | None:
    """From here on this process and its workers write beneath the run directory alone, whatever
    the scenario tells SUMO (None), or why not. Ray's processes write their session files where
    Ray keeps them, so a run on Ray is not confined."""
    from hero_sumo.rundir import RunDir
    from hero_sumo.sim.confine import confine_writes

    if cfg.ray:
        return "a run on Ray is not confined (its processes write where Ray keeps its sessions)"
    run = RunDir(run_dir)
    if run.path.exists() and not run.path.is_dir():
        return None  # the trainer refuses it, in one line
    try:
        return confine_writes([run.path], removable=[run.path.resolve().parent], scratch=run.scratch)
    except OSError as exc:  # a folder that cannot be made: the trainer says so in one line
        return f"{exc.strerror or exc}"


def cli(argv=None) -> int:
    """``hero-sumo train`` as a program: :func:`main` with the process's writes confined to the
    run directory (:mod:`hero_sumo.sim.confine`; a process cannot be let out again, so a caller
    of :func:`main` in its own process is not confined)."""
    return main(argv, confine=True)


def main(argv=None, confine: bool = False) -> int:
    args = build_parser().parse_args(argv)
    from hero_sumo.learn.checkpoints import CorruptCheckpoint, NonFiniteLoss
    from hero_sumo.learn.run.trainer import train
    from hero_sumo.learn.run.workers import WorkersFailing
    from hero_sumo.rundir import RunDir, RunLocked
    from hero_sumo.sim.sumo import SumoError

    if args.resume and args.run_dir and args.algo is None:  # resuming: the run's own method unless one is named
        args.algo = RunDir(args.run_dir).read_config().get("algo")
    try:
        cfg = config_from_args(args)  # bad input fails here, before anything is written
    except (ScenarioError, FileNotFoundError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    run_dir = args.run_dir or f"runs/{Path(cfg.scenario).stem}-{cfg.algo}-{cfg.preset}-s{cfg.seed}"
    print(describe(cfg, args.resume), flush=True)
    new = not Path(run_dir).exists()  # confining makes the folder
    not_confined = _confine(cfg, run_dir) if confine else None
    if not_confined:
        print(f"note: writes are not confined to {run_dir}: {not_confined}", flush=True)
    try:
        result = train(cfg, run_dir, resume=args.resume, progress=not args.no_progress, skills_only=args.skills_only,
                       new=new)
    except (ScenarioError, FileNotFoundError, FileExistsError, CorruptCheckpoint, RunLocked, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except SumoError as exc:
        print(f"error: {cfg.scenario}: SUMO stopped ({exc}); what was saved is kept in {run_dir} (--resume continues)",
              file=sys.stderr)
        return 2
    except OSError as exc:  # a read-only folder, a full disk: nothing is left half-written
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"error: {where}{exc.strerror or exc}; what was saved is kept in {run_dir} (--resume continues once it "
              "can be written)", file=sys.stderr)
        return 2
    except WorkersFailing as exc:
        print(f"error: {exc}; the last good checkpoint is kept in {run_dir}/checkpoints (--resume continues)", file=sys.stderr)
        return 4
    except NonFiniteLoss as exc:
        print(f"error: {exc}; the run stopped, its last good checkpoint is kept in {run_dir}/checkpoints", file=sys.stderr)
        return 3
    if args.skills_only:
        print(f"{run_dir}/skills.pt: lane keeping |deviation| {result['lane_keep_mean_abs_deviation']:.4f} m, "
              f"lane change success {result['lane_change_success_rate']:.2f}")
        return 0
    if not result.get("episodes"):
        print(f"{run_dir}: trained; not evaluated (--eval-episodes 0)")
        return 0
    keys = ["success_rate", "collision_rate", "off_road_rate", "mean_speed", "mean_episode_reward"]
    print(f"{run_dir}: " + ", ".join(f"{k}={result[k]:.3f}" for k in keys) + f" over {result['episodes']} episodes")
    return 0


if __name__ == "__main__":
    raise SystemExit(cli())
