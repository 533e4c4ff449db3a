"""Parallel rollout workers: each its own SUMO and Bullet; a failed worker is restarted."""

import subprocess
import sys

import pytest
from conftest import MERGE, ROOT


def _cfg(skills):
    from hero_sumo.learn.trainer import make_config

    return make_config(str(MERGE), "smoke", skills_file=str(skills), env={"camera_size": 32, "time_limit": 8.0})


def test_workers_feed_the_learner_and_a_crashed_worker_is_restarted(tiny_skills):
    from hero_sumo.env import parallel_env
    from hero_sumo.learn.trainer import make_learner
    from hero_sumo.learn.workers import ParallelCollector

    cfg = _cfg(tiny_skills)
    probe = parallel_env(MERGE, level="option", camera_size=32)
    learner = make_learner(cfg, probe)
    probe.close()
    collector = ParallelCollector(cfg, tiny_skills, n_workers=2, seed=0)
    try:
        collector.inject_crash(0, after_steps=3)
        episodes, sizes = [], []
        for _ in range(5):
            before = sum(len(b) for b in learner.opp_buffers.values())
            ep, _ = collector.next_episode(learner)
            episodes.append(ep)
            sizes.append((before, sum(len(b) for b in learner.opp_buffers.values())))
        failed = [i for i, e in enumerate(episodes) if e.get("worker_failed")]
        assert len(failed) == 1 and episodes[failed[0]]["truncated"]
        assert collector.restarts == 1 and len(collector.procs) == 2
        assert all(after >= before for before, after in sizes)  # nothing collected is lost
        assert sum(not e.get("worker_failed") and e["length"] > 0 for e in episodes) == 4  # training goes on
        assert all(p.is_alive() for p, _ in collector.procs.values())
    finally:
        collector.close()


def test_train_cli_with_two_workers(tiny_skills, tmp_path):
    run_dir = tmp_path / "w2"
    out = subprocess.run([sys.executable, "-m", "hero_sumo.train", str(MERGE), "--preset", "smoke", "--skills", str(tiny_skills),
                          "--workers", "2", "--run-dir", str(run_dir), "--no-progress"],
                         cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    import csv

    rows = [r for r in csv.DictReader(open(run_dir / "metrics.csv")) if r["stage"] == "option"]
    assert [int(r["episode"]) for r in rows] == [1, 2, 3, 4]


def test_ray_workers_on_a_local_two_cpu_ray(tiny_skills):
    pytest.importorskip("ray", reason="the optional [ray] extra is not installed (pip install '.[ray]')")
    from hero_sumo.env import parallel_env
    from hero_sumo.learn.trainer import make_learner
    from hero_sumo.learn.workers import RayCollector

    cfg = _cfg(tiny_skills)
    probe = parallel_env(MERGE, level="option", camera_size=32)
    learner = make_learner(cfg, probe)
    probe.close()
    collector = RayCollector(cfg, tiny_skills, n_workers=2, seed=0, num_cpus=2)
    try:
        episodes = [collector.next_episode(learner)[0] for _ in range(3)]
        assert all(e["length"] > 0 for e in episodes)
        assert sum(len(b) for b in learner.opp_buffers.values()) > 0
    finally:
        collector.close()
