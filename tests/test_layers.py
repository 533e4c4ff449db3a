"""The architecture holds: imports run one way through the layers, no module circle, and the robot
side (``hero_sumo.deploy``) loads none of the training stack."""

import subprocess
import sys

from tests.support import ROOT
from tests.support.layers import cycles, graph, unknown_layers, upward_imports


def test_no_import_goes_up_a_layer_and_none_goes_round_in_a_circle():
    g = graph()
    assert len(g) > 50  # the whole package was read, not an empty folder
    assert unknown_layers(g) == []
    assert upward_imports(g) == []
    assert cycles(g) == []


def test_the_checks_catch_an_upward_import_a_command_import_and_a_circle():
    g = {"hero_sumo.sim.cosim": {"hero_sumo.envs.base"}, "hero_sumo.envs.base": {"hero_sumo.sim.cosim"},
         "hero_sumo.experiments.series": {"hero_sumo.train"}, "hero_sumo.train": {"hero_sumo.compare"},
         "hero_sumo.compare": set(), "hero_sumo.analysis.summary": {"hero_sumo.deploy.export"}, "hero_sumo.deploy.export": set()}
    bad = upward_imports(g)
    assert "hero_sumo.sim.cosim -> hero_sumo.envs.base: sim (layer 1) may not import envs (layer 3)" in bad
    assert "hero_sumo.train -> hero_sumo.compare: a command imports another command" in bad
    assert any(b.startswith("hero_sumo.experiments.series -> hero_sumo.train") for b in bad)
    assert any(b.startswith("hero_sumo.analysis.summary -> hero_sumo.deploy.export") for b in bad)  # side by side
    assert len(bad) == 4  # envs -> sim is downward: allowed
    assert cycles(g) == [["hero_sumo.envs.base", "hero_sumo.sim.cosim"]]


def test_a_lazy_import_inside_a_function_counts_and_a_type_checking_one_does_not(tmp_path):
    from tests.support.layers import PKG, imports_of

    f = PKG / "sim" / "_layers_probe.py"
    f.write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from hero_sumo.envs import base\n"
                 "def f():\n    from hero_sumo.task import options\n")
    try:
        found = imports_of(f, {"hero_sumo.envs", "hero_sumo.envs.base", "hero_sumo.task", "hero_sumo.task.options"})
    finally:
        f.unlink()
    assert found == {"hero_sumo.task", "hero_sumo.task.options"}


def test_importing_the_robot_side_loads_no_simulator_torch_or_env():
    code = ("import sys, hero_sumo.deploy\n"
            "heavy = ['torch', 'pybullet', 'libsumo', 'traci', 'pettingzoo', 'gymnasium', 'cv2']\n"
            "print(','.join(m for m in heavy if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_the_package_face_is_lazy_and_still_gives_the_env():
    code = ("import sys, hero_sumo\n"
            "before = [m for m in ('pybullet', 'libsumo', 'pettingzoo') if m in sys.modules]\n"
            "env = hero_sumo.parallel_env\n"
            "print(before, hero_sumo.ScenarioError.__module__, env.__module__)")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[] hero_sumo.sim.scenario hero_sumo.envs"


def test_only_the_run_directory_module_spells_a_run_directorys_file_names():
    """hero_sumo.rundir owns the layout: no other module writes a run's file names as strings."""
    import re

    from tests.support.layers import PKG

    names = r'"(config|eval|eval_last|eval_rule|metrics|validation|selection|skills_eval|skills_selection)\.(json|csv)"' \
            r'|"(best|last|resume|policy|skills)\.pt"'
    spelled = sorted(str(p.relative_to(PKG.parent)) for p in PKG.rglob("*.py") if re.search(names, p.read_text()))
    assert spelled == ["hero_sumo/rundir.py"]
