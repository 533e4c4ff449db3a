"""The greedy validations of checkpoint selection: in a process of their own (``ValidationWorker``),
so the learner never waits on them, or in this process (``InlineValidation``, the serial loop)."""

from __future__ import annotations

import multiprocessing as mp
import queue

from hero_sumo.learn.run import workers
from hero_sumo.learn.run.config import VAL_SEED0
from hero_sumo.learn.run.rollout import evaluate_policy, make_learner, option_env
from hero_sumo.learn.run.threads import one_thread
from hero_sumo.sim.sumo import exit_now
from hero_sumo.task.rewards import aggregate


def _validation_main(conn, cfg, skills_path: str) -> None:
    one_thread()
    from hero_sumo.learn.skills import load_skills

    env = option_env(None, load_skills(skills_path), cfg, seed=VAL_SEED0, lidar_threads=1)
    learner = make_learner(cfg, env)
    try:
        while True:
            task = conn.recv()
            if task is None:
                break
            episode, weights = task
            workers.restore(learner, weights)
            episodes = []
            for seed in range(VAL_SEED0, VAL_SEED0 + cfg.val_episodes):  # one word per episode: a long validation is no hang
                episodes += evaluate_policy(env, learner, [seed])[1]
                conn.send(("alive", episode, None, None))
            conn.send(("val", episode, aggregate(episodes), None))
    except (EOFError, KeyboardInterrupt, BrokenPipeError):
        pass
    finally:
        env.close()
    exit_now()


class ValidationWorker:
    """Greedy validations (``cfg.val_episodes`` fixed seeds) of weight snapshots, in a process of
    its own: ``submit`` returns at once, ``poll`` gives the finished ones in order, ``drain`` waits
    for all. A snapshot's result does not depend on when it is computed."""

    target = staticmethod(_validation_main)  # tests put a faulty one here

    def __init__(self, cfg, skills_path, timeout: float | None = None):
        self.cfg, self.skills_path = cfg, str(skills_path)
        self.timeout = float(timeout if timeout is not None else cfg.worker_timeout)  # s without a word: hung
        self.ctx = mp.get_context("spawn")
        self.worker = workers._Worker(self.ctx, self.target, (cfg, self.skills_path))
        self.pending: dict[int, bytes] = {}  # episode -> weights, submitted and not yet back
        self.failures_in_a_row = 0
        self.restarts = 0

    def submit(self, episode: int, weights: bytes) -> None:
        self.pending[episode] = weights
        if not self.worker.send((episode, weights)):
            self._restart("it was gone when a validation was sent to it")

    def _restart(self, why: str) -> None:
        self.failures_in_a_row += 1
        self.worker.kill()
        if self.failures_in_a_row >= workers.MAX_FAILURES_IN_A_ROW:
            raise workers.WorkersFailing(f"the validation worker failed {self.failures_in_a_row} times in a row (the last: {why}); "
                                 "run with --workers 0 to see the error")
        self.restarts += 1
        self.worker = workers._Worker(self.ctx, self.target, (self.cfg, self.skills_path))
        for episode, weights in sorted(self.pending.items()):
            self.worker.send((episode, weights))

    def _take(self, block: bool) -> list[tuple[int, dict, bytes]]:
        out = []
        while self.pending:
            wait = self.timeout if self.worker.started.is_set() else max(self.timeout, workers.STARTUP_TIMEOUT)
            try:
                kind, episode, metrics, _ = self.worker.inbox.get(block=block, timeout=wait if block else None)
            except queue.Empty:
                if not block:
                    break
                kind = "hung"
            if kind == "alive":
                continue
            if kind in ("dead", "hung"):
                self._restart("it died" if kind == "dead" else f"no word for {wait:g} s")
                continue
            self.failures_in_a_row = 0
            out.append((episode, metrics, self.pending.pop(episode)))
        return out

    def poll(self) -> list[tuple[int, dict, bytes]]:
        """(episode, metrics, weights) of the validations finished so far."""
        return self._take(block=False)

    def drain(self) -> list[tuple[int, dict, bytes]]:
        return self._take(block=True)

    def close(self) -> None:
        if self.worker.proc.is_alive():
            self.worker.stop()
        else:
            self.worker.kill()


class InlineValidation:
    """The same interface in this process: ``submit`` validates at once (the serial loop)."""

    def __init__(self, env, learner, cfg):
        self.env, self.learner, self.cfg = env, learner, cfg
        self.pending: dict[int, bytes] = {}
        self.done: list[tuple[int, dict, bytes]] = []

    def submit(self, episode: int, weights: bytes) -> None:
        metrics, _ = evaluate_policy(self.env, self.learner, range(VAL_SEED0, VAL_SEED0 + self.cfg.val_episodes))
        self.done.append((episode, metrics, weights))

    def poll(self) -> list[tuple[int, dict, bytes]]:
        out, self.done = self.done, []
        return out

    drain = poll

    def close(self) -> None:
        self.env.close()
