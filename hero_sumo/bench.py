"""python -m hero_sumo.bench [SCENARIO] [--steps N] [--workers N] [--sensors none|lidar|camera|both] [--json]
   python -m hero_sumo.bench --robots N [--vehicles M] ...   (a generated straight road instead of SCENARIO)
   python -m hero_sumo.bench --train [--algo A] [--episodes N] [--workers N] [--json]

Throughput of the co-simulation against its own floor, measured in one run.

The workload: the skill-level env of the scenario (default scenarios/merge.sumocfg) driven by
in-bounds random (v, ω), every learner reading its sensors each step (``--sensors``; default both a
64x64 camera and a 360-ray lidar). The floor: the same steps' components, each call timed on its
own inside the run: Bullet physics for dt, the camera renders, the lidar batch, the SUMO step. The
rest is the env's own overhead. Prints a table, then one JSON line:
{"steps_per_s", "floor_steps_per_s", "ratio", "components": {name: ms_per_step}, "config", ...}.

``--train`` times stage 2 instead (see :func:`train_bench`).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from hero_sumo._cli import HelpFormatter
from hero_sumo.rundir import RunDir
from hero_sumo.sim.sensors.lidar import CASTS

DEFAULT_SCENARIO = "merge"  # the shipped scenario of that name


SENSORS = {"none": (), "lidar": ("lidar",), "camera": ("camera",), "both": ("camera", "lidar")}


def run(scenario=DEFAULT_SCENARIO, steps: int = 300, seed: int = 0, camera: int = 64, rays: int = 360,
        lidar_threads: int = 0, sensors: str = "both", renderer: str = "raster", lidar_cast: str = "bullet") -> dict:
    """Skill-level env steps/s with the given sensors read every step, against the floor of its
    components: Bullet physics, the sensors and SUMO, each call timed on its own inside the same
    steps (so on the very states the run visits); the rest is the env's own overhead."""
    from hero_sumo.envs import parallel_env

    if sensors not in SENSORS:
        raise ValueError(f"sensors must be one of {', '.join(SENSORS)}, got {sensors!r}")
    used = SENSORS[sensors]
    env = parallel_env(scenario, level="skill", seed=seed, camera_size=camera, lidar_rays=rays, time_limit=10**6,
                       lidar_threads=lidar_threads, skill_sensors=used, camera_renderer=renderer, lidar_cast=lidar_cast)
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    cs = env.unwrapped.cosim
    agents = list(env.agents)
    space = env.action_space(agents[0])
    spent = {"physics": 0.0, "cameras": 0.0, "lidar": 0.0, "sumo": 0.0}

    def timed(name, fn):
        def call(*args, **kwargs):
            t = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                spent[name] += time.perf_counter() - t
        return call

    cs.world.step = timed("physics", cs.world.step)
    cs.images = timed("cameras", cs.images)
    cs.scan = timed("lidar", cs.scan)
    cs.sumo.step = timed("sumo", cs.sumo.step)

    def step() -> float:
        """One env step with in-bounds random (v, ω); an ended episode is reset, and that time returned."""
        env.step({a: rng.uniform(space.low, space.high).astype(np.float32) for a in agents})
        if env.agents:
            return 0.0
        r0 = time.perf_counter()
        env.reset()
        return time.perf_counter() - r0

    for _ in range(20):  # warm up
        step()
    for k in spent:
        spent[k] = 0.0
    t0 = time.perf_counter()
    resets = sum(step() for _ in range(steps))  # resets after crashes are timed apart
    total = time.perf_counter() - t0 - resets
    env.close()
    comp = {k: v for k, v in spent.items() if k in ("physics", "sumo") or (k == "cameras" and "camera" in used)
            or (k == "lidar" and "lidar" in used)}
    floor = sum(comp.values())
    ms = {k: v / steps * 1e3 for k, v in comp.items()}
    ms["overhead (sync, rewards, obs)"] = max(0.0, (total - floor) / steps * 1e3)
    return {
        "steps_per_s": steps / total,
        "floor_steps_per_s": steps / floor,
        "ratio": floor / total,
        "components": ms,
        "config": {"scenario": str(scenario), "steps": steps, "agents": len(agents), "sensors": sensors,
                   "camera": f"{camera}x{camera}" if "camera" in used else None, "renderer": renderer if "camera" in used else None,
                   "lidar_rays": rays if "lidar" in used else None, "lidar_cast": lidar_cast if "lidar" in used else None, "dt": cs.dt, "physics_hz": env.unwrapped.cfg.physics_hz},
    }


