"""Stage 1: the low-level skills, soft actor-critic from camera images (paper §IV-C).

``sac``: the algorithm and its networks, saving and loading; ``mapping``: what a skill reads and
how its action becomes (v, ω); ``frozen``: the trained skills as the env's low-level controller
(numpy when greedy); ``train``: the stage-1 loop and the skills' evaluation.
"""

from hero_sumo.learn.skills.frozen import GreedySkillsNumpy, LearnedSkills
from hero_sumo.learn.skills.mapping import (
           EXTRAS,
           MAX_LANES,
           from_command,
           preprocess_image,
           skill_extras,
           to_command,
)
from hero_sumo.learn.skills.sac import SACConfig, SkillAgent, load_skills, save_skills
from hero_sumo.learn.skills.train import evaluate_skills, skill_env, train_skills

__all__ = ["EXTRAS", "MAX_LANES", "GreedySkillsNumpy", "LearnedSkills", "SACConfig", "SkillAgent", "evaluate_skills",
           "from_command", "load_skills", "preprocess_image", "save_skills", "skill_env", "skill_extras", "to_command",
           "train_skills"]
