"""hero_sumo: HERO (hierarchical RL with opponent modeling) on a SUMO + PyBullet co-simulation.

    import hero_sumo
    env = hero_sumo.parallel_env("scenarios/merge.sumocfg", level="option", seed=0)
"""

from .env import HeroParallelEnv, env, parallel_env
from .options import Option
from .scenario import Scenario, ScenarioError

__version__ = "0.1.0"
__all__ = ["HeroParallelEnv", "Option", "Scenario", "ScenarioError", "__version__", "env", "parallel_env"]
