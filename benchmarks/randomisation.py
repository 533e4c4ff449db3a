"""python benchmarks/randomisation.py NAME=SKILLS.pt [NAME=SKILLS.pt ...] [--episodes 30] [--out FILE]

What domain randomisation is for: sets of skills (e.g. one trained on the nominal env and one
trained with ``train --skills-only --skills-env ...``) each evaluated greedily on the nominal
skill-level env and on a randomised one (``RANDOMISED``, drawn per episode from the episode's
seed), on the same seeds. Lane keeping's mean |deviation| from the lane centre (metres; an off-road
step counts 1 m) and the lane change success rate, as ``evaluate_skills`` measures them for
skills_eval.json.

Prints a markdown table, then one JSON line {"randomised": {...}, "episodes", "rows": [...]};
``--out`` also writes that JSON (atomically).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# the randomised env of the table: the camera's noise, brightness and pose, the actuation's latency
# and wheel noise, and the robot's mass, wheel friction and wheel radius (the skills read no lidar)
RANDOMISED = dict(camera_noise=8.0, camera_brightness=0.25, camera_pose_offset=0.03, actuation_latency=1,
                  wheel_speed_noise=0.05, mass_scale=(0.8, 1.25), wheel_friction=(0.6, 1.0), wheel_radius_scale=(0.95, 1.05))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("skills", nargs="+", metavar="NAME=SKILLS.pt")
    p.add_argument("--scenario", default=str(ROOT / "scenarios" / "skills.sumocfg"))
    p.add_argument("--episodes", type=int, default=30, help="episodes of each kind (lane keeping, lane change)")
    p.add_argument("--seed", type=int, default=30_000, help="first evaluation seed (apart from training and validation)")
    p.add_argument("--out", type=Path)
    args = p.parse_args(argv)

    from hero_sumo.learn.run.threads import one_thread
    from hero_sumo.learn.skills import evaluate_skills, load_skills

    one_thread()
    named = []
    for item in args.skills:
        name, sep, path = item.partition("=")
        if not sep or not Path(path).is_file():
            print(f"error: expected NAME=SKILLS.pt with an existing file, got {item!r}", file=sys.stderr)
            return 2
        named.append((name, path))
    rows = []
    print("| skills | evaluated on | lane keep mean abs deviation (m) | lane change success | s |")
    print("|---|---|---|---|---|")
    for name, path in named:
        agent = load_skills(path)
        for env_name, env_kw in (("nominal", {}), ("randomised", RANDOMISED)):
            t0 = time.perf_counter()
            r = evaluate_skills(args.scenario, agent, episodes=args.episodes, seed=args.seed, env_kw=env_kw)
            row = {"skills": name, "file": str(path), "env": env_name, **r, "time_s": time.perf_counter() - t0}
            rows.append(row)
            print(f"| {name} | {env_name} | {r['lane_keep_mean_abs_deviation']:.4f} | "
                  f"{r['lane_change_success_rate']:.2f} ({r['lane_changes']}) | {row['time_s']:.0f} |", flush=True)
    record = {"randomised": RANDOMISED, "episodes": args.episodes, "seed": args.seed, "scenario": args.scenario, "rows": rows}
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=args.out.parent, suffix=".tmp")
        with os.fdopen(fd, "w") as fh:
            json.dump(record, fh, indent=2)
        os.replace(tmp, args.out)
    print(json.dumps(record))
    return 0


if __name__ == "__main__":
    sys.exit(main())
