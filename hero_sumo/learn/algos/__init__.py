"""The stage-2 learners on the option interface, one file each; every one subclasses
:class:`hero_sumo.learn.base.Learner`. The names the commands use are in
:mod:`hero_sumo.learn.registry`.
"""

from hero_sumo.learn.algos.coma import COMA, COMAConfig
from hero_sumo.learn.algos.hero import Hero, HeroConfig
from hero_sumo.learn.algos.idqn import IDQN, IDQNConfig
from hero_sumo.learn.algos.maac import MAAC, MAACConfig
from hero_sumo.learn.algos.maddpg import MADDPG, MADDPGConfig
from hero_sumo.learn.algos.mappo import MAPPO, MAPPOConfig

__all__ = ["COMA", "IDQN", "MAAC", "MADDPG", "MAPPO", "COMAConfig", "Hero", "HeroConfig", "IDQNConfig", "MAACConfig",
           "MADDPGConfig", "MAPPOConfig"]
