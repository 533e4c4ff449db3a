"""Every mistake on a command line is one line on stderr and exit 2, before anything runs or is
written (cheap: these are in make test-fast)."""

import subprocess
import sys

import pytest

from tests.support import ROOT


def _run(tmp_path, *args):
    return subprocess.run([sys.executable, "-m", *map(str, args)], cwd=tmp_path, capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("option, says", [
    ("--env=time_limit=abc", "env option time_limit takes a number, got 'abc'"),
    ("--env=shuffle_starts=maybe", "env option shuffle_starts takes true or false, got 'maybe'"),
    ("--env=lidar_rays=3.5", "env option lidar_rays takes a whole number, got 3.5"),
    ("--env=camera_noise=-1", "camera_noise must be >= 0"),
    ("--env=sumo_backend=gpu", "env option sumo_backend takes one of auto, local, process, got 'gpu'"),
    ("--env=bogus=1", "unknown env option(s) bogus; valid:"),
    ("--learner=bogus=1", "unknown hero learner option(s) bogus; valid: "),
    ("--learner=critc_lr=1e-3", "unknown hero learner option(s) critc_lr (did you mean critic_lr?); valid: "),
    ("--env=shufle_starts=true", "unknown env option(s) shufle_starts (did you mean shuffle_starts?); valid:"),
    ("--sac=sac_step=10", "unknown sac option(s) sac_step (did you mean sac_steps?); valid:"),
    ("--curriculum=merger", "curriculum must be one of none, merger-first"),
    ("--explore-floor=0.2,x", "--explore-floor takes START[,END[,FRACTION]]"),
    ("--explore-floor=1.5", "explore_floor [1.5, 1.5, 1.0]: START and END must be in [0, 1)"),
    ("--env=lidar_cast=gpu", "env option lidar_cast takes one of bullet, boxes, hybrid, got 'gpu'"),
    ("--sac=lane_cue=side", "sac option lane_cue takes current, target or both, got 'side'"),
    ("--sac=sac_steps=many", "sac option sac_steps takes a whole number, got 'many'"),
    ("--sac=bogus=1", "unknown sac option(s) bogus; valid:"),
])
def test_a_bad_option_value_stops_train_before_it_writes_a_run_directory(tmp_path, option, says):
    res = _run(tmp_path, "hero_sumo.train", "merge", "--preset", "smoke", option, "--run-dir", tmp_path / "run")
    assert res.returncode == 2 and says in res.stderr and res.stderr.count("\n") == 1, res.stderr
    assert not (tmp_path / "run").exists()


def test_the_valid_learner_keys_are_listed(tmp_path):
    res = _run(tmp_path, "hero_sumo.train", "merge", "--learner=actor_lrr=1e-3", "--run-dir", tmp_path / "run")
    assert res.returncode == 2 and "actor_lr" in res.stderr.split("valid:")[1]


def test_render_refuses_a_video_it_cannot_write_before_running_the_episode(tmp_path):
    res = _run(tmp_path, "hero_sumo.render", "merge", "--out", tmp_path / "ep.avi")
    assert res.returncode == 2 and "ep.avi: a video must end in .mp4 or .gif" in res.stderr
    assert list(tmp_path.iterdir()) == []


def test_evaluate_names_the_checkpoint_a_committed_run_keeps(tmp_path):
    res = _run(tmp_path, "hero_sumo.evaluate", ROOT / "results/merge/hero-s0", "--checkpoint", "last", "--episodes", "1")
    assert res.returncode == 2 and "it has policy.pt; use --checkpoint best" in res.stderr and res.stderr.count("\n") == 1
    res = _run(tmp_path, "hero_sumo.evaluate", ROOT / "results/merge/hero-s0", "--video", tmp_path / "ep.webm")
    assert res.returncode == 2 and "must end in .mp4 or .gif" in res.stderr


@pytest.mark.parametrize("bad", ["scenarios/nope.sumocfg", "README.md"])
def test_bad_scenario_is_one_line_and_exit_status_2(bad, tmp_path):
    res = subprocess.run([sys.executable, "-m", "hero_sumo.train", bad, "--preset", "smoke", "--run-dir", str(tmp_path / "r")],
                         cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in res.stderr
    assert not (tmp_path / "r").exists()


def test_a_mistyped_scenario_name_suggests_the_shipped_one(tmp_path):
    res = _run(tmp_path, "hero_sumo.train", "merg", "--preset", "smoke", "--run-dir", tmp_path / "run")
    assert res.returncode == 2 and "merg: expected a SUMO configuration file (.sumocfg) (did you mean merge?)" in res.stderr
    assert res.stderr.count("\n") == 1 and not (tmp_path / "run").exists()


def test_train_says_what_it_trains_and_what_the_smoke_preset_is_for():
    from hero_sumo import train

    cfg = train.config_from_args(train.build_parser().parse_args(["three_lane", "--preset", "smoke", "--seed", "2"]))
    line = train.describe(cfg)
    assert line.startswith("training hero on three_lane, seed 2: stage 1 (skills) on skills_three_lane_peers.sumocfg, then 4")  # the task file's
    assert "smoke preset" in line and "expect its policy to fail" in line
