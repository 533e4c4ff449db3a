"""The learner's contract in the registry: what a method declares is what training, evaluation,
export and tuning read, so a method defined in the test suite runs through all of them by its
registry entry alone (registered by a module named in HERO_SUMO_ALGOS, in every process)."""

import csv
import json
import subprocess
import sys

import pytest

from hero_sumo.learn import registry
from tests.support import ROOT

PLUGIN = "tests.support.plugin_learner"


def test_every_builtin_method_declares_what_the_others_read():
    table = {name: (s.off_policy, s.centralised_critic, s.exportable, s.warm_start, s.tuning_family, s.tuning is not None)
             for name, s in registry.algos().items()}
    assert table["hero"] == (True, False, True, True, "hero", True)
    assert table["hero-central"] == (True, True, True, True, "hero", True)
    assert table["coma"] == (False, True, True, False, "coma", True)
    assert table["mappo"] == (False, True, True, False, "mappo", True)
    assert table["idqn"] == (True, False, True, False, "idqn", True)
    assert table["maac"][:2] == table["maddpg"][:2] == (True, True)
    assert registry.series_methods() == ["hero", "hero-noom", "hero-noom-actor", "hero-noom-target", "idqn", "coma",
                                         "maddpg", "maac", "mappo"]
    assert registry.variants() == ["hero-central", "hero-shared", "hero-roles", "coma-shared", "mappo-shared"]
    assert registry.spec("mappo-shared").fixed == {"share_actor": True} and registry.spec("mappo-shared").tuning_family == "mappo"


def test_an_unknown_name_suggests_the_nearest_and_a_bad_plugin_names_the_variable(monkeypatch):
    with pytest.raises(ValueError, match=r"unknown algo 'madpg' \(did you mean maddpg\?\)"):
        registry.spec("madpg")
    monkeypatch.setenv(registry.PLUGINS_ENV, "no_such_module_anywhere")
    monkeypatch.setattr(registry, "_plugins_loaded", False)
    with pytest.raises(ImportError, match="HERO_SUMO_ALGOS=no_such_module_anywhere: cannot import"):
        registry.algos()


@pytest.mark.slow
def test_a_method_from_the_test_suite_trains_evaluates_exports_and_tunes_through_the_registry(
        tiny_skills, tmp_path, monkeypatch):
    import importlib

    from hero_sumo.deploy.export import export_run
    from hero_sumo.experiments.tuning import tune
    from hero_sumo.learn.run.config import make_config
    from hero_sumo.learn.run.trainer import train

    monkeypatch.setenv(registry.PLUGINS_ENV, PLUGIN)
    monkeypatch.setenv("PYTHONPATH", str(ROOT))  # the spawned workers and the series' subprocesses import it
    monkeypatch.chdir(ROOT)
    plugin = importlib.import_module(PLUGIN)
    try:
        name = plugin.NAME
        assert registry.spec(name).tuning.key == "temperature" and registry.spec(name).exportable
        run = tmp_path / "run"
        cfg = make_config("merge", "smoke", algo=name, skills_file=str(tiny_skills), workers=1, episodes=4)
        assert cfg.learner == {"batch_size": 32, "learning_starts": 8}  # the smoke preset's, where it has them
        result = train(cfg, run, progress=False)
        assert result["algo"] == name and result["episodes"] == 3
        with open(run / "metrics.csv", newline="") as fh:
            rows = [r for r in csv.DictReader(fh) if r["stage"] == "option"]
        assert [int(r["episode"]) for r in rows] == [1, 2, 3, 4]
        assert any(r["actor_loss"] not in ("", None) for r in rows)  # it updated

        out = subprocess.run([sys.executable, "-m", "hero_sumo.evaluate", str(run), "--episodes", "2"], cwd=ROOT,
                             capture_output=True, text=True, timeout=600)
        assert out.returncode == 0, out.stderr[-2000:]
        assert json.loads((run / "eval_2ep.json").read_text())["algo"] == name

        spec = export_run(run, tmp_path / "robot")
        assert spec["algo"] == name and spec["outputs"]["scores"].startswith("probabilities")
        assert all((tmp_path / "robot" / f).is_file() for f in spec["high_level"].values())

        series = tmp_path / "series"  # the tuning's skills: set 0 given, so only the tuning runs train
        (series / "skills" / "set-0").mkdir(parents=True)
        (series / "skills" / "set-0" / "skills.pt").write_bytes(tiny_skills.read_bytes())
        (series / "skills" / "set-0" / "skills_eval.json").write_text("{}")
        from hero_sumo.experiments import tuning

        monkeypatch.setattr(tuning, "LR_GRID", [1e-3])  # one learning rate, then the knob: two runs are enough here
        record = tune("merge", series, [name], parallel=2, episodes=2, extra=["--preset", "smoke"])
        assert record["knobs"][name] == {"key": "temperature", "default": 1.0, "alternative": 0.5}
        assert record["lr_keys"][name] == ["lr"] and sorted(record["runs"]) == [f"{name}-lr0.001",
                                                                                f"{name}-lr0.001-temperature0.5"]
        assert set(record["chosen"][name]) == {"lr", "temperature"}
    finally:
        registry.unregister(plugin.NAME)
