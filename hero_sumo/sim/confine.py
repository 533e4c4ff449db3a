"""A guard on what a training process may write that does not depend on knowing how a scenario
could make SUMO write: Linux's Landlock, through the ``landlock`` package.

``scenario_guard`` refuses every element, option and parameter known to make SUMO write a file.
This is the second wall, for the ways nobody listed: once :func:`confine_writes` has run, the
process and every process it starts (rollout and validation workers, SUMO children) can create,
change, rename or delete files only beneath the folders it was given — the run directory — and
``/dev/shm`` (multiprocessing's semaphores), ``/dev/null`` and matplotlib's cache. Reading is not
restricted. An output file SUMO tries to open elsewhere fails to open, so SUMO refuses the scenario,
and nothing is written.

It cannot be undone within a process, so only commands apply it (``hero-sumo train``), never
the library. Where the kernel has no Landlock (not Linux, Linux before 5.13, Landlock disabled at
boot), the guard is absent and :func:`confine_writes` says why; ``HERO_SUMO_CONFINE=0`` turns it off.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def _rights():
    import landlock

    fs = landlock.FSAccess
    dir_rights = (fs.WRITE_FILE | fs.REMOVE_DIR | fs.REMOVE_FILE | fs.MAKE_CHAR | fs.MAKE_DIR | fs.MAKE_REG
                  | fs.MAKE_SOCK | fs.MAKE_FIFO | fs.MAKE_BLOCK | fs.MAKE_SYM)
    file_rights = fs.WRITE_FILE
    abi = landlock.landlock_abi_version()
    if abi >= 2:
        dir_rights |= fs.REFER  # a rename from one folder of the run to another
    if abi >= 3:
        dir_rights |= fs.TRUNCATE
        file_rights |= fs.TRUNCATE
    return landlock, dir_rights, file_rights


def confine_writes(folders: list[str | Path], removable: list[str | Path] = (), scratch: str | Path | None = None) -> str | None:
    """Let this process (and its children) write beneath ``folders`` only, and remove empty
    folders beneath ``removable`` (a run directory's parent, so a failed start can remove the run
    folder it made). Each folder is created if missing. ``scratch`` (beneath a folder) becomes the
    process's temporary folder. Returns None once applied, else why it is not (nothing changed)."""
    if os.environ.get("HERO_SUMO_CONFINE", "1") == "0":
        return "turned off by HERO_SUMO_CONFINE=0"
    try:
        landlock, dir_rights, file_rights = _rights()
        ruleset = landlock.Ruleset(restrict_rules=dir_rights)
    except (ImportError, OSError, AttributeError) as exc:  # no package, no syscall, not Linux
        return f"Landlock is not available here ({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})"
    folders = [Path(f).resolve() for f in folders]
    for f in folders:
        f.mkdir(parents=True, exist_ok=True)
    scratch = Path(scratch).resolve() if scratch else folders[0] / "tmp"
    scratch.mkdir(parents=True, exist_ok=True)
    extra = [Path("/dev/shm")] if Path("/dev/shm").is_dir() else []
    try:
        ruleset.allow(*folders, *extra, *_matplotlib_folders())
        ruleset.allow(os.devnull, rules=file_rights)
        for r in removable:
            ruleset.allow(Path(r).resolve(), rules=landlock.FSAccess.REMOVE_DIR)
        ruleset.apply()
    except (OSError, landlock.LandlockError) as exc:
        return f"Landlock refused the rules ({exc})"
    os.environ["TMPDIR"] = str(scratch)  # workers started from here inherit it
    tempfile.tempdir = str(scratch)
    return None


def _matplotlib_folders() -> list[Path]:
    """matplotlib's config and cache folders (its font list is written there once): without them
    it makes a temporary cache on every run and says so."""
    try:
        import matplotlib

        return sorted({Path(matplotlib.get_configdir()), Path(matplotlib.get_cachedir())})
    except Exception:  # noqa: BLE001 - no matplotlib, or no writable home: nothing to allow
        return []
