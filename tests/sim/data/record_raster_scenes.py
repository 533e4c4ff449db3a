"""Record the scenes of tests/sim/test_raster_equivalence.py: the bodies' visual shapes and the
cameras' poses at several steps of random driving, and the images the raster camera drew of them.
The committed raster_scenes.npz was drawn by the raster camera of commit 8c7c5be (a python loop
over the polygons and their spans), before the vectorised one replaced it:

    git show 8c7c5be:hero_sumo/sim/sensors/raster.py > /tmp/raster_8c7c5be.py
    python tests/sim/data/record_raster_scenes.py /tmp/raster_8c7c5be.py
"""

from __future__ import annotations

import importlib.util
import sys
import tempfile
from pathlib import Path

import numpy as np

# (name, shipped scenario or None for hero_sumo.sim.generate.straight_road, robots, vehicles, camera size)
SCENES = [
    ("merge_traffic", "merge_traffic", 3, 0, 64),
    ("straight_3x200", None, 3, 200, 64),
    ("straight_3x200_32", None, 3, 200, 32),
    ("straight_10x50", None, 10, 50, 32),
]
STEPS = (6, 14, 22)  # the control steps recorded


def scenario_of(scenario, robots, vehicles, folder) -> str:
    from hero_sumo.sim.generate import straight_road

    return scenario or str(straight_road(folder, robots=robots, vehicles=vehicles, name=f"r{robots}v{vehicles}"))


def main(raster_file: str) -> None:
    from hero_sumo.envs import parallel_env

    spec = importlib.util.spec_from_file_location("raster_reference", raster_file)
    ref = sys.modules["raster_reference"] = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ref)
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, scenario, robots, vehicles, size in SCENES:
            env = parallel_env(scenario_of(scenario, robots, vehicles, tmp), level="skill", seed=0, camera_size=size, time_limit=10**6)
            env.reset(seed=0)
            cs, rng = env.unwrapped.cosim, np.random.default_rng(0)
            camera = ref.RasterCamera(cs.raster.ground, cs.raster.config)
            for step in range(max(STEPS) + 1):
                if step in STEPS:
                    ids = list(cs.ids)
                    parts = cs.world.visual_snapshot()
                    poses = np.array([cs._camera_pose(v) for v in ids])
                    own = np.array([cs.world.robots[v].body for v in ids])
                    key = f"{name}/{step}/"
                    for field in ("body", "kind", "rotation", "position", "dims", "rgba"):
                        out[key + field] = getattr(parts, field)
                    out[key + "poses"], out[key + "own"] = poses, own
                    out[key + "images"] = camera.render_many(poses, ref.SceneParts(0, *(getattr(parts, f) for f in (
                        "body", "kind", "rotation", "position", "dims", "rgba"))), list(own))
                # forward and slightly turning, so that nobody leaves the road before the last step
                env.step({a: np.array([rng.uniform(0.1, 0.25), rng.uniform(-0.2, 0.2)], np.float32) for a in env.agents})
            env.close()
    np.savez_compressed(Path(__file__).with_name("raster_scenes.npz"), **out)


if __name__ == "__main__":
    main(sys.argv[1])
