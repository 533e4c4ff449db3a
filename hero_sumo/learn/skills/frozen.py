"""The learned skills frozen as the option-level env's low-level controller (stage 2 and evaluation)."""

from __future__ import annotations

import numpy as np
import torch.nn as nn

from hero_sumo.learn.skills.mapping import preprocess_image, skill_extras, to_command
from hero_sumo.learn.skills.sac import SkillAgent
from hero_sumo.task.options import clip_to_bounds


class GreedySkillsNumpy:
    """The frozen skills' greedy action tanh(mean), computed with numpy from the trained weights:
    the same function as ``SkillAgent.act(..., deterministic=True)`` (within 1e-5,
    tests/learn/test_learners.py) at about half its cost per control step, where the network is small
    and the framework's per-call overhead is most of the time."""

    def __init__(self, agent: SkillAgent):
        def f32(t):
            return t.detach().numpy().astype(np.float32).copy()

        self.convs = []
        for m in agent.encoder.conv:
            if isinstance(m, nn.Conv2d):
                if m.padding != (0, 0) or m.dilation != (1, 1) or m.groups != 1:
                    raise ValueError("GreedySkillsNumpy handles unpadded, undilated, ungrouped convolutions")
                self.convs.append((f32(m.weight).reshape(m.out_channels, -1).T.copy(), f32(m.bias), m.kernel_size, m.stride))
        lin, norm = agent.encoder.head[0], agent.encoder.head[1]
        self.head = (f32(lin.weight).T.copy(), f32(lin.bias), f32(norm.weight), f32(norm.bias), norm.eps)
        self.mlp = [(f32(m.weight).T.copy(), f32(m.bias)) for m in agent.actor.net if isinstance(m, nn.Linear)]
        self.act_dim = self.mlp[-1][0].shape[1] // 2

    def __call__(self, images: np.ndarray, extras: np.ndarray) -> np.ndarray:
        """images (n, C, H, W) uint8, extras (n, EXTRAS) -> normalised actions (n, 2)."""
        from numpy.lib.stride_tricks import sliding_window_view

        x = (images.astype(np.float32) / np.float32(255.0) - np.float32(0.5)).transpose(0, 2, 3, 1)  # NHWC
        for w, b, (kh, kw), (sh, sw) in self.convs:
            win = sliding_window_view(x, (kh, kw), axis=(1, 2))[:, ::sh, ::sw]  # (n, Ho, Wo, C, kh, kw)
            n, ho, wo = win.shape[:3]
            x = np.maximum(win.reshape(n * ho * wo, -1) @ w + b, 0).reshape(n, ho, wo, -1)
        x = x.transpose(0, 3, 1, 2).reshape(len(x), -1)  # torch's flatten order (C, H, W)
        w, b, g, beta, eps = self.head
        h = x @ w + b
        h = np.tanh((h - h.mean(-1, keepdims=True)) / np.sqrt(h.var(-1, keepdims=True) + np.float32(eps)) * g + beta)
        z = np.concatenate([h, extras.astype(np.float32)], -1)
        for i, (w, b) in enumerate(self.mlp):
            z = z @ w + b
            if i < len(self.mlp) - 1:
                z = np.maximum(z, 0)
        return np.tanh(z[:, : self.act_dim])


class LearnedSkills:
    """Plug-in for ``parallel_env(..., skills=LearnedSkills(agent))``: acts from the camera, one
    forward pass for every robot that runs a skill this control step (greedy: with numpy)."""

    needs_camera = True

    def __init__(self, agent: SkillAgent, deterministic: bool = True):
        self.agent = agent.eval()
        self.deterministic = deterministic
        self.size = agent.cfg.image_size
        self._greedy = GreedySkillsNumpy(agent) if deterministic else None

    def act(self, agents, learners, option_states, lanes, observations) -> dict[str, tuple[float, float]]:
        if not agents:
            return {}
        imgs = np.stack([preprocess_image(observations[a]["image"], self.size) for a in agents])
        cue = self.agent.cfg.lane_cue
        extras = np.stack([skill_extras(observations[a], lane_cue=cue) for a in agents])
        actions = self._greedy(imgs, extras) if self._greedy is not None else self.agent.act(imgs, extras, False)
        out = {}
        for a, act in zip(agents, actions, strict=True):
            o = option_states[a]
            out[a] = clip_to_bounds(o, *to_command(act, int(o.option), o.direction))  # keep lane holds its speed
        return out
