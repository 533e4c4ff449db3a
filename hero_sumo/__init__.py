"""hero_sumo: HERO (hierarchical RL with opponent modeling) on a SUMO + PyBullet co-simulation.

    import hero_sumo
    env = hero_sumo.parallel_env("scenarios/merge.sumocfg", level="option", seed=0)

The simulators are imported on first use, so validating a scenario stays cheap.
"""

from .scenario import Scenario, ScenarioError

__version__ = "0.1.0"
__all__ = ["HeroParallelEnv", "Option", "Scenario", "ScenarioError", "__version__", "env", "parallel_env"]


def __getattr__(name):
    if name in ("HeroParallelEnv", "env", "parallel_env"):
        from . import env as _env

        return getattr(_env, name)
    if name == "Option":
        from .options import Option

        return Option
    raise AttributeError(f"module 'hero_sumo' has no attribute {name!r}")
