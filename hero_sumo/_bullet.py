"""pybullet, imported without its build banner (it prints one on import and on connect)."""

from __future__ import annotations

import contextlib
import os


@contextlib.contextmanager
def quiet_stdout(fds=(1,)):
    """Silence C-level writes to stdout/stderr for a moment (pybullet's banners)."""
    try:
        saved = [os.dup(fd) for fd in fds]
    except OSError:
        yield
        return
    try:
        with open(os.devnull, "w") as null:
            for fd in fds:
                os.dup2(null.fileno(), fd)
            yield
    finally:
        for fd, s in zip(fds, saved, strict=True):
            os.dup2(s, fd)
            os.close(s)


with quiet_stdout((1, 2)):  # "pybullet build time: ..." on import
    import pybullet
    from pybullet_utils.bullet_client import BulletClient

__all__ = ["BulletClient", "pybullet", "quiet_stdout"]