DEFAULT_SKILLS = RunDir(Path(__file__).resolve().parents[1] / "results" / "merge" / "skills" / "set-0").skills  # in a checkout


def train_bench(scenario=DEFAULT_SCENARIO, algo: str = "hero", episodes: int = 30, warmup: int = 20, workers: int = 1,
                skills=DEFAULT_SKILLS, seed: int = 0) -> dict:
    """Stage 2 on frozen skills: control steps per wall second with the learner's updates included,
    against the option-level env alone (same skills and sensors, random options), in one run.

    Episodes 1, 2, ... until the replay buffers hold enough for updates to run, ``warmup`` more,
    then ``episodes`` timed ones, in three passes: the env alone (on the timed episodes' seeds);
    training in this process with every part timed (simulation, skill inference, learner updates,
    the rest); training as ``train`` runs it, ``workers`` rollout processes stepping while this
    process learns."""

    from hero_sumo.learn.run.config import episode_seed, make_config
    from hero_sumo.learn.run.rollout import make_learner, option_env, run_episode
    from hero_sumo.learn.run.threads import one_thread
    from hero_sumo.learn.run.workers import RolloutCollector
    from hero_sumo.learn.skills import load_skills

    one_thread()
    skills = Path(skills)
    if not skills.is_file():
        raise FileNotFoundError(f"{skills}: skills file not found (the committed ones are in a source checkout); "
                                "pass --skills RUN_DIR/skills.pt")
    cfg = make_config(str(scenario), "default", algo=algo, episodes=10**6, skills_file=str(skills), seed=seed, workers=workers)
    agent = load_skills(skills)
    env = option_env(None, agent, cfg, seed=seed)

    # training in this process: warm up until updates run, then time every part
    spent = {"skills": 0.0, "env": 0.0, "updates": 0.0}

    def timed_call(name, fn):
        def call(*a, **k):
            t = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                spent[name] += time.perf_counter() - t
        return call

    learner = make_learner(cfg, env)
    ep = 0
    while True:
        ep += 1
        if run_episode(env, learner, episode_seed(seed, ep), explore=True, train=True)[1] or ep >= 2000:
            break
    first = ep + warmup + 1  # the first timed episode
    for ep in range(ep + 1, first):  # noqa: B020 - the warm-up goes on from where it stopped
        run_episode(env, learner, episode_seed(seed, ep), explore=True, train=True)
    timed = range(first, first + episodes)
    real = env.skills.act, env.step, learner.update
    env.skills.act, env.step = timed_call("skills", env.skills.act), timed_call("env", env.step)
    learner.update = timed_call("updates", learner.update)
    steps, t0 = 0, time.perf_counter()
    for ep in timed:
        steps += run_episode(env, learner, episode_seed(seed, ep), explore=True, train=True)[0]["length"]
    serial_s = time.perf_counter() - t0
    env.skills.act, env.step = real[0], real[1]
    split = {"simulation": spent["env"] - spent["skills"], "skill inference": spent["skills"],
             "learner updates": spent["updates"]}
    split["other"] = max(0.0, serial_s - sum(split.values()))

    # the env alone, on the timed episodes
    rng = np.random.default_rng(seed)
    env_steps, t0 = 0, time.perf_counter()
    for ep in timed:
        _, infos = env.reset(seed=episode_seed(seed, ep))
        while env.agents:
            _, _, _, _, infos = env.step({a: int(rng.integers(4)) for a in env.agents if infos[a]["needs_decision"]})
            env_steps += next(iter(infos.values()))["steps"]
    env_rate = env_steps / (time.perf_counter() - t0)

    # training as `train` runs it: rollout workers step while this process learns
    learner = make_learner(cfg, env)
    env.close()
    updates = {"s": 0.0}
    real_update = learner.update

    def counted():
        t = time.perf_counter()
        try:
            return real_update()
        finally:
            updates["s"] += time.perf_counter() - t

    learner.update = counted
    collector = RolloutCollector(cfg, skills, max(workers, 1))
    try:
        collector.start(learner, 1)
        for ep in range(1, first):
            collector.next_episode(learner, ep)
        updates["s"], par_steps, t0 = 0.0, 0, time.perf_counter()
        for ep in timed:
            par_steps += collector.next_episode(learner, ep)[0]["length"]
        par_s = time.perf_counter() - t0
    finally:
        collector.close()
    return {
        "train_steps_per_s": par_steps / par_s,
        "env_steps_per_s": env_rate,
        "ratio": par_steps / par_s / env_rate,
        "train_steps_per_s_in_process": steps / serial_s,
        "split_ms_per_step": {k: v / steps * 1e3 for k, v in split.items()},
        "learner_busy": updates["s"] / par_s,
        "config": {"scenario": str(scenario), "algo": algo, "episodes": episodes, "first_timed_episode": first,
                   "workers": max(workers, 1), "control_steps": par_steps, "skills": str(skills)},
    }


