"""One configuration with a file form: ``train --config FILE`` (TOML, or a run's config.json) with the
flags as overrides; a run's config.json trains the same run again; unknown keys are refused with
the nearest valid name, before anything is written."""

import csv
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from hero_sumo import train
from tests.support import ROOT


def _config(argv):
    return train.config_from_args(train.build_parser().parse_args(argv))


def test_a_toml_file_gives_every_section_and_the_flags_override_it(tmp_path):
    f = tmp_path / "run.toml"
    f.write_text('scenario = "merge"\npreset = "smoke"\nalgo = "maac"\nseed = 4\nepisodes = 6\n'
                 'curriculum = "none"\n[learner]\nreward_scale = 10.0\n[env]\nshuffle_starts = true\n'
                 '[sac]\nsac_steps = 50\n')
    cfg = _config(["--config", str(f)])
    assert (cfg.algo, cfg.seed, cfg.episodes, cfg.preset, cfg.curriculum) == ("maac", 4, 6, "smoke", "none")
    assert cfg.learner["reward_scale"] == 10.0 and cfg.learner["batch_size"] == 32  # the smoke preset's, where maac has it
    assert cfg.env == {"camera_size": 32, "shuffle_starts": True}  # the given options over the default ones
    assert cfg.sac.sac_steps == 50 and cfg.sac.demo_steps == 300  # the file's, over the smoke preset's
    over = _config(["--config", str(f), "--seed", "7", "--episodes", "8", "--learner", "reward_scale=3",
                    "--env", "time_limit=20"])
    assert (over.seed, over.episodes, over.algo) == (7, 8, "maac")
    assert over.learner["reward_scale"] == 3 and over.env["shuffle_starts"] is True and over.env["time_limit"] == 20


def test_a_scenario_in_a_config_file_is_found_from_the_files_folder(tmp_path, monkeypatch):
    shutil.copytree(ROOT / "scenarios", tmp_path / "mine" / "scenarios")
    shutil.copytree(ROOT / "networks", tmp_path / "mine" / "networks")
    f = tmp_path / "mine" / "run.toml"
    f.write_text('scenario = "scenarios/merge.sumocfg"\npreset = "smoke"\n')
    monkeypatch.chdir(tmp_path)
    cfg = _config(["--config", str(f)])
    assert cfg.scenario == str((tmp_path / "mine" / "scenarios" / "merge.sumocfg").resolve())


