"""python benchmarks/deploy_latency.py [RUN_DIR] [--reps 500]

Inference time per control step of one robot, exported (onnxruntime) against the run's torch
modules, on the same recorded observations: the high-level actor (lidar, speed, lane -> option
scores; HERO's with its opponent model) and the skills (camera image -> (v, ω)). One thread each,
batch 1, as a robot-side node runs them. Exports RUN_DIR into a temporary folder first and prints
the files' sizes.

Prints a table, then one JSON line {"run", "sizes_kb", "ms": {...}, "reps"}.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _time(fn, reps: int) -> float:
    for _ in range(min(20, reps)):
        fn()
    t0 = time.perf_counter()
    for _ in range(reps):
        fn()
    return (time.perf_counter() - t0) / reps * 1e3


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dir", nargs="?", type=Path, default=ROOT / "results" / "merge" / "hero-s0")
    p.add_argument("--reps", type=int, default=500)
    args = p.parse_args(argv)

    import onnxruntime as ort
    import torch

    import hero_sumo
    from hero_sumo.deploy.export import export_run
    from hero_sumo.learn.checkpoints import safe_load
    from hero_sumo.learn.run.config import config_from_json
    from hero_sumo.learn.run.rollout import make_learner
    from hero_sumo.learn.run.threads import one_thread
    from hero_sumo.learn.skills import load_skills, preprocess_image, skill_extras

    one_thread()
    run = args.run_dir
    cfg = config_from_json(json.loads((run / "config.json").read_text()))
    out = Path(tempfile.mkdtemp(prefix="hero_export_"))
    t0 = time.perf_counter()
    export_run(run, out)
    export_s = time.perf_counter() - t0
    spec = json.loads((out / "controller.json").read_text())
    sizes = {f.name: round(f.stat().st_size / 1024, 1) for f in sorted(out.glob("*.onnx"))}

    env = hero_sumo.parallel_env(cfg.scenario, level="skill", seed=1, camera_size=32, skill_sensors=("camera", "lidar"))
    learner = make_learner(cfg, hero_sumo.parallel_env(cfg.scenario, level="option", **cfg.env))
    learner.load_state_dict(safe_load(run / "checkpoints" / "best.pt")["learner"])
    skills = load_skills(run / "skills.pt")
    obs, _ = env.reset(seed=1)
    agent = spec["learners"][0]
    o = obs[agent]
    env.close()

    opts = ort.SessionOptions()
    opts.intra_op_num_threads = opts.inter_op_num_threads = 1
    high = ort.InferenceSession(str(out / spec["high_level"][agent]), opts)
    low = ort.InferenceSession(str(out / spec["skills"]), opts)
    feed_h = {"lidar": o["lidar"][None], "speed": np.clip(o["speed"], -1, 1)[None], "lane": o["lane"][None]}
    extras = skill_extras(o)[None]
    feed_l = {"image": o["image"][None], "extras": extras}

    i = spec["learners"].index(agent)

    def torch_high():
        flat = learner.featurize({"lidar": o["lidar"], "speed": np.clip(o["speed"], -1, 1), "lane": o["lane"]})
        stacked = np.zeros((learner.n, 1, flat.shape[0]), np.float32)
        stacked[i, 0] = flat
        with torch.no_grad():
            return learner.policy(torch.from_numpy(stacked))[i]

    def torch_low():
        return skills.act(preprocess_image(o["image"], 32)[None], extras, deterministic=True)

    ms = {"onnx_high_level": _time(lambda: high.run(None, feed_h), args.reps),
          "torch_high_level": _time(torch_high, args.reps),
          "onnx_skills": _time(lambda: low.run(None, feed_l), args.reps),
          "torch_skills": _time(torch_low, args.reps)}
    ms["onnx_step"] = ms["onnx_high_level"] + ms["onnx_skills"]
    ms["torch_step"] = ms["torch_high_level"] + ms["torch_skills"]
    print(f"export of {run}: {export_s:.1f} s; " + ", ".join(f"{k} {v} KB" for k, v in sizes.items()))
    print("| part | onnxruntime ms | torch ms |\n|---|---|---|")
    for part in ("high_level", "skills", "step"):
        print(f"| {part} | {ms['onnx_' + part]:.3f} | {ms['torch_' + part]:.3f} |")
    print(json.dumps({"run": str(run), "export_s": export_s, "sizes_kb": sizes, "ms": ms, "reps": args.reps}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
