"""A task file, ``<scenario>.task.toml`` beside the .sumocfg: what the task is and its version, so
that a result names the task it was measured on (``merge-v1``)."""

from __future__ import annotations

from pathlib import Path

from hero_sumo._cli import tomllib, unknown_names

TASK_KEYS = {"version": int, "description": str}


def read_task_file(path: Path, error) -> dict:
    """A task file, checked: a table of the keys in TASK_KEYS with their types; ``error(path, reason)``
    is raised where it is not (the scenario module passes its ScenarioError)."""
    if not path.is_file():
        return {}
    try:
        d = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise error(path, f"not a valid task file ({exc})") from None
    unknown = set(d) - set(TASK_KEYS)
    if unknown:
        raise error(path, unknown_names(unknown, TASK_KEYS, "key(s)"))
    for key, kind in TASK_KEYS.items():
        if key in d and (not isinstance(d[key], kind) or isinstance(d[key], bool)):
            raise error(path, f"{key} must be {'a whole number' if kind is int else 'a string'}, got {d[key]!r}")
    if d.get("version", 0) < 0:
        raise error(path, f"version must be >= 0, got {d['version']}")
    return d
