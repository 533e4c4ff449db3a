"""``hero-sumo scenario new``: a task from a few choices, as plain SUMO files that pass the check,
that the rule policy drives and that trains; a choice that cannot work is one line and writes nothing."""

import pytest

import hero_sumo
from hero_sumo.envs.policies import run_episodes
from hero_sumo.scenario import main
from hero_sumo.sim.scenario import Scenario
from hero_sumo.task.controllers import RulePolicy
from hero_sumo.task.lint import lint
from hero_sumo.task.roles import roles, traffic


def _new(capsys, *args):
    code = main(["new", *map(str, args)])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_the_default_task_passes_the_check_and_the_rule_policy_merges_on_it(tmp_path, capsys):
    code, out, _ = _new(capsys, tmp_path / "mine")
    assert code == 0 and "warning:" not in out and "next: hero-sumo scenario check" in out
    files = {p.name for p in (tmp_path / "mine").iterdir()}
    assert {"mine.sumocfg", "mine.rou.xml", "mine.net.xml", "mine.nod.xml", "mine.edg.xml", "mine.netccfg", "mine.task.toml",
            "skills_mine.sumocfg", "skills_mine.rou.xml"} <= files
    sc = Scenario.load(tmp_path / "mine" / "mine.sumocfg")
    assert sc.learner_ids == ["learner_0", "learner_1", "learner_2"] and lint(sc) == []
    assert roles(sc)["learner_0"] == "merger"
    env = hero_sumo.parallel_env(sc, level="option")
    try:
        metrics, _ = run_episodes(env, RulePolicy(), list(range(10)))
    finally:
        env.close()
    assert metrics["success_rate"] >= 0.9 and metrics["collision_rate"] == 0.0, metrics
    assert env.metadata["name"] == "mine-v1"  # its task file names it


@pytest.mark.parametrize("args, lanes, learners, flows", [
    (["--curve", "4", "--angle", "-45", "--length", "10", "--traffic", "20"], 2, 3, 1),
    (["--lanes", "3", "--learners", "5"], 3, 5, 0),
    (["--no-blocker", "--learners", "2", "--length", "6"], 2, 2, 0),
])
def test_each_choice_gives_a_task_that_loads_and_warns_of_nothing(tmp_path, capsys, args, lanes, learners, flows):
    code, out, err = _new(capsys, tmp_path / "t", *args)
    assert code == 0, err
    sc = Scenario.load(tmp_path / "t" / "t.sumocfg")
    assert len(sc.learner_ids) == learners and lint(sc) == [], lint(sc)
    assert sum(line.startswith("  flow ") for line in traffic(sc)) == flows
    assert Scenario.load(tmp_path / "t" / "skills_t.sumocfg").net_file == sc.net_file
    assert f"({lanes} lanes" in out


@pytest.mark.parametrize("args, says", [
    (["--curve", "0.5"], "--curve 0.5: a robot keeping its lane follows a radius of 1.4 m or more"),
    (["--traffic", "10", "--traffic-speed", "0.3"], "--traffic-speed in (0, 0.14] m/s"),
    (["--curve", "5", "--angle", "90", "--length", "6"], "make it at least 9.9 m long"),
    (["--lanes", "1"], "lanes >= 2"),
    (["--name", "my task"], "'my task' is not a name"),
])
def test_a_choice_that_cannot_work_is_one_line_and_writes_nothing(tmp_path, capsys, args, says):
    code, _, err = _new(capsys, tmp_path / "t", *args)
    assert code == 2 and err.count("\n") == 1 and says in err, err
    assert not (tmp_path / "t").exists() or not any((tmp_path / "t").iterdir())


def test_an_existing_task_is_not_overwritten(tmp_path, capsys):
    assert _new(capsys, tmp_path / "t")[0] == 0
    before = (tmp_path / "t" / "t.rou.xml").read_text()
    code, _, err = _new(capsys, tmp_path / "t", "--learners", "2")
    assert code == 2 and "t.sumocfg exists" in err and (tmp_path / "t" / "t.rou.xml").read_text() == before


@pytest.mark.slow
def test_a_new_task_trains_both_stages_under_the_smoke_preset(tmp_path, capsys):
    from hero_sumo.learn.run.config import make_config, skills_scenario_for
    from hero_sumo.learn.run.trainer import train

    assert _new(capsys, tmp_path / "mine", "--traffic", "15")[0] == 0
    cfg = make_config(str(tmp_path / "mine" / "mine.sumocfg"), "smoke", select_top=0, eval_episodes=2)
    assert cfg.episodes == 4 and skills_scenario_for(cfg).endswith("skills_mine.sumocfg")  # the smoke preset over the task's 1,500
    result = train(cfg, tmp_path / "run", progress=False)
    assert result["episodes"] == 2 and (tmp_path / "run" / "skills.pt").is_file()
    assert {"skills", "option"} <= {line.split(",")[0] for line in (tmp_path / "run" / "metrics.csv").read_text().splitlines()[1:]}
