"""hero_sumo: HERO (hierarchical RL with opponent modeling) on a SUMO + PyBullet co-simulation.

    import hero_sumo
    env = hero_sumo.parallel_env("merge", level="option", seed=0)

The layers, each importing only those below it (checked by ``tests/test_layers.py`` and ``make lint``)::

    commands (train, evaluate, compare, export, bench, render, scenario)
      -> experiments -> analysis
      -> deploy -> learn -> envs -> task -> sim -> vehicle_dynamics

The names below are imported on first use (PEP 562), so ``import hero_sumo.deploy`` on a robot
loads neither PyBullet nor SUMO.
"""

from __future__ import annotations

import importlib

__version__ = "0.3.5"

_FACE = {
    "HeroParallelEnv": "hero_sumo.envs",
    "parallel_env": "hero_sumo.envs",
    "env": "hero_sumo.envs",
    "Option": "hero_sumo.task.options",
    "Scenario": "hero_sumo.sim.scenario",
    "ScenarioError": "hero_sumo.sim.scenario",
}
__all__ = [*_FACE, "__version__"]


def __getattr__(name: str):
    if name in _FACE:
        value = getattr(importlib.import_module(_FACE[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'hero_sumo' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_FACE))
