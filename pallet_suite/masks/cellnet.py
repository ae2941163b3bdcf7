"""The per-cell mask network: a small 2D CNN over the support channels of one option, one logit per cell.

Where the 3D U-Net reads the voxel grid and must find, for every corner, the window-maximum of the
heightmap under an up-to-8x8 footprint, this network is handed what decides stability per corner
(`pallet_suite.cells`: support ratio, supported corners, support of each footprint half, rigidity
and density of the tops below, the weakest box in the columns under the footprint, the box's own
mass, rigidity and extent) and only learns how they combine; two 3x3 layers give it the
neighbourhood. About 17k parameters; a forward pass for a whole buffer costs a few milliseconds on
one core.

The paper's two shortcuts are fixed, not learnt: a box resting on the pallet floor is stable, a box
with under 25 % of its footprint supported is not (`decided`). Training leaves those cells out of
the loss (`CellMaskNet.learnable`), and the network's logit there is replaced by a large fixed one,
so labels and predictions agree on them by construction.

A network for a scenario that names an arm (`arm_reach`) learns the arm's reach too, from labels
that judge it (`pallet_suite.labelling.labeller`): it is handed where each cell lies on the pallet
(two coordinate channels it adds itself, since reach depends on the distance to the robot, which no
support channel holds), and floor cells are learnt rather than fixed, because a floor cell out of
the arm's reach is not feasible. Only the low-support shortcut stays fixed.
"""
from __future__ import annotations

from collections import OrderedDict
from dataclasses import asdict, dataclass
from functools import cached_property
from typing import Any, Sequence

import numpy as np
import torch
from torch import nn

import pallet_suite.torch_cpu  # noqa: F401  (subnormals flushed: see the module)
from pallet_suite.boxes import Box
from pallet_suite.cells import MASK_CHANNELS, NAMES, OptionEncoder
from pallet_suite.masks.config import NetworkConfigError, fields, size
from pallet_suite.pallet import PalletState
from pallet_suite.scenario import Scenario

KIND = "cells"
MIN_SUPPORT = 0.25
FIXED_LOGIT = 20.0
MEMO_BYTES = 256 * 2 ** 20  # encoded training queries remembered (a query is encoded once, not every update)
FLOOR = MASK_CHANNELS.index(NAMES.index("floor"))
SUPPORT = MASK_CHANNELS.index(NAMES.index("support"))


@dataclass(frozen=True)
class CellNetConfig:
    """Input channels and hidden width of the per-cell mask network, and whether it learns an arm's reach
    (`arm_reach`); NetworkConfigError if a size is no size."""

    in_channels: int = len(MASK_CHANNELS)
    width: int = 32
    kind: str = KIND
    arm_reach: bool = False

    def __post_init__(self) -> None:
        size(self.in_channels, "in_channels")
        size(self.width, "width")
        if self.kind != KIND:
            raise NetworkConfigError(f"mask network 'kind' of the per-cell network is {KIND!r}, got {self.kind!r}")
        if not isinstance(self.arm_reach, bool):
            raise NetworkConfigError(f"mask network 'arm_reach' must be true or false, got {self.arm_reach!r}")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Any) -> "CellNetConfig":
        """The config of a `to_dict` mapping (as read from mask.json; one written before `arm_reach` existed
        learns no reach); NetworkConfigError naming a bad field."""
        data = fields(data, ("in_channels", "width", "kind", "arm_reach"), ("in_channels", "width"),
                      "per-cell mask network")
        return cls(data["in_channels"], data["width"], data.get("kind", KIND), data.get("arm_reach", False))


def decided(inputs: torch.Tensor, floor_fixed: bool = True) -> tuple[torch.Tensor, torch.Tensor]:
    """(bool[B, L, W] cells the shortcuts decide, bool[B, L, W] their verdict) for encoded inputs; with
    `floor_fixed=False` only the low-support shortcut decides (floor cells may be out of an arm's reach)."""
    low = inputs[:, SUPPORT] < MIN_SUPPORT  # never a floor cell: the floor supports the whole footprint
    if not floor_fixed:
        return low, torch.zeros_like(low)
    floor = inputs[:, FLOOR] > 0.5
    return floor | low, floor


def positions(inputs: torch.Tensor) -> torch.Tensor:
    """float32[B, 2, L, W]: each cell's x / (L - 1) and y / (W - 1), where it lies on the pallet."""
    batch, _, length, width = inputs.shape
    x = torch.linspace(0.0, 1.0, length, dtype=inputs.dtype).view(1, 1, length, 1).expand(batch, 1, length, width)
    y = torch.linspace(0.0, 1.0, width, dtype=inputs.dtype).view(1, 1, 1, width).expand(batch, 1, length, width)
    return torch.cat([x, y], dim=1)


