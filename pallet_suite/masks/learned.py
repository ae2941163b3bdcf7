"""The `learned` mask: a network's L x W map for the chosen box, thresholded, within the pallet's geometry.

Two networks: the per-cell 2D CNN over support channels (`pallet_suite.masks.cellnet`, the default)
and the paper's 3D U-Net over the voxel grid (`unet3d`, kept for the ablation). A checkpoint names
its network (`network.kind`; checkpoints without one are U-Nets). The rest of this docstring is the
U-Net's input.

Input encoding (shared by training and inference through `Encoding.encode`), per voxel:

- channels 0-1: the pallet's density and rigidity, divided by the catalog's largest values;
- channel 2, the *landing column*: for every cell (x, y) where the box fits, the voxels its body
  would fill if its minimum corner went to (x, y) and it dropped (z from the drop height to the
  drop height plus its height). The label of a cell depends on the maximum of the heightmap over the
  box's footprint, a window-max a small network finds hard to learn; this channel hands it over, and
  with it the support level each footprint cell is compared with;
- channel 3, the *footprint profile*: at corner (x, y), voxel z holds the share of the box's
  footprint cells whose heightmap is z. At the drop height this is the support ratio; below it, the
  gaps. It is also indexed by the corner, so the decision for a cell can be made by local
  convolutions instead of an aggregation over an up-to-8x8 window learnt from few samples;
- channels 4-8: the box's rotated size (over L, W, H), density and rigidity, broadcast as constants
  (the paper's input), so the network knows the load and the footprint.

Channels 2-3 (and the label) are indexed by the box's minimum corner, channels 0-1 by voxel; the
training augmentation relies on that split (`CORNER_CHANNELS`, `SIZE_CHANNELS`).

The network's map is thresholded and then restricted to cells where the box fits on the pallet
under the height limit (the `none` mask: pure geometry, no reason to learn it); the env projects the
policy's cell onto the result. Without a checkpoint the network starts random, as in the paper.
Checkpoints are a plain state dict (`mask.pt`, read with `weights_only=True`) beside a JSON config
(`mask.json`) in one folder.
"""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
import torch
from numpy.lib.stride_tricks import sliding_window_view

import pallet_suite.torch_cpu  # noqa: F401  (subnormals flushed: see the module)
from pallet_suite.atomic import atomic_write
from pallet_suite.boxes import Box
from pallet_suite.cells import MASK_CHANNELS
from pallet_suite.errors import CheckpointError, PalletError
from pallet_suite.json_files import read_json
from pallet_suite.masks.base import MaskProvider
from pallet_suite.masks.cellnet import KIND, CellEncoding, CellMaskNet, CellNetConfig
from pallet_suite.masks.config import probability
from pallet_suite.masks.unet import MaskUNet, UNetConfig
from pallet_suite.pallet import PalletState
from pallet_suite.scenario import Scenario
from pallet_suite.schema import Bound, check_keys, integer, mapping
from pallet_suite.tensors import load_tensors

WEIGHTS_FILE = "mask.pt"
CONFIG_FILE = "mask.json"
FORMAT = "pallet_suite.mask/2"
# mask.json: the network, its encoding and threshold, and what the online mask (updates, best_iou,
# stale) or `pallet mask-train` (metrics) add.
META_KEYS = ("format", "network", "encoding", "threshold", "updates", "best_iou", "stale", "metrics")
MAX_COUNT = 10 ** 12
FRACTION = Bound(0.0, 1.0)
CHANNELS = 9
CORNER_CHANNELS = (2, 3)  # indexed by the box's minimum corner, like the label
SIZE_CHANNELS = (4, 5)    # footprint length / L and width / W


@dataclass(frozen=True)
class Encoding:
    """How a (pallet state, box, orientation) request becomes network input for one grid."""

    grid: tuple[int, int, int]
    density_scale: float
    rigidity_scale: float

    @classmethod
    def for_scenario(cls, scenario: Scenario) -> "Encoding":
        types = scenario.box_types
        return cls(scenario.grid_shape, max(b.density for b in types), max(b.rigidity for b in types))

    def encode(self, state: PalletState, box: Box, orientation: int) -> tuple[np.ndarray, np.ndarray]:
        """(float32[CHANNELS, L, W, H] input, bool[L, W] cells where the box fits)."""
        length, width, height = self.grid
        extent = state.extent(box, orientation)
        drop = state.drop_map(extent)
        fits = (drop >= 0) & (drop + extent[2] <= height)
        out = np.empty((CHANNELS, length, width, height), dtype=np.float32)
        out[0] = state.voxels[0] / self.density_scale
        out[1] = state.voxels[1] / self.rigidity_scale
        z = np.arange(height)
        out[2] = fits[:, :, None] & (z >= drop[:, :, None]) & (z < (drop + extent[2])[:, :, None])
        out[3] = 0.0
        if extent[0] <= length and extent[1] <= width:
            windows = sliding_window_view(state.heightmap, extent[:2])
            profile = np.eye(height + 1, dtype=np.float32)[windows].mean(axis=(2, 3))[..., :height]
            out[3, :windows.shape[0], :windows.shape[1]] = profile
        constants = (extent[0] / length, extent[1] / width, extent[2] / height,
                     box.density / self.density_scale, box.rigidity / self.rigidity_scale)
        for channel, value in enumerate(constants, start=4):
            out[channel] = value
        return out, fits

    def to_meta(self) -> dict:
        return {**asdict(self), "grid": list(self.grid)}

    def encode_batch(self, requests: Sequence[tuple[PalletState, Box, int]]) -> tuple[torch.Tensor, np.ndarray]:
        """(float32 tensor[B, CHANNELS, L, W, H], bool[B, L, W] fit maps)."""
        inputs = np.empty((len(requests), CHANNELS, *self.grid), dtype=np.float32)
        fits = np.empty((len(requests), *self.grid[:2]), dtype=bool)
        for i, (state, box, orientation) in enumerate(requests):
            inputs[i], fits[i] = self.encode(state, box, orientation)
        return torch.from_numpy(inputs), fits


