"""A run's configuration as a file: TOML written by hand, or a run's own config.json.

The TOML form is :class:`hero_sumo.learn.run.config.TrainConfig` as written: its fields at the top
level and four tables for the nested options::

    scenario = "merge_traffic"      # a shipped scenario's name, or a path relative to this file
    algo = "hero"
    preset = "default"              # applied first; every other key overrides it
    seed = 0
    episodes = 600
    curriculum = "merger-first"

    [learner]                       # the algorithm's options (hero_sumo.learn.algos)
    critic_lr = 3e-4

    [env]                           # EnvConfig options of stage 2's env (hero_sumo.envs.EnvConfig)
    shuffle_starts = false

    [sac]                           # stage 1 (hero_sumo.learn.skills.SACConfig)
    sac_steps = 6000

    [skills_env]                    # EnvConfig options of stage 1's training env only

A run's config.json holds the same fields (and, for the record, the resolved learner and env
options, which are not read back): ``train --config RUN/config.json`` trains that run again, bit
for bit. Unknown keys anywhere are refused with the nearest valid name.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from hero_sumo._cli import tomllib, unknown_names
from hero_sumo.learn.registry import spec
from hero_sumo.learn.run.config import PATH_FIELDS, TrainConfig, find_path, learner_fields
from hero_sumo.learn.skills import SACConfig

RECORD_KEYS = ("learner_resolved", "env_resolved")  # written to config.json for the record, never read back
TABLES = ("sac", "learner", "env", "skills_env")


class ConfigFileError(ValueError):
    """A configuration file that cannot be used; the message names the file and the fix."""


def _parse(path: Path) -> dict:
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigFileError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise ConfigFileError(f"{path}: not a text file; a config file is TOML or a run's config.json") from None
    if path.suffix == ".toml":
        try:
            return tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigFileError(f"{path}: not valid TOML ({exc})") from None
    if path.suffix == ".json":
        try:
            d = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ConfigFileError(f"{path}: not valid JSON ({exc}); it was cut short or edited by hand") from None
        if not isinstance(d, dict):
            raise ConfigFileError(f"{path}: a config file holds a table of options, not a {type(d).__name__}")
        return {k: v for k, v in d.items() if k not in RECORD_KEYS}
    raise ConfigFileError(f"{path}: a config file is a .toml file or a run's config.json")


def read_config_file(path, algo: str | None = None) -> dict:
    """The options of a config file as a dict for :func:`hero_sumo.learn.run.config.make_config`
    (``scenario`` and ``preset`` included where the file gives them), every key checked against
    the fields it names (the learner's against ``algo``, else the file's own ``algo``), its paths
    resolved from the file's folder."""
    from hero_sumo.envs import env_config

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such config file (a .toml file, or a run's config.json)")
    d = _parse(path)
    fields = {f.name for f in dataclasses.fields(TrainConfig)}
    unknown = set(d) - fields
    if unknown:
        raise ConfigFileError(f"{path}: " + unknown_names(unknown, fields, "key(s)"))
    for table in TABLES:
        if table in d and not isinstance(d[table], dict):
            raise ConfigFileError(f"{path}: {table} is a table of options ([{table}]), got {d[table]!r}")
    algo = algo or d.get("algo", "hero")
    try:
        spec(algo)
    except ValueError as exc:
        raise ConfigFileError(f"{path}: {exc}") from None
    checks = {"sac": {f.name for f in dataclasses.fields(SACConfig)}, "learner": learner_fields(algo)}
    for table, valid in checks.items():
        bad = set(d.get(table, {})) - valid
        if bad:
            raise ConfigFileError(f"{path}: [{table}] " + unknown_names(bad, valid, "option(s)"))
    for table in ("env", "skills_env"):
        try:
            env_config(**d.get(table, {}))
        except (TypeError, ValueError) as exc:
            raise ConfigFileError(f"{path}: [{table}] {exc}") from None
    base = path.resolve().parent
    for key in PATH_FIELDS:
        if d.get(key):
            d[key] = find_path(str(d[key]), base)
    if "mix" in d:
        d["mix"] = [find_path(str(m), base) for m in d["mix"]]
    return d
