"""The train / evaluate CLIs and the run directory, end to end on the smoke preset."""

import csv
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import MERGE, ROOT

PY = [sys.executable, "-m"]


def _run(args, **kw):
    return subprocess.run(PY + args, cwd=ROOT, capture_output=True, text=True, timeout=600, **kw)


def _rows(run_dir):
    with open(run_dir / "metrics.csv", newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("runs") / "smoke"
    out = _run(["hero_sumo.train", str(MERGE), "--preset", "smoke", "--run-dir", str(run_dir), "--no-progress"])
    assert out.returncode == 0, out.stderr[-3000:]
    return run_dir


def test_smoke_preset_runs_both_stages_end_to_end(smoke_run):
    for name in ("config.json", "metrics.csv", "skills.pt", "eval.json", "curves.png", "checkpoints/last.pt",
                 "checkpoints/best.pt"):
        assert (smoke_run / name).exists(), name
    assert any(p.name.startswith("events.out.tfevents") for p in (smoke_run / "tb").iterdir())
    rows = _rows(smoke_run)
    stages = [r["stage"] for r in rows]
    assert "skills" in stages and [int(r["episode"]) for r in rows if r["stage"] == "option"] == [1, 2, 3, 4]
    ev = json.loads((smoke_run / "eval.json").read_text())
    for k in ("collision_rate", "success_rate", "mean_speed", "mean_episode_reward"):
        assert 0 <= ev[k] if k != "mean_episode_reward" else np.isfinite(ev[k])
    assert ev["episodes"] == 3
    cfg = json.loads((smoke_run / "config.json").read_text())
    assert cfg["preset"] == "smoke" and cfg["learner_resolved"]["hidden"] == 32
    assert (smoke_run / "checkpoints" / "last.pt").stat().st_size < 5_000_000


def test_stage_two_alone_with_given_skills_and_evaluate_cli(smoke_run, tmp_path):
    run_dir = tmp_path / "stage2"
    out = _run(["hero_sumo.train", str(MERGE), "--preset", "smoke", "--algo", "hero-noom", "--skills",
                str(smoke_run / "skills.pt"), "--run-dir", str(run_dir), "--episodes", "2", "--no-progress"])
    assert out.returncode == 0, out.stderr[-3000:]
    assert (run_dir / "skills.pt").read_bytes() == (smoke_run / "skills.pt").read_bytes()  # a copy: stage 1 skipped
    stages = {r["stage"] for r in _rows(run_dir)}
    assert "skills" not in stages and "option" in stages
    out = _run(["hero_sumo.evaluate", str(smoke_run), "--episodes", "2"])
    assert out.returncode == 0, out.stderr[-2000:]
    assert "| hero" in out.stdout and json.loads((smoke_run / "eval.json").read_text())["episodes"] == 2


@pytest.mark.parametrize("algo", ["idqn", "coma", "maddpg", "maac"])
def test_each_baseline_runs_its_smoke_preset(smoke_run, tmp_path, algo):
    run_dir = tmp_path / algo
    out = _run(["hero_sumo.train", str(MERGE), "--preset", "smoke", "--algo", algo, "--skills", str(smoke_run / "skills.pt"),
                "--run-dir", str(run_dir), "--no-progress"])
    assert out.returncode == 0, out.stderr[-3000:]
    ev = json.loads((run_dir / "eval.json").read_text())
    assert ev["algo"] == algo and ev["episodes"] == 3
    rows = [r for r in _rows(run_dir) if r["stage"] == "option"]
    assert any(r["critic_loss"] for r in rows)  # it learned something


def test_evaluate_on_another_scenario(smoke_run, tmp_path, nets):
    from helpers import write_scenario

    vehicles = "".join(
        f'<vehicle id="learner_{i}" type="robot" route="r" depart="0" departLane="{lane}" departPos="{pos}"/>'
        for i, (lane, pos) in enumerate([(0, 1.2), (1, 0.9), (1, 1.9)])
    ) + '<vehicle id="blocker" type="plodder" route="r" depart="0" departLane="0" departPos="2.4" departSpeed="0.03"/>'
    cfg = write_scenario(tmp_path, nets["curved"], vehicles)
    out = _run(["hero_sumo.evaluate", str(smoke_run), "--episodes", "2", "--scenario", str(cfg)])
    assert out.returncode == 0, out.stderr[-2000:]
    assert json.loads((smoke_run / "eval_s.json").read_text())["scenario"] == str(cfg)


def _episode_rows(run_dir, name="metrics.csv"):
    """Rows without the wall-clock column: what a run learned and did, episode by episode."""
    with open(run_dir / name, newline="") as fh:
        return [{k: v for k, v in r.items() if k != "time_s"} for r in csv.DictReader(fh)]


@pytest.mark.slow
def test_a_run_killed_at_any_moment_resumes_to_the_rows_of_an_uninterrupted_run(smoke_run, tmp_path):
    base = PY + ["hero_sumo.train", str(MERGE), "--preset", "smoke", "--skills", str(smoke_run / "skills.pt"),
                 "--episodes", "8", "--no-progress"]
    whole = tmp_path / "whole"
    out = _run(base[2:] + ["--run-dir", str(whole)])
    assert out.returncode == 0, out.stderr[-3000:]
    run_dir = tmp_path / "killed"
    proc = subprocess.Popen(base + ["--run-dir", str(run_dir)], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    deadline = time.time() + 300
    while time.time() < deadline and not (run_dir / "checkpoints" / "resume.pt").exists():
        time.sleep(0.05)
    rows_at_kill = len(_episode_rows(run_dir)) if (run_dir / "metrics.csv").exists() else 0
    os.killpg(proc.pid, signal.SIGKILL)  # the workers and the validation process die with it
    proc.wait()
    assert (run_dir / "checkpoints" / "last.pt").exists()
    out = _run(base[2:] + ["--run-dir", str(run_dir), "--resume"])
    assert out.returncode == 0, out.stderr[-3000:]
    resumed, uninterrupted = _episode_rows(run_dir), _episode_rows(whole)
    assert [int(r["episode"]) for r in resumed if r["stage"] == "option"] == list(range(1, 9))
    assert resumed == uninterrupted  # rewards, losses, everything: bit-identical
    assert _episode_rows(run_dir, "validation.csv") == _episode_rows(whole, "validation.csv")
    assert rows_at_kill < len(resumed)  # it was stopped before the end


def test_starting_over_an_existing_run_is_refused(smoke_run):
    before = (smoke_run / "metrics.csv").read_bytes()
    out = _run(["hero_sumo.train", str(MERGE), "--preset", "smoke", "--run-dir", str(smoke_run)])
    assert out.returncode == 2 and "--resume" in out.stderr
    assert (smoke_run / "metrics.csv").read_bytes() == before  # nothing written over


@pytest.mark.parametrize("bad", ["scenarios/nope.sumocfg", "README.md"])
def test_bad_scenario_is_one_line_and_exit_status_2(bad, tmp_path):
    out = _run(["hero_sumo.train", bad, "--preset", "smoke", "--run-dir", str(tmp_path / "r")])
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in out.stderr
    assert not (tmp_path / "r").exists()


def test_a_non_finite_loss_stops_the_run_and_keeps_the_last_good_checkpoint(smoke_run, tmp_path, monkeypatch):
    from hero_sumo.learn import trainer
    from hero_sumo.learn.checkpoints import NonFiniteLoss
    from hero_sumo.learn.hero import Hero

    calls = {"n": 0}
    real_update = Hero.update

    def poisoned(self):
        calls["n"] += 1
        out = real_update(self)
        if calls["n"] > 60:  # after the first checkpoints
            out = {**out, "critic_loss": float("nan")}
        return out

    monkeypatch.setattr(Hero, "update", poisoned)
    cfg = trainer.make_config(str(MERGE), "smoke", episodes=20, skills_file=str(smoke_run / "skills.pt"))
    run_dir = tmp_path / "nan"
    with pytest.raises(NonFiniteLoss, match="critic_loss"):
        trainer.train(cfg, run_dir, progress=False)
    last = run_dir / "checkpoints" / "last.pt"
    assert last.exists()
    from hero_sumo.learn.checkpoints import safe_load

    state = safe_load(last)
    assert 1 <= state["episode"] < 20
    assert not any(p.name.endswith(".tmp") for p in (run_dir / "checkpoints").iterdir())


def test_done_masks_separate_termination_from_truncation(smoke_run):
    """A time limit is stored with done = 0 (bootstrapped), a crash with done = 1."""
    import hero_sumo
    from hero_sumo.learn.hero import Hero, HeroConfig, obs_dim_of
    from hero_sumo.learn.rollout import run_episode
    from hero_sumo.learn.sac import LearnedSkills, load_skills

    skills = LearnedSkills(load_skills(smoke_run / "skills.pt"))

    class Scripted(Hero):
        def __init__(self, option, *a, **k):
            super().__init__(*a, **k)
            self.option = option

        def act(self, obs, deciding, explore):
            return {a: self.option for a in deciding}

    for option, time_limit, expect_done in ((0, 3.0, 0.0), (2, 40.0, 1.0)):  # keep lane until the limit; speed into the blocker
        env = hero_sumo.parallel_env(MERGE, level="option", seed=0, skills=skills, time_limit=time_limit)
        dim = obs_dim_of(env.observation_space("learner_0"), HeroConfig().lidar_sectors)
        learner = Scripted(option, env.possible_agents, dim, HeroConfig(learning_starts=10**9), seed=0)
        episode, _ = run_episode(env, learner, seed=0, explore=False, train=True)
        env.close()
        buf = learner.buffer
        size = int(buf.size[buf.index["learner_0"]])
        assert size >= 1
        done = buf.data["done"][buf.index["learner_0"], :size]
        assert done[-1].item() == expect_done, (option, episode)
        assert done[:-1].sum().item() == 0  # only the final transition can be terminal
        assert episode["collision"] == bool(expect_done)


def test_mean_and_95_percent_interval_over_seeds():
    from hero_sumo.compare import mean_ci

    r = mean_ci([0.8, 0.9, 1.0])
    assert r["mean"] == pytest.approx(0.9) and r["ci95"] == pytest.approx(4.303 * 0.1 / np.sqrt(3))
    assert mean_ci([0.7])["ci95"] is None


def test_compare_groups_runs_by_algorithm(smoke_run, tmp_path):
    import shutil

    twin = tmp_path / "twin"
    shutil.copytree(smoke_run, twin)
    cfg = json.loads((twin / "config.json").read_text())
    cfg["seed"] = 1
    (twin / "config.json").write_text(json.dumps(cfg))
    ev = json.loads((twin / "eval.json").read_text())
    ev["success_rate"] = 1.0 - ev["success_rate"]
    (twin / "eval.json").write_text(json.dumps(ev))
    out = _run(["hero_sumo.compare", str(smoke_run), str(twin), "--out", str(tmp_path / "cmp")])
    assert out.returncode == 0, out.stderr[-2000:]
    summary = json.loads((tmp_path / "cmp" / "summary.json").read_text())
    hero = summary["algos"]["hero"]
    assert hero["seeds"] == [0, 1] and hero["success_rate"]["mean"] == pytest.approx(0.5)
    assert hero["success_rate"]["ci95"] is not None
    for name in ("table.md", "comparison.png", "curves.png"):
        assert (tmp_path / "cmp" / name).exists()
    assert "| hero | 2 |" in (tmp_path / "cmp" / "table.md").read_text()
    from hero_sumo.compare import README_BEGIN, README_END

    readme = tmp_path / "README.md"
    readme.write_text(f"# r\nbefore\n{README_BEGIN}\n| stale |\n{README_END}\nafter\n")
    out = _run(["hero_sumo.compare", str(smoke_run), str(twin), "--out", str(tmp_path / "cmp"), "--readme", str(readme)])
    assert out.returncode == 0, out.stderr[-2000:]
    text = readme.read_text()
    assert "| stale |" not in text and "| hero | 2 |" in text and text.startswith("# r\nbefore\n") and text.endswith("after\n")
    readme.write_text("no markers\n")
    out = _run(["hero_sumo.compare", str(smoke_run), "--out", str(tmp_path / "cmp"), "--readme", str(readme)])
    assert out.returncode == 2 and "results-table markers" not in out.stderr and "add them" in out.stderr
    assert readme.read_text() == "no markers\n"  # untouched
    bad = _run(["hero_sumo.compare", str(tmp_path)])
    assert bad.returncode == 2 and "error:" in bad.stderr
