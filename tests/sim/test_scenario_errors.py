"""Every bad input raises ScenarioError naming the file at fault, before SUMO starts; the process
stays usable and a good scenario loads right after."""

import warnings
import xml.etree.ElementTree as ET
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
    e = _expect(nets["straight"].name, lambda: Scenario.load(nets["straight"]))
    assert e.reason == "root element is <net>, expected <configuration> (is this a .sumocfg?)"


# -- a scenario is untrusted input: it reads what it names and never makes SUMO write ------------------


def test_an_output_option_is_refused_and_nothing_is_written(tmp_path, nets):
    cfg = write_scenario(tmp_path, nets["straight"], LEARNER)
    outside = tmp_path.parent / "x.xml"
    for option in ("summary-output", "tripinfo-output", "log", "save-configuration", "device.ssm.file"):
        cfg.write_text(cfg.read_text().split("<output>")[0].replace("</configuration>", "") +
                       f'<output><{option} value="../x.xml"/></output></configuration>')
        e = _expect(cfg.name, lambda: Scenario.load(cfg))
        assert option in e.reason and "write" in e.reason
    assert not outside.exists()


def test_a_detector_writing_a_file_in_an_additional_file_is_refused(tmp_path, nets):
    cfg = write_scenario(tmp_path, nets["straight"], LEARNER)
    add = tmp_path / "det.add.xml"
    lane = next(ln.get("id") for ln in ET.parse(nets["straight"]).getroot().iter("lane") if not ln.get("id").startswith(":"))
    add.write_text(f'<additional><inductionLoop id="d" lane="{lane}" pos="1" period="1" file="../../stolen.xml"/></additional>')
    cfg.write_text(cfg.read_text().replace("</input>", '<additional-files value="det.add.xml"/></input>'))
    e = _expect("det.add.xml", lambda: Scenario.load(cfg))
    assert "inductionLoop" in e.reason and "../../stolen.xml" in e.reason


@pytest.mark.parametrize("payload", ["entities", "external"])
def test_hostile_xml_is_refused_whatever_the_expat(tmp_path, nets, payload):
    cfg = write_scenario(tmp_path, nets["straight"], LEARNER)
    rou = tmp_path / "s.rou.xml"
    body = rou.read_text()
    if payload == "entities":  # "billion laughs": expands to gigabytes if expanded
        dtd = ('<!DOCTYPE routes [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;">'
               '<!ENTITY c "&b;&b;&b;&b;&b;&b;&b;&b;&b;&b;"><!ENTITY d "&c;&c;&c;&c;&c;&c;&c;&c;&c;&c;">]>')
        body = body.replace("<routes>", f'{dtd}<routes><!-- &d; -->').replace('id="r"', 'id="r" note="&d;"')
    else:  # an external entity that would read a local file into the scenario
        body = body.replace("<routes>", '<!DOCTYPE routes [<!ENTITY x SYSTEM "file:///etc/passwd">]><routes>'
                            ).replace('id="r"', 'id="r" note="&x;"')
    rou.write_text(body)
    e = _expect("s.rou.xml", lambda: Scenario.load(cfg))
    assert "<!DOCTYPE>" in e.reason  # a DTD of any kind is refused before anything in it is read
    assert Scenario.load(write_scenario(tmp_path, nets["straight"], LEARNER, name="good")).learner_ids == ["l"]  # still usable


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


# -- what scenario check explains --------------------------------------------------------------------


def test_a_negative_depart_pos_is_read_as_sumo_reads_it_and_said_out_loud(tmp_path, nets):
    from hero_sumo.sim.scenario import ScenarioWarning

    cfg = write_scenario(tmp_path, nets["straight"], LEARNER.replace('departPos="1.0"', 'departPos="-1"'))
    with pytest.warns(ScenarioWarning, match=r"departPos -1 counts from the end of lane .*: it departs at 9 m of 10 m"):
        sc = Scenario.load(cfg)
    assert sc.learners[0].depart_pos == pytest.approx(9.0)


