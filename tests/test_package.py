"""The installed package, not the checkout: a wheel built from the project runs from any folder."""

import subprocess
import sys
import zipfile

import pytest

from tests.support import ROOT


def runtime_files() -> list[str]:
    """Every non-Python file the package opens at run time, where the wheel must hold it: the robot
    template, and every shipped scenario with the files it names and the networks they use."""
    files = ["hero_sumo/vehicle_dynamics/robot.urdf.in"]
    for folder in ("scenarios", "networks"):
        for f in sorted((ROOT / folder).iterdir()):
            if f.suffix in (".sumocfg", ".xml", ".netccfg"):
                files.append(f"hero_sumo/{folder}/{f.name}")
    return files


SCRIPT = """
import sys, pathlib
import hero_sumo
where = pathlib.Path(hero_sumo.__file__).resolve()
assert str(where).startswith(sys.argv[1]), where  # the installed copy, not the checkout
env = hero_sumo.parallel_env("merge", level="option", seed=0)  # a shipped scenario, by name
obs, infos = env.reset(seed=0)
for _ in range(5):
    obs, rew, term, trunc, infos = env.step({a: 0 for a in env.agents if infos[a]["needs_decision"]})
    if not env.agents:
        break
print("steps", sum(i["steps"] for i in infos.values()) > 0, sorted(obs))
env.close()
"""


@pytest.mark.slow
def test_a_wheel_holds_every_runtime_file_and_runs_five_steps_from_another_folder(tmp_path):
    dist = tmp_path / "dist"
    out = subprocess.run([sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps", "-q", "-w", str(dist)],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    wheel = next(dist.glob("hero_sumo-*.whl"))
    names = set(zipfile.ZipFile(wheel).namelist())
    expected = runtime_files()
    assert len(expected) > 10 and "hero_sumo/networks/two_lane.net.xml" in expected
    missing = [f for f in expected if f not in names]
    assert not missing, f"the wheel lacks {missing}"
    target = tmp_path / "site"
    out = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target), str(wheel)],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    out = subprocess.run([sys.executable, "-c", SCRIPT, str(target.resolve())], cwd=elsewhere, capture_output=True,
                         text=True, timeout=600, env={"PYTHONPATH": str(target), "PATH": "/usr/bin:/bin"})
    assert out.returncode == 0, out.stderr[-3000:]
    assert "steps True ['learner_0', 'learner_1', 'learner_2']" in out.stdout


def test_a_shipped_scenario_is_found_by_name_and_a_wrong_name_lists_them(tmp_path):
    from hero_sumo.sim.scenario import Scenario, ScenarioError, shipped_scenarios

    assert {"merge", "skills"} <= set(shipped_scenarios())
    assert Scenario.load("merge").path == (ROOT / "scenarios" / "merge.sumocfg").resolve()
    assert Scenario.load("merge.sumocfg").learner_ids == ["learner_0", "learner_1", "learner_2"]
    with pytest.raises(ScenarioError, match="name a shipped scenario: .*merge"):
        Scenario.load("mergee")
