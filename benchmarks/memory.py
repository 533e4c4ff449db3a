"""python benchmarks/memory.py [--episodes 1000] [--scenario merge_traffic] [--skills SKILLS.pt] [--json]
   python benchmarks/memory.py --learner hero [--workers 1] ...   (stage 2: the learner and its rollout workers)

Resident memory over many option-level episodes in one process: the leak-prone path of a long
training run (every reset reloads SUMO and moves Bullet's bodies; SUMO's cars enter and leave, so
their Bullet proxies are spawned and removed; the learned skills run every control step). The
rule policy chooses the options, so the curve is the simulator's and not a learner's growing
replay buffer.

Prints the resident set size every ``--every`` episodes, then one JSON line:
{"episodes", "curve": [[episode, rss_mb], ...], "growth_after_warmup_mb", "warmup", "limit_mb",
"proxies_spawned", "ok"}.
``ok``: the growth from episode ``--warmup`` to the last stays under ``--limit-mb``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def rss_mb(pid: int | str = "self") -> float:
    """A process's resident set size (Linux /proc; this process's peak from getrusage elsewhere)."""
    status = Path(f"/proc/{pid}/status")
    if status.exists():
        for line in status.read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=int, default=1000)
    p.add_argument("--scenario", default="merge_traffic", help="a .sumocfg or a shipped scenario's name")
    p.add_argument("--skills", default=str(ROOT / "results" / "merge" / "skills" / "set-0" / "skills.pt"))
    p.add_argument("--time-limit", type=float, default=20.0, help="seconds of simulated time per episode")
    p.add_argument("--every", type=int, default=50)
    p.add_argument("--warmup", type=int, default=100)
    p.add_argument("--limit-mb", type=float, default=50.0)
    p.add_argument("--child-sumo", action="store_true",
                   help="keep another env open first, so the measured env's SUMO runs in a child process (its memory "
                        "is measured with this process's)")
    p.add_argument("--leak-mb", type=float, default=0.0, help="a leak on purpose, MB an episode (to check the check)")
    p.add_argument("--learner", metavar="ALGO", help="train ALGO instead of running the rule policy: stage 2 as `train` "
                                                  "runs it, the learner here and --workers rollout processes (the curve "
                                                  "is the sum of all of them; the replay is kept small, so it is full "
                                                  "before the warm-up ends)")
    p.add_argument("--workers", type=int, default=1, help="with --learner: rollout worker processes")
    p.add_argument("--json", action="store_true", help="only the JSON line")
    args = p.parse_args(argv)

    from hero_sumo.learn.run.threads import one_thread

    one_thread()
    import hero_sumo
    from hero_sumo.learn.run.rollout import LearnedSkills
    from hero_sumo.learn.skills import load_skills
    from hero_sumo.task.controllers import RulePolicy

    if args.learner:
        return _learner_curve(args)
    holder = None
    if args.child_sumo:  # this one holds the process's libsumo
        holder = hero_sumo.parallel_env(args.scenario, level="option", seed=0, camera_size=32)
        holder.reset(seed=0)
    env = hero_sumo.parallel_env(args.scenario, level="option", seed=0, camera_size=32, time_limit=args.time_limit,
                                 skills=LearnedSkills(load_skills(args.skills)))
    env.reset(seed=0)
    sumo = env.unwrapped.cosim.sumo
    child = None if sumo.in_process else sumo._impl._proc.pid

    def resident() -> float:
        return rss_mb() + (rss_mb(child) if child is not None else 0.0)

    policy = RulePolicy()
    proxies = 0  # SUMO vehicles that got a Bullet proxy: the spawn / remove path under test
    curve, t0, leaked = [], time.perf_counter(), []
    warm = min(args.warmup, args.episodes)
    for ep in range(1, args.episodes + 1):
        env.reset(seed=ep)
        seen = set()
        while env.agents:
            env.step(policy(env))
            seen.update(env.unwrapped.cosim.world.proxies)
        proxies += len(seen)
        if args.leak_mb:  # fresh pages (malloc would first reuse the free heap SUMO's reloads leave), written: resident
            import mmap

            block = mmap.mmap(-1, int(args.leak_mb * 2**20))
            block.write(b"x" * len(block))
            leaked.append(block)
        if ep % args.every == 0 or ep in (1, warm, args.episodes):
            curve.append([ep, round(resident(), 1)])
            if not args.json:
                print(f"episode {ep:5d}  rss {curve[-1][1]:8.1f} MB  ({time.perf_counter() - t0:.0f} s)", flush=True)
    env.close()
    if holder is not None:
        holder.close()
    at_warm = next(mb for ep, mb in curve if ep == warm)
    growth = curve[-1][1] - at_warm
    per_episode = growth / max(args.episodes - warm, 1)
    print(json.dumps({"episodes": args.episodes, "scenario": args.scenario, "curve": curve, "warmup": warm,
                      "growth_after_warmup_mb": round(growth, 1), "growth_per_episode_mb": round(per_episode, 3),
                      "limit_mb": args.limit_mb, "proxies_spawned": proxies, "child_sumo": child is not None,
                      "ok": growth < args.limit_mb, "seconds": round(time.perf_counter() - t0, 1)}))
    return 0


def _learner_curve(args) -> int:
    """Stage 2 of ``args.learner`` through the rollout workers: the resident memory of this process
    (the learner and its updates) plus every worker's (SUMO, Bullet, the skills, the weights it
    restores each episode)."""
    from hero_sumo.learn.run.config import learner_fields, make_config
    from hero_sumo.learn.run.rollout import make_learner, option_env
    from hero_sumo.learn.run.workers import RolloutCollector
    from hero_sumo.learn.skills import load_skills

    cfg = make_config(args.scenario, algo=args.learner, episodes=args.episodes, skills_file=args.skills,
                      workers=args.workers, env={"camera_size": 32, "time_limit": args.time_limit},
                      learner={k: v for k, v in {"buffer_size": 128, "batch_size": 64, "learning_starts": 32,
                                                 "batch_episodes": 2}.items() if k in learner_fields(args.learner)})
    probe = option_env(None, load_skills(args.skills), cfg, seed=0)
    learner = make_learner(cfg, probe)
    probe.close()
    collector = RolloutCollector(cfg, args.skills, args.workers)
    curve, t0, leaked = [], time.perf_counter(), []
    warm = min(args.warmup, args.episodes)
    try:
        collector.start(learner, 1)
        for ep in range(1, args.episodes + 1):
            collector.next_episode(learner, ep)
            if args.leak_mb:
                import mmap

                block = mmap.mmap(-1, int(args.leak_mb * 2**20))
                block.write(b"x" * len(block))
                leaked.append(block)
            if ep % args.every == 0 or ep in (1, warm, args.episodes):
                pids = [w.proc.pid for w in collector.workers if w.proc.is_alive()]
                curve.append([ep, round(rss_mb() + sum(rss_mb(pid) for pid in pids), 1)])
                if not args.json:
                    print(f"episode {ep:5d}  rss {curve[-1][1]:8.1f} MB  ({len(pids)} workers, "
                          f"{time.perf_counter() - t0:.0f} s)", flush=True)
        restarts = collector.restarts
    finally:
        collector.close()
    at_warm = next(mb for ep, mb in curve if ep == warm)
    growth = curve[-1][1] - at_warm
    print(json.dumps({"episodes": args.episodes, "scenario": args.scenario, "learner": args.learner,
                      "workers": args.workers, "curve": curve, "warmup": warm, "growth_after_warmup_mb": round(growth, 1),
                      "growth_per_episode_mb": round(growth / max(args.episodes - warm, 1), 3), "limit_mb": args.limit_mb,
                      "worker_restarts": restarts, "ok": growth < args.limit_mb,
                      "seconds": round(time.perf_counter() - t0, 1)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