def test_a_depart_pos_past_the_lane_end_points_at_the_junction_radius(tmp_path, nets):
    cfg = write_scenario(tmp_path, nets["straight"], LEARNER.replace('departPos="1.0"', 'departPos="12"'))
    e = _expect(cfg.name.replace(".sumocfg", ".rou.xml"), lambda: Scenario.load(cfg))
    assert "outside lane" in e.reason and "--default.junctions.radius 0.1" in e.reason


def test_a_lane_a_junction_ate_is_explained_with_the_netconvert_flag_that_keeps_it(tmp_path):
    """Three 5 m edges meeting at a junction: netconvert's default radius leaves 0.70 m of each."""
    import subprocess
    import sys

    from hero_sumo.sim.scenario import ScenarioWarning
    from tests.support.scenarios import build_net

    edges = ''.join(f'<edge id="{e}" from="{a}" to="{b}" numLanes="2" width="0.3" speed="0.2" spreadType="center"/>'
                    for e, a, b in (("e1", "a", "b"), ("e2", "b", "c"), ("e3", "b", "d")))
    nodes = '<node id="a" x="0" y="0"/><node id="b" x="5" y="0"/><node id="c" x="5" y="5"/><node id="d" x="5" y="-5"/>'
    net = build_net(tmp_path, "junction", edges, nodes)
    cfg = write_scenario(tmp_path, net, LEARNER.replace('departPos="1.0"', 'departPos="0.3"'), route_edges="e1 e2")
    with pytest.warns(ScenarioWarning, match=r"edge\(s\) 'e1' \(0.70 m of lane between nodes 5.00 m apart\).*"
                                             r"--default.junctions.radius 0.1"):
        Scenario.load(cfg)
    res = subprocess.run([sys.executable, "-m", "hero_sumo.scenario", "check", str(cfg)], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0 and "warning: " in res.stdout and "junction radius" in res.stdout
    # the same net built with the README's flag: whole lanes, nothing to say
    fixed = build_net(tmp_path / "fixed", "junction", edges, nodes, extra=("--default.junctions.radius", "0.1"))
    cfg = write_scenario(fixed.parent, fixed, LEARNER.replace('departPos="1.0"', 'departPos="0.3"'), route_edges="e1 e2")
    with warnings.catch_warnings():
        warnings.simplefilter("error", ScenarioWarning)
        assert Scenario.load(cfg).geometry.lane_on_edge("e1", 0).length > 4.5


def test_scenario_check_warns_of_a_blocker_with_no_learner_behind_it(tmp_path, nets):
    from hero_sumo.task.roles import report

    vehicles = (LEARNER.replace('departPos="1.0"', 'departPos="6.0"') +
                '<vehicle id="slow" type="plodder" route="r" depart="0" departLane="0" departPos="3.0"/>')
    sc = Scenario.load(write_scenario(tmp_path, nets["straight"], vehicles))
    assert sc.blocker_ids == ["slow"]
    assert "warning: blocker slow has no learner behind it in its lane" in report(sc)


# -- every vector by which a scenario could make SUMO write, wherever it stands in the scenario -------


def _with_route_extra(tmp_path, nets, extra, vtype_extra=""):
    """A scenario whose route file holds ``extra`` after the vehicles (and ``vtype_extra`` inside the
    robots' vType)."""
    cfg = write_scenario(tmp_path, nets["straight"], LEARNER)
    rou = tmp_path / "s.rou.xml"
    text = rou.read_text().replace("</routes>", f"{extra}</routes>")
    if vtype_extra:
        text = text.replace('<param key="hero_sumo.role" value="learner"/>',
                            f'<param key="hero_sumo.role" value="learner"/>{vtype_extra}', 1)
    rou.write_text(text)
    return cfg


@pytest.mark.parametrize("where, extra, vtype_extra, says", [
    ("device parameter", "", '<param key="has.ssm.device" value="true"/><param key="device.ssm.file" value="../../x.xml"/>',
     'param key="device.ssm.file"'),
    ("include", '<include href="more.xml"/>', "", "<include href=\"more.xml\">"),
    ("newline id", '<vType id="odd&#10;line" length="0.2" width="0.15"/>', "", "control character"),
])
def test_a_route_file_that_would_make_sumo_write_is_refused(tmp_path, nets, where, extra, vtype_extra, says):
    (tmp_path / "more.xml").write_text('<additional><edgeData id="e" file="../../y.xml"/></additional>')
    cfg = _with_route_extra(tmp_path, nets, extra, vtype_extra)
    e = _expect("s.rou.xml", lambda: Scenario.load(cfg))
    assert says in e.reason, e.reason


def test_an_output_option_nested_inside_another_or_a_prefix_is_refused(tmp_path, nets):
    cfg = write_scenario(tmp_path, nets["straight"], LEARNER)
    good = cfg.read_text()
    cfg.write_text(good.replace('.rou.xml"/>', '.rou.xml"><tripinfo-output value="../x.xml"/></route-files>', 1))
    assert "tripinfo-output" in _expect(cfg.name, lambda: Scenario.load(cfg)).reason
    cfg.write_text(good.replace("</configuration>", '<output><output-prefix value="../"/></output></configuration>'))
    assert "output-prefix" in _expect(cfg.name, lambda: Scenario.load(cfg)).reason


@pytest.mark.parametrize("element", ['<e1Detector id="d" lane="x" pos="1" period="1" file="../z.xml"/>',
                                     '<edgeData id="e" file="../z.xml"/>', '<edgeData id="e"/>'])
def test_a_net_file_holding_anything_but_the_network_is_refused(tmp_path, nets, element):
    net = tmp_path / "n.net.xml"
    net.write_text(nets["straight"].read_text().replace("</net>", f"{element}</net>"))
    cfg = write_scenario(tmp_path, net, LEARNER)
    e = _expect("n.net.xml", lambda: Scenario.load(cfg))
    assert ("would make SUMO write" in e.reason) or ("is not part of a network" in e.reason), e.reason


def test_a_doctype_naming_a_local_file_is_refused_in_the_sumocfg(tmp_path, nets):
    cfg = write_scenario(tmp_path, nets["straight"], LEARNER)
    cfg.write_text('<!DOCTYPE configuration SYSTEM "file:///etc/passwd">' + cfg.read_text())
    assert "<!DOCTYPE>" in _expect(cfg.name, lambda: Scenario.load(cfg)).reason


@pytest.mark.parametrize("change, says", [
    (('width="0.30"', 'width="-0.30"'), "not a finite positive number"),
    (('shape="', 'shape="nan,0.00 '), "not a finite positive number"),
])
def test_a_net_with_a_nan_shape_or_a_negative_width_is_refused_naming_the_net(tmp_path, nets, change, says):
    text = nets["straight"].read_text()
    assert change[0] in text
    net = tmp_path / "n.net.xml"
    net.write_text(text.replace(change[0], change[1], 1 if change[0] == 'shape="' else -1))
    cfg = write_scenario(tmp_path, net, LEARNER)
    assert says in _expect("n.net.xml", lambda: Scenario.load(cfg)).reason


def test_absurdly_many_learners_are_refused_at_once(tmp_path, nets):
    many = "".join(f'<vehicle id="l{i}" type="robot" route="r" depart="0" departLane="0" departPos="{1 + i * 1e-4:.4f}"/>'
                   for i in range(10_000))
    cfg = write_scenario(tmp_path, nets["straight"], many)
    e = _expect(cfg.name, lambda: Scenario.load(cfg))
    assert "10000 learners; hero_sumo trains at most 64" in e.reason
