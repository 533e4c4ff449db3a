"""The merge task as PettingZoo environments at two levels: ``level="option"`` (the high
level: options in, s_h out) and ``level="skill"`` (the low level: (v, ω) in, camera out), two
classes over one base; ``EnvConfig`` and ``env_config``; wrappers and the renderer beside them.
"""

from __future__ import annotations

from pettingzoo.utils.conversions import parallel_to_aec

from hero_sumo.envs.actions import InvalidAction
from hero_sumo.envs.base import HeroParallelEnv, VehicleView
from hero_sumo.envs.config import LEVELS, EnvConfig, env_config
from hero_sumo.envs.option_level import OptionLevelEnv
from hero_sumo.envs.skill_level import SkillLevelEnv

_CLASSES = {"option": OptionLevelEnv, "skill": SkillLevelEnv}


def parallel_env(scenario, level: str = "option", seed: int | None = None, render_mode: str | None = None,
                 **config) -> HeroParallelEnv:
    """The HERO environment as a ``pettingzoo.ParallelEnv``: ``scenario`` a .sumocfg path, a shipped
    scenario's name (``"merge"``) or a loaded ``Scenario``; ``config`` any ``EnvConfig`` option."""
    if level not in _CLASSES:
        raise ValueError(f"level must be one of {LEVELS}, got {level!r}")
    return _CLASSES[level](scenario, seed=seed, render_mode=render_mode, **config)


def env(scenario, level: str = "option", seed: int | None = None, render_mode: str | None = None, **config):
    """The AEC form, through PettingZoo's own converter."""
    return parallel_to_aec(parallel_env(scenario, level=level, seed=seed, render_mode=render_mode, **config))


__all__ = ["LEVELS", "EnvConfig", "HeroParallelEnv", "InvalidAction", "OptionLevelEnv", "SkillLevelEnv", "VehicleView", "env",
           "env_config", "parallel_env"]
