"""Stage-2 rollouts in worker processes, stepping while the learner updates.

Each worker has its own SUMO and PyBullet (libsumo allows one simulation per process) and a copy
of the policy. The learner stays in the main process and consumes the episodes in a fixed order:
episode e is run by worker (e - 1) mod N and dispatched as soon as episode e - N has been fully
consumed, with the learner's weights at that moment. So N episodes are always in flight, the
workers step while the learner learns from what they streamed, and one seed gives one run for a
given N (the episodes' seeds are a function of their numbers, the dispatch points are fixed in the
sequence of updates, and a worker seeds its action sampling from the episode's seed).

Workers stream their records (transitions, the others' options, one "update" marker per
option-level step) after every step, through a reader thread per worker into a queue, so a worker
never waits on a full pipe and one that dies loses only its unfinished options. A worker that
dies, or, once started, says nothing for ``timeout`` seconds (it hangs), is replaced; its episode is logged as
truncated and failed, and training goes on. ``RayCollector`` runs the same scheme on Ray actors
(``pip install .[ray]``), whole episodes at a time. ``ValidationWorker`` runs the greedy
validations of checkpoint selection in a process of its own, so the learner never waits on them.
"""

from __future__ import annotations

import atexit
import io
import multiprocessing as mp
import queue
import threading

import numpy as np
import torch

from hero_sumo.learn.run.config import episode_seed
from hero_sumo.learn.run.curriculum import episode_plan
from hero_sumo.learn.run.rollout import FAILED_EPISODE, make_learner, option_env, run_episode
from hero_sumo.learn.run.threads import one_thread
from hero_sumo.sim.sumo import exit_now


class _Recorder:
    """Stands in for the learner inside a worker: what it stores is recorded (and sent to the
    trainer's learner); everything else is the local copy's, which acts."""

    def __init__(self, learner):
        object.__setattr__(self, "learner", learner)
        object.__setattr__(self, "records", [])

    def __getattr__(self, name):
        return getattr(self.learner, name)

    def __setattr__(self, name, value):  # the episode's plan sets option_floor on the copy that acts
        setattr(self.learner, name, value)

    def store(self, agent, tr):
        self.records.append(("store", agent, tr))

    def store_opponents(self, agent, obs, others):
        self.records.append(("store_opponents", agent, obs, others))

    def store_demo(self, agent, obs, option):
        self.records.append(("store_demo", agent, obs, option))

    def end_episode(self):
        self.records.append(("end_episode",))

    def update(self):
        self.records.append(("update",))  # the main process updates here, as the serial loop would
        return {}

    def flush(self) -> list[tuple]:
        out = self.records
        object.__setattr__(self, "records", [])
        return out


def snapshot(learner) -> bytes:
    """The learner's weights and counters as bytes. Tensors sent through a multiprocessing pipe
    would share their storage with the sender (torch registers that reduction), so a worker would
    read the weights as they change; bytes are a copy, taken now."""
    buf = io.BytesIO()
    torch.save(learner.state_dict(with_buffers=False), buf)
    return buf.getvalue()


def restore(learner, weights: bytes) -> None:
    from hero_sumo.learn.checkpoints import safe_load

    learner.load_state_dict(safe_load(io.BytesIO(weights)))


def apply_records(learner, records, losses: dict[str, list[float]]) -> None:
    """Replay a worker's stores and update points on the main learner, in order."""
    for rec in records:
        if rec[0] == "update":
            for k, v in learner.update().items():
                losses.setdefault(k, []).append(v)
        elif hasattr(learner, rec[0]):
            getattr(learner, rec[0])(*rec[1:])


def _seed_acting(learner, seed: int) -> None:
    """A worker's action sampling, seeded by the episode (numpy for most learners, torch for the
    Gumbel and categorical samplers)."""
    learner.rng = np.random.default_rng([int(seed), 1])
    torch.manual_seed(int(seed))


