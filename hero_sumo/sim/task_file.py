"""A task file, ``<scenario>.task.toml`` beside the .sumocfg: what the task is and its version, so
that a result names the task it was measured on (``merge-v1``), and what training the task needs
(a table ``[train]``: its stage-2 budget and the scenario its skills are learned on), so that
``train TASK`` with no other option is the task's benchmark run."""

from __future__ import annotations

from pathlib import Path

from hero_sumo._cli import table_problem, tomllib

TASK_KEYS = {"version": int, "description": str, "train": dict}
TRAIN_KEYS = {"episodes": int, "skills_scenario": str}  # TrainConfig's fields a task may set


def read_task_file(path: Path, error) -> dict:
    """A task file, checked: a table of the keys in TASK_KEYS with their types (``[train]``: of
    TRAIN_KEYS, ``skills_scenario`` an existing .sumocfg relative to the task file); ``error(path,
    reason)`` is raised where it is not (the scenario module passes its ScenarioError)."""
    if not path.is_file():
        return {}
    try:
        d = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise error(path, f"not a valid task file ({exc})") from None
    _check_table(d, TASK_KEYS, path, error, "")
    if d.get("version", 0) < 0:
        raise error(path, f"version must be >= 0, got {d['version']}")
    train = d.get("train", {})
    _check_table(train, TRAIN_KEYS, path, error, "train.")
    if train.get("episodes", 1) < 1:
        raise error(path, f"train.episodes must be at least 1, got {train['episodes']}")
    if "skills_scenario" in train:
        skills = path.parent / train["skills_scenario"]
        if skills.suffix != ".sumocfg" or not skills.is_file():
            raise error(path, f"train.skills_scenario: {skills} is not a .sumocfg file (give it relative to the task file)")
    return d


def _check_table(d: dict, keys: dict, path: Path, error, prefix: str) -> None:
    problem = table_problem(d, keys, prefix)
    if problem:
        raise error(path, problem)


def training_defaults(path: Path, error) -> dict:
    """The task's ``[train]`` values as TrainConfig fields (``skills_scenario`` as a path), {} where
    the scenario has no task file or the file no such table."""
    train = dict(read_task_file(path, error).get("train", {}))
    if "skills_scenario" in train:
        train["skills_scenario"] = str((path.parent / train["skills_scenario"]).resolve())
    return train