NETS = ("cells", "unet3d")
MaskNet = MaskUNet | CellMaskNet
MaskEncoding = Encoding | CellEncoding


def encoding_for(scenario: Scenario, net: str = "cells") -> MaskEncoding:
    """The input encoding of network kind `net` for a scenario."""
    if net not in NETS:
        raise CheckpointError(f"unknown mask network '{net}' (known: {', '.join(NETS)})")
    return CellEncoding.for_scenario(scenario) if net == "cells" else Encoding.for_scenario(scenario)


def new_model(encoding: MaskEncoding, widths: tuple[int, ...] | None = None, seed: int = 0,
              arm_reach: bool | None = None) -> MaskNet:
    """A randomly initialised network for this encoding (seeded, without touching torch's global generator).

    `widths`: the U-Net's channels per level, or (width,) of the per-cell network, which learns the
    arm's reach when `arm_reach` says so (by default, when the scenario names an arm)."""
    with torch.random.fork_rng():
        torch.manual_seed(seed)
        if isinstance(encoding, CellEncoding):
            width = CellNetConfig.width if widths is None else int(widths[0])
            learns_reach = encoding.scenario.arm is not None if arm_reach is None else arm_reach
            return CellMaskNet(CellNetConfig(width=width, arm_reach=learns_reach))
        if arm_reach:
            raise CheckpointError("only the per-cell mask network (cells) can learn an arm's reach")
        config = UNetConfig(CHANNELS, encoding.grid[2]) if widths is None else UNetConfig(
            CHANNELS, encoding.grid[2], tuple(widths))
        return MaskUNet(config)


class LearnedMask(MaskProvider):
    """Feasible cells from the network: sigmoid(logit) > threshold, within the pallet geometry."""

    name = "learned"

    def __init__(self, model: MaskNet, encoding: MaskEncoding, threshold: float = 0.5) -> None:
        if not 0.0 < threshold < 1.0:
            raise ValueError(f"threshold must lie in (0, 1), got {threshold}")
        self.model, self.encoding, self.threshold = model.eval(), encoding, threshold
        self._logit_threshold = float(np.log(threshold / (1.0 - threshold)))

    def logits(self, requests: Sequence[tuple[PalletState, Box, int]]) -> tuple[np.ndarray, np.ndarray]:
        """(float32[B, L, W] raw logits, bool[B, L, W] fit maps) in one forward pass."""
        inputs, fits = self.encoding.encode_batch(requests)
        self.model.eval()
        with torch.inference_mode():
            return self.model(inputs).numpy(), fits

    def feasible_batch(self, requests: Sequence[tuple[PalletState, Box, int]]) -> np.ndarray:
        if not requests:
            return np.zeros((0, *self.encoding.grid[:2]), dtype=bool)
        logits, fits = self.logits(requests)
        return (logits > self._logit_threshold) & fits

    def feasible(self, state: PalletState, box: Box, orientation: int) -> np.ndarray:
        return self.feasible_batch([(state, box, orientation)])[0]

    def feasible_encoded(self, inputs: np.ndarray) -> np.ndarray:
        """bool[B, L, W] from inputs already encoded for this network (the per-cell observation's
        mask channels), before the fit restriction: what the training loop uses, since the env
        process has already computed the channels."""
        self.model.eval()
        with torch.inference_mode():
            return self.model(torch.as_tensor(inputs)).numpy() > self._logit_threshold


def _files(path: str | Path) -> tuple[Path, Path]:
    """(weights, config) paths for a checkpoint folder or its weights file."""
    path = Path(path)
    folder = path.parent if path.suffix == ".pt" else path
    return folder / (path.name if path.suffix == ".pt" else WEIGHTS_FILE), folder / CONFIG_FILE