def _worker(args) -> float:
    scenario, steps, seed = args
    from hero_sumo.learn.run.threads import one_thread

    one_thread()
    return run(scenario, steps=steps, seed=seed, lidar_threads=1)["steps_per_s"]


def scaling(scenario=DEFAULT_SCENARIO, steps: int = 300, workers: int = 2) -> dict:
    """Env steps/s of one worker process alone, then of ``workers`` processes at once (each its own
    SUMO and Bullet, one lidar thread), in the same invocation."""
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    with ctx.Pool(1) as pool:
        one = pool.map(_worker, [(scenario, steps, 0)])[0]
    with ctx.Pool(workers) as pool:
        many = pool.map(_worker, [(scenario, steps, i) for i in range(workers)])
    return {"workers": workers, "one_worker_steps_per_s": one, "total_steps_per_s": float(sum(many)),
            "speedup": float(sum(many)) / one}


def reset_times(scenario=DEFAULT_SCENARIO, repeats: int = 20) -> dict:
    """Mean ms of SUMO's reset strategies: load with a new seed, and loadState of the start."""
    from hero_sumo.sim.scenario import Scenario
    from hero_sumo.sim.sumo import SumoSimulation

    sim = SumoSimulation(Scenario.load(scenario))
    try:
        sim.reset(0)
        out = {}
        for name, seed_of in (("load (reseed)", lambda i: i), ("loadState", lambda i: None)):
            t0 = time.perf_counter()
            for i in range(repeats):
                sim.reset(seed_of(i))
            out[name] = (time.perf_counter() - t0) / repeats * 1e3
    finally:
        sim.close()
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="hero-sumo bench", description=__doc__,
                                formatter_class=HelpFormatter)
    p.add_argument("scenario", nargs="?", default=DEFAULT_SCENARIO, help="a .sumocfg, or a shipped scenario's name (default merge)")
    p.add_argument("--steps", type=int, default=300, help="timed control steps of each measurement")
    p.add_argument("--seed", type=int, default=0, help="the episodes' seed")
    p.add_argument("--workers", type=int, default=1, help="also measure N worker processes at once against one")
    p.add_argument("--sensors", choices=list(SENSORS), default="both", help="which sensors every step reads (default both)")
    p.add_argument("--renderer", choices=["raster", "tiny"], default="raster", help="camera renderer (tiny: TinyRenderer)")
    p.add_argument("--lidar-cast", choices=CASTS, default="bullet",
                   help="lidar rays by Bullet's rayTestBatch, against the bodies' boxes in numpy, or both (hybrid: Bullet's where the boxes may read otherwise)")
    p.add_argument("--robots", type=int, help="bench a generated straight 4-lane road with this many robots instead "
                                             "of SCENARIO (hero_sumo.sim.generate)")
    p.add_argument("--vehicles", type=int, default=0, help="with --robots: SUMO vehicles ahead of the robots")
    p.add_argument("--json", action="store_true", help="print only the JSON line")
    p.add_argument("--train", action="store_true", help="time stage 2 (training on frozen skills) instead")
    p.add_argument("--algo", default="hero", help="--train: the learner (default hero)")
    p.add_argument("--episodes", type=int, default=30, help="--train: timed episodes")
    p.add_argument("--warmup", type=int, default=20, help="--train: untimed episodes after updates start")
    p.add_argument("--skills", default=str(DEFAULT_SKILLS), help="--train: the frozen skills (default the committed ones)")
    args = p.parse_args(argv)
    from hero_sumo.sim.scenario import ScenarioError

    if args.train:
        try:
            r = train_bench(args.scenario, algo=args.algo, episodes=args.episodes, warmup=args.warmup,
                            workers=max(args.workers, 1), skills=args.skills, seed=args.seed)
        except (ScenarioError, FileNotFoundError, RuntimeError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        if not args.json:
            c = r["config"]
            print(f"stage 2, {c['algo']}, {c['episodes']} timed episodes ({c['control_steps']} control steps), "
                  f"{c['workers']} rollout worker(s)")
            print("| part (training in one process) | ms per control step |")
            print("|---|---|")
            for k, v in r["split_ms_per_step"].items():
                print(f"| {k} | {v:.3f} |")
            print(f"train {r['train_steps_per_s']:.1f} steps/s with workers ({r['train_steps_per_s_in_process']:.1f} in one "
                  f"process), env alone {r['env_steps_per_s']:.1f} steps/s, ratio {r['ratio']:.2f}, learner busy "
                  f"{r['learner_busy']:.0%}")
        print(json.dumps(r))
        return 0
    if args.robots is not None:
        import tempfile

        from hero_sumo.sim.generate import straight_road

        if args.robots < 1 or args.vehicles < 0:
            print(f"error: --robots must be >= 1 and --vehicles >= 0, got {args.robots} and {args.vehicles}", file=sys.stderr)
            return 2
        tmp = tempfile.TemporaryDirectory(prefix="hero_sumo_bench_")
        args.scenario = str(straight_road(tmp.name, robots=args.robots, vehicles=args.vehicles))
    try:
        r = run(args.scenario, steps=args.steps, seed=args.seed, sensors=args.sensors, renderer=args.renderer, lidar_cast=args.lidar_cast)
        r["config"].update(robots=args.robots, vehicles=args.vehicles if args.robots is not None else None)
        r["reset_ms"] = reset_times(args.scenario)
        if args.workers > 1:
            r["scaling"] = scaling(args.scenario, steps=args.steps, workers=args.workers)
    except ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if not args.json:
        cfg = r["config"]
        print(f"{cfg['agents']} learners, sensors {cfg['sensors']} (camera {cfg['camera']} {cfg['renderer'] or ''}, "
              f"lidar {cfg['lidar_rays']} rays), dt {cfg['dt']} s, {args.steps} steps")
        print("| component | ms per step |")
        print("|---|---|")
        for k, v in r["components"].items():
            print(f"| {k} | {v:.3f} |")
        print(f"| **env step** | {1e3 / r['steps_per_s']:.3f} |")
        print(f"steps/s {r['steps_per_s']:.1f}, floor {r['floor_steps_per_s']:.1f} steps/s, ratio {r['ratio']:.2f}")
        print("reset: " + ", ".join(f"{k} {v:.2f} ms" for k, v in r["reset_ms"].items()))
        if "scaling" in r:
            sc = r["scaling"]
            print(f"workers: 1 -> {sc['one_worker_steps_per_s']:.1f} steps/s, {sc['workers']} -> "
                  f"{sc['total_steps_per_s']:.1f} steps/s ({sc['speedup']:.2f}x)")
    print(json.dumps(r))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
