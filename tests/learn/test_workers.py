"""Rollout workers: each its own SUMO and Bullet, stepping while the learner learns; episodes are
consumed in a fixed order, and a worker that dies or hangs is replaced."""

import csv
import functools
import json
import os
import subprocess
import sys
import time

import pytest

from tests.support import MERGE, ROOT, faults
from tests.support.learners import smoke_cfg, smoke_learner


class _Counting:
    """Counts what reaches the learner."""

    def __init__(self, learner):
        self.stored = 0
        real = learner.store_opponents

        def store_opponents(*a):
            self.stored += 1
            return real(*a)

        learner.store_opponents = store_opponents


def test_a_worker_that_dies_mid_episode_is_replaced_and_what_it_streamed_reached_the_learner(tiny_skills):
    from hero_sumo.learn.run.workers import RolloutCollector

    cfg = smoke_cfg(tiny_skills)
    learner = smoke_learner(cfg)
    count = _Counting(learner)
    collector = RolloutCollector(cfg, tiny_skills, n_workers=2)
    collector.step_hooks[2] = functools.partial(faults.exit_after, 3)  # episode 2's worker dies after its third step
    try:
        collector.start(learner, 1)
        first, _ = collector.next_episode(learner, 1)
        before = count.stored
        failed, _ = collector.next_episode(learner, 2)
        streamed = count.stored - before
        assert failed["worker_failed"] and failed["truncated"]
        assert streamed >= 3  # the decisions of its first steps were streamed before it died, and kept
        assert collector.restarts == 1 and all(w.proc.is_alive() for w in collector.workers)
        assert [e for e, _ in collector.in_flight()] == [3, 4]  # the replacement runs the next episode of its slot
        rest = [collector.next_episode(learner, e)[0] for e in (3, 4)]
        assert not first.get("worker_failed") and all(not e.get("worker_failed") and e["length"] > 0 for e in rest)
    finally:
        collector.close()


def test_a_hung_worker_is_given_up_after_the_timeout(tiny_skills):
    from hero_sumo.learn.run.workers import RolloutCollector

    cfg = smoke_cfg(tiny_skills)
    learner = smoke_learner(cfg)
    collector = RolloutCollector(cfg, tiny_skills, n_workers=1, timeout=5.0)
    collector.step_hooks[1] = functools.partial(faults.hang_after, 1)  # hangs after its first option-level step
    try:
        collector.start(learner, 1)
        assert collector.workers[0].started.wait(120)  # its start (imports, SUMO, Bullet) is not what is timed
        t0 = time.perf_counter()
        hung, _ = collector.next_episode(learner, 1)
        waited = time.perf_counter() - t0
        assert hung["worker_failed"] and collector.restarts == 1
        assert 5.0 <= waited < 15.0  # the 5 s timeout after its last word (one step), not forever
        assert collector.next_episode(learner, 2)[0]["length"] > 0  # training goes on
    finally:
        collector.close()


def _rows(run_dir):
    with open(run_dir / "metrics.csv", newline="") as fh:
        return [{k: v for k, v in r.items() if k != "time_s"} for r in csv.DictReader(fh) if r["stage"] == "option"]


@pytest.mark.xdist_group("ray")
def test_one_seed_and_one_number_of_workers_give_one_run_on_processes_and_on_ray(tiny_skills, tmp_path):
    """Two runs on worker processes, then one whose workers are Ray actors (a local Ray): the same
    episodes, in the same order, with the same updates."""
    try:
        import ray  # noqa: F401
        ways = {"a": [], "b": [], "ray": ["--ray", "local"]}
    except ImportError:  # the optional [ray] extra
        ways = {"a": [], "b": []}
    runs = []
    for name, extra in ways.items():
        run_dir = tmp_path / name
        out = subprocess.run([sys.executable, "-m", "hero_sumo.train", str(MERGE), "--preset", "smoke", "--skills",
                              str(tiny_skills), "--workers", "2", "--episodes", "6", "--run-dir", str(run_dir),
                              "--no-progress", *extra], cwd=ROOT, capture_output=True, text=True, timeout=600)
        assert out.returncode == 0, out.stderr[-3000:]
        runs.append(_rows(run_dir))
    assert [int(r["episode"]) for r in runs[0]] == [1, 2, 3, 4, 5, 6]
    assert any(r["critic_loss"] for r in runs[0])  # updates ran while the workers stepped
    assert all(r == runs[0] for r in runs[1:])


@pytest.mark.xdist_group("ray")
def test_ray_workers_on_a_local_two_cpu_ray(tiny_skills):
    pytest.importorskip("ray", reason="the optional [ray] extra is not installed (pip install '.[ray]')")
    from hero_sumo.learn.run.workers import RayCollector

    cfg = smoke_cfg(tiny_skills)
    learner = smoke_learner(cfg)
    count = _Counting(learner)
    collector = RayCollector(cfg, tiny_skills, n_workers=2, num_cpus=2)
    try:
        collector.start(learner, 1)
        episodes = [collector.next_episode(learner, e)[0] for e in (1, 2, 3)]
    finally:
        collector.close()
    # the same episodes, and the same records reaching the learner, as the worker processes give
    from hero_sumo.learn.run.workers import RolloutCollector

    reference = smoke_learner(cfg)
    ref_count = _Counting(reference)
    procs = RolloutCollector(cfg, tiny_skills, n_workers=2)
    try:
        procs.start(reference, 1)
        want = [procs.next_episode(reference, e)[0] for e in (1, 2, 3)]
    finally:
        procs.close()
    assert all(e["length"] > 0 for e in episodes)
    assert [(e["length"], e["reward"]) for e in episodes] == [(e["length"], e["reward"]) for e in want]
    assert count.stored == ref_count.stored > 0


@pytest.mark.slow
def test_one_thread_limits_torch_and_every_blas_pool_of_a_fresh_process():
    """Workers call one_thread(): numpy's OpenBLAS otherwise keeps a thread per core that spins
    against the run's other processes (benchmarks/blas_threads.py)."""
    code = ("import numpy, torch, json; from threadpoolctl import threadpool_info; "
            "before = [p['num_threads'] for p in threadpool_info()]; "
            "from hero_sumo.learn.run.threads import one_thread; one_thread(); "
            "print(json.dumps([before, [p['num_threads'] for p in threadpool_info()], torch.get_num_threads()]))")
    env = {k: v for k, v in os.environ.items() if not k.endswith("_NUM_THREADS")}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env, cwd=ROOT)
    before, after, torch_threads = json.loads(out.stdout.strip().splitlines()[-1])
    assert any(n > 1 for n in before) or os.cpu_count() == 1  # a pool with one thread per core
    assert after and all(n == 1 for n in after)
    assert torch_threads == 1