class CellMaskNet(nn.Module):
    """Encoded options float32[B, C, L, W] -> logits float32[B, L, W], shortcuts fixed."""

    def __init__(self, config: CellNetConfig = CellNetConfig()) -> None:
        super().__init__()
        self.config = config
        w = config.width
        inputs = config.in_channels + (2 if config.arm_reach else 0)
        self.body = nn.Sequential(nn.Conv2d(inputs, w, 3, padding=1), nn.ReLU(),
                                  nn.Conv2d(w, w, 3, padding=1), nn.ReLU(), nn.Conv2d(w, w, 1), nn.ReLU(),
                                  nn.Conv2d(w, 1, 1))
        # NHWC convolutions run about 1.7x faster on CPU than NCHW at these widths (oneDNN)
        self.to(memory_format=torch.channels_last)

    def forward(self, inputs: torch.Tensor) -> torch.Tensor:
        seen = torch.cat([inputs, positions(inputs)], dim=1) if self.config.arm_reach else inputs
        logits = self.body(seen.contiguous(memory_format=torch.channels_last)).squeeze(1)
        fixed, verdict = decided(inputs, not self.config.arm_reach)
        return torch.where(fixed, torch.where(verdict, FIXED_LOGIT, -FIXED_LOGIT).to(logits.dtype), logits)

    def learnable(self, inputs: torch.Tensor, fits: torch.Tensor) -> torch.Tensor:
        """Cells the loss covers: where the box fits and no fixed shortcut decides."""
        return fits & ~decided(inputs, not self.config.arm_reach)[0]


@dataclass(frozen=True)
class CellEncoding:
    """How a (pallet state, box, orientation) request becomes the per-cell network's input."""

    grid: tuple[int, int, int]
    scenario: Scenario

    @classmethod
    def for_scenario(cls, scenario: Scenario) -> "CellEncoding":
        return cls(scenario.grid_shape, scenario)

    @cached_property
    def encoder(self) -> OptionEncoder:
        return OptionEncoder(self.scenario)

    def encode(self, state: PalletState, box: Box, orientation: int) -> tuple[np.ndarray, np.ndarray]:
        """(float32[C, L, W] input, bool[L, W] cells where the box fits)."""
        channels, fits = self.encoder.encode(state, box, orientation)
        return channels[list(MASK_CHANNELS)], fits

    def encode_batch(self, requests: Sequence[tuple[PalletState, Box, int]]) -> tuple[torch.Tensor, np.ndarray]:
        encoder = self.encoder
        inputs = np.empty((len(requests), len(MASK_CHANNELS), *self.grid[:2]), dtype=np.float32)
        fits = np.empty((len(requests), *self.grid[:2]), dtype=bool)
        for i, (state, box, orientation) in enumerate(requests):
            channels, fits[i] = encoder.encode(state, box, orientation)
            inputs[i] = channels[list(MASK_CHANNELS)]
        return torch.from_numpy(inputs), fits

    @cached_property
    def _memo(self) -> OrderedDict:
        return OrderedDict()

    def encode_queries(self, queries: Sequence) -> tuple[torch.Tensor, np.ndarray]:
        """`encode_batch` of labelling queries (objects with state, box, orientation), remembering the
        newest `MEMO_BYTES` of encodings: mask training draws the same stored records update after update,
        and a record's encoding never changes. A query is known by identity (the memo holds it)."""
        memo, grid = self._memo, self.grid[:2]
        inputs = np.empty((len(queries), len(MASK_CHANNELS), *grid), dtype=np.float32)
        fits = np.empty((len(queries), *grid), dtype=bool)
        keep = max(1, MEMO_BYTES // (inputs[0].nbytes + fits[0].nbytes))
        for i, query in enumerate(queries):
            known = memo.get(id(query))
            if known is None or known[0] is not query:
                known = (query, *self.encode(query.state, query.box, query.orientation))
                memo[id(query)] = known
                while len(memo) > keep:
                    memo.popitem(last=False)
            else:
                memo.move_to_end(id(query))
            inputs[i], fits[i] = known[1], known[2]
        return torch.from_numpy(inputs), fits

    def to_meta(self) -> dict:
        return {"kind": KIND, "grid": list(self.grid), "scenario": self.scenario.to_dict()}
