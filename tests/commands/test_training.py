"""The train / evaluate CLIs and the run directory, end to end on the smoke preset."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tests.support import MERGE, ROOT

PY = [sys.executable, "-m"]


def _run(args, **kw):
    return subprocess.run(PY + args, cwd=ROOT, capture_output=True, text=True, timeout=600, **kw)


def _rows(run_dir, name="metrics.csv"):
    with open(run_dir / name, newline="") as fh:
        return list(csv.DictReader(fh))


pytestmark = pytest.mark.slow  # end-to-end runs of the CLIs: `make test-fast` leaves them out


def _copy(run_dir, tmp_path):
    """A private copy of a shared run directory, for a test that writes into it."""
    import shutil

    return Path(shutil.copytree(run_dir, tmp_path / run_dir.name))


def _rates_are_counts(ev):
    n = ev["episodes"]
    for k in ("collision_rate", "success_rate", "off_road_rate"):
        assert 0.0 <= ev[k] <= 1.0 and abs(ev[k] * n - round(ev[k] * n)) < 1e-9, (k, ev[k])  # a fraction of n episodes
    assert ev["success_rate"] + ev["collision_rate"] + ev["off_road_rate"] <= 1.0  # the outcomes are exclusive


def test_smoke_preset_runs_both_stages_end_to_end(smoke_run):
    for name in ("config.json", "metrics.csv", "validation.csv", "skills.pt", "skills_selection.json", "eval.json",
                 "eval_last.json", "curves.png", "checkpoints/last.pt", "checkpoints/best.pt"):
        assert (smoke_run / name).exists(), name
    assert any(p.name.startswith("events.out.tfevents") for p in (smoke_run / "tb").iterdir())
    rows = _rows(smoke_run)
    keys = [(r["stage"], int(r["episode"])) for r in rows]
    assert len(keys) == len(set(keys))  # one row per episode of each stage
    assert "skills" in {s for s, _ in keys} and [e for s, e in keys if s == "option"] == [1, 2, 3, 4]
    assert all(r["reward"] != "" and r["length"] != "" for r in rows if r["stage"] == "option")
    # the role diagnostics: every stage-2 row counts the merger's and the partners' choices
    names = ("keep_lane", "slow_down", "accelerate", "lane_change")
    for r in (r for r in rows if r["stage"] == "option"):
        merger, partner = (sum(int(r[f"{role}_{n}"]) for n in names) for role in ("merger", "partner"))
        assert merger >= 1 and partner >= 2, r  # the merger and both partners decided at the start at least
        assert int(r["merger_lc_success"]) + int(r["merger_lc_fail"]) <= int(r["merger_lane_change"])
    val = [(r["stage"], int(r["episode"])) for r in _rows(smoke_run, "validation.csv")]
    assert ("option", 2) in val and ("option", 4) in val  # every val_every=2 episodes, in its own file
    # the smoke preset warm-starts: the imitated policy is validated for the record, never chosen
    assert ("warm_start", 1) in val
    from hero_sumo.learn.checkpoints import safe_load

    # the final selection: both validated checkpoints (the last is one of them) looked at again, the
    # better there is best.pt
    chosen = json.loads((smoke_run / "selection.json").read_text())
    ranked = [(-r["val_score"], r["episode"]) for r in chosen["candidates"]]
    assert sorted(e for _, e in ranked) == [2, 4] and ranked == sorted(ranked)  # best by validation first
    assert chosen["seeds"] == [70_000, 70_001] and chosen["chosen_episode"] in (2, 4)
    assert safe_load(smoke_run / "checkpoints" / "best.pt")["episode"] == chosen["chosen_episode"]
    assert sorted(int(r["episode"]) for r in _rows(smoke_run, "validation.csv") if r["stage"] == "select") == [2, 4]
    assert json.loads((smoke_run / "eval.json").read_text())["checkpoint_episode"] == chosen["chosen_episode"]
    # the default plan: the floor from 0.2 down to 0.05 over half the run, the partners scripted in episode 1
    plan = [(float(r["explore_floor"]), float(r["scripted_partners"]), int(r["scripted"])) for r in rows
            if r["stage"] == "option"]
    assert plan == [(0.2, 1.0, 2), (0.125, 0.0, 0), (0.05, 0.0, 0), (0.05, 0.0, 0)]  # merge: two partners
    selection = json.loads((smoke_run / "skills_selection.json").read_text())
    assert {"score_cloned", "score_final"} <= set(selection)
    ev = json.loads((smoke_run / "eval.json").read_text())
    assert ev["episodes"] == 3 and ev["eval_seeds"] == [100_000, 100_002]
    _rates_are_counts(ev)
    assert 0.02 < ev["mean_speed"] < 0.2 and np.isfinite(ev["mean_episode_reward"])  # robot speeds, m/s
    cfg = json.loads((smoke_run / "config.json").read_text())
    assert cfg["preset"] == "smoke" and cfg["learner_resolved"]["hidden"] == 32
    assert cfg["env_resolved"]["observe_others"] is False and cfg["env_resolved"]["camera_size"] == 32  # the paper's s_h
    assert (smoke_run / "checkpoints" / "last.pt").stat().st_size < 5_000_000


def test_stage_two_alone_with_given_skills_and_evaluate_cli(smoke_run, tmp_path):
    run_dir = tmp_path / "stage2"
    out = _run(["hero_sumo.train", str(MERGE), "--preset", "smoke", "--algo", "hero-noom", "--skills",
                str(smoke_run / "skills.pt"), "--run-dir", str(run_dir), "--episodes", "2", "--no-progress"])
    assert out.returncode == 0, out.stderr[-3000:]
    assert (run_dir / "skills.pt").read_bytes() == (smoke_run / "skills.pt").read_bytes()  # a copy: stage 1 skipped
    stages = {r["stage"] for r in _rows(run_dir)}
    assert "skills" not in stages and "option" in stages
    mine = _copy(smoke_run, tmp_path)
    trained = json.loads((mine / "eval.json").read_text())  # the run's own evaluation: 3 episodes (smoke)
    assert trained["episodes"] == 3
    same = _run(["hero_sumo.evaluate", str(mine), "--episodes", "3"])
    assert same.returncode == 0, same.stderr[-2000:]
    assert "| hero" in same.stdout
    ev = json.loads((mine / "eval.json").read_text())
    assert ev == trained  # greedy on fixed seeds: the training's numbers again, its timings kept
    # a quick look over fewer episodes keeps the run's evaluation and writes beside it
    quick = _run(["hero_sumo.evaluate", str(mine), "--episodes", "2"])
    assert quick.returncode == 0 and "is kept" in quick.stderr
    assert json.loads((mine / "eval.json").read_text()) == ev
    assert json.loads((mine / "eval_2ep.json").read_text())["episodes"] == 2
    video = _run(["hero_sumo.evaluate", str(mine), "--episodes", "0", "--video", str(tmp_path / "one.gif")])
    assert video.returncode == 0 and (tmp_path / "one.gif").stat().st_size > 1000
    assert json.loads((mine / "eval.json").read_text()) == ev
    nothing = _run(["hero_sumo.evaluate", str(mine), "--episodes", "0"])
    assert nothing.returncode == 2 and "--video" in nothing.stderr


def test_a_mix_of_scenarios_trains_through_the_rollout_workers(smoke_run, tmp_path):
    """--mix with the default worker process: the second scenario's SUMO runs in a server process,
    a child of the worker (a daemonic worker could not have one: every episode on it failed)."""
    run_dir = tmp_path / "mix"
    out = _run(["hero_sumo.train", str(MERGE), "--mix", str(ROOT / "scenarios" / "s_bend.sumocfg"), "--preset", "smoke",
                "--algo", "hero-noom", "--skills", str(smoke_run / "skills.pt"), "--run-dir", str(run_dir), "--episodes",
                "4", "--eval-episodes", "1", "--select", "0", "--no-progress"])
    assert out.returncode == 0, out.stderr[-3000:]
    assert "daemonic" not in out.stderr
    rows = [r for r in _rows(run_dir) if r["stage"] == "option"]
    assert [int(r["episode"]) for r in rows] == [1, 2, 3, 4]
    assert not any(r["worker_failed"] in ("True", "1") for r in rows)
    assert json.loads((run_dir / "config.json").read_text())["mix"] == ["s_bend"]  # a shipped scenario, by name


def _weights_moved(run_dir, algo):
    """The last checkpoint's networks differ from the ones the run started from."""
    import torch

    from hero_sumo.envs import parallel_env
    from hero_sumo.learn.checkpoints import safe_load
    from hero_sumo.learn.run.config import config_from_json
    from hero_sumo.learn.run.rollout import make_learner

    cfg = config_from_json(json.loads((run_dir / "config.json").read_text()))
    probe = parallel_env(MERGE, level="option", **cfg.env)
    start = make_learner(cfg, probe).state_dict()["modules"]
    probe.close()
    last = safe_load(run_dir / "checkpoints" / "last.pt")["learner"]["modules"]
    shapes = {(k, name): v.shape for k, m in start.items() for name, v in m.items() if isinstance(v, torch.Tensor)}
    assert shapes == {(k, name): v.shape for k, m in last.items() for name, v in m.items() if isinstance(v, torch.Tensor)}
    moved = [k for k, m in start.items() if "opt" not in k for name, v in m.items() if isinstance(v, torch.Tensor)
             and v.is_floating_point() and not torch.equal(v, last[k][name])]
    assert moved, f"{algo}: no network changed during training"
    assert all(torch.isfinite(v).all() for m in last.values() for v in m.values() if isinstance(v, torch.Tensor)
               and v.is_floating_point())


