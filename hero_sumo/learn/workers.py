"""Parallel rollouts: worker processes, each with its own SUMO and PyBullet (libsumo allows one
simulation per process), acting with a copy of the current policy. The learner stays in the main
process. Workers stream their transitions after every option-level step, so a worker that dies
loses only its unfinished options: it is restarted, its episode is reported as truncated, and
training goes on. ``RayCollector`` runs the same workers as Ray actors (``pip install .[ray]``).
"""

from __future__ import annotations

import multiprocessing as mp
import os
from multiprocessing.connection import wait

import numpy as np


class _Recorder:
    """Stands in for the learner inside a worker: acts with a local copy, records what to store."""

    def __init__(self, learner):
        self.learner = learner
        self.cfg = learner.cfg
        self.records: list[tuple] = []

    def featurize(self, o):
        return self.learner.featurize(o)

    def act(self, obs, deciding, explore):
        return self.learner.act(obs, deciding, explore)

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
        out, self.records = self.records, []
        return out


def _worker_main(conn, cfg, skills_path: str, worker_seed: int) -> None:
    import torch

    torch.set_num_threads(1)
    from .sac import load_skills
    from .trainer import make_learner, option_env, run_episode

    env = option_env(cfg.scenario, load_skills(skills_path), cfg, seed=worker_seed, lidar_threads=1)
    learner = make_learner(cfg, env)
    rec = _Recorder(learner)
    steps = {"n": 0}
    real_step = env.step

    def streaming_step(actions):
        out = real_step(actions)
        steps["n"] += 1
        if task.get("crash_after") is not None and steps["n"] >= task["crash_after"]:
            os._exit(13)  # fault injection for tests: die mid-episode
        conn.send(("data", rec.flush(), None))
        return out

    env.step = streaming_step
    try:
        while True:
            task = conn.recv()
            if task is None:
                break
            learner.load_state_dict(task["weights"])
            steps["n"] = 0
            episode, _ = run_episode(env, rec, task["seed"], explore=task["explore"], train=True)
            conn.send(("episode", rec.flush(), episode))
    except (EOFError, KeyboardInterrupt):
        pass
    finally:
        env.close()


class ParallelCollector:
    """N rollout workers feeding one learner. ``next_episode(learner)`` applies the streamed data to
    the learner's buffers, runs one learner update per option-level step collected (as the serial
    loop does), and returns the next finished episode's stats and losses."""

    def __init__(self, cfg, skills_path, n_workers: int, seed: int = 0):
        self.cfg, self.skills_path, self.n = cfg, str(skills_path), int(n_workers)
        self.ctx = mp.get_context("spawn")
        self.rng = np.random.default_rng(seed)
        self.procs: dict[int, tuple] = {}
        self.restarts = 0
        self.pending_crash: dict[int, int] = {}
        for wid in range(self.n):
            self._start(wid)
        self.idle = set(self.procs)

    def _start(self, wid: int) -> None:
        parent, child = self.ctx.Pipe()
        proc = self.ctx.Process(target=_worker_main, args=(child, self.cfg, self.skills_path, 7919 * (wid + 1) + self.restarts),
                                daemon=True)
        proc.start()
        child.close()
        self.procs[wid] = (proc, parent)

    def inject_crash(self, wid: int, after_steps: int) -> None:
        """Test hook: worker ``wid`` dies after this many steps of its next episode."""
        self.pending_crash[wid] = after_steps

    def _dispatch(self, learner) -> None:
        weights = learner.state_dict(with_buffers=False)
        for wid in sorted(self.idle):
            task = {"weights": weights, "seed": int(self.rng.integers(2**31 - 1)), "explore": True,
                    "crash_after": self.pending_crash.pop(wid, None)}
            self.procs[wid][1].send(task)
        self.idle.clear()

    @staticmethod
    def _apply(learner, records, losses: dict[str, list[float]]) -> None:
        """Replay a worker's stores and update points on the main learner, in order."""
        for rec in records:
            if rec[0] == "update":
                for k, v in learner.update().items():
                    losses.setdefault(k, []).append(v)
            elif hasattr(learner, rec[0]):
                getattr(learner, rec[0])(*rec[1:])

    def next_episode(self, learner) -> tuple[dict, dict]:
        self._dispatch(learner)
        losses: dict[str, list[float]] = {}
        while True:
            conns = {self.procs[w][1]: w for w in self.procs}
            for conn in wait(list(conns)):
                wid = conns[conn]
                try:
                    kind, records, payload = conn.recv()
                except (EOFError, ConnectionResetError, OSError):
                    return self._restart(wid), {}
                self._apply(learner, records, losses)
                if kind == "episode":
                    self.idle.add(wid)
                    return payload, {k: float(np.mean(v)) for k, v in losses.items()}

    def _restart(self, wid: int) -> dict:
        proc, conn = self.procs.pop(wid)
        proc.join(timeout=5)
        conn.close()
        self.restarts += 1
        self._start(wid)
        self.idle.add(wid)
        return {"reward": float("nan"), "collision": False, "success": False, "mean_speed": float("nan"), "length": 0,
                "truncated": True, "worker_failed": True}

    def close(self) -> None:
        for _, conn in self.procs.values():
            try:
                conn.send(None)
            except (BrokenPipeError, OSError):
                pass
        for proc, conn in self.procs.values():
            proc.join(timeout=10)
            if proc.is_alive():
                proc.kill()
            conn.close()
        self.procs.clear()


