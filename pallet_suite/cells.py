"""Per-cell channels of a placement option: the input of the per-cell policy and of the 2D mask network.

One option (a box in one orientation on the current pallet) becomes float32[CHANNELS, L, W],
indexed by the box's minimum corner like the action and the label. Channels:

  the greedy terms (`pallet_suite.planners.features.TERMS`): drop, top, gap, contact, corner,
    headroom, support, on_soft, on_hard, floor;
  corners         supported footprint corners / 4 (1 on the floor);
  half supports   share of each half of the footprint (low x, high x, low y, high y) resting on
                  what lies below: a box whose centre of mass is past its support tips;
  top rigidity    mean and minimum rigidity of the box tops the footprint rests on, and the
                  smallest rigidity in any column under the footprint (a soft box deep in the
                  stack crushes too), over the catalog's largest;
  top density     mean density of those tops;
  the box         strength (density x rigidity over the catalog's largest), density, rigidity,
                  mass over the heaviest box, and its extent over (L, W, H);
  the episode     share of the catalog's hard boxes still to come and the pallet's utilisation.

The last two (`CONTEXT_CHANNELS`), `headroom` and `corner` depend on the episode or on
where the pallet's corner is, not on physics: the mask network leaves them out (`MASK_CHANNELS`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from pallet_suite.boxes import Box
from pallet_suite.pallet import PalletState
from pallet_suite.planners.features import TERMS, StepContext, box_strength, cell_terms
from pallet_suite.scenario import Scenario

EXTRA = ("corners", "support_x_low", "support_x_high", "support_y_low", "support_y_high", "top_rigidity_mean",
         "top_rigidity_min", "column_rigidity_min", "top_density_mean")
BOX = ("strength", "density", "rigidity", "mass", "length", "width", "height")
CONTEXT = ("hard_left", "utilization")
NAMES = TERMS + EXTRA + BOX + CONTEXT
CHANNELS = len(NAMES)
MASK_CHANNELS = tuple(i for i, n in enumerate(NAMES) if n not in CONTEXT + ("headroom", "corner"))


@dataclass(frozen=True)
class OptionEncoder:
    """Turns (pallet, box, orientation) into the option's channels and its fit map, for one scenario."""

    scenario: Scenario

    def __post_init__(self) -> None:
        types = self.scenario.box_types
        object.__setattr__(self, "strength", box_strength(self.scenario))
        object.__setattr__(self, "density_scale", max(b.density for b in types))
        object.__setattr__(self, "rigidity_scale", max(b.rigidity for b in types))
        object.__setattr__(self, "mass_scale", max(b.density * b.volume for b in types))

    def context(self, pallet: PalletState) -> StepContext:
        return StepContext.of(pallet, self.strength)

    def encode(self, pallet: PalletState, box: Box, orientation: int,
               context: StepContext | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(float32[CHANNELS, L, W] channels, bool[L, W] cells where the box fits on the pallet)."""
        context = context or self.context(pallet)
        length, width, height = pallet.shape
        extent = pallet.extent(box, orientation)
        drop = pallet.drop_map(extent)
        fits = (drop >= 0) & (drop + extent[2] <= height)
        out = np.zeros((CHANNELS, length, width), dtype=np.float32)
        terms = cell_terms(pallet, extent, drop, context)
        for i, name in enumerate(TERMS):
            out[i] = terms[name]
        lx, ly, lz = extent
        n, m = length - lx + 1, width - ly + 1
        if n > 0 and m > 0:
            out[len(TERMS):len(TERMS) + len(EXTRA), :n, :m] = self._support_detail(pallet, extent, drop[:n, :m])
        strength = self.strength.get(box, box.density * box.rigidity / (self.density_scale * self.rigidity_scale))
        values = (strength, box.density / self.density_scale, box.rigidity / self.rigidity_scale,
                  box.density * box.volume / self.mass_scale, lx / length, ly / width, lz / height,
                  context.hard_left, pallet.utilization)
        for i, value in enumerate(values, start=len(TERMS) + len(EXTRA)):
            out[i] = value
        out[:, ~fits] = 0.0
        return out, fits

    def _support_detail(self, pallet: PalletState, extent: tuple[int, int, int], drop: np.ndarray) -> np.ndarray:
        """The EXTRA channels over the n x m corners where the footprint is on the pallet."""
        lx, ly, _ = extent
        heightmap = pallet.heightmap
        windows = sliding_window_view(heightmap, (lx, ly))
        touching = windows == drop[:, :, None, None]
        floor = drop == 0
        column = np.indices(heightmap.shape)
        top_index = np.clip(heightmap - 1, 0, None)
        top_rigidity = np.where(heightmap > 0, pallet.voxels[1][column[0], column[1], top_index], 0.0)
        top_density = np.where(heightmap > 0, pallet.voxels[0][column[0], column[1], top_index], 0.0)
        rigidity = pallet.voxels[1]
        column_min = np.where(heightmap > 0, np.where(rigidity > 0, rigidity, np.inf).min(axis=2), np.inf)
        hx, hy = max(lx // 2, 1), max(ly // 2, 1)
        halves = [touching[:, :, :hx, :], touching[:, :, lx - hx:, :], touching[:, :, :, :hy], touching[:, :, :, ly - hy:]]
        corners = (touching[:, :, 0, 0].astype(np.float32) + touching[:, :, 0, -1] + touching[:, :, -1, 0]
                   + touching[:, :, -1, -1]) / 4
        count = np.maximum(touching.sum(axis=(2, 3)), 1)
        rig_windows = sliding_window_view(top_rigidity, (lx, ly))
        mean_rig = (rig_windows * touching).sum(axis=(2, 3)) / count
        min_rig = np.where(touching, rig_windows, np.inf).min(axis=(2, 3))
        mean_den = (sliding_window_view(top_density, (lx, ly)) * touching).sum(axis=(2, 3)) / count
        col_min = sliding_window_view(column_min, (lx, ly)).min(axis=(2, 3))
        rs = self.rigidity_scale
        out = np.stack([np.where(floor, 1.0, corners)]
                       + [np.where(floor, 1.0, h.mean(axis=(2, 3))) for h in halves]
                       + [np.where(floor, 1.0, mean_rig / rs), np.where(floor, 1.0, np.minimum(min_rig, rs) / rs),
                          np.where(np.isfinite(col_min), np.minimum(col_min, rs) / rs, 1.0),
                          np.where(floor, 0.0, mean_den / self.density_scale)])
        return out.astype(np.float32)