@pytest.mark.parametrize("algo", ["hero-noom-actor", "hero-noom-target", "hero-central", "hero-shared", "hero-roles", "idqn", "coma", "maddpg", "maac"])
def test_each_algorithm_trains_moves_its_weights_and_evaluates_on_its_smoke_preset(tiny_skills, tmp_path, algo):
    """The smoke preset is far too short to learn the task: this checks the whole path of every
    algorithm (updates with finite losses that move every network, checkpoints, the evaluation),
    with its rollout worker, in this process (the command line is hero's, above)."""
    from hero_sumo.learn.run.trainer import make_config, train

    run_dir = tmp_path / algo
    cfg = make_config(str(MERGE), "smoke", algo=algo, skills_file=str(tiny_skills), select_top=0,  # selection: hero's, below
                      **({"env": {"observe_role": True}} if algo == "hero-roles" else {}))
    train(cfg, run_dir, progress=False)
    ev = json.loads((run_dir / "eval.json").read_text())
    assert ev["algo"] == algo and ev["episodes"] == 3
    _rates_are_counts(ev)
    losses = [float(r["critic_loss"]) for r in _rows(run_dir) if r["stage"] == "option" and r["critic_loss"]]
    assert losses and all(np.isfinite(losses))
    _weights_moved(run_dir, algo)


