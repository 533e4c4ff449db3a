"""Exported controllers: ONNX models that compute what torch computes, and a numpy + onnxruntime
controller that drives the co-simulation as the trained run does."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from tests.support import MERGE, ROOT

pytest.importorskip("onnxruntime", reason="the [export] extra is not installed (pip install '.[export]')")

EVAL = 100_000  # the evaluation seeds
pytestmark = pytest.mark.xdist_group("export")  # with pytest -n, one process builds the module's export


@pytest.fixture(scope="module")
def exported(tiny_skills, tmp_path_factory):
    root = tmp_path_factory.mktemp("export")
    run = root / "run"
    out = subprocess.run([sys.executable, "-m", "hero_sumo.train", str(MERGE), "--preset", "smoke", "--skills", str(tiny_skills),
                          "--episodes", "6", "--run-dir", str(run), "--no-progress", "--select", "0"], cwd=ROOT, capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    res = subprocess.run([sys.executable, "-m", "hero_sumo.export", str(run), "--out", str(root / "onnx")], cwd=ROOT,
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    return run, root / "onnx"


def _learner_and_skills(run):
    from hero_sumo.envs import parallel_env
    from hero_sumo.learn.checkpoints import safe_load
    from hero_sumo.learn.run.config import config_from_json
    from hero_sumo.learn.run.rollout import make_learner
    from hero_sumo.learn.skills import load_skills

    cfg = config_from_json(json.loads((run / "config.json").read_text()))
    probe = parallel_env(MERGE, level="option", **cfg.env)
    learner = make_learner(cfg, probe)
    probe.close()
    learner.load_state_dict(safe_load(run / "checkpoints" / "best.pt")["learner"])
    return cfg, learner, load_skills(run / "skills.pt")


def test_the_export_writes_a_model_per_learner_the_skills_and_what_their_inputs_are(exported):
    run, out = exported
    spec = json.loads((out / "controller.json").read_text())
    assert spec["learners"] == ["learner_0", "learner_1", "learner_2"] and spec["algo"] == "hero"
    assert set(spec["high_level"].values()) == {f"learner_{i}.high_level.onnx" for i in range(3)}
    assert spec["inputs"]["lidar"]["shape"] == [360] and spec["inputs"]["image"]["shape"] == [32, 32, 3]
    assert spec["options"]["lane_change"]["v"] == [0.1, 0.2] and spec["termination"]["duration_steps"] == 5
    assert spec["control_period_s"] == pytest.approx(0.2)
    for f in [*spec["high_level"].values(), spec["skills"]]:
        assert 1_000 < (out / f).stat().st_size < 2_000_000


def test_onnxruntime_computes_what_torch_computes_on_recorded_observations(exported):
    import onnxruntime as ort
    import torch

    import hero_sumo
    from hero_sumo.learn.skills import preprocess_image, skill_extras

    run, out = exported
    cfg, learner, skills = _learner_and_skills(run)
    env = hero_sumo.parallel_env(MERGE, level="skill", seed=1, camera_size=32, skill_sensors=("camera", "lidar"))
    obs, _ = env.reset(seed=1)
    rng = np.random.default_rng(0)
    recorded = []
    for _ in range(12):
        recorded.append(obs)
        obs, *_ = env.step({a: rng.uniform([0.05, -0.2], [0.15, 0.2]) for a in env.agents})
        if not env.agents:
            obs, _ = env.reset()
    env.close()
    spec = json.loads((out / "controller.json").read_text())
    for i, agent in enumerate(spec["learners"]):
        sess = ort.InferenceSession(str(out / spec["high_level"][agent]))
        o = [r[agent] for r in recorded]
        feed = {"lidar": np.stack([x["lidar"] for x in o]), "speed": np.stack([np.clip(x["speed"], -1, 1) for x in o]),
                "lane": np.stack([x["lane"] for x in o])}
        got = sess.run(None, feed)[0]
        flat = np.stack([learner.featurize({"lidar": x["lidar"], "speed": np.clip(x["speed"], -1, 1), "lane": x["lane"]}) for x in o])
        stacked = np.zeros((learner.n, len(flat), flat.shape[1]), np.float32)
        stacked[i] = flat
        want = learner.policy(torch.from_numpy(stacked))[i].detach().numpy()
        np.testing.assert_allclose(got, want, atol=1e-5)
    sess = ort.InferenceSession(str(out / spec["skills"]))
    o = [r[a] for r in recorded for a in r]
    images = np.stack([x["image"] for x in o])
    extras = np.stack([skill_extras(x) for x in o])
    got = sess.run(None, {"image": images, "extras": extras})[0]
    want = skills.act(np.stack([preprocess_image(x["image"], 32) for x in o]), extras, deterministic=True)
    np.testing.assert_allclose(got, want, atol=1e-5)


def _readings(env, obs):
    """What a robot reads each control step, from the co-simulation's ground truth."""
    from hero_sumo.deploy import Reading
    from hero_sumo.task.options import heading_error

    u = env.unwrapped
    view = u.traffic_view()
    out = {}
    for a in env.agents:
        me = u.cosim.learners[a]
        lane = u._last_lane.get(a) or me.lane_id
        s = u.geometry.project(lane, me.x, me.y)[0] if lane else 0.0
        room = {}
        for d in (+1, -1):
            nb = u.geometry.neighbour(lane, d) if lane else None
            room[d] = min((abs(v.s - s) for v in view.values() if v.id != a and nb is not None and v.lane_id == nb.id),
                          default=math.inf)
        out[a] = Reading(lidar=obs[a]["lidar"], speed=me.speed, lane_index=me.lane_index,
                         lane_offset=me.lane_offset if math.isfinite(me.lane_offset) else 0.0,
                         heading_error=heading_error(me.yaw, me.lane_heading), image=obs[a]["image"],
                         room_left=room[+1], room_right=room[-1])
    return out


