"""hero_sumo: HERO (hierarchical RL with opponent modeling) on a SUMO + PyBullet co-simulation."""

from .scenario import Scenario, ScenarioError

__version__ = "0.1.0"
__all__ = ["Scenario", "ScenarioError", "__version__"]