def _rollout_main(conn, cfg, skills_path: str, wid: int) -> None:
    one_thread()
    from hero_sumo.learn.skills import load_skills

    env = option_env(None, load_skills(skills_path), cfg, seed=7919 * (wid + 1), lidar_threads=1)
    learner = make_learner(cfg, env)
    rec = _Recorder(learner)
    conn.send(("ready", None, None, None))  # started: from now on the collector's timeout applies
    state = {"steps": 0, "task": {}}
    real_step = env.step

    def streaming_step(actions):
        out = real_step(actions)
        state["steps"] += 1
        task = state["task"]
        if task.get("on_step") is not None:  # a caller's hook, with the episode's step count so far
            task["on_step"](state["steps"])
        conn.send(("data", task["episode"], rec.flush(), None))
        return out

    env.step = streaming_step
    try:
        while True:
            task = conn.recv()
            if task is None:
                break
            state["task"], state["steps"] = task, 0
            restore(learner, task["weights"])
            _seed_acting(learner, task["seed"])
            episode, _ = run_episode(env, rec, task["seed"], explore=True, train=True,
                                     plan=episode_plan(cfg, task["episode"]))
            conn.send(("episode", task["episode"], rec.flush(), episode))
    except (EOFError, KeyboardInterrupt, BrokenPipeError):
        pass
    finally:
        env.close()
    exit_now()


_CLOSED = object()  # the sender thread's end


class _Worker:
    """One worker process, its pipe, a thread that moves its messages into a queue and one that
    sends it its tasks."""

    def __init__(self, ctx, target, args):
        self.conn, child = ctx.Pipe()
        # not daemonic: a worker may need a child of its own (a second scenario of a mix gets its
        # SUMO in a server process, libsumo holding one simulation per process); it is killed at
        # exit if it is still running then, as a daemonic one would be
        self.proc = ctx.Process(target=target, args=(child, *args), daemon=False)
        self.proc.start()
        atexit.register(self._reap)
        child.close()
        self.inbox: queue.Queue = queue.Queue()
        self.outbox: queue.Queue = queue.Queue()
        self.started = threading.Event()  # a word came from it: until then it may still be starting (imports, SUMO, Bullet)
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()
        # tasks go through a thread of their own: the weights (hundreds of KB) fill the pipe's buffer,
        # and a worker that never reads (hung before its first task) must not block the learner
        self.sender = threading.Thread(target=self._write, daemon=True)
        self.sender.start()

    def _read(self) -> None:
        while True:
            try:
                msg = self.conn.recv()
            except (EOFError, OSError):
                self.inbox.put(("dead", None, None, None))
                self.started.set()  # nothing more to wait for
                return
            self.started.set()
            if msg[0] != "ready":
                self.inbox.put(msg)

    def _write(self) -> None:
        while True:
            task = self.outbox.get()
            if task is _CLOSED:
                return
            try:
                self.conn.send(task)
            except (BrokenPipeError, OSError, ValueError):  # it died, or was killed and its pipe closed
                self.inbox.put(("dead", None, None, None))
                return

    def send(self, task) -> bool:
        """Queue ``task`` for the worker and return at once (False: the worker is gone)."""
        if not self.proc.is_alive() and self.proc.exitcode is not None:
            return False
        self.outbox.put(task)
        return True

    def stop(self, wait: float = 10.0) -> None:
        """Ask it to finish; killed if it has not within ``wait`` seconds."""
        self.send(None)
        self.proc.join(timeout=wait)
        self.kill()

    def kill(self) -> None:
        self._reap()
        self.outbox.put(_CLOSED)
        self.conn.close()
        atexit.unregister(self._reap)

    def _reap(self) -> None:
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join(timeout=5)


class WorkersFailing(RuntimeError):
    """Rollout workers died or hung on several episodes in a row: something is wrong with them, not with one episode."""


MAX_FAILURES_IN_A_ROW = 3
STARTUP_TIMEOUT = 120.0  # s a new worker has for its first word (a loaded machine starts it slowly), if above the timeout


