import numpy as np
import pytest

from hero_sumo.sim.bullet import BulletWorld
from hero_sumo.sim.scenario import Scenario
from hero_sumo.sim.sensors import Camera, Lidar
from hero_sumo.vehicle_dynamics import RobotSpec
from tests.support import MERGE


@pytest.fixture
def world():
    w = BulletWorld(Scenario.load(MERGE).geometry)
    yield w
    w.close()


def test_lidar_reads_a_box_at_a_known_distance(world):
    lidar = Lidar(world.client)
    world.spawn_proxy("box", 0.20, 0.15, 0.08, (1, 0, 0))
    world.move_proxy("box", 0.80 + 0.10, 0.0, 0.0)  # near face 0.80 m ahead
    world.spawn_proxy("side", 0.20, 0.15, 0.08, (1, 0, 0))
    world.move_proxy("side", 0.0, 0.50 + 0.075, 0.0)  # near face 0.50 m to the left
    scan = lidar.scan([(0.0, 0.0, 0.0)])[0] * lidar.config.range
    assert scan[0] == pytest.approx(0.80, abs=0.01)
    assert scan[90] == pytest.approx(0.50, abs=0.01)
    assert scan[180] == pytest.approx(lidar.config.range)  # nothing behind
    assert scan[270] == pytest.approx(lidar.config.range)


def test_lidar_rays_turn_with_the_robot_and_batch_over_robots(world):
    lidar = Lidar(world.client)
    world.spawn_proxy("box", 0.20, 0.15, 0.08, (1, 0, 0))
    world.move_proxy("box", 0.0, 0.60 + 0.10, np.pi / 2)  # near face 0.60 m along +y
    scans = lidar.scan([(0.0, 0.0, np.pi / 2), (0.0, 0.0, 0.0)]) * lidar.config.range
    assert scans.shape == (2, 360)
    assert scans[0, 0] == pytest.approx(0.60, abs=0.01)  # facing it
    assert scans[1, 90] == pytest.approx(0.60, abs=0.01)  # it is on the left
    assert scans[1, 0] == pytest.approx(lidar.config.range)


def test_lidar_sees_other_robots(world):
    lidar = Lidar(world.client)
    other = world.add_robot("other", RobotSpec())
    other.place(0.5 + 0.1, 0.0, 0.0)
    assert lidar.scan([(0.0, 0.0, 0.0)])[0, 0] * lidar.config.range == pytest.approx(0.50, abs=0.01)


def _white(img):
    return np.all(img > 200, axis=-1)


def test_camera_sees_lane_markings_on_the_road_and_none_on_grass(world):
    cam = Camera(world.client)
    lane0 = world.frame.to_bullet(3.0, -0.15)
    on_road = cam.render((*lane0, 0.0))
    assert on_road.shape == (64, 64, 3) and on_road.dtype == np.uint8
    lower = on_road[32:]
    assert _white(lower).sum() >= 20  # edge line and dashed centre line
    left, right = _white(lower[:, :32]).sum(), _white(lower[:, 32:]).sum()
    assert left > 0 and right > 0  # markings on both sides of lane 0
    grass = cam.render((*world.frame.to_bullet(3.0, -3.0), 0.0))
    assert _white(grass[32:]).sum() == 0


def test_camera_image_changes_when_a_car_is_ahead(world):
    cam = Camera(world.client)
    pose = (*world.frame.to_bullet(3.0, -0.15), 0.0)
    empty = cam.render(pose).astype(int)
    world.spawn_proxy("car", 0.20, 0.15, 0.08, (1.0, 0.0, 0.0))
    world.move_proxy("car", pose[0] + 0.4, pose[1], 0.0)
    with_car = cam.render(pose).astype(int)
    changed = np.abs(with_car - empty).sum(axis=-1) > 60
    assert changed.sum() > 100
    red = (with_car[..., 0] > 150) & (with_car[..., 1] < 80)
    cols = np.nonzero(red.any(axis=0))[0]
    assert 20 < cols.mean() < 44  # the car is in the middle of the view


# -- the raster camera: TinyRenderer's image of the same Bullet scene -------------------------------


def _drive(env, steps, seed=0):
    """Random in-bounds (v, ω) for a while: robots and SUMO's cars in all kinds of poses."""
    rng = np.random.default_rng(seed)
    space = env.action_space(env.possible_agents[0])
    for _ in range(steps):
        env.step({a: rng.uniform(space.low, space.high).astype(np.float32) for a in env.agents})
        if not env.agents:
            env.reset()