def test_the_controller_drives_the_cosimulation_as_the_trained_run_does(exported):
    """Closed loop: the skill-level env takes (v, ω) from one Controller per robot (its own options,
    its ONNX models); the episodes end as the run's greedy evaluation of the same seeds does."""
    import hero_sumo
    from hero_sumo.deploy import Controller
    from hero_sumo.learn.run.rollout import evaluate_policy, option_env

    run, out = exported
    cfg, learner, skills = _learner_and_skills(run)
    seeds = range(EVAL, EVAL + 4)
    env = option_env(MERGE, skills, cfg, seed=EVAL)
    reference, ref_episodes = evaluate_policy(env, learner, seeds)
    env.close()
    controllers = {a: Controller(out, a) for a in cfg_agents(out)}
    env = hero_sumo.parallel_env(MERGE, level="skill", seed=EVAL, skill_sensors=("camera", "lidar"), clip_commands=False,
                                 **cfg.env)
    episodes = []
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        for c in controllers.values():
            c.reset()
        while env.agents:
            readings = _readings(env, obs)
            obs, _, _, _, infos = env.step({a: np.array(controllers[a].step(readings[a])) for a in env.agents})
        episodes.append(next(iter(infos.values()))["episode"])
    env.close()
    for ours, ref in zip(episodes, ref_episodes, strict=True):
        assert (ours["success"], ours["collision"], ours["off_road"]) == (ref["success"], ref["collision"], ref["off_road"])
        assert ours["length"] == pytest.approx(ref["length"], abs=3)


def cfg_agents(out):
    return json.loads((out / "controller.json").read_text())["learners"]


def _fresh_run(tmp_path, algo, skills, **env):
    """A run directory holding a fresh (untrained) learner's checkpoint: what the export reads, at no
    training cost (its weights are random, so its greedy choices are not degenerate)."""
    import shutil

    from hero_sumo.envs import parallel_env
    from hero_sumo.learn.checkpoints import atomic_save
    from hero_sumo.learn.run.config import config_to_json, make_config
    from hero_sumo.learn.run.rollout import make_learner

    cfg = make_config(str(MERGE), "smoke", algo=algo, skills_file=str(skills), env={"camera_size": 32, **env})
    probe = parallel_env(MERGE, level="option", **cfg.env)
    learner = make_learner(cfg, probe)
    probe.close()
    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    (run / "config.json").write_text(json.dumps(config_to_json(cfg)))
    shutil.copy(skills, run / "skills.pt")
    atomic_save({"algo": algo, "episode": 0, "best": 0.0, "learner": learner.state_dict()}, run / "checkpoints" / "best.pt")
    return run


@pytest.mark.parametrize("algo", ["hero-noom", "hero-shared", "hero-roles", "idqn", "coma", "coma-shared", "maddpg", "maac",
                                  "mappo", "mappo-shared"])
def test_every_algorithms_export_chooses_the_options_its_torch_policy_chooses(tiny_skills, tmp_path, algo):
    """Export parity beyond HERO: on recorded observations, the ONNX high level's greedy option is the
    learner's own greedy choice (``act(..., explore=False)``) for every robot (a role-aware policy's
    with the role as the controller's input, by default the robot's role in the scenario)."""
    import onnxruntime as ort

    import hero_sumo
    from hero_sumo.deploy import Controller
    from hero_sumo.deploy.export import export_run

    env_extra = {"observe_role": True} if algo == "hero-roles" else {}
    run, onnx_dir = _fresh_run(tmp_path, algo, tiny_skills, **env_extra), tmp_path / "onnx"
    spec = export_run(run, onnx_dir)
    cfg, learner, _ = _learner_and_skills(run)
    assert spec["algo"] == algo and ("role" in spec["inputs"]) == bool(env_extra)
    env = hero_sumo.parallel_env(MERGE, level="option", seed=3, camera_size=32, **env_extra)
    obs, _ = env.reset(seed=3)
    recorded, rng = [], np.random.default_rng(0)
    while len(recorded) < 10:
        recorded.append(obs)
        obs, *_ = env.step({a: int(rng.integers(4)) for a in env.agents if env.unwrapped.needs_decision(a)})
        if not env.agents:
            obs, _ = env.reset(seed=4)
    env.close()
    agents = spec["learners"]
    sessions = {a: ort.InferenceSession(str(onnx_dir / spec["high_level"][a])) for a in agents}
    controllers = {a: Controller(onnx_dir, a) for a in agents}
    for o in recorded:
        want = learner.act({a: learner.featurize(o[a]) for a in agents}, agents, explore=False)
        for a in agents:
            feed = {"lidar": o[a]["lidar"][None], "speed": np.clip(o[a]["speed"], -1, 1)[None], "lane": o[a]["lane"][None]}
            if env_extra:
                feed["role"] = o[a]["role"][None]
                assert np.array_equal(controllers[a].role[0], o[a]["role"])  # the scenario's role, by default
            assert int(np.argmax(sessions[a].run(None, feed)[0][0])) == want[a], (algo, a)


@pytest.mark.parametrize("variant", ["observe_others", "observe_motion"])
def test_a_run_on_more_than_the_papers_s_h_is_refused_naming_the_input(tiny_skills, tmp_path, variant):
    """The controller's inputs are lidar, speed and lane: a run trained on another input is refused
    before anything is written, naming that input."""
    from hero_sumo.deploy.export import export_run

    run = _fresh_run(tmp_path, "hero", tiny_skills, **{variant: True})
    with pytest.raises(ValueError, match=f"trained with {variant}"):
        export_run(run, tmp_path / "onnx")
    assert not (tmp_path / "onnx").exists()
