"""Networks shared by the learners: MLPs, the small conv encoder for camera images, Polyak."""

from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F


def mlp(sizes: list[int], activation=nn.ReLU, out_activation=None) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(activation())
        elif out_activation is not None:
            layers.append(out_activation())
    return nn.Sequential(*layers)


class ConvEncoder(nn.Module):
    """Grayscale frames (B, C, H, W) uint8 -> features; LayerNorm + tanh as in SAC-AE/DrQ."""

    def __init__(self, in_channels: int = 1, size: int = 32, features: int = 64):
        super().__init__()
        self.conv = nn.Sequential(
            nn.Conv2d(in_channels, 16, 3, stride=2), nn.ReLU(),
            nn.Conv2d(16, 32, 3, stride=2), nn.ReLU(),
            nn.Conv2d(32, 32, 3, stride=1), nn.ReLU(),
            nn.Flatten(),
        )  # fmt: skip
        with torch.no_grad():
            n = self.conv(torch.zeros(1, in_channels, size, size)).shape[1]
        self.head = nn.Sequential(nn.Linear(n, features), nn.LayerNorm(features), nn.Tanh())
        self.features = features

    def forward(self, img: torch.Tensor) -> torch.Tensor:
        return self.head(self.conv(img.float() / 255.0 - 0.5))


def random_shift(img: torch.Tensor, pad: int = 2) -> torch.Tensor:
    """DrQ's augmentation: pad by replication and crop back at a random offset per sample."""
    b, c, h, w = img.shape
    padded = F.pad(img.float(), (pad, pad, pad, pad), mode="replicate")
    dx = torch.randint(0, 2 * pad + 1, (b,), device=img.device)
    dy = torch.randint(0, 2 * pad + 1, (b,), device=img.device)
    rows = (torch.arange(h, device=img.device)[None, :] + dy[:, None])  # (b, h)
    cols = (torch.arange(w, device=img.device)[None, :] + dx[:, None])  # (b, w)
    out = padded[torch.arange(b)[:, None, None, None], torch.arange(c)[None, :, None, None],
                 rows[:, None, :, None], cols[:, None, None, :]]  # fmt: skip
    return out


def softmax(x: torch.Tensor) -> torch.Tensor:
    """Softmax over the last dimension. The same as F.softmax; written out because over a handful
    of options (the last dimension is 4 here) PyTorch's CPU kernel is several times slower."""
    e = (x - x.amax(-1, keepdim=True)).exp()
    return e / e.sum(-1, keepdim=True)


def log_softmax(x: torch.Tensor) -> torch.Tensor:
    """log softmax over the last dimension (see :func:`softmax`)."""
    z = x - x.amax(-1, keepdim=True)
    return z - z.exp().sum(-1, keepdim=True).log()


def adam(params, lr: float) -> torch.optim.Adam:
    """Adam with PyTorch's fused CPU kernel where it has one (the same update, one kernel per step)."""
    try:
        return torch.optim.Adam(params, lr=lr, fused=True)
    except (RuntimeError, TypeError):  # pragma: no cover - older torch
        return torch.optim.Adam(params, lr=lr)


@torch.no_grad()
def polyak_update(net: nn.Module, target: nn.Module, tau: float, members: torch.Tensor | None = None) -> None:
    """target <- tau * net + (1 - tau) * target (for stacked parameters, only the given members)."""
    for p, tp in zip(net.parameters(), target.parameters(), strict=True):
        if members is None or bool(members.all()):
            tp.mul_(1.0 - tau).add_(p, alpha=tau)
        else:
            w = tau * members.to(p.dtype).view(-1, *([1] * (p.dim() - 1)))
            tp.mul_(1.0 - w).add_(w * p)


# ------------------------------------------------------------------------------------------------
# N agents' networks as one: stacked weights, one batched matmul per layer


class BatchedLinear(nn.Module):
    """``n`` independent linear layers applied at once: x (n, B, in) -> (n, B, out).

    Member i is exactly ``nn.Linear(fan_in, fan_out)`` with weight ``weight[i].T`` and bias
    ``bias[i, 0]``, initialised the way nn.Linear initialises (uniform in ±1/sqrt(fan_in))."""

    def __init__(self, n: int, fan_in: int, fan_out: int):
        super().__init__()
        bound = 1.0 / fan_in**0.5 if fan_in else 0.0
        self.weight = nn.Parameter(torch.empty(n, fan_in, fan_out).uniform_(-bound, bound))
        self.bias = nn.Parameter(torch.empty(n, 1, fan_out).uniform_(-bound, bound))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.baddbmm(self.bias, x, self.weight)


