"""The run directory: what a training run holds, under which names, and how each file is written.

This module is the only place that spells a run directory's file names; everything else asks a
:class:`RunDir` for a path. It imports nothing heavy (no torch, no simulator), so the commands can
read runs before loading the training stack.

A run directory holds::

  config.json            the whole configuration (``hero_sumo.learn.run.config.TrainConfig``)
  metrics.csv            one row per episode of each stage (stage, episode, reward, collision, ..., losses)
  validation.csv         one row per greedy validation of stage 2 (checkpoint selection)
  skills.pt              the stage-1 skills the run used (trained here or copied in: the run is self-contained)
  skills_eval.json       the skills' evaluation;  skills_selection.json  stage 1's choice of skills
  tb/                    TensorBoard events
  checkpoints/           last.pt, best.pt (networks and counters), resume.pt (+ replay buffers),
                         policy.pt (best.pt's greedy policy alone: what a committed run keeps),
                         candidates/ep-NNNNNN.pt (the best few by validation, for the final selection)
  selection.json         the final selection: the candidates and the last checkpoint on fresh episodes
  eval.json              greedy evaluation of best.pt on the evaluation seeds (written last: the run is complete)
  eval_last.json         the same for last.pt
  curves.png             learning curves
  .lock                  held by the process training the run

Every ``.pt`` file is written with a ``.pt.sha256`` beside it (its SHA-256), checked when it is read.

Files are written atomically: a temporary file in the same folder, flushed and fsync'ed, renamed
over the target, and the folder fsync'ed; a reader sees the old file or the new one, never half of
one. New files get the permissions the umask gives (not a temporary file's 0600).
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO

CONFIG = "config.json"
METRICS = "metrics.csv"
VALIDATION = "validation.csv"
SKILLS = "skills.pt"
SKILLS_EVAL = "skills_eval.json"
SKILLS_SELECTION = "skills_selection.json"
SELECTION = "selection.json"
EVAL = "eval.json"
EVAL_LAST = "eval_last.json"
EVAL_RULE = "eval_rule.json"
CURVES = "curves.png"
TB = "tb"
LOCK = ".lock"
SCRATCH = ".tmp"  # the trainer's temporary files while it runs (SUMO's saved state, Bullet's meshes)
CHECKPOINTS = "checkpoints"
BEST = "best.pt"
LAST = "last.pt"
RESUME = "resume.pt"
POLICY = "policy.pt"
CANDIDATES = "candidates"
DIGEST_SUFFIX = ".sha256"

# The run's protocol fields that older runs' config.json lack, and what those runs were trained with
# (before the curriculum, the exploration floor, the final selection and the choice after the
# handover existed): read from an old config.json, a field takes this value, never today's default.
LEGACY_DEFAULTS = {"curriculum": "none", "explore_floor": [0.0, 0.0, 0.5], "select_top": 0, "select_from": "start",
                   "learn_from_scripted": False, "warm_start_episodes": 0}


def with_legacy_defaults(config: dict) -> dict:
    """A config.json's dict with the fields older runs lack set to what they were trained with."""
    return {**{k: (list(v) if isinstance(v, list) else v) for k, v in LEGACY_DEFAULTS.items()}, **config}


def candidate_name(episode: int) -> str:
    return f"ep-{episode:06d}.pt"


def eval_name(checkpoint: str = "best", scenario: str | None = None, episodes: int | None = None) -> str:
    """The evaluation file of ``checkpoint`` (best, last, rule or a checkpoint file's name), on
    another ``scenario`` (its stem), over a non-standard number of ``episodes``."""
    stem = {"best": EVAL[:-5], "last": EVAL_LAST[:-5], "rule": EVAL_RULE[:-5]}.get(checkpoint) or \
        f"{EVAL[:-5]}_{Path(checkpoint).stem}"
    if scenario:
        stem = f"{stem}_{Path(scenario).stem}"
    if episodes is not None:
        stem = f"{stem}_{episodes}ep"
    return f"{stem}.json"