class _OrderedCollector:
    """What both collectors share: episode e goes to worker (e - 1) mod N, N episodes in flight."""

    n: int
    sent: dict[int, bytes]

    def _dispatch(self, episode: int, weights: bytes) -> None:
        raise NotImplementedError

    def start(self, learner, first: int, in_flight: list[tuple[int, bytes]] | None = None) -> None:
        """Dispatch the first N episodes from ``first`` (resuming: the ``in_flight()`` ones saved)."""
        if in_flight:
            for episode, weights in in_flight:
                self._dispatch(episode, weights)
        else:
            weights = snapshot(learner)
            for episode in range(first, first + self.n):
                self._dispatch(episode, weights)

    def in_flight(self) -> list[tuple[int, bytes]]:
        """The dispatched, unconsumed episodes and their weights (what a resumed run dispatches again)."""
        return sorted(self.sent.items())


class RolloutCollector(_OrderedCollector):
    """N rollout worker processes feeding one learner in a fixed order (see the module docstring).

    ``start(learner, first)`` dispatches the first N episodes (or, resuming, the ``in_flight()``
    ones saved with the checkpoint); ``next_episode(learner, e)`` applies episode e's records to
    the learner (one update per option-level step, as the serial loop does) and returns its stats
    and mean losses."""

    def __init__(self, cfg, skills_path, n_workers: int, timeout: float | None = None):
        self.cfg, self.skills_path, self.n = cfg, str(skills_path), int(n_workers)
        self.timeout = float(timeout if timeout is not None else cfg.worker_timeout)
        self.ctx = mp.get_context("spawn")
        self.workers = [self._spawn(w) for w in range(self.n)]
        self.restarts = 0
        self.failures_in_a_row = 0
        self.sent: dict[int, bytes] = {}  # in-flight episode -> the weights it was dispatched with
        # episode -> a picklable callable the worker calls with the step count after each of that
        # episode's option-level steps (the tests inject their faults there)
        self.step_hooks: dict[int, object] = {}

    target = staticmethod(_rollout_main)  # tests put a faulty one here

    def _spawn(self, wid: int) -> _Worker:
        return _Worker(self.ctx, self.target, (self.cfg, self.skills_path, wid))

    def worker_of(self, episode: int) -> int:
        return (episode - 1) % self.n

    def _dispatch(self, episode: int, weights: bytes) -> None:
        if episode > self.cfg.episodes:
            return
        task = {"episode": episode, "seed": episode_seed(self.cfg.seed, episode), "weights": weights,
                "on_step": self.step_hooks.pop(episode, None)}
        self.sent[episode] = weights
        self.workers[self.worker_of(episode)].send(task)

    def next_episode(self, learner, episode: int) -> tuple[dict, dict]:
        w = self.worker_of(episode)
        worker = self.workers[w]
        losses: dict[str, list[float]] = {}
        result = None
        while result is None:
            worker.started.wait(max(self.timeout, STARTUP_TIMEOUT))  # a new worker's start is not a hang
            try:
                kind, ep, records, payload = worker.inbox.get(timeout=self.timeout)
            except queue.Empty:
                kind, ep, records, payload = "hung", episode, None, None
            if kind in ("dead", "hung"):
                self.failures_in_a_row += 1
                if self.failures_in_a_row >= MAX_FAILURES_IN_A_ROW:
                    raise WorkersFailing(f"rollout workers failed {self.failures_in_a_row} episodes in a row (the last: "
                                         f"episode {episode}, worker {w} {kind}); run with --workers 0 to see the error")
                self._replace(w)
                result = dict(FAILED_EPISODE)
                break
            if ep != episode:
                raise RuntimeError(f"worker {w} sent episode {ep} while episode {episode} was expected")
            apply_records(learner, records, losses)
            if kind == "episode":
                result = payload
                self.failures_in_a_row = 0
        self.sent.pop(episode, None)
        self._dispatch(episode + self.n, snapshot(learner))
        return result, {k: float(np.mean(v)) for k, v in losses.items()}

    def _replace(self, w: int) -> None:
        self.workers[w].kill()
        self.restarts += 1
        self.workers[w] = self._spawn(w)

    def close(self) -> None:
        for worker in self.workers:
            worker.stop()
        self.workers = []


