"""The stage-2 learners on the option interface, one file each, and the registry the commands use.

Every learner subclasses :class:`hero_sumo.learn.base.Learner`.
"""

from hero_sumo.learn.algos.coma import COMA, COMAConfig
from hero_sumo.learn.algos.hero import Hero, HeroConfig
from hero_sumo.learn.algos.idqn import IDQN, IDQNConfig
from hero_sumo.learn.algos.maac import MAAC, MAACConfig
from hero_sumo.learn.algos.maddpg import MADDPG, MADDPGConfig
from hero_sumo.learn.algos.mappo import MAPPO, MAPPOConfig

# name -> (learner class, its config dataclass, config values fixed for the name)
ALGOS = {"hero": (Hero, HeroConfig, {}), "hero-noom": (Hero, HeroConfig, {"opponent_model": False}),
         "hero-noom-actor": (Hero, HeroConfig, {"model_in_actor": False}),
         "hero-noom-target": (Hero, HeroConfig, {"model_in_target": False}),
         "hero-central": (Hero, HeroConfig, {"critic_obs": "all"}),  # a variant: the critic sees every robot's s_h
         "hero-shared": (Hero, HeroConfig, {"share": "robots"}),  # a variant: one network of each kind for every robot
         "hero-roles": (Hero, HeroConfig, {"share": "roles"}),  # a variant: one for the merger, one for the partners
         "idqn": (IDQN, IDQNConfig, {}), "coma": (COMA, COMAConfig, {}), "maddpg": (MADDPG, MADDPGConfig, {}),
         "maac": (MAAC, MAACConfig, {}), "mappo": (MAPPO, MAPPOConfig, {})}

__all__ = ["ALGOS", "COMA", "IDQN", "MAAC", "MADDPG", "MAPPO", "Hero"]
