"""Faults end in bounded time with one clear error, never a hang: workers that die or hang before
their first read, a validation worker that keeps failing, Ray actors that always fail, and the SUMO
child process hanging or crashing."""

import os
import re
import signal
import time

import pytest

from tests.support import MERGE
from tests.support.faults import FailingRayWorker, die_at_start, hang_before_reading, validate_forever
from tests.support.learners import smoke_cfg, smoke_learner


def test_a_worker_that_hangs_before_its_first_read_never_blocks_the_learner(tiny_skills, monkeypatch):
    from hero_sumo.learn.run import workers

    monkeypatch.setattr(workers, "STARTUP_TIMEOUT", 2.0)
    monkeypatch.setattr(workers.RolloutCollector, "target", staticmethod(hang_before_reading))
    cfg = smoke_cfg(tiny_skills)
    learner = smoke_learner(cfg)
    t0 = time.perf_counter()
    collector = workers.RolloutCollector(cfg, tiny_skills, n_workers=1, timeout=1.0)
    try:
        collector.start(learner, 1)  # ~400 KB of weights to a worker that never reads: returns at once
        assert time.perf_counter() - t0 < 10
        episode, _ = collector.next_episode(learner, 1)
        assert episode["worker_failed"] and collector.restarts == 1
        collector.next_episode(learner, 2)
        with pytest.raises(workers.WorkersFailing, match="3 episodes in a row"):
            collector.next_episode(learner, 3)
    finally:
        collector.close()
    assert time.perf_counter() - t0 < 60


def test_a_validation_worker_that_keeps_dying_stops_the_run_with_one_error(tiny_skills, monkeypatch):
    from hero_sumo.learn.run import validation, workers

    monkeypatch.setattr(validation.ValidationWorker, "target", staticmethod(die_at_start))
    cfg = smoke_cfg(tiny_skills)
    t0 = time.perf_counter()
    val = validation.ValidationWorker(cfg, tiny_skills, timeout=5.0)
    try:
        val.submit(50, b"weights")
        with pytest.raises(workers.WorkersFailing, match="validation worker failed 3 times in a row"):
            val.drain()
        assert val.restarts == 2
    finally:
        val.close()
    assert time.perf_counter() - t0 < 60


def test_a_validation_worker_found_dead_when_a_validation_is_sent_is_restarted_and_validates(tiny_skills, monkeypatch):
    """The path where the send itself finds the worker gone (it died between two validations): the
    worker is replaced and every pending validation is sent to the new one."""
    from hero_sumo.learn.run import validation

    cfg = smoke_cfg(tiny_skills)
    learner = smoke_learner(cfg)
    from hero_sumo.learn.run.workers import snapshot

    val = validation.ValidationWorker(cfg, tiny_skills, timeout=120.0)
    try:
        val.worker.proc.kill()
        val.worker.proc.join(timeout=10)
        assert val.worker.send(("probe", b"")) is False  # what submit meets: the worker is gone
        val.submit(2, snapshot(learner))
        assert val.restarts == 1
        done = val.drain()
        assert [ep for ep, _, _ in done] == [2] and 0.0 <= done[0][1]["success_rate"] <= 1.0
    finally:
        val.close()


def test_a_validation_worker_that_hangs_is_given_up_after_its_timeout(tiny_skills, monkeypatch):
    from hero_sumo.learn.run import validation, workers

    monkeypatch.setattr(workers, "STARTUP_TIMEOUT", 1.0)
    monkeypatch.setattr(validation.ValidationWorker, "target", staticmethod(validate_forever))
    cfg = smoke_cfg(tiny_skills)
    t0 = time.perf_counter()
    val = validation.ValidationWorker(cfg, tiny_skills, timeout=1.0)
    try:
        val.submit(50, b"weights")
        with pytest.raises(workers.WorkersFailing, match="no word for"):
            val.drain()
    finally:
        val.close()
    assert time.perf_counter() - t0 < 60


def test_a_long_validation_sends_a_word_per_episode_and_is_not_taken_for_a_hang(tiny_skills):
    from hero_sumo.learn.run.validation import ValidationWorker
    from hero_sumo.learn.run.workers import snapshot

    cfg = smoke_cfg(tiny_skills, val_episodes=3)
    learner = smoke_learner(cfg)
    val = ValidationWorker(cfg, tiny_skills)
    try:
        val.submit(50, snapshot(learner))
        (episode, metrics, _), = val.drain()
        assert episode == 50 and metrics["episodes"] == 3 and val.restarts == 0
    finally:
        val.close()


@pytest.mark.xdist_group("ray")
def test_ray_actors_that_always_fail_stop_the_run_and_close_shuts_ray_down(tiny_skills, monkeypatch):
    ray = pytest.importorskip("ray")
    from hero_sumo.learn.run import workers

    monkeypatch.setattr(workers, "_RayWorker", FailingRayWorker)
    cfg = smoke_cfg(tiny_skills, worker_timeout=60.0)
    learner = smoke_learner(cfg)
    collector = workers.RayCollector(cfg, tiny_skills, n_workers=1, num_cpus=1)
    try:
        collector.start(learner, 1)
        assert collector.next_episode(learner, 1)[0]["worker_failed"]
        assert collector.next_episode(learner, 2)[0]["worker_failed"]
        with pytest.raises(workers.WorkersFailing, match="Ray rollout actors failed 3 episodes in a row"):
            collector.next_episode(learner, 3)
    finally:
        collector.close()
    assert not ray.is_initialized()


@pytest.mark.parametrize("signal_, says", [(signal.SIGSTOP, "did not answer 'step' within 2 s and was stopped"),
                                            (signal.SIGKILL, "died (exit code -9)")])
def test_the_sumo_child_hanging_or_killed_is_a_sumo_error_and_the_child_is_gone(signal_, says):
    from hero_sumo.sim.scenario import Scenario
    from hero_sumo.sim.sumo import SumoError, SumoSimulation

    sim = SumoSimulation(Scenario.load(MERGE), backend="process")
    remote = sim._impl
    remote._timeout = 2.0
    sim.reset(0)
    os.kill(remote._proc.pid, signal_)  # stopped (it hangs) or killed, between two steps
    t0 = time.perf_counter()
    with pytest.raises(SumoError, match=re.escape(says)):
        sim.step({})
    assert time.perf_counter() - t0 < 20 and not remote._proc.is_alive()
    with pytest.raises(SumoError, match="make a new environment"):  # never a stale reply
        sim.reset(1)
    sim.close()