def test_select_from_handover_never_chooses_a_checkpoint_of_the_scripted_stage(tiny_skills, tmp_path):
    """merger-first:0.5 scripts the partners in episodes 1-2 of 4: episode 2's validation is logged
    but is neither a candidate nor best.pt; episode 4's is, and the evaluation reads it."""
    run_dir = tmp_path / "handover"
    out = _run(["hero_sumo.train", str(MERGE), "--preset", "smoke", "--skills", str(tiny_skills), "--run-dir", str(run_dir),
                "--curriculum", "merger-first:0.5", "--select-from", "handover", "--no-progress"])
    assert out.returncode == 0, out.stderr[-3000:]
    assert json.loads((run_dir / "config.json").read_text())["select_from"] == "handover"
    assert [int(r["episode"]) for r in _rows(run_dir, "validation.csv") if r["stage"] == "option"] == [2, 4]
    assert sorted(p.name for p in (run_dir / "checkpoints" / "candidates").glob("*.pt")) == ["ep-000004.pt"]
    assert json.loads((run_dir / "eval.json").read_text())["checkpoint_episode"] == 4
    bad = _run(["hero_sumo.train", str(MERGE), "--preset", "smoke", "--select-from", "later", "--run-dir", str(tmp_path / "x")])
    assert bad.returncode != 0 and "--select-from" in bad.stderr and not (tmp_path / "x").exists()


