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


@torch.no_grad()
def polyak_update(net: nn.Module, target: nn.Module, tau: float) -> None:
    """target <- tau * net + (1 - tau) * target."""
    for p, tp in zip(net.parameters(), target.parameters(), strict=True):
        tp.mul_(1.0 - tau).add_(p, alpha=tau)