class RayCollector:
    """The same rollouts as Ray actors, for a cluster: ``address`` is "auto", a cluster address, or
    None for a local Ray. Episodes are returned whole (a failed actor is recreated and its episode
    reported as truncated)."""

    def __init__(self, cfg, skills_path, n_workers: int, seed: int = 0, address: str | None = None, num_cpus: int | None = None):
        try:
            import ray
        except ImportError as exc:  # pragma: no cover - depends on the extra
            raise RuntimeError("Ray is not installed: pip install 'hero_sumo[ray]'") from exc
        self.ray = ray
        if not ray.is_initialized():
            ray.init(address=address, num_cpus=num_cpus, include_dashboard=False, log_to_driver=False)
        self.cfg, self.skills_path = cfg, str(skills_path)
        self.rng = np.random.default_rng(seed)
        self.actor_cls = ray.remote(num_cpus=1)(_RayWorker)
        self.actors = {w: self.actor_cls.remote(cfg, self.skills_path, 7919 * (w + 1)) for w in range(n_workers)}
        self.futures: dict = {}

    def next_episode(self, learner) -> tuple[dict, dict]:
        weights = learner.state_dict(with_buffers=False)
        for w, actor in self.actors.items():
            if w not in self.futures.values():
                self.futures[actor.run.remote(weights, int(self.rng.integers(2**31 - 1)))] = w
        done, _ = self.ray.wait(list(self.futures), num_returns=1)
        w = self.futures.pop(done[0])
        try:
            records, episode = self.ray.get(done[0])
        except self.ray.exceptions.RayError:
            self.actors[w] = self.actor_cls.remote(self.cfg, self.skills_path, 7919 * (w + 1) + 1)
            return {"reward": float("nan"), "collision": False, "success": False, "mean_speed": float("nan"),
                    "length": 0, "truncated": True, "worker_failed": True}, {}
        losses: dict[str, list[float]] = {}
        ParallelCollector._apply(learner, records, losses)
        return episode, {k: float(np.mean(v)) for k, v in losses.items()}

    def close(self) -> None:
        for a in self.actors.values():
            self.ray.kill(a)
        self.actors.clear()


class _RayWorker:
    def __init__(self, cfg, skills_path, seed):
        import torch

        torch.set_num_threads(1)
        from .sac import load_skills
        from .trainer import make_learner, option_env

        self.env = option_env(cfg.scenario, load_skills(skills_path), cfg, seed=seed, lidar_threads=1)
        self.learner = make_learner(cfg, self.env)
        self.rec = _Recorder(self.learner)

    def run(self, weights, seed):
        from .trainer import run_episode

        self.learner.load_state_dict(weights)
        episode, _ = run_episode(self.env, self.rec, seed, explore=True, train=True)
        return self.rec.flush(), episode