def test_evaluate_on_another_scenario(smoke_run, tmp_path, nets):
    from tests.support.scenarios import write_scenario

    vehicles = "".join(
        f'<vehicle id="learner_{i}" type="robot" route="r" depart="0" departLane="{lane}" departPos="{pos}"/>'
        for i, (lane, pos) in enumerate([(0, 1.2), (1, 0.9), (1, 1.9)])
    ) + '<vehicle id="blocker" type="plodder" route="r" depart="0" departLane="0" departPos="2.4" departSpeed="0.03"/>'
    cfg = write_scenario(tmp_path, nets["curved"], vehicles)
    mine = _copy(smoke_run, tmp_path)
    out = _run(["hero_sumo.evaluate", str(mine), "--episodes", "2", "--scenario", str(cfg)])
    assert out.returncode == 0, out.stderr[-2000:]
    ev = json.loads((mine / "eval_s.json").read_text())
    assert (mine / ev["scenario"]).resolve() == cfg.resolve() and ev["episodes"] == 2  # relative to the run
    _rates_are_counts(ev)


def _episode_rows(run_dir, name="metrics.csv"):
    """Rows without the wall-clock column: what a run learned and did, episode by episode."""
    with open(run_dir / name, newline="") as fh:
        return [{k: v for k, v in r.items() if k != "time_s"} for r in csv.DictReader(fh)]


