"""python -m hero_sumo.bench [SCENARIO] [--steps N] [--workers N] [--json]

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

DEFAULT_SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "merge.sumocfg"


SENSORS = {"none": (), "lidar": ("lidar",), "camera": ("camera",), "both": ("camera", "lidar")}


def run(scenario=DEFAULT_SCENARIO, steps: int = 300, seed: int = 0, camera: int = 64, rays: int = 360,
        lidar_threads: int = 0, sensors: str = "both", renderer: str = "raster") -> dict:
    """Skill-level env steps/s with the given sensors read every step, against the floor of its
    components: Bullet physics, the sensors and SUMO, each call timed on its own inside the same
    steps (so on the very states the run visits); the rest is the env's own overhead."""
    from .env import parallel_env

    if sensors not in SENSORS:
        raise ValueError(f"sensors must be one of {', '.join(SENSORS)}, got {sensors!r}")
    used = SENSORS[sensors]
    env = parallel_env(scenario, level="skill", seed=seed, camera_size=camera, lidar_rays=rays, time_limit=10**6,
                       lidar_threads=lidar_threads, skill_sensors=used, camera_renderer=renderer)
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
                   "lidar_rays": rays if "lidar" in used else None, "dt": cs.dt, "physics_hz": env.unwrapped.cfg.physics_hz},
    }


def _worker(args) -> float:
    scenario, steps, seed = args
    import torch

    torch.set_num_threads(1)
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
    from .scenario import Scenario
    from .sumo_sim import SumoSimulation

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
    p = argparse.ArgumentParser(prog="python -m hero_sumo.bench", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scenario", nargs="?", default=str(DEFAULT_SCENARIO))
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=1, help="also measure N worker processes at once against one")
    p.add_argument("--sensors", choices=list(SENSORS), default="both", help="which sensors every step reads (default both)")
    p.add_argument("--renderer", choices=["raster", "tiny"], default="raster", help="camera renderer (tiny: TinyRenderer)")
    p.add_argument("--json", action="store_true", help="print only the JSON line")
    args = p.parse_args(argv)
    from .scenario import ScenarioError

    try:
        r = run(args.scenario, steps=args.steps, seed=args.seed, sensors=args.sensors, renderer=args.renderer)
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
