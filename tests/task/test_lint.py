"""`scenario check`'s warnings: each likely mistake at robot scale, on files made here, warned once
with its fix; the shipped scenarios warn about nothing."""

import subprocess
import sys

import pytest

from hero_sumo.sim.scenario import Scenario, shipped_scenarios
from hero_sumo.task.lint import MIN_RADIUS, lint, min_radius
from tests.support import ROOT
from tests.support.scenarios import ROBOT_VTYPES, build_net, curved_net, write_scenario

LEARNERS = ('<vehicle id="learner_0" type="robot" route="r" depart="0" departLane="0" departPos="1.2"/>'
            '<vehicle id="learner_1" type="robot" route="r" depart="0" departLane="1" departPos="1.0"/>')


def _warnings(cfg):
    return lint(Scenario.load(cfg))


def test_the_shipped_scenarios_warn_about_nothing():
    assert {n: _warnings(p) for n, p in shipped_scenarios().items() if _warnings(p)} == {}


def test_a_car_scale_net_is_named_with_the_lane_width_to_give(tmp_path):
    net = build_net(tmp_path, "wide", '<edge id="road" from="a" to="b" numLanes="2" speed="0.2"/>',
                    '<node id="a" x="0" y="0"/><node id="b" x="30" y="0"/>')  # netconvert's default 3.2 m lanes
    (w,) = _warnings(write_scenario(tmp_path, net, LEARNERS))
    assert "wide.net.xml: lanes of a car's width on edge(s) road (3.2 m)" in w and "--default.lanewidth 0.3" in w


def test_car_scale_traffic_and_a_vehicle_of_no_known_type(tmp_path, nets):
    vtypes = ROBOT_VTYPES + '<vType id="sedan" length="4.5" width="1.8" maxSpeed="13.9"/>'
    cfg = write_scenario(tmp_path, nets["straight"], LEARNERS + '<vehicle id="c" type="sedan" route="r" depart="0" departLane="1" '
                         'departPos="8"/><vehicle id="d" type="DEFAULT_VEHTYPE" route="r" depart="0" departLane="0" departPos="9"/>',
                         vtypes=vtypes)
    w = _warnings(cfg)
    assert any("vType 'sedan' is 4.5 m long with maxSpeed 13.9 m/s, a car's" in x for x in w)
    assert any("vehicle 'd' has no vType hero_sumo knows (SUMO's default: a 5 m car" in x for x in w)


@pytest.mark.parametrize("pos, says", [(1.3, "overlap"), (1.44, "are 0.04 m apart, less than the minGap 0.05 m")])
def test_starts_that_overlap_or_sit_closer_than_the_min_gap(tmp_path, nets, pos, says):
    cfg = write_scenario(tmp_path, nets["straight"], LEARNERS + f'<vehicle id="learner_2" type="robot" route="r" depart="0" '
                         f'departLane="0" departPos="{pos}"/>')
    (w,) = _warnings(cfg)
    assert "'learner_0' (departPos 1.2) and 'learner_2'" in w and says in w and "at least length + minGap (0.25 m)" in w


def test_traffic_entering_behind_faster_than_the_robots_can_drive(tmp_path, nets):
    vtypes = ROBOT_VTYPES + '<vType id="quick" length="0.2" width="0.15" minGap="0.05" maxSpeed="0.3"/>'
    fast = '<flow id="f" type="quick" route="r" begin="0" end="30" period="10" departLane="1" departPos="0"/>'
    (w,) = _warnings(write_scenario(tmp_path, nets["straight"], LEARNERS + fast, vtypes=vtypes))
    assert "flow 'f' (vType 'quick', maxSpeed 0.3 m/s) enters behind the robots faster than their fastest option" in w
    ahead = '<vehicle id="v" type="quick" route="r" depart="0" departLane="1" departPos="6"/>'  # it drives away
    assert _warnings(write_scenario(tmp_path, nets["straight"], LEARNERS + ahead, vtypes=vtypes)) == []


def test_a_curve_tighter_than_keep_lane_follows(tmp_path, nets):
    assert _warnings(write_scenario(tmp_path, nets["curved"], LEARNERS)) == []  # 3 m radius
    tight = curved_net(tmp_path / "tight", radius=0.8, sweep_deg=90)
    (w,) = _warnings(write_scenario(tmp_path, tight, LEARNERS))
    assert "curve tighter than a robot keeping its lane follows" in w and f"at least {MIN_RADIUS:.1f} m" in w


def test_the_radius_of_a_polyline_ignores_the_centimetre_rounding_of_a_net():
    import numpy as np

    t = np.linspace(0.0, np.pi / 2, 60)
    arc = np.round(np.stack([2.0 * np.cos(t), 2.0 * np.sin(t)], axis=1), 2)
    assert min_radius(arc) == pytest.approx(2.0, rel=0.05)
    assert min_radius(np.array([[0.0, 0.0], [5.0, 0.0], [10.0, 0.0]])) == float("inf")


def test_scenario_check_prints_the_warnings(tmp_path, nets):
    cfg = write_scenario(tmp_path, nets["straight"], LEARNERS + '<vehicle id="learner_2" type="robot" route="r" depart="0" '
                         'departLane="0" departPos="1.3"/>')
    res = subprocess.run([sys.executable, "-m", "hero_sumo", "scenario", "check", str(cfg)], cwd=ROOT, capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 0 and res.stdout.count("warning: ") == 1 and "overlap" in res.stdout
