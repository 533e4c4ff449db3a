"""Checkpoints: written atomically with their SHA-256 beside them (``hero_sumo.rundir``), read with
weights_only=True and checked against that digest."""

from __future__ import annotations

import io
import os
from pathlib import Path

import torch

from hero_sumo import rundir
from hero_sumo.rundir import RunDir


class NonFiniteLoss(RuntimeError):
    """A loss became NaN or infinite; the run stops and the last good checkpoint is kept."""


def atomic_save(obj, path) -> Path:
    """``torch.save(obj)`` at ``path``, atomically, with ``path.sha256`` beside it."""
    buf = io.BytesIO()
    torch.save(obj, buf)
    return rundir.write_with_digest(path, buf.getvalue())


class CorruptCheckpoint(ValueError):
    """A checkpoint file that cannot be read: empty, cut short, or not a hero_sumo checkpoint."""


def safe_load(path):
    """torch.load(weights_only=True): tensors, numpy arrays and plain containers only. A file that
    is empty, cut short or holds anything else raises :class:`CorruptCheckpoint` naming it (never
    torch's advice to load it with weights_only=False, which would run whatever it holds)."""
    import pickle
    import zipfile

    import numpy as np

    if isinstance(path, str | os.PathLike):  # else a file object (weights sent to a worker)
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no such checkpoint")
    if isinstance(path, Path) and path.stat().st_size == 0:
        raise CorruptCheckpoint(f"{path}: the checkpoint is empty (0 bytes): it was never written to the end; "
                                "use another checkpoint or train the run again")
    if isinstance(path, Path):
        try:
            data = rundir.verified_bytes(path)
        except rundir.DigestMismatch as exc:
            raise CorruptCheckpoint(str(exc)) from None
        except OSError as exc:
            raise CorruptCheckpoint(f"{path}: cannot be read ({exc.strerror or exc}); check its permissions") from None
        source = io.BytesIO(data)
    else:
        source = path
    core = getattr(np, "_core", None) or np.core
    dtypes = [type(np.dtype(t)) for t in ("float32", "float64", "uint8", "int64", "int32", "bool")]
    try:
        with torch.serialization.safe_globals([np.ndarray, np.dtype, core.multiarray._reconstruct, *dtypes]):
            return torch.load(source, map_location="cpu", weights_only=True)
    except (RuntimeError, EOFError, pickle.UnpicklingError, zipfile.BadZipFile, KeyError, ValueError, OSError) as exc:
        kind = ("it holds objects other than tensors and plain containers" if "Unsupported global" in str(exc)
                else "not in torch's format" if "weights_only" in str(exc) else type(exc).__name__)
        raise CorruptCheckpoint(f"{path}: not a readable hero_sumo checkpoint ({kind}); it was cut short, "
                                "damaged or is another kind of file: use another checkpoint or train the run again") from None


def checkpoint_file(run_dir, which: str = "best") -> Path:
    """The run's ``best.pt`` (else ``policy.pt``, the best checkpoint's policy that committed runs keep,
    else ``last.pt``, for a run that never validated) or ``last.pt``, or a checkpoint file given by
    its path (in the run directory, e.g. ``checkpoints/candidates/ep-001250.pt``, or anywhere); a
    missing one names the checkpoints the run has and how to use them."""
    ckpts = RunDir(run_dir).checkpoints
    if which not in ("best", "last"):
        if not str(which).endswith(".pt"):
            raise ValueError(f"checkpoint must be best, last or a checkpoint file (.pt), got {which!r}")
        for f in (Path(run_dir) / which, Path(which)):
            if f.is_file():
                return f
        have = sorted(str(p.relative_to(run_dir)) for p in ckpts.rglob("*.pt")) if ckpts.is_dir() else []
        raise FileNotFoundError(f"{which}: no such checkpoint in {run_dir} or here; the run has {', '.join(have) or 'none'}")
    order = [rundir.BEST, rundir.POLICY, rundir.LAST] if which == "best" else [rundir.LAST]  # policy: best's alone
    for name in order:
        if (ckpts / name).is_file():
            return ckpts / name
    have = sorted(p.name for p in ckpts.glob("*.pt")) if ckpts.is_dir() else []
    best = rundir.BEST in have or rundir.POLICY in have
    hint = (f"it has {', '.join(have)}" + ("; use --checkpoint best" if best else "")) if have else \
        "it has none (a committed run keeps checkpoints/policy.pt; train the run again to get its weights)"
    raise FileNotFoundError(f"{ckpts / order[0]}: this run has no {which} checkpoint; {hint}")


def check_finite(losses: dict[str, float], where: str) -> None:
    bad = {k: v for k, v in losses.items() if not (v == v and abs(v) != float("inf"))}
    if bad:
        raise NonFiniteLoss(f"non-finite loss in {where}: {bad}")
