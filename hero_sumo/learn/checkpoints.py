"""Checkpoints written atomically (temp file, fsync, rename) and read with weights_only=True."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import torch


class NonFiniteLoss(RuntimeError):
    """A loss became NaN or infinite; the run stops and the last good checkpoint is kept."""


def atomic_save(obj, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            torch.save(obj, fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def safe_load(path):
    """torch.load(weights_only=True): tensors, numpy arrays and plain containers only."""
    import numpy as np

    core = getattr(np, "_core", None) or np.core
    dtypes = [type(np.dtype(t)) for t in ("float32", "float64", "uint8", "int64", "int32", "bool")]
    with torch.serialization.safe_globals([np.ndarray, np.dtype, core.multiarray._reconstruct, *dtypes]):
        return torch.load(path, map_location="cpu", weights_only=True)


def check_finite(losses: dict[str, float], where: str) -> None:
    bad = {k: v for k, v in losses.items() if not (v == v and abs(v) != float("inf"))}
    if bad:
        raise NonFiniteLoss(f"non-finite loss in {where}: {bad}")