def test_a_run_killed_at_any_moment_resumes_to_the_rows_of_an_uninterrupted_run(tiny_skills, tmp_path):
    base = PY + ["hero_sumo.train", str(MERGE), "--preset", "smoke", "--skills", str(tiny_skills),
                 "--episodes", "8", "--no-progress", "--select", "0", "--eval-episodes", "1"]  # rows and validations are compared
    whole = tmp_path / "whole"
    out = _run(base[2:] + ["--run-dir", str(whole)])
    assert out.returncode == 0, out.stderr[-3000:]
    run_dir = tmp_path / "killed"
    proc = subprocess.Popen(base + ["--run-dir", str(run_dir)], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    deadline = time.time() + 300
    while time.time() < deadline and not (run_dir / "checkpoints" / "resume.pt").exists():
        time.sleep(0.05)
    assert (run_dir / "checkpoints" / "resume.pt").exists(), "the run never wrote a resumable checkpoint"
    assert proc.poll() is None, "the run ended before it could be killed"
    os.killpg(proc.pid, signal.SIGKILL)  # the workers and the validation process die with it
    proc.wait()
    assert proc.returncode == -signal.SIGKILL
    rows_at_kill = sum(r["stage"] == "option" for r in _episode_rows(run_dir))  # counted after the kill
    assert (run_dir / "checkpoints" / "last.pt").exists() and not (run_dir / "eval.json").exists()
    out = _run(base[2:] + ["--run-dir", str(run_dir), "--resume"])
    assert out.returncode == 0, out.stderr[-3000:]
    resumed, uninterrupted = _episode_rows(run_dir), _episode_rows(whole)
    assert [int(r["episode"]) for r in resumed if r["stage"] == "option"] == list(range(1, 9))
    assert resumed == uninterrupted  # rewards, losses, everything: bit-identical
    assert _episode_rows(run_dir, "validation.csv") == _episode_rows(whole, "validation.csv")
    assert rows_at_kill < 8  # it was stopped before the end, and the resume wrote the rest


def test_starting_over_an_existing_run_is_refused(smoke_run):
    before = (smoke_run / "metrics.csv").read_bytes()
    out = _run(["hero_sumo.train", str(MERGE), "--preset", "smoke", "--run-dir", str(smoke_run)])
    assert out.returncode == 2 and "--resume" in out.stderr
    assert (smoke_run / "metrics.csv").read_bytes() == before  # nothing written over



def test_a_non_finite_loss_stops_the_run_and_keeps_the_last_good_checkpoint(tiny_skills, tmp_path, monkeypatch):
    import torch

    from hero_sumo.learn.algos.hero import Hero
    from hero_sumo.learn.checkpoints import NonFiniteLoss, safe_load
    from hero_sumo.learn.run import trainer

    calls = {"n": 0}
    real_update = Hero.update

    def poisoned(self):
        calls["n"] += 1
        out = real_update(self)
        if calls["n"] > 60:  # after the first checkpoints
            out = {**out, "critic_loss": float("nan")}
        return out

    monkeypatch.setattr(Hero, "update", poisoned)
    cfg = trainer.make_config(str(MERGE), "smoke", episodes=20, skills_file=str(tiny_skills), workers=0)
    run_dir = tmp_path / "nan"
    with pytest.raises(NonFiniteLoss, match=r"non-finite loss in hero update \(episode \d+\): \{'critic_loss': nan\}") as err:
        trainer.train(cfg, run_dir, progress=False)
    import re

    nan_episode = int(re.search(r"episode (\d+)", str(err.value)).group(1))
    state = safe_load(run_dir / "checkpoints" / "last.pt")
    assert 1 <= state["episode"] < nan_episode  # the kept checkpoint predates the NaN ...
    tensors = [v for m in state["learner"]["modules"].values() for v in m.values()
               if isinstance(v, torch.Tensor) and v.is_floating_point()]
    assert tensors and all(torch.isfinite(v).all() for v in tensors)  # ... and is finite
    assert not any(p.name.endswith(".tmp") for p in (run_dir / "checkpoints").iterdir())
    rows = [r for r in _rows(run_dir) if r["stage"] == "option"]
    assert [int(r["episode"]) for r in rows] == list(range(1, nan_episode))  # the poisoned episode is not logged


def test_done_masks_separate_termination_from_truncation(tiny_skills):
    """A time limit is stored with done = 0 (bootstrapped), a crash with done = 1."""
    import hero_sumo
    from hero_sumo.learn.algos.hero import Hero, HeroConfig
    from hero_sumo.learn.features import obs_dim_of
    from hero_sumo.learn.run.rollout import run_episode
    from hero_sumo.learn.skills import LearnedSkills, load_skills

    skills = LearnedSkills(load_skills(tiny_skills))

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


def test_compare_reads_real_run_directories(smoke_run, tmp_path):
    """The statistics are tested on written files (test_compare.py); here, on what train writes."""
    twin = _copy(smoke_run, tmp_path)
    cfg = json.loads((twin / "config.json").read_text())
    (twin / "config.json").write_text(json.dumps({**cfg, "seed": 1}))
    out = _run(["hero_sumo.compare", str(smoke_run), str(twin), "--out", str(tmp_path / "cmp")])
    assert out.returncode == 0, out.stderr[-2000:]
    hero = json.loads((tmp_path / "cmp" / "summary.json").read_text())["algos"]["hero"]
    ev, last = (json.loads((smoke_run / n).read_text()) for n in ("eval.json", "eval_last.json"))
    assert hero["seeds"] == [0, 1] and hero["success_rate"]["per_seed"] == [ev["success_rate"]] * 2
    assert hero["last"]["success_rate"]["per_seed"] == [last["success_rate"]] * 2 and last["checkpoint"] == "last.pt"


def test_compare_train_runs_the_series_and_a_second_call_skips_what_is_complete(smoke_series):
    from tests.commands.conftest import SERIES_ARGS

    out = smoke_series
    for k in (0, 1):  # two sets of skills, trained by `train --skills-only --seed k`
        assert (out / "skills" / f"set-{k}" / "skills.pt").exists() and (out / "skills" / f"rule-{k}.json").exists()
        assert json.loads((out / "skills" / f"set-{k}" / "config.json").read_text())["seed"] == k
    for seed in (0, 1):
        cfg = json.loads((out / f"hero-s{seed}" / "config.json").read_text())
        assert cfg["skills_file"].endswith(f"set-{seed % 2}/skills.pt")  # run s uses skills s mod 2
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["algos"]) == {"hero", "rule"} and summary["algos"]["hero"]["seeds"] == [0, 1]
    second = _run(["hero_sumo.compare", *SERIES_ARGS, "--out", str(out)])
    assert second.returncode == 0 and "start:" not in second.stdout  # nothing left to run
    assert json.loads((out / "summary.json").read_text()) == summary


