"""Would cheaper physics settings keep the trajectories? Three robots on merge driven by the same
seeded random (v, omega), held for 1 s each, for 3 episodes of 30 s, under the reference settings
(60 Hz substeps, 20 solver iterations) and cheaper ones; prints, per setting, the largest distance
of any robot from where the reference has it, per episode and after 6 s, then one JSON line.
Issue 30 accepts a setting only within 1 cm over recorded episodes.

    python benchmarks/physics_settings.py [--episodes 3] [--steps 150]
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from hero_sumo.sim.cosim import CoSim

SETTINGS = [(60, 20), (60, 10), (60, 5), (40, 20), (30, 20)]  # (physics Hz, solver iterations)


def trajectory(hz: float, iterations: int, episodes: int, steps: int, seed: int = 0) -> np.ndarray:
    cs = CoSim("scenarios/merge.sumocfg", physics_hz=hz)
    cs.world.client.setPhysicsEngineParameter(numSolverIterations=iterations)
    rng, poses = np.random.default_rng(seed), []
    try:
        for ep in range(episodes):
            cs.reset(seed=ep)
            for k in range(steps):
                if k % 5 == 0:
                    cmd = {v: (float(rng.uniform(0.05, 0.25)), float(rng.uniform(-0.3, 0.3))) for v in cs.ids}
                cs.step(cmd)
                poses.append([cs.world.robots[v].pose()[:2] for v in cs.ids])
    finally:
        cs.close()
    return np.array(poses).reshape(episodes, steps, -1, 2)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--episodes", type=int, default=3)
    p.add_argument("--steps", type=int, default=150)
    a = p.parse_args(argv)
    ref = trajectory(*SETTINGS[0], a.episodes, a.steps)
    rows = []
    for hz, it in SETTINGS:
        d = np.linalg.norm(trajectory(hz, it, a.episodes, a.steps) - ref, axis=-1)  # (episodes, steps, robots)
        rows.append({"physics_hz": hz, "solver_iterations": it, "max_m_per_episode": d.max(axis=(1, 2)).round(4).tolist(),
                     "max_m_after_6s": float(d[:, min(29, a.steps - 1)].max().round(4))})
        print(f"{hz:3d} Hz, {it:2d} iterations: largest deviation per episode {rows[-1]['max_m_per_episode']} m, "
              f"after 6 s {rows[-1]['max_m_after_6s']} m")
    print(json.dumps({"rows": rows}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