class RunDir:
    """The paths of one run directory (nothing is created by asking)."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)

    def __fspath__(self) -> str:  # a RunDir stands wherever a path does (Path(run), open(run / ...))
        return str(self.path)

    def __repr__(self) -> str:
        return f"RunDir({str(self.path)!r})"

    def file(self, name: str) -> Path:
        return self.path / name

    config = property(lambda self: self.path / CONFIG)
    metrics = property(lambda self: self.path / METRICS)
    validation = property(lambda self: self.path / VALIDATION)
    skills = property(lambda self: self.path / SKILLS)
    skills_eval = property(lambda self: self.path / SKILLS_EVAL)
    skills_selection = property(lambda self: self.path / SKILLS_SELECTION)
    selection = property(lambda self: self.path / SELECTION)
    eval = property(lambda self: self.path / EVAL)
    eval_last = property(lambda self: self.path / EVAL_LAST)
    curves = property(lambda self: self.path / CURVES)
    tb = property(lambda self: self.path / TB)
    lock_file = property(lambda self: self.path / LOCK)
    scratch = property(lambda self: self.path / SCRATCH)
    checkpoints = property(lambda self: self.path / CHECKPOINTS)
    best = property(lambda self: self.path / CHECKPOINTS / BEST)
    last = property(lambda self: self.path / CHECKPOINTS / LAST)
    resume = property(lambda self: self.path / CHECKPOINTS / RESUME)
    policy = property(lambda self: self.path / CHECKPOINTS / POLICY)
    candidates = property(lambda self: self.path / CHECKPOINTS / CANDIDATES)

    def candidate(self, episode: int) -> Path:
        return self.candidates / candidate_name(episode)

    def has_config(self) -> bool:
        return self.config.is_file()

    def is_started(self) -> bool:
        """Training has written its first episode's row: a new run here needs ``--resume`` or another
        folder (a start that failed before it, e.g. on a scenario SUMO refused, can simply be tried again)."""
        try:
            with open(self.metrics, newline="") as fh:
                return sum(1 for line in fh if line.strip()) > 1
        except OSError:
            return False

    def is_complete(self) -> bool:
        """config.json and eval.json: eval.json is written last, so its presence marks the end."""
        return self.config.is_file() and self.eval.is_file()

    def skills_done(self) -> bool:
        return self.skills.is_file() and self.skills_eval.is_file()

    def read_json(self, name: str, default=None):
        """One of the run's JSON files; ``default`` where it is missing or unreadable (when given)."""
        try:
            return json.loads((self.path / name).read_text())
        except (OSError, ValueError):
            if default is not None:
                return default
            raise

    def read_config(self) -> dict:
        """config.json as a dict ({} where missing or unreadable), old runs' fields as they trained."""
        d = self.read_json(CONFIG, default={})
        return with_legacy_defaults(d) if d else {}

    @contextlib.contextmanager
    def lock(self):
        """Hold the run directory for one trainer: a second one is refused with :class:`RunLocked`.
        The lock is the OS's (``fcntl.flock``), so a trainer that dies releases it."""
        import fcntl

        self.path.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.lock_file, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                if exc.errno in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                    raise RunLocked(f"{self.path}: another process is training this run; wait for it to end or "
                                    "choose another --run-dir") from None
                raise
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
            yield self
        finally:
            os.close(fd)


class RunLocked(RuntimeError):
    """Another process holds the run directory."""


class DigestMismatch(ValueError):
    """A file whose content no longer matches the SHA-256 recorded beside it."""


# -- atomic writes --------------------------------------------------------------------------------------


def _umask_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write(path: str | os.PathLike, write: Callable[[IO[bytes]], None] | bytes) -> Path:
    """Write ``path`` atomically: ``write(fh)`` (or the bytes) into a temporary file beside it,
    fsync, rename over ``path``, fsync the folder. On any failure the temporary file is removed
    and ``path`` is as it was."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            if isinstance(write, bytes | bytearray):
                fh.write(write)
            else:
                write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, _umask_mode())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    _fsync_dir(path.parent)
    return path


def atomic_text(path: str | os.PathLike, text: str) -> Path:
    return atomic_write(path, text.encode())


def atomic_json(obj, path: str | os.PathLike) -> Path:
    """``obj`` as indented JSON at ``path``, atomically."""
    return atomic_text(path, json.dumps(obj, indent=2))


def atomic_copy(src: str | os.PathLike, dst: str | os.PathLike) -> Path:
    data = Path(src).read_bytes()
    return atomic_write(dst, data)


# -- content digests ------------------------------------------------------------------------------------


def digest_path(path: str | os.PathLike) -> Path:
    path = Path(path)
    return path.with_name(path.name + DIGEST_SUFFIX)


def remove(path: str | os.PathLike) -> None:
    """A file and the digest beside it, where they exist."""
    Path(path).unlink(missing_ok=True)
    digest_path(path).unlink(missing_ok=True)


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def write_with_digest(path: str | os.PathLike, data: bytes) -> Path:
    """``data`` at ``path`` and its SHA-256 at ``path.sha256`` (the digest first: a file never
    lies beside a digest of another content for longer than one rename)."""
    path = Path(path)
    atomic_text(digest_path(path), f"{sha256_bytes(data)}  {path.name}\n")
    return atomic_write(path, data)


def verified_bytes(path: str | os.PathLike) -> bytes:
    """The content of ``path``, checked against the ``.sha256`` beside it where there is one (files
    written before digests existed have none and are read as they are)."""
    path = Path(path)
    data = path.read_bytes()
    side = digest_path(path)
    if side.is_file():
        want = side.read_text().split()[:1]
        if not want or want[0] != sha256_bytes(data):
            raise DigestMismatch(f"{path}: its content does not match the SHA-256 in {side.name}: the file was damaged "
                                 "or replaced after it was written; use another checkpoint or train the run again")
    return data