def save_checkpoint(path: str | Path, model: MaskNet, encoding: MaskEncoding, threshold: float = 0.5,
                    extra: dict | None = None) -> Path:
    """Write weights (plain state dict) and JSON config into folder `path`, each file atomically."""
    weights, config = _files(path)
    weights.parent.mkdir(parents=True, exist_ok=True)
    meta = {"format": FORMAT, "network": model.config.to_dict(),
            "encoding": encoding.to_meta(), "threshold": threshold,
            **(extra or {})}
    state = {k: v.detach().cpu().clone() for k, v in model.state_dict().items()}
    atomic_write(weights, lambda handle: torch.save(state, handle))
    atomic_write(config, lambda handle: handle.write(json.dumps(meta, indent=2).encode()))
    return weights.parent


def check_meta(meta: dict) -> None:
    """PalletError naming the first field of a mask.json outside META_KEYS or out of range: the online
    mask's counters (updates, stale) are counts, its best IoU a fraction (or null before the first)."""
    check_keys(meta, META_KEYS, "", PalletError)
    for key in ("updates", "stale"):
        if key in meta:
            integer(meta[key], key, PalletError, 0, MAX_COUNT)
    if meta.get("best_iou") is not None:
        FRACTION.check(meta["best_iou"], "best_iou", PalletError)
    if "metrics" in meta:
        mapping(meta["metrics"], "metrics", PalletError)


def load_checkpoint(path: str | Path, scenario: Scenario | None = None) -> tuple[MaskNet, MaskEncoding, dict]:
    """(model, encoding, config) from a checkpoint; CheckpointError if missing, unreadable or for another grid
    (the per-cell network takes any grid within its own)."""
    weights, config = _files(path)
    if not weights.is_file() or not config.is_file():
        raise CheckpointError(f"mask checkpoint not found: {path} (needs {WEIGHTS_FILE} and {CONFIG_FILE})")
    meta = read_json(config, CheckpointError, "mask checkpoint config")
    try:
        if isinstance(meta, dict):
            check_meta(meta)
        if not isinstance(meta, dict) or meta.get("format") != FORMAT:
            raise ValueError(f"format {meta.get('format') if isinstance(meta, dict) else meta!r}, expected {FORMAT!r}")
        enc, kind = meta["encoding"], meta["network"].get("kind", "unet3d")
        if kind == KIND:
            from pallet_suite.scenario import parse_scenario

            encoding = CellEncoding(tuple(int(g) for g in enc["grid"]), parse_scenario(enc["scenario"], "mask.json"))
            network = CellNetConfig.from_dict(meta["network"])
            expected = len(MASK_CHANNELS)
        else:
            encoding = Encoding(tuple(int(g) for g in enc["grid"]), float(enc["density_scale"]),
                                float(enc["rigidity_scale"]))
            network = UNetConfig.from_dict(meta["network"])
            expected = CHANNELS
        probability(meta.get("threshold", 0.5), "threshold")
    except (ValueError, KeyError, TypeError, AttributeError, PalletError) as exc:
        raise CheckpointError(f"{config}: not a mask checkpoint config ({exc})") from None
    if network.in_channels != expected:
        raise CheckpointError(f"{config}: network takes {network.in_channels} channels, this code encodes {expected}")
    if (scenario is not None and kind == KIND and encoding.grid != scenario.grid_shape
            and all(s <= g for s, g in zip(scenario.grid_shape, encoding.grid))):
        # the per-cell network is fully convolutional: it serves any grid within the one it was trained on
        encoding = CellEncoding(scenario.grid_shape, encoding.scenario)
    if scenario is not None and encoding.grid != scenario.grid_shape:
        raise CheckpointError(f"{path}: trained for a {'x'.join(map(str, encoding.grid))} grid, the scenario "
                              f"'{scenario.name}' has {'x'.join(map(str, scenario.grid_shape))}")
    model = CellMaskNet(network) if kind == KIND else MaskUNet(network)
    state = load_tensors(weights)
    try:
        model.load_state_dict(state)
    except (RuntimeError, ValueError, KeyError, AttributeError) as exc:
        raise CheckpointError(f"{weights}: weights do not load ({str(exc).splitlines()[0]})") from None
    return model.eval(), encoding, meta


def make_learned_mask(scenario: Scenario, checkpoint: str | Path | None = None, seed: int = 0,
                      threshold: float | None = None, net: str = "cells") -> LearnedMask:
    """The `learned` provider: from a checkpoint, or a seeded random network of kind `net` when there is none."""
    if checkpoint is None:
        encoding = encoding_for(scenario, net)
        return LearnedMask(new_model(encoding, seed=seed), encoding, 0.5 if threshold is None else threshold)
    model, encoding, meta = load_checkpoint(checkpoint, scenario)
    return LearnedMask(model, encoding, float(meta.get("threshold", 0.5)) if threshold is None else threshold)
