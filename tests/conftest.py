import pytest

from hero_sumo.learn.run.threads import one_thread
from tests.support import ROOT

one_thread()  # small networks on 2 shared cores: more threads only contend (as in rollout workers)


@pytest.fixture(scope="session")
def nets(tmp_path_factory):
    """Nets built once per session with netconvert: straight 1-, 2- and 3-lane, and a curved 2-lane arc."""
    from tests.support.scenarios import curved_net, straight_net

    d = tmp_path_factory.mktemp("nets")
    return {"straight": straight_net(d), "three": straight_net(d, lanes=3), "one": straight_net(d, lanes=1),
            "curved": curved_net(d)}


@pytest.fixture
def cosim_factory():
    """Make CoSims that are closed after the test, whatever happens."""
    from hero_sumo.sim.cosim import CoSim

    made = []

    def make(scenario, **kw):
        cs = CoSim(scenario, **kw)
        made.append(cs)
        return cs

    yield make
    for cs in made:
        cs.close()


@pytest.fixture(scope="session")
def tiny_skills(tmp_path_factory):
    """Skills cloned from the scripted teacher in a few seconds: enough to drive the robots."""
    from hero_sumo.learn.skills import SACConfig, save_skills, train_skills
    cfg = SACConfig(demo_steps=300, bc_updates=60, sac_steps=0, episode_time=6.0)
    agent = train_skills(ROOT / "scenarios" / "skills.sumocfg", cfg, seed=0)
    path = tmp_path_factory.mktemp("skills") / "skills.pt"
    save_skills(agent, path)
    return path
