"""A smoke-sized stage-2 config and a learner on it, for the tests of workers and faults."""

from tests.support import MERGE


def smoke_cfg(skills, **kw):
    from hero_sumo.learn.run.config import make_config

    # no curriculum: the workers' tests count what every robot stores, and with the partners scripted
    # for the first quarter of the run only the merger would
    return make_config(str(MERGE), "smoke", skills_file=str(skills), env={"camera_size": 32, "time_limit": 8.0},
                       episodes=8, **{"curriculum": "none", **kw})


def smoke_learner(cfg):
    from hero_sumo.envs import parallel_env
    from hero_sumo.learn.run.rollout import make_learner

    probe = parallel_env(MERGE, level="option", camera_size=32)
    learner = make_learner(cfg, probe)
    probe.close()
    return learner
