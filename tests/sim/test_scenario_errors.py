"""Every bad input raises ScenarioError naming the file at fault, before SUMO starts; the process
stays usable and a good scenario loads right after."""

from pathlib import Path

import pytest

from hero_sumo.sim.scenario import Scenario, ScenarioError
from tests.support import MERGE
from tests.support.scenarios import ROBOT_VTYPES, write_scenario

LEARNER = '<vehicle id="l" type="robot" route="r" depart="0" departLane="0" departPos="1.0"/>'


def _expect(path_part, fn):
    with pytest.raises(ScenarioError) as err:
        fn()
    assert Path(err.value.path).name == path_part, err.value
    assert path_part in str(err.value)
    return err.value


def test_missing_sumocfg(tmp_path):
    e = _expect("nope.sumocfg", lambda: Scenario.load(tmp_path / "nope.sumocfg"))
    assert "not found" in e.reason


def test_malformed_sumocfg(tmp_path):
    (tmp_path / "bad.sumocfg").write_text("<configuration><input>")
    e = _expect("bad.sumocfg", lambda: Scenario.load(tmp_path / "bad.sumocfg"))
    assert "malformed XML" in e.reason


def test_sumocfg_with_an_option_sumo_does_not_know(tmp_path, nets):
    cfg = write_scenario(tmp_path, nets["straight"], LEARNER)
    cfg.write_text(cfg.read_text().replace("<time>", '<time><stpe-length value="0.1"/>'))
    e = _expect(cfg.name, lambda: Scenario.load(cfg))
    assert "stpe-length" in e.reason


def test_net_file_given_as_sumocfg(nets):
    e = _expect(nets["straight"].name.replace(".net.xml", ".net.xml"), lambda: Scenario.load(Path(str(nets["straight"]))))
    assert "sumocfg" in e.reason or "configuration" in e.reason


def test_missing_net_file(tmp_path):
    (tmp_path / "s.rou.xml").write_text(f"<routes>{ROBOT_VTYPES}</routes>")
    cfg = tmp_path / "s.sumocfg"
    cfg.write_text('<configuration><input><net-file value="gone.net.xml"/><route-files value="s.rou.xml"/></input></configuration>')
    _expect("gone.net.xml", lambda: Scenario.load(cfg))


def test_no_net_file_option(tmp_path):
    cfg = tmp_path / "s.sumocfg"
    cfg.write_text('<configuration><input><route-files value="s.rou.xml"/></input></configuration>')
    e = _expect("s.sumocfg", lambda: Scenario.load(cfg))
    assert "net-file" in e.reason


def test_malformed_net_file(tmp_path, nets):
    net = tmp_path / "broken.net.xml"
    net.write_text(nets["straight"].read_text()[:500])
    cfg = write_scenario(tmp_path, nets["straight"], LEARNER)
    cfg.write_text(cfg.read_text().replace(str(nets["straight"].resolve()), str(net)))
    _expect("broken.net.xml", lambda: Scenario.load(cfg))


def test_missing_route_file(tmp_path, nets):
    cfg = write_scenario(tmp_path, nets["straight"], LEARNER)
    (tmp_path / "s.rou.xml").unlink()
    _expect("s.rou.xml", lambda: Scenario.load(cfg))


def test_malformed_route_file(tmp_path, nets):
    cfg = write_scenario(tmp_path, nets["straight"], LEARNER)
    (tmp_path / "s.rou.xml").write_text("<routes><vType id='x'></routes>")
    _expect("s.rou.xml", lambda: Scenario.load(cfg))


def test_no_learner(tmp_path, nets):
    cfg = write_scenario(tmp_path, nets["straight"], '<vehicle id="c" type="car" route="r" depart="0"/>')
    e = _expect("s.sumocfg", lambda: Scenario.load(cfg))
    assert "hero_sumo.role" in e.reason


@pytest.mark.parametrize(
    "vehicle, words",
    [
        ('<vehicle id="l" type="robott" route="r" depart="0"/>', "vType 'robott'"),
        ('<vehicle id="l" type="robot" route="nowhere" depart="0"/>', "route 'nowhere'"),
        ('<vehicle id="l" type="robot" depart="0"/>', "no route"),
        ('<vehicle id="l" type="robot" depart="0"><route edges="road ghost"/></vehicle>', "ghost"),
        ('<vehicle id="l" type="robot" route="r" depart="0" departLane="5"/>', "departLane 5"),
        ('<vehicle id="l" type="robot" route="r" depart="0" departPos="random"/>', "departPos"),
        ('<vehicle id="l" type="robot" route="r" depart="0" departPos="99"/>', "outside lane"),
        ('<vehicle id="l" type="robot" route="r" depart="12"/>', "departs at 12"),
        ('<flow id="l" type="robot" route="r" begin="0" number="2"/>', "<flow>"),
    ],
)
def test_bad_learner_declarations(tmp_path, nets, vehicle, words):
    cfg = write_scenario(tmp_path, nets["straight"], vehicle)
    e = _expect("s.rou.xml", lambda: Scenario.load(cfg))
    assert words in e.reason


def test_learner_with_sumo_default_size(tmp_path, nets):
    vtypes = '<vType id="robot"><param key="hero_sumo.role" value="learner"/></vType>'
    cfg = write_scenario(tmp_path, nets["straight"], '<vehicle id="l" type="robot" route="r" depart="0" departPos="6"/>', vtypes=vtypes)
    e = _expect("s.rou.xml", lambda: Scenario.load(cfg))
    assert "length" in e.reason


def test_unknown_role(tmp_path, nets):
    vtypes = ROBOT_VTYPES.replace('value="blocker"', 'value="bloker"')
    cfg = write_scenario(tmp_path, nets["straight"], LEARNER, vtypes=vtypes)
    e = _expect("s.rou.xml", lambda: Scenario.load(cfg))
    assert "bloker" in e.reason


def test_learners_that_sumo_cannot_insert_name_the_route_file(tmp_path, nets, cosim_factory):
    twins = LEARNER + LEARNER.replace('id="l"', 'id="m"')
    cfg = write_scenario(tmp_path, nets["straight"], twins)
    scenario = Scenario.load(cfg)  # statically fine ...
    cs = cosim_factory(scenario)
    with pytest.raises(ScenarioError) as err:  # ... but they overlap: SUMO delays one
        cs.reset(seed=0)
    assert Path(err.value.path).name == "s.rou.xml" and "m" in err.value.reason


def test_process_stays_usable_after_bad_inputs(tmp_path, cosim_factory):
    for bad in ("missing.sumocfg", "also_missing.sumocfg"):
        with pytest.raises(ScenarioError):
            Scenario.load(tmp_path / bad)
    cs = cosim_factory(MERGE)
    learners = cs.reset(seed=0)
    assert sorted(learners) == ["learner_0", "learner_1", "learner_2"]
    assert cs.step({v: (0.1, 0.0) for v in learners})["learner_0"].speed > 0.05
