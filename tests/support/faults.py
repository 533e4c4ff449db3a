"""Worker targets that fail on purpose, importable by a spawned process (multiprocessing finds a
process's target by its module and name)."""

import os
import time


def exit_after(steps: int, done: int) -> None:
    """A rollout worker's step hook: the process dies once ``steps`` steps are done (mid-episode)."""
    if done >= steps:
        os._exit(13)


def hang_after(steps: int, done: int) -> None:
    """A rollout worker's step hook: the process hangs once ``steps`` steps are done."""
    if done >= steps:
        time.sleep(10**6)


def hang_before_reading(conn, *args) -> None:
    """A worker that starts and never reads its first task (nor says a word)."""
    time.sleep(10**6)


def die_at_start(conn, *args) -> None:
    """A worker that fails before it is ready, every time (as a missing skills file makes it)."""
    raise SystemExit(3)


def validate_forever(conn, *args) -> None:
    """A validation worker that reads its task and then never answers."""
    conn.recv()
    time.sleep(10**6)


class FailingRayWorker:
    """A Ray actor whose every episode fails (a deterministic fault)."""

    def __init__(self, *args):
        pass

    def run(self, weights, seed, number):
        raise RuntimeError("this actor always fails")