def test_a_committed_run_finds_its_skills_in_a_clone_at_another_path(tmp_path):
    """config.json names the skills by the absolute path they had where the series ran; a clone
    elsewhere finds the same file by its trailing parts under the run's ancestors."""
    from hero_sumo.learn.run.config import make_config
    from hero_sumo.learn.run.evaluation import run_skills

    clone = tmp_path / "clone"
    skills = clone / "results" / "merge" / "skills" / "set-0" / "skills.pt"
    run = clone / "results" / "merge" / "hero-s0"
    skills.parent.mkdir(parents=True)
    run.mkdir(parents=True)
    skills.write_bytes(b"x")
    cfg = make_config(str(MERGE), skills_file="/elsewhere/main/results/merge/skills/set-0/skills.pt")
    assert run_skills(run, cfg) == skills.resolve()
    (run / "skills.pt").write_bytes(b"y")  # a run's own copy comes first
    assert run_skills(run, cfg) == (run / "skills.pt").resolve()
    cfg.skills_file = "/elsewhere/main/results/merge/skills/set-7/skills.pt"
    (run / "skills.pt").unlink()
    with pytest.raises(FileNotFoundError, match="set-7"):
        run_skills(run, cfg)


def test_the_last_checkpoint_evaluated_in_a_second_process_matches_it_evaluated_here(smoke_run):
    from hero_sumo.learn.run.evaluation import evaluate_run

    written = json.loads((smoke_run / "eval_last.json").read_text())
    here = evaluate_run(smoke_run, episodes=written["episodes"], checkpoint="last")
    assert here == written and written["checkpoint"] == "last.pt"


def test_the_final_selection_in_two_processes_matches_it_in_one(smoke_run, tmp_path):
    from hero_sumo.learn.run import selection
    from hero_sumo.learn.run.config import load_run_config

    cfg = load_run_config(smoke_run)
    cfg.select_episodes = 10  # enough for the second process
    files = [str(smoke_run / "checkpoints" / "last.pt"), *map(str, selection.Candidates(smoke_run, 3).files())]
    two = selection._validate_in_two(cfg, str(smoke_run / "skills.pt"), files)
    assert two == selection._validate_files(cfg, str(smoke_run / "skills.pt"), files) and len(two) == 3
    assert all(m["episodes"] == 10 for m in two)


def test_evaluate_takes_any_checkpoint_file_of_the_run(smoke_run, tmp_path):
    run = _copy(smoke_run, tmp_path)
    out = _run(["hero_sumo.evaluate", str(run), "--checkpoint", "checkpoints/candidates/ep-000002.pt", "--episodes", "2"])
    assert out.returncode == 0, out.stderr[-3000:]
    ev = json.loads((run / "eval_ep-000002.json").read_text())
    assert ev["checkpoint"] == "ep-000002.pt" and ev["checkpoint_episode"] == 2 and ev["episodes"] == 2
    assert json.loads((run / "eval.json").read_text())["episodes"] == 3  # the run's own evaluation is untouched
    out = _run(["hero_sumo.evaluate", str(run), "--checkpoint", "checkpoints/ep-9.pt", "--episodes", "2"])
    assert out.returncode == 2 and "checkpoints/candidates/ep-000004.pt" in out.stderr and "Traceback" not in out.stderr


def test_best_and_last_with_the_same_weights_are_evaluated_once(smoke_run, tmp_path, monkeypatch):
    import shutil

    from hero_sumo.learn.run import evaluation as trainer
    from hero_sumo.learn.run.config import config_from_json

    twin = _copy(smoke_run, tmp_path)
    for suffix in ("", ".sha256"):  # a checkpoint travels with its digest
        shutil.copy(twin / "checkpoints" / f"last.pt{suffix}", twin / "checkpoints" / f"best.pt{suffix}")
    cfg = config_from_json(json.loads((twin / "config.json").read_text()))
    calls = []
    real = trainer.evaluate_run
    monkeypatch.setattr(trainer, "evaluate_run", lambda *a, **k: calls.append(k.get("checkpoint", "best")) or real(*a, **k))
    best, last = trainer.evaluate_checkpoints(twin, cfg, None)
    assert calls == ["best"]
    assert last == {**best, "checkpoint": "last.pt"} and last["checkpoint_episode"] == best["checkpoint_episode"] == 4
