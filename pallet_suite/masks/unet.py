"""The mask network: a small 3D U-Net over the voxel grid whose last layer collapses height into an L x W map.

As in the paper's released code, the decoder ends in `Conv3d(C, 1, kernel=(1, 1, H))`, so every
(x, y) column of the grid becomes one logit: "may the chosen box's minimum corner go here".
Pooling uses `ceil_mode` and the decoder upsamples to each skip's exact size, so any grid works
(25 x 25 x 20, 12 x 12 x 10, ...); only the height `H` is fixed per model, by the scenario.

Width and depth are sized for CPU (see `pallet bench mask`): 6/12/24 channels over three levels,
with BatchNorm. PyTorch routes a batch-1 3x3x3 convolution on a small grid to its slow im2col path
(`slow_conv3d_forward`, ~5x slower than oneDNN here), so `Conv3d` below calls oneDNN directly on CPU.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import torch
from torch import nn
from torch.nn import functional as F

import pallet_suite.torch_cpu  # noqa: F401  (subnormals flushed: see the module)
from pallet_suite.masks.config import NetworkConfigError, fields, size

KIND = "unet3d"
MAX_DEPTH = 8  # levels; each halves the grid, so 8 already pools a 256-cell side to one


@dataclass(frozen=True)
class UNetConfig:
    """Shape of the network: input channels, grid height and channel width per level (the depth: 1 to MAX_DEPTH).

    NetworkConfigError, naming the field, for a value that is not a positive integer or past its limit.
    """

    in_channels: int
    height: int
    widths: tuple[int, ...] = (6, 12, 24)

    def __post_init__(self) -> None:
        size(self.in_channels, "in_channels")
        size(self.height, "height")
        if not isinstance(self.widths, tuple) or not 1 <= len(self.widths) <= MAX_DEPTH:
            raise NetworkConfigError(f"mask network 'widths' must list 1 to {MAX_DEPTH} integers (one per level), "
                                     f"got {self.widths!r}")
        for level, width in enumerate(self.widths):
            size(width, f"widths[{level}]")

    def to_dict(self) -> dict:
        return {**asdict(self), "widths": list(self.widths)}

    @classmethod
    def from_dict(cls, data: Any) -> "UNetConfig":
        """The config of a `to_dict` mapping (as read from mask.json); NetworkConfigError naming a bad field."""
        data = fields(data, ("in_channels", "height", "widths", "kind"), ("in_channels", "height", "widths"),
                      "U-Net mask network")
        if data.get("kind", KIND) != KIND:
            raise NetworkConfigError(f"mask network 'kind' of the U-Net is {KIND!r}, got {data['kind']!r}")
        widths = data["widths"]
        return cls(data["in_channels"], data["height"], tuple(widths) if isinstance(widths, list) else widths)


class Conv3d(nn.Conv3d):
    """`nn.Conv3d` that uses oneDNN for batch-1 float32 CPU tensors too (same numbers, same gradients).

    PyTorch's own heuristic sends batch-1 inputs with small kernels to the im2col fallback, which
    made one decision of an 8/16/32 network cost ~35 ms instead of ~10 ms on one thread.
    """

    def _conv_forward(self, x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor | None) -> torch.Tensor:
        if (x.shape[0] == 1 and x.device.type == "cpu" and x.dtype == torch.float32 and self.padding_mode == "zeros"
                and torch.backends.mkldnn.is_available() and isinstance(self.padding, tuple)):
            return torch.mkldnn_convolution(x.contiguous(), weight, bias, list(self.padding), list(self.stride),
                                            list(self.dilation), self.groups)
        return super()._conv_forward(x, weight, bias)


def _block(cin: int, cout: int) -> nn.Sequential:
    """Two 3x3x3 convolutions, each followed by BatchNorm and ReLU."""
    return nn.Sequential(
        Conv3d(cin, cout, 3, padding=1, bias=False), nn.BatchNorm3d(cout), nn.ReLU(inplace=True),
        Conv3d(cout, cout, 3, padding=1, bias=False), nn.BatchNorm3d(cout), nn.ReLU(inplace=True),
    )


class MaskUNet(nn.Module):
    """(B, C, L, W, H) encoded requests -> (B, L, W) feasibility logits."""

    def __init__(self, config: UNetConfig) -> None:
        super().__init__()
        if config.height < 1 or config.in_channels < 1 or not config.widths:
            raise ValueError(f"invalid U-Net config {config}")
        self.config = config
        widths = config.widths
        self.down = nn.ModuleList()
        cin = config.in_channels
        for w in widths:
            self.down.append(_block(cin, w))
            cin = w
        self.up = nn.ModuleList(_block(widths[i + 1] + widths[i], widths[i]) for i in reversed(range(len(widths) - 1)))
        self.head = Conv3d(widths[0], 1, kernel_size=(1, 1, config.height))

    @staticmethod
    def learnable(inputs: torch.Tensor, fits: torch.Tensor) -> torch.Tensor:
        """Cells the loss covers: every cell where the box fits (the U-Net learns the shortcuts too)."""
        return fits

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.shape[1] != self.config.in_channels or x.shape[-1] != self.config.height:
            raise ValueError(f"expected (B, {self.config.in_channels}, L, W, {self.config.height}), "
                             f"got {tuple(x.shape)}")
        skips = []
        for i, block in enumerate(self.down):
            if i:
                x = F.max_pool3d(x, 2, ceil_mode=True)
            x = block(x)
            skips.append(x)
        for block, skip in zip(self.up, reversed(skips[:-1])):
            x = F.interpolate(x, size=skip.shape[2:], mode="nearest")
            x = block(torch.cat([x, skip], dim=1))
        return self.head(x)[:, 0, :, :, 0]