@pytest.mark.parametrize("text, says", [
    ('scenario = "merge"\nepisdes = 3\n', "unknown key(s) episdes (did you mean episodes?)"),
    ('scenario = "merge"\n[learner]\ncritc_lr = 1e-3\n', "[learner] unknown option(s) critc_lr (did you mean critic_lr?)"),
    ('scenario = "merge"\nalgo = "maac"\n[learner]\nactor_lr = 1e-3\n', "[learner] unknown option(s) actor_lr"),
    ('scenario = "merge"\n[env]\nshufle_starts = true\n', "[env] unknown env option(s) shufle_starts (did you mean shuffle_starts?)"),
    ('scenario = "merge"\n[sac]\nsac_step = 10\n', "[sac] unknown option(s) sac_step (did you mean sac_steps?)"),
    ('scenario = "merge"\nalgo = "heroo"\n', "unknown algo 'heroo' (did you mean hero?)"),
    ('scenario = "merge"\npreset = "smok"\n', "preset must be one of smoke, default, paper, got 'smok' (did you mean smoke?)"),
    ('scenario = "merge"\nlearner = 3\n', "learner is a table of options ([learner]), got 3"),
    ('scenario = "merge\n', "not valid TOML"),
])
def test_a_mistake_in_a_config_file_is_one_line_naming_it_and_nothing_is_written(tmp_path, capsys, text, says):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    run_dir = tmp_path / "run"
    assert train.main(["--config", str(f), "--run-dir", str(run_dir), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert says in err and err.count("\n") == 1, err
    assert not run_dir.exists()


def test_a_config_file_of_another_kind_or_none_at_all_is_refused(tmp_path, capsys):
    for name, says in (("run.yaml", "a config file is a .toml file or a run's config.json"),
                       ("missing.toml", "no such config file")):
        f = tmp_path / name
        if name.endswith(".yaml"):
            f.write_text("scenario: merge\n")
        assert train.main(["--config", str(f), "--run-dir", str(tmp_path / "run")]) == 2
        err = capsys.readouterr().err
        assert says in err and err.count("\n") == 1, err
    assert train.main(["--run-dir", str(tmp_path / "run")]) == 2
    assert "name a SCENARIO" in capsys.readouterr().err


def _rows(path):
    with open(path, newline="") as fh:
        return [{k: v for k, v in r.items() if k != "time_s"} for r in csv.DictReader(fh)]


@pytest.mark.slow
def test_a_runs_config_json_trains_the_same_run_again_bit_for_bit(smoke_run, tmp_path):
    again = tmp_path / "again"
    out = subprocess.run([sys.executable, "-m", "hero_sumo.train", "--config", str(smoke_run / "config.json"),
                          "--run-dir", str(again), "--no-progress"], cwd=tmp_path, capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    for name in ("metrics.csv", "validation.csv"):
        assert _rows(again / name) == _rows(smoke_run / name), name
    first, second = (json.loads((d / "eval.json").read_text()) for d in (smoke_run, again))
    assert {k: v for k, v in first.items() if k != "timings"} == {k: v for k, v in second.items() if k != "timings"}
    cfg1, cfg2 = (json.loads((d / "config.json").read_text()) for d in (smoke_run, again))
    assert cfg1 == cfg2


def test_train_task_with_no_option_is_the_tasks_benchmark_run_and_a_bad_train_table_names_its_file(tmp_path):
    """The task file's [train] table: the budget and the skills' scenario a task needs, under the
    preset's values and the flags; the choice of checkpoint after the handover by default."""
    from hero_sumo.sim.scenario import Scenario, ScenarioError

    cfg = _config(["s_bend"])
    assert (cfg.episodes, Path(cfg.skills_scenario).name, cfg.select_from) == (1500, "skills_s_bend_traffic.sumocfg", "handover")
    assert _config(["three_lane", "--episodes", "20"]).episodes == 20  # a flag over the task's
    assert _config(["three_lane", "--preset", "smoke"]).episodes == 4  # the preset's over the task's
    assert Path(_config(["merge_traffic", "--preset", "smoke"]).skills_scenario).name == "skills_traffic.sumocfg"
    assert _config(["bend_heldout"]).skills_scenario is None  # no [train] table: stage 1 on the scenario's own choice
    for name in ("merge.sumocfg", "merge.rou.xml", "skills.sumocfg", "skills.rou.xml"):
        shutil.copy(ROOT / "scenarios" / name, tmp_path / name)
    for name in ("merge.sumocfg", "skills.sumocfg"):
        (tmp_path / name).write_text((tmp_path / name).read_text().replace("../networks/", f"{ROOT}/networks/"))
    for text, says in (('[train]\nepisode = 5\n', "unknown key(s) train.episode (did you mean train.episodes?)"),
                       ('[train]\nepisodes = 0\n', "train.episodes must be at least 1"),
                       ('[train]\nskills_scenario = "nope.sumocfg"\n', "is not a .sumocfg file"),
                       ('train = 3\n', "train must be a table")):
        (tmp_path / "merge.task.toml").write_text(text)
        with pytest.raises(ScenarioError, match="merge.task.toml") as err:
            Scenario.load(tmp_path / "merge.sumocfg")
        assert says in str(err.value)
        with pytest.raises(ScenarioError, match=re.escape(says)):  # before anything is trained
            _config([str(tmp_path / "merge.sumocfg")])
    (tmp_path / "merge.task.toml").write_text('[train]\nepisodes = 7\nskills_scenario = "skills.sumocfg"\n')
    cfg = _config([str(tmp_path / "merge.sumocfg")])
    assert cfg.episodes == 7 and cfg.skills_scenario == str(tmp_path / "skills.sumocfg")