def _agreement(env, size):
    """Fraction of pixels whose channels all lie within 8 levels of TinyRenderer's, per image."""
    from hero_sumo.sim.sensors import Camera, CameraConfig, RasterCamera

    cs = env.unwrapped.cosim
    cfg = CameraConfig(width=size, height=size)
    tiny, raster = Camera(cs.world.client, cfg), RasterCamera(cs.world.ground_view, cfg)
    ids = list(env.agents)
    poses = [cs._bullet_poses[a] for a in ids]
    ref = np.stack([tiny.render(p) for p in poses]).astype(int)
    ours = raster.render_many(poses, cs.world.visual_snapshot(), [cs.world.robots[a].body for a in ids]).astype(int)
    bodies = np.abs(ref - raster.render_many(poses).astype(int)).max(-1) > 30  # pixels where a robot or car stands
    return (np.abs(ref - ours).max(-1) <= 8).mean(axis=(1, 2)), bodies


@pytest.mark.parametrize("road", ["straight", "curved"])
def test_raster_camera_matches_tinyrenderer_with_cars_in_view(road, nets, tmp_path):
    import hero_sumo
    from tests.support.scenarios import write_scenario

    net = MERGE if road == "straight" else None
    if road == "curved":  # robots in both lanes of an arc, a blocker ahead of them, a SUMO car behind
        vehicles = ('<vehicle id="blocker" type="plodder" route="r" depart="0" departLane="0" departPos="1.6" departSpeed="0.03"/>'
                    '<vehicle id="a" type="robot" route="r" depart="0" departLane="0" departPos="1.0"/>'
                    '<vehicle id="b" type="robot" route="r" depart="0" departLane="1" departPos="1.3"/>'
                    '<vehicle id="car" type="car" route="r" depart="0" departLane="1" departPos="0.5"/>')
        net = write_scenario(tmp_path, nets["curved"], vehicles)
    env = hero_sumo.parallel_env(net, level="skill", seed=3, camera_size=64)
    env.reset(seed=3)
    worst, body_pixels = 1.0, 0
    for _ in range(6):
        frac, bodies = _agreement(env, 64)
        worst = min(worst, float(frac.min()))
        body_pixels += int(bodies.sum())
        _drive(env, 8)
    env.close()
    assert body_pixels > 200, "robots and cars must be in view for the comparison to mean something"
    assert worst >= 0.95


def test_raster_camera_draws_the_ground_exactly_where_nothing_stands(world):
    from hero_sumo.sim.sensors import Camera, CameraConfig, RasterCamera

    cfg = CameraConfig(width=64, height=64)
    pose = (*world.frame.to_bullet(3.0, -0.15), 0.3)
    ref = Camera(world.client, cfg).render(pose).astype(int)
    ours = RasterCamera(world.ground_view, cfg).render(pose).astype(int)
    assert (np.abs(ref - ours).max(-1) <= 2).mean() >= 0.99  # texels, grass and sky alike


def test_raster_camera_is_the_default_and_tinyrenderer_stays_available():
    import hero_sumo

    images = {}
    for renderer in ("raster", "tiny"):
        env = hero_sumo.parallel_env(MERGE, level="skill", seed=0, camera_renderer=renderer)
        obs, _ = env.reset(seed=0)
        images[renderer] = np.stack([obs[a]["image"] for a in env.agents]).astype(int)
        env.close()
    assert (np.abs(images["raster"] - images["tiny"]).max(-1) <= 8).mean() >= 0.95
    with pytest.raises(ValueError, match="camera_renderer"):
        hero_sumo.parallel_env(MERGE, level="skill", camera_renderer="opengl").reset(seed=0)


# -- the lidar casts only the rays that can reach a body ------------------------------------------------


def _masked_against_every_ray(env, rounds: int, steps: int) -> int:
    """Drive ``rounds`` times ``steps`` steps; after each, the masked scan must equal casting every
    ray; the rays that hit something, summed."""
    cs = env.unwrapped.cosim
    hits = 0
    for k in range(rounds):
        _drive(env, steps, seed=k)
        ids = list(env.agents)
        every = cs.lidar.scan([cs._bullet_poses[a] for a in ids])
        masked = cs.scan(ids)
        hits += int((every < 1.0).sum())
        np.testing.assert_array_equal(np.stack([masked[a] for a in ids]), every)
    return hits


