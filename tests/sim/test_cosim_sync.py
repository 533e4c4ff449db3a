"""Both simulators hold the same world at the same instant: a robot moved in Bullet stands at the same
pose in SUMO, a SUMO vehicle at its SUMO pose in Bullet, whatever the net's offset."""

import math

import pytest

from tests.support.scenarios import write_scenario


def _front_from_centre(x, y, yaw, length):
    return x + length / 2 * math.cos(yaw), y + length / 2 * math.sin(yaw)


def _scenario(nets, kind, tmp_path):
    lane = "0"
    vehicles = (
        f'<vehicle id="car" type="car" route="r" depart="0" departLane="{lane}" departPos="1.5" departSpeed="0.1"/>'
        '<vehicle id="learner" type="robot" route="r" depart="0" departLane="1" departPos="1.0" departSpeed="0"/>'
    )
    return write_scenario(tmp_path, nets[kind], vehicles)


@pytest.mark.parametrize("kind", ["straight", "curved"])
def test_learner_moved_in_bullet_is_at_the_same_pose_in_sumo(nets, kind, tmp_path, cosim_factory):
    cs = cosim_factory(_scenario(nets, kind, tmp_path))
    cs.reset(seed=3)
    omega = 0.0 if kind == "straight" else 0.1 / 3.15  # follow the arc of lane 1 (radius about 3.15 m)
    worst = 0.0
    for _ in range(30):
        learners = cs.step({"learner": (0.1, omega)})
        me = learners["learner"]
        fx, fy = _front_from_centre(me.x, me.y, me.yaw, 0.20)
        sx, sy, angle, lane = cs.sumo_state.learners["learner"]
        worst = max(worst, math.hypot(sx - fx, sy - fy))
        assert (90.0 - angle) % 360 == pytest.approx(math.degrees(me.yaw) % 360, abs=0.5)
        assert lane.startswith(me.edge_id)
    assert worst < 0.01


@pytest.mark.parametrize("kind", ["straight", "curved"])
def test_sumo_vehicle_is_at_its_sumo_pose_in_bullet(nets, kind, tmp_path, cosim_factory):
    cs = cosim_factory(_scenario(nets, kind, tmp_path))
    cs.reset(seed=3)
    client, frame = cs.world.client, cs.world.frame
    moved = 0.0
    for _ in range(30):
        cs.step({"learner": (0.0, 0.0)})
        sx, sy, angle, speed, _ = cs.sumo_state.traffic["car"]
        (bx, by, _), q = client.getBasePositionAndOrientation(cs.world.proxies["car"])
        yaw = 2 * math.atan2(q[2], q[3])
        fx, fy = _front_from_centre(bx + frame.origin_x, by + frame.origin_y, yaw, 0.20)
        assert math.hypot(fx - sx, fy - sy) < 0.01
        assert math.radians(90.0 - angle) == pytest.approx(yaw, abs=0.01) or abs(abs(math.radians(90 - angle) - yaw) - 2 * math.pi) < 0.01
        moved += speed * cs.dt
    assert moved > 0.5  # the car really drove


def test_network_offset_is_handled(tmp_path, cosim_factory):
    """A net far from (0, 0): Bullet works near its origin, poses still agree in net coordinates."""
    from tests.support.scenarios import build_net

    net = build_net(tmp_path, "far", '<edge id="road" from="a" to="b" numLanes="2" width="0.3" speed="0.2" spreadType="center"/>',
                    '<node id="a" x="5000" y="-3000"/><node id="b" x="5010" y="-3000"/>')
    cfg = write_scenario(tmp_path, net, '<vehicle id="learner" type="robot" route="r" depart="0" departLane="0" departPos="1.0"/>')
    cs = cosim_factory(cfg)
    learners = cs.reset(seed=0)
    assert learners["learner"].x == pytest.approx(5000.9, abs=0.01)
    assert abs(cs.world.robots["learner"].pose()[0]) < 10  # Bullet coordinates stay small
    me = cs.step({"learner": (0.1, 0.0)})["learner"]
    fx, fy = _front_from_centre(me.x, me.y, me.yaw, 0.2)
    sx, sy, _, _ = cs.sumo_state.learners["learner"]
    assert math.hypot(sx - fx, sy - fy) < 0.01
