"""A trained run as ONNX models that run without torch (onnxruntime; see ``hero_sumo.deploy``):

  DIR/<learner>.high_level.onnx   lidar, speed, lane -> option scores (the greedy option is the argmax)
  DIR/skills.onnx                 camera image, speed, lane, option, direction -> normalised (v, ω)
  DIR/controller.json             what every input is (shapes, units, normalisation), the option
                                  names, bounds and durations, the lane-change termination, files

Every robot runs the same skills (one option-conditioned policy, as in training); each learner has
its own high-level actor. HERO's actor includes its opponent model (the actor reads the model's
predictions of the others' options, computed from the robot's own observation); the baselines'
decentralised actors are exported the same way (IDQN: its Q-values, argmax greedy).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import torch
from torch import nn

from hero_sumo import rundir
from hero_sumo.rundir import RunDir, atomic_copy, atomic_json
from hero_sumo.task.options import BOUNDS, N_OPTIONS, OPTION_NAMES, OptionConfig

FORMAT = 1
# the env's inputs beyond the paper's s_h that the controller cannot give: option -> why (the role,
# which the task gives each robot, is an input of the controller: controller.json's inputs.role)
_NOT_S_H = {"observe_others": ("the others' options as input", "a robot has no such sensor"),
            "observe_motion": ("the lidar of the previous decision as input", "the exported controller keeps no such state")}
RGB_TO_GRAY = (4899.0, 9617.0, 1868.0)  # OpenCV's fixed-point RGB2GRAY: (R 4899 + G 9617 + B 1868 + 8192) >> 14


class Featurizer(nn.Module):
    """flatten_obs in torch: lidar min-pooled into sectors, speed x 5, lane one-hot (, role one-hot)."""

    def __init__(self, rays: int, sectors: int):
        super().__init__()
        self.rays, self.sectors = rays, sectors if sectors and rays % sectors == 0 else 0

    def forward(self, lidar, speed, lane, role=None):
        if self.sectors:
            lidar = lidar.reshape(lidar.shape[0], self.sectors, self.rays // self.sectors).amin(-1)
        parts = [lidar, speed * 5.0, lane] + ([role] if role is not None else [])
        return torch.cat(parts, -1)


class HighLevel(nn.Module):
    def __init__(self, featurizer: Featurizer, head: nn.Module):
        super().__init__()
        self.featurizer, self.head = featurizer, head

    def forward(self, lidar, speed, lane, role=None):
        return self.head(self.featurizer(lidar, speed, lane, role))


class SkillsGraph(nn.Module):
    """RGB (B, S, S, 3) uint8 -> OpenCV's grayscale -> the encoder -> tanh of the actor's mean."""

    def __init__(self, agent):
        super().__init__()
        self.encoder, self.actor = agent.encoder.eval(), agent.actor.eval()
        self.register_buffer("gray", torch.tensor(RGB_TO_GRAY))

    def forward(self, image, extras):
        rgb = image.to(torch.float32)
        gray = torch.floor(((rgb * self.gray).sum(-1) + 8192.0) / 16384.0)  # exact in float32, as OpenCV's uint8 result
        mean, _ = self.actor(self.encoder(gray[:, None]), extras)  # the encoder scales 0..255 to [-0.5, 0.5]
        return torch.tanh(mean)


def _onnx(module: nn.Module, args: tuple, path: Path, inputs: list[str], outputs: list[str]) -> None:
    """torch.export-based ONNX export (opset 18), the batch dimension dynamic; written atomically."""
    from torch.export import Dim

    tmp = path.with_name(f".{path.name}.tmp")
    batch = Dim("batch", min=1, max=4096)
    with torch.no_grad(), warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="# The axis name")  # one batch size for all inputs, as meant
        warnings.filterwarnings("ignore", message=".*LeafSpec", category=FutureWarning)  # torch.export's own internals
        program = torch.onnx.export(module, args, input_names=inputs, output_names=outputs, dynamo=True, verbose=False,
                                    dynamic_shapes=tuple({0: batch} for _ in args), optimize=True)
    program.save(str(tmp))
    try:
        atomic_copy(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def export_run(run_dir, out, checkpoint: str = "best") -> dict:
    """Write the run's high-level actors, its skills and controller.json into ``out``."""
    from hero_sumo.envs import env_config
    from hero_sumo.learn.checkpoints import checkpoint_file, safe_load
    from hero_sumo.learn.registry import spec
    from hero_sumo.learn.run.config import load_run_config
    from hero_sumo.learn.run.evaluation import check_algo, run_skills, trained_agents
    from hero_sumo.learn.run.rollout import make_learner
    from hero_sumo.learn.skills import EXTRAS, MAX_LANES, load_skills
    from hero_sumo.sim.scenario import load_scenario

    run_dir, out = Path(run_dir), Path(out)
    if not RunDir(run_dir).has_config():
        raise FileNotFoundError(f"{run_dir}: not a run directory (no {rundir.CONFIG})")
    ckpt = checkpoint_file(run_dir, checkpoint)  # best.pt, else the policy.pt a committed run keeps
    cfg = load_run_config(run_dir)
    ecfg = env_config(**cfg.env)
    for name, (what, why) in _NOT_S_H.items():
        if getattr(ecfg, name):
            raise ValueError(f"{run_dir}: trained with {name} ({what}): {why}; export a run on the paper's s_h")
    scenario = load_scenario(cfg.scenario)
    agents = trained_agents(cfg)
    n_lanes = max(len(v) for v in scenario.geometry.edges.values() if not v[0].internal)
    space = _option_space(ecfg.lidar_rays, n_lanes, ecfg.observe_role)

    class _Probe:  # what make_learner reads from an env
        possible_agents = agents

        @staticmethod
        def observation_space(_):
            return space

    if not spec(cfg.algo).exportable:
        raise ValueError(f"{run_dir}: {cfg.algo} has no decentralised policy (its robots do not decide from their own "
                         "s_h alone): nothing a robot can run")
    learner = make_learner(cfg, _Probe)
    state = safe_load(ckpt)
    check_algo(state, cfg, ckpt)
    learner.load_state_dict(state["learner"])
    sectors = getattr(learner.cfg, "lidar_sectors", 0)
    out.mkdir(parents=True, exist_ok=True)
    files, scores = {}, None
    rays = ecfg.lidar_rays
    example = (torch.zeros(1, rays), torch.zeros(1, 1), torch.zeros(1, n_lanes)) + ((torch.zeros(1, 2),) if ecfg.observe_role else ())
    inputs = ["lidar", "speed", "lane"] + (["role"] if ecfg.observe_role else [])
    for i, agent in enumerate(agents):
        head, scores = learner.greedy_head(i)
        name = f"{agent}.high_level.onnx"
        _onnx(HighLevel(Featurizer(rays, sectors), head).eval(), example, out / name, inputs, ["scores"])
        files[agent] = name
    skills = load_skills(run_skills(run_dir, cfg))
    size = skills.cfg.image_size
    _onnx(SkillsGraph(skills).eval(), (torch.zeros(1, size, size, 3, dtype=torch.uint8), torch.zeros(1, EXTRAS)),
          out / "skills.onnx", ["image", "extras"], ["action"])
    oc = OptionConfig()
    spec = {
        "format": FORMAT, "run": str(run_dir), "algo": cfg.algo, "checkpoint": ckpt.name, "scenario": Path(cfg.scenario).name,
        "control_period_s": scenario.step_length, "learners": agents, "high_level": files, "skills": "skills.onnx",
        "inputs": {
            "lidar": {"shape": [rays], "dtype": "float32", "units": f"range / {ecfg.lidar_range} m, 1 = nothing within range",
                      "rays": f"ray k points at yaw + 2 pi k / {rays}, counter-clockwise, from the robot's centre"},
            "speed": {"shape": [1], "dtype": "float32", "units": "m/s forward, clipped to [-1, 1]"},
            "lane": {"shape": [n_lanes], "dtype": "float32", "units": "one-hot of the lane index, 0 the rightmost"},
            **({"role": {"shape": [2], "dtype": "float32", "units": "one-hot (merger, partner): the robot's role in the task",
                         "roles": _roles(scenario, agents)}} if ecfg.observe_role else {}),
            "image": {"shape": [size, size, 3], "dtype": "uint8",
                      "units": "the first-person RGB camera (mount 0.10 m ahead, 0.10 m up, pitched 25 deg down, "
                               f"80 deg vertical field of view), resized to {size}x{size}; made gray inside the graph"},
            "extras": {"shape": [EXTRAS], "dtype": "float32",
                       "layout": ["speed x 5 (m/s)", f"lane one-hot padded to {MAX_LANES}", f"option one-hot ({N_OPTIONS})",
                                  "lane change direction (+1 left, -1 right, 0)"],
                       "lane_cue": skills.cfg.lane_cue,
                       "lane": {"current": "the lane the robot is on",
                                "target": "the lane the option follows (a lane change's target lane)",
                                "both": "1 at the lane the robot is on, 0.5 at the lane the option follows where "
                                        "that is another (a lane change before it crosses)"}[skills.cfg.lane_cue]},
        },
        "outputs": {"scores": f"{scores} over the options; the greedy option is the argmax",
                    "action": "normalised (a_v, a_w) in [-1, 1]: v = lo + (a_v + 1) / 2 (hi - lo) within the option's "
                              "bounds, the same for w (mirrored for a lane change to the right)"},
        "options": {name: {"index": k, "v": list(BOUNDS[k].v), "omega": list(BOUNDS[k].omega)}
                    for k, name in enumerate(OPTION_NAMES)},
        "termination": {"duration_steps": oc.duration_steps, "lane_change_max_steps": oc.lane_change_max_steps,
                        "arrive_offset_m": oc.arrive_offset, "arrive_heading_rad": oc.arrive_heading,
                        "keep_lane": "holds the speed it starts with, clipped to its v bounds"},
    }
    atomic_json(spec, out / "controller.json")
    return spec


def _option_space(rays: int, n_lanes: int, role: bool = False):
    from gymnasium import spaces

    space = {"lidar": spaces.Box(0.0, 1.0, (rays,), np.float32), "speed": spaces.Box(-1.0, 1.0, (1,), np.float32),
             "lane": spaces.Box(0.0, 1.0, (n_lanes,), np.float32)}
    if role:
        space["role"] = spaces.Box(0.0, 1.0, (2,), np.float32)
    return spaces.Dict(space)


def _roles(scenario, agents: list[str]) -> dict[str, str]:
    """Each learner's role on the scenario it was trained on (the controller's default role input)."""
    from hero_sumo.task.roles import roles

    known = roles(scenario)
    return {a: known.get(a, "partner") for a in agents}
