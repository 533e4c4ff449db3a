"""Plain torch modules of one robot's greedy decision, cut out of a learner's batched networks:
what :meth:`hero_sumo.learn.base.Learner.greedy_head` returns and the ONNX export traces
(features (B, d) -> option scores (B, 4))."""

from __future__ import annotations

import torch
from torch import nn

from hero_sumo.learn.networks import member_state, mlp
from hero_sumo.task.options import N_OPTIONS


def plain_member(batched: nn.Module, i: int, sizes: list[int], activation=nn.ReLU) -> nn.Sequential:
    """Member i of a batched (or shared) MLP as a plain ``nn.Sequential`` of the same weights."""
    net = mlp(sizes, activation=activation)
    net.load_state_dict(member_state(batched, i))
    return net.eval()


class RowsOf(nn.Module):
    """A batched module, x (n, B, in) -> (n, B, out), on plain rows x (B, in) as one batch: for a
    :class:`hero_sumo.learn.networks.RoleMLP`, every row through its own role's network (the role
    one-hot the row carries), both roles' networks kept."""

    def __init__(self, batched: nn.Module):
        super().__init__()
        self.batched = batched.eval()

    def forward(self, x):
        return self.batched(x[None])[0]


class SoftmaxHead(nn.Module):
    """softmax(net([x, prefix])): a policy's logits as probabilities; ``prefix`` is a shared actor's
    one-hot agent id, appended to every row."""

    def __init__(self, net: nn.Module, prefix: torch.Tensor | None = None):
        super().__init__()
        self.net = net
        self.register_buffer("prefix", prefix if prefix is not None else torch.zeros(0))

    def forward(self, x):
        if self.prefix.numel():
            x = torch.cat([x, self.prefix.expand(x.shape[0], -1)], -1)
        return torch.softmax(self.net(x), -1)


class OpponentModelHead(nn.Module):
    """π_i(o | s, ô_-i): the opponent model's predictions from the robot's own s, fed to the actor."""

    def __init__(self, opp: nn.Module | None, actor: nn.Module, m: int, use_model: bool):
        super().__init__()
        self.opp, self.actor, self.m, self.use_model = opp, actor, m, use_model

    def forward(self, x):
        if self.use_model and self.opp is not None:
            pred = torch.softmax(self.opp(x).reshape(x.shape[0], self.m, N_OPTIONS), -1).flatten(1)
        else:
            pred = x.new_zeros(x.shape[0], self.m * N_OPTIONS)
        return torch.softmax(self.actor(torch.cat([x, pred], -1)), -1)