def test_masked_lidar_reads_exactly_what_casting_every_ray_reads():
    import hero_sumo

    env = hero_sumo.parallel_env(MERGE, level="skill", seed=1, skill_sensors=("lidar",))
    env.reset(seed=1)
    hits = _masked_against_every_ray(env, 15, 6)
    env.close()
    assert hits > 100  # the robots saw each other and the blocker


def test_masked_lidar_on_a_crowded_generated_road_reads_what_casting_every_ray_reads(tmp_path):
    import hero_sumo
    from hero_sumo.sim.generate import straight_road

    env = hero_sumo.parallel_env(straight_road(tmp_path, robots=10, vehicles=40), level="skill", seed=2,
                                 skill_sensors=("lidar",))
    env.reset(seed=2)
    assert len(env.agents) == 10 and len(env.unwrapped.cosim.traffic) == 40
    hits = _masked_against_every_ray(env, 6, 4)
    env.close()
    assert hits > 500


# -- the raster camera's coverage rule ----------------------------------------------------------------


def _inside_convex(poly, x, y):
    """Reference: the sample point (x, y) is inside the convex polygon or on its boundary."""
    e = np.roll(poly, -1, axis=0) - poly
    cross = e[:, 0] * (y - poly[:, 1]) - e[:, 1] * (x - poly[:, 0])
    return bool((cross >= -1e-9).all() or (cross <= 1e-9).all())


def test_paint_polygons_paints_the_sample_points_inside_in_painters_order():
    import cv2

    from hero_sumo.sim.sensors import paint_polygons

    rng = np.random.default_rng(0)
    painted = 0
    for _ in range(40):
        polys, colours, cams = [], [], []
        for k in range(2):
            for _ in range(int(rng.integers(0, 6))):
                pts = rng.uniform(-6, 22, size=(int(rng.integers(3, 8)), 2))
                if rng.random() < 0.3:
                    pts = np.round(pts)  # vertices and edges right on sample points
                hull = cv2.convexHull(pts.astype(np.float32))[:, 0].astype(np.float64)
                polys.append(hull if rng.random() < 0.5 else hull[::-1])  # either winding
                colours.append(tuple(int(v) for v in rng.integers(0, 255, 3)))
                cams.append(k)
        images = np.full((2, 16, 16, 3), 255, np.uint8)
        paint_polygons(images, polys, colours, cams)
        expected = np.full_like(images, 255)
        for poly, colour, k in zip(polys, colours, cams, strict=True):
            area = np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1])
            if abs(area) <= 1e-9:
                continue
            for r in range(16):
                for c in range(16):
                    if _inside_convex(poly, c, r):
                        expected[k, r, c] = colour
        np.testing.assert_array_equal(images, expected)
        painted += int((expected != 255).any(-1).sum())
    assert painted > 1000


def test_raster_camera_draws_objects_the_size_tinyrenderer_does():
    """At 32x32 a robot ahead is a few dozen pixels: painting the pixels an edge crosses (OpenCV's
    rule) made them a quarter larger than TinyRenderer's, and skills trained on one misread the other."""
    import hero_sumo
    from hero_sumo.sim.sensors import Camera, CameraConfig, RasterCamera

    env = hero_sumo.parallel_env(MERGE, level="skill", seed=3, camera_size=32)
    env.reset(seed=3)
    cs = env.unwrapped.cosim
    cfg = CameraConfig(width=32, height=32)
    tiny, raster = Camera(cs.world.client, cfg), RasterCamera(cs.world.ground_view, cfg)
    counts = np.zeros(2)
    for step in range(30):
        _drive(env, 4, seed=step)
        ids = list(env.agents)
        poses = [cs._bullet_poses[a] for a in ids]
        ground = raster.render_many(poses).astype(int)
        ref = np.stack([tiny.render(p) for p in poses]).astype(int)
        ours = raster.render_many(poses, cs.world.visual_snapshot(), [cs.world.robots[a].body for a in ids]).astype(int)
        counts += [(np.abs(ref - ground).max(-1) > 30).sum(), (np.abs(ours - ground).max(-1) > 30).sum()]
    env.close()
    assert counts[0] > 500
    assert counts[1] / counts[0] == pytest.approx(1.0, abs=0.03)