class RayCollector(_OrderedCollector):
    """The same ordered rollouts as Ray actors, for a cluster: ``address`` is "auto", a cluster
    address, or None for a local Ray. Episodes come back whole; a failed actor is recreated and its
    episode logged as failed."""

    def __init__(self, cfg, skills_path, n_workers: int, address: str | None = None, num_cpus: int | None = None):
        try:
            import ray
        except ImportError as exc:  # pragma: no cover - depends on the extra
            raise RuntimeError("Ray is not installed: pip install 'hero_sumo[ray]'") from exc
        self.ray = ray
        self.owns_ray = not ray.is_initialized()  # a Ray this collector started is shut down by close()
        if self.owns_ray:
            local = {"_system_config": {"worker_niceness": 0}} if address is None else {}  # not niced below the learner
            ray.init(address=address, num_cpus=num_cpus, include_dashboard=False, log_to_driver=False, **local)
        self.failures_in_a_row = 0
        self.restarts = 0
        self.cfg, self.skills_path, self.n = cfg, str(skills_path), int(n_workers)
        self.actor_cls = ray.remote(num_cpus=1)(_RayWorker)
        self.actors = [self.actor_cls.remote(cfg, self.skills_path, w) for w in range(self.n)]
        self.futures: dict[int, object] = {}
        self.sent: dict[int, bytes] = {}

    def _dispatch(self, episode: int, weights: bytes) -> None:
        if episode > self.cfg.episodes:
            return
        actor = self.actors[(episode - 1) % self.n]
        self.sent[episode] = weights
        self.futures[episode] = actor.run.remote(weights, episode_seed(self.cfg.seed, episode), episode)

    def next_episode(self, learner, episode: int) -> tuple[dict, dict]:
        future = self.futures.pop(episode)
        losses: dict[str, list[float]] = {}
        try:
            records, result = self.ray.get(future, timeout=self.cfg.worker_timeout)
            apply_records(learner, records, losses)
        except (self.ray.exceptions.RayError, self.ray.exceptions.GetTimeoutError) as exc:
            w = (episode - 1) % self.n
            self.ray.kill(self.actors[w])
            self.failures_in_a_row += 1
            if self.failures_in_a_row >= MAX_FAILURES_IN_A_ROW:
                raise WorkersFailing(f"Ray rollout actors failed {self.failures_in_a_row} episodes in a row (the last: "
                                     f"episode {episode}, actor {w}: {type(exc).__name__}); run with --workers 0 to see "
                                     "the error") from None
            self.restarts += 1
            self.actors[w] = self.actor_cls.remote(self.cfg, self.skills_path, w)
            result = dict(FAILED_EPISODE)
        else:
            self.failures_in_a_row = 0
        self.sent.pop(episode, None)
        self._dispatch(episode + self.n, snapshot(learner))
        return result, {k: float(np.mean(v)) for k, v in losses.items()}

    def close(self) -> None:
        for a in self.actors:
            self.ray.kill(a)
        self.actors = []
        if self.owns_ray and self.ray.is_initialized():
            self.ray.shutdown()


class _RayWorker:
    def __init__(self, cfg, skills_path, wid):
        one_thread()
        from hero_sumo.learn.skills import load_skills

        self.env = option_env(None, load_skills(skills_path), cfg, seed=7919 * (wid + 1), lidar_threads=1)
        self.learner = make_learner(cfg, self.env)
        self.rec = _Recorder(self.learner)
        self.cfg = cfg

    def run(self, weights: bytes, seed, number: int):
        restore(self.learner, weights)
        _seed_acting(self.learner, seed)
        episode, _ = run_episode(self.env, self.rec, seed, explore=True, train=True,
                                 plan=episode_plan(self.cfg, number))
        return self.rec.flush(), episode