def batched_mlp(n: int, sizes: list[int], activation=nn.ReLU) -> nn.Sequential:
    """``n`` MLPs of the same shape (see :func:`mlp`) evaluated as one: (n, B, sizes[0]) -> (n, B, sizes[-1])."""
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(BatchedLinear(n, sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(activation())
    return nn.Sequential(*layers)


class AgentMLPs(nn.Module):
    """One MLP per agent (see :func:`mlp`): row b of x (B, in) goes through the network of agent
    ``idx[b]``, so each network learns from its own agent's rows alone."""

    def __init__(self, n: int, sizes: list[int], activation=nn.ReLU):
        super().__init__()
        self.out_dim = sizes[-1]
        self.nets = nn.ModuleList(mlp(sizes, activation) for _ in range(n))

    def forward(self, x: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
        out = x.new_zeros(len(x), self.out_dim)
        for i, net in enumerate(self.nets):
            rows = idx == i
            if rows.any():
                out = out.index_put((rows,), net(x[rows]))
        return out


class SharedMLP(nn.Module):
    """One MLP for every agent (parameter sharing, as pymarl's and EPyMARL's shared agents) behind
    the interface of :func:`batched_mlp`: x (n, B, in) -> (n, B, out), every agent's rows through
    the same weights, with agent i's one-hot id appended to its rows' input when ``agent_id``.

    Its parameters are one member (leading dim 1), so :class:`MemberAdam`, the per-member clip and
    :func:`polyak_update` treat it as one learner; :func:`member_state` gives agent i's network as a
    plain MLP, the id folded into the first layer's bias."""

    def __init__(self, n: int, sizes: list[int], agent_id: bool = True, activation=nn.ReLU):
        super().__init__()
        self.n, self.agent_id, self.in_dim = n, agent_id, sizes[0]
        self.net = batched_mlp(1, [sizes[0] + (n if agent_id else 0), *sizes[1:]], activation)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        n, b = x.shape[:2]
        if self.agent_id:
            x = torch.cat([x, torch.eye(self.n, dtype=x.dtype)[:, None, :].expand(n, b, self.n)], -1)
        return self.net(x.reshape(1, n * b, x.shape[-1])).reshape(n, b, -1)

    def member_state(self, i: int) -> dict[str, torch.Tensor]:
        out = member_state(self.net, 0)
        if self.agent_id:  # W [x, e_i] + b = W_x x + (b + W[:, in + i])
            w = out["0.weight"]
            out["0.bias"] = out["0.bias"] + w[:, self.in_dim + i]
            out["0.weight"] = w[:, : self.in_dim].contiguous()
        return out


class RoleMLP(nn.Module):
    """One MLP per role behind the interface of :func:`batched_mlp`: x (n, B, in) -> (n, B, out),
    each row through the network of the role whose one-hot (merger, partner) its input carries at
    ``role_at``. Member 0 is the merger's network, member 1 the partners'; a row's gradient reaches
    only its role's member, so with the per-member clip and :class:`MemberAdam` the two are separate
    learners, each trained on every robot's rows of its role."""

    def __init__(self, n: int, sizes: list[int], role_at: int, activation=nn.ReLU):
        super().__init__()
        self.role_at = role_at
        self.net = batched_mlp(2, sizes, activation)

    def roles(self, x: torch.Tensor) -> torch.Tensor:
        """The role one-hot of every row, (..., 2)."""
        return x[..., self.role_at : self.role_at + 2]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        n, b = x.shape[:2]
        y = self.net(x.reshape(1, n * b, x.shape[-1]).expand(2, -1, -1))  # (2, n*B, out): both roles on every row
        pick = self.roles(x).reshape(n * b, 2).T[..., None]  # (2, n*B, 1)
        return (pick * y).sum(0).reshape(n, b, -1)


def clip_grad_norm_per_member_(params, max_norm: float) -> torch.Tensor:
    """``torch.nn.utils.clip_grad_norm_`` applied to each member (leading dim) of stacked
    parameters on its own: the member's gradients are scaled by min(1, max_norm / (norm + 1e-6))."""
    params = [p for p in params if p.grad is not None]
    total = torch.stack([p.grad.pow(2).flatten(1).sum(1) for p in params]).sum(0).sqrt()  # (n,)
    coef = (max_norm / (total + 1e-6)).clamp(max=1.0)
    for p in params:
        p.grad.mul_(coef.view(-1, *([1] * (p.grad.dim() - 1))))
    return total


class MemberAdam(torch.optim.Optimizer):
    """Adam for stacked parameters (leading dim = member), each member with its own step count:
    ``step(active)`` updates only the active members, so a member that starts learning later
    is exactly a separate Adam started then (torch's Adam shares one step count per tensor).

    A group's moments live in one flat tensor (the per-parameter state entries are views of it),
    so a step is a dozen operations on that tensor, whatever the number of parameters."""

    def __init__(self, params, lr: float, betas=(0.9, 0.999), eps: float = 1e-8):
        super().__init__(params, {"lr": lr, "betas": betas, "eps": eps})
        self._flat: dict[int, dict] = {}

    def _flat_state(self, i: int, params: list[torch.Tensor]) -> dict:
        """Group i's flat moments, built (from the per-parameter state, e.g. one just loaded) when
        the state entries are not its views."""
        fl = self._flat.get(i)
        if fl is not None and all(self.state[p].get("m") is m for p, m in zip(params, fl["views"], strict=True)):
            return fl
        n, sizes = params[0].shape[0], [p.numel() for p in params]
        m, v, step = torch.zeros(sum(sizes)), torch.zeros(sum(sizes)), torch.zeros(n)
        old = self.state.get(params[0])
        if old:
            step.copy_(old["step"])
        for p, pm, pv in zip(params, m.split(sizes), v.split(sizes), strict=True):
            st = self.state[p]
            pm, pv = pm.view(p.shape), pv.view(p.shape)
            if st:
                pm.copy_(st["m"])
                pv.copy_(st["v"])
            st.update(step=step, m=pm, v=pv)
        member = torch.cat([torch.arange(n).repeat_interleave(p[0].numel()) for p in params])
        fl = {"m": m, "v": v, "step": step, "member": member, "sizes": sizes, "views": [self.state[p]["m"] for p in params]}
        self._flat[i] = fl
        return fl

    @torch.no_grad()
    def step(self, active: torch.Tensor | None = None):
        for i, group in enumerate(self.param_groups):
            params = [p for p in group["params"] if p.grad is not None]
            if not params:
                continue
            if len(params) != len(group["params"]):
                raise RuntimeError("MemberAdam: some parameters of a group have no gradient; zero them or give them their own optimizer")
            b1, b2 = group["betas"]
            fl = self._flat_state(i, params)
            on = torch.ones(params[0].shape[0]) if active is None else active.to(torch.float32)
            fl["step"] += on
            t = fl["step"].clamp(min=1)
            member = fl["member"]
            mask = on[member]
            g = torch.cat([p.grad.reshape(-1) for p in params])
            fl["m"].lerp_(g, mask * (1 - b1))  # m <- m + w (g - m): only the active members move
            fl["v"].lerp_(g * g, mask * (1 - b2))
            bc1, bc2 = (1 - b1**t)[member], (1 - b2**t)[member]
            update = (fl["m"] / bc1).div_((fl["v"] / bc2).sqrt_().add_(group["eps"])).mul_(mask * group["lr"])
            torch._foreach_sub_(params, [u.view(p.shape) for u, p in zip(update.split(fl["sizes"]), params, strict=True)])


def member_state(module: nn.Module, i: int) -> dict[str, torch.Tensor]:
    """Member i of a batched module as the state dict of the matching plain one (nn.Linear layout);
    of a :class:`SharedMLP`, agent i's network."""
    if isinstance(module, SharedMLP):
        return module.member_state(i)
    out = {}
    for name, value in module.state_dict().items():
        key = name.rsplit(".", 1)
        member = value[i]
        if key[-1] == "weight":
            member = member.T
        elif key[-1] == "bias":
            member = member[0]
        out[name] = member.contiguous()
    return out
