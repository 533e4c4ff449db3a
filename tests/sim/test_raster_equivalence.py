"""The raster camera draws today the images its first version drew, pixel for pixel, on recorded
scenes (tests/sim/data/record_raster_scenes.py says how they were recorded): three robots on
merge_traffic, three before 200 SUMO cars at 64x64 and 32x32, ten among 50 cars."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.sim.data.record_raster_scenes import SCENES, STEPS, scenario_of

DATA = np.load(Path(__file__).parent / "data" / "raster_scenes.npz")
FIELDS = ("body", "kind", "rotation", "position", "dims", "rgba")


@pytest.mark.parametrize("name,scenario,robots,vehicles,size", SCENES, ids=[s[0] for s in SCENES])
def test_raster_camera_draws_the_recorded_images(name, scenario, robots, vehicles, size, tmp_path):
    from hero_sumo.envs import parallel_env
    from hero_sumo.sim.sensors import SceneParts

    env = parallel_env(scenario_of(scenario, robots, vehicles, tmp_path), level="skill", seed=0, camera_size=size)
    try:
        env.reset(seed=0)
        camera = env.unwrapped.cosim.raster
        bodies = 0
        for layout, step in enumerate(STEPS):
            key = f"{name}/{step}/"
            parts = SceneParts(layout, *(DATA[key + f] for f in FIELDS))
            poses, own, expected = DATA[key + "poses"], DATA[key + "own"].tolist(), DATA[key + "images"]
            images = camera.render_many(poses, parts, own)
            np.testing.assert_array_equal(images, expected)
            bodies += int((expected != camera.render_many(poses, None, own)).any(-1).sum())
        assert bodies > 100 * len(STEPS)  # the scenes show bodies, not only the road
    finally:
        env.close()
