"""hero_sumo: HERO (hierarchical RL with opponent modeling) on a SUMO + PyBullet co-simulation.

    import hero_sumo
    env = hero_sumo.parallel_env("scenarios/merge.sumocfg", level="option", seed=0)
"""

import warnings

# `python -m hero_sumo.scenario check ...` runs a module this package imports; runpy's note about it is noise
warnings.filterwarnings("ignore", message="'hero_sumo.scenario' found in sys.modules", category=RuntimeWarning)

from .env import HeroParallelEnv, env, parallel_env  # noqa: E402
from .options import Option  # noqa: E402
from .scenario import Scenario, ScenarioError  # noqa: E402

__version__ = "0.1.0"
__all__ = ["HeroParallelEnv", "Option", "Scenario", "ScenarioError", "__version__", "env", "parallel_env"]
